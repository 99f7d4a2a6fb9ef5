"""The GRF estimator (paper section III-C): proprioception -> the four normalized GRFs, at 100 Hz.

A real Go1 has no reliable foot-force sensing, so the oscillators may be fed a prediction of
G_i = min(N_i / (g M), 1) instead of the simulator's. The estimator is a small MLP whose input is,
for each of the last `history_steps` control steps (10 ms apart, newest first):

    joint angles relative to the home pose (12, rad), joint velocities (12, rad/s),
    foot contact I_i (4, 1.0 where the touch sensor reads more than `contact_threshold_n`,
    like a foot switch, else 0.0)

so 28 * history_steps inputs (84 by default), and whose output is the four G in [0, 1] (sigmoid),
legs in the paper's order RF, LF, RH, LH. Its training target is G_sim `target_lead_s` after the
reading (0 by default: the G of the same reading). The prediction made at a control step is held
while the oscillators integrate the five 2-ms physics steps that follow, so a target of the same
reading reaches them 2-10 ms late; at 4 Hz a few ms of delay put the load later in stance, where
the feedback slows the phase (`lead_target`, docs/protocols.md). The inputs are read from MuJoCo sensor data through the
`Go1Layout` accessors (`joint_angles`, `joint_velocities`, `foot_forces`).

- `GrfEstimator`: the network (torch, for training) with a numpy forward pass (for the 100-Hz loop,
  no torch call per step), `fit` (MSE against G_sim), `state`/`set_state` (the weights that are
  sent to the environments), `save`/`load` (`grf_estimator.pt` + a JSON sidecar).
- `InputHistory`: the rolling input frames of n robots (fresh episodes start from a full history
  of their first frame).
- `collect_dataset`: (inputs, G_sim) pairs from rollouts of a low-level policy.
- `rollout_predictions`: G_sim and G_pred side by side along a fixed-command rollout (plots).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from mw_lib.errors import CheckpointError, ObservationError
from mw_lib.go1 import constants as c

# Touch-sensor force above which a foot counts as in contact (N): a foot switch's threshold.
CONTACT_THRESHOLD_N = 1.0
# Size of one input frame: joint angles (12), joint velocities (12), contact indicators (4).
FRAME_SIZE = 2 * c.N_JOINTS + c.N_LEGS
# File names of a saved estimator (inside a policy folder).
ESTIMATOR_FILE = "grf_estimator.pt"
ESTIMATOR_SIDECAR = "grf_estimator.json"
# Smallest input standard deviation used by the normalization (a constant input is not divided by 0).
_MIN_STD = 1e-3


@dataclasses.dataclass(frozen=True)
class EstimatorConfig:
    """Architecture, inputs and training of the GRF estimator."""

    history_steps: int = 3
    """input frames: the newest and the previous history_steps - 1 control steps (10 ms apart)"""
    hidden: tuple = (128, 128)
    """hidden layer widths (ELU)"""
    contact_threshold_n: float = CONTACT_THRESHOLD_N
    """touch force (N) above which a foot's contact indicator is 1"""
    learning_rate: float = 1e-3
    """Adam learning rate"""
    epochs: int = 4
    """passes over the data per `fit` call (one call per PPO rollout in the curriculum)"""
    batch_size: int = 512
    """minibatch size"""
    seed: int = 0
    """seed of the weight initialization and the minibatch shuffling"""
    target_lead_s: float = 0.0
    """the target is G_sim this long after the reading (s, 0 to one control step, 0.01): 0 is the
    G of the same reading; 0.005 the middle of the control step over which the output is held"""

    def __post_init__(self):
        if not 0.0 <= self.target_lead_s <= c.CONTROL_TIMESTEP + 1e-12:
            raise ValueError(f"target_lead_s must be in [0, {c.CONTROL_TIMESTEP}] s (one control "
                             f"step), got {self.target_lead_s}")

    @property
    def input_size(self) -> int:
        """Returns the number of inputs (FRAME_SIZE per history step)."""
        return FRAME_SIZE * self.history_steps


def config_from_dict(d: dict) -> EstimatorConfig:
    """Rebuilds an EstimatorConfig from its JSON form."""
    d = dict(d)
    d["hidden"] = tuple(d["hidden"])
    return EstimatorConfig(**d)


def lead_target(g_reading: np.ndarray, g_substeps: np.ndarray, lead_s: float,
                substep_s: float = c.PHYSICS_TIMESTEP) -> np.ndarray:
    """Returns G_sim `lead_s` after a reading (n, 4), linearly interpolated.

    Args:
      g_reading: G_sim of the reading the estimator's inputs come from (n, 4), at time 0.
      g_substeps: G_sim after each physics step of the control step that follows (n, K, 4), at
        substep_s, 2 substep_s, ..., K substep_s (the task's `substep_grf_sim`).
      lead_s: 0 to K substep_s (s).
    """
    g_reading = np.asarray(g_reading, dtype=float)
    if lead_s <= 0.0:
        return g_reading.copy()
    g = np.concatenate([g_reading[:, None], np.asarray(g_substeps, dtype=float)], axis=1)
    pos = lead_s / substep_s
    if pos > g.shape[1] - 1 + 1e-9:
        raise ValueError(f"lead {lead_s} s is past the {g.shape[1] - 1} physics steps given")
    k = min(int(np.floor(pos)), g.shape[1] - 2)
    a = pos - k
    return (1.0 - a) * g[:, k] + a * g[:, k + 1]


def input_frame(layout, sensordata: np.ndarray, contact_threshold_n: float = CONTACT_THRESHOLD_N):
    """Returns one input frame (n, 28) from sensor data (n, nsensordata): q - home, qd, contact."""
    q = layout.joint_angles(sensordata) - c.HOME_JOINT_POSE
    qd = layout.joint_velocities(sensordata)
    contact = (layout.foot_forces(sensordata) > contact_threshold_n).astype(float)
    return np.concatenate([q, qd, contact], axis=-1)


class InputHistory:
    """The estimator's inputs for `n` robots: the newest `history_steps` frames, newest first."""

    def __init__(self, n: int, history_steps: int, contact_threshold_n: float = CONTACT_THRESHOLD_N):
        self.n = n
        self.history_steps = history_steps
        self.contact_threshold_n = contact_threshold_n
        self.frames = np.zeros((n, history_steps, FRAME_SIZE))

    def push(self, layout, sensordata: np.ndarray, fresh=None) -> np.ndarray:
        """Adds the frame read from `sensordata` (n, nsensordata); returns the inputs (n, 28 H).

        `fresh` (n,) bool marks robots whose episode just began: their whole history is set to
        this frame (a robot standing still has had the same reading for a while).
        """
        frame = input_frame(layout, sensordata, self.contact_threshold_n)
        self.frames[:, 1:] = self.frames[:, :-1]
        self.frames[:, 0] = frame
        if fresh is not None and np.any(fresh):
            self.frames[fresh] = frame[fresh, None, :]
        return self.frames.reshape(self.n, -1).copy()


def _elu(x):
    return np.where(x > 0, x, np.expm1(np.minimum(x, 0)))


class GrfEstimator:
    """The GRF estimator: a torch MLP (for `fit`) and the same network in numpy (for `__call__`).

    The input normalization (mean, std) is part of the weights: it is fitted on the first data
    `fit` sees and then kept, so the estimator's state is one dict of arrays.
    """

    def __init__(self, config: EstimatorConfig = EstimatorConfig()):
        import torch

        self.config = config
        self.input_size = config.input_size
        self.history_steps = config.history_steps
        self.contact_threshold_n = config.contact_threshold_n
        self.info: dict = {"updates": 0, "samples_seen": 0}
        generator = torch.Generator().manual_seed(config.seed)
        layers, width = [], self.input_size
        for h in config.hidden:
            layers += [torch.nn.Linear(width, h), torch.nn.ELU()]
            width = h
        layers.append(torch.nn.Linear(width, c.N_LEGS))
        self.net = torch.nn.Sequential(*layers)
        with torch.no_grad():  # seeded initialization, independent of the global torch seed
            for p in self.net.parameters():
                if p.ndim == 2:
                    bound = 1.0 / np.sqrt(p.shape[1])
                    p.uniform_(-bound, bound, generator=generator)
                else:
                    p.zero_()
        self.in_mean = np.zeros(self.input_size, dtype=np.float32)
        self.in_std = np.ones(self.input_size, dtype=np.float32)
        self.normalization_fitted = False
        self._optimizer = None
        self._rng = np.random.default_rng(config.seed)
        self._sync_numpy()

    # --- inference ----------------------------------------------------------------------------
    def new_history(self, n: int) -> InputHistory:
        """Returns an empty input history for `n` robots that matches this estimator's inputs."""
        return InputHistory(n, self.history_steps, self.contact_threshold_n)

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """Returns G_pred (n, 4) in [0, 1] for inputs (n, input_size) (numpy, float32 inside)."""
        x = np.asarray(inputs, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != self.input_size:
            raise ObservationError(f"the GRF estimator takes inputs (n, {self.input_size}) "
                                   f"({self.history_steps} frames of {FRAME_SIZE}); got {x.shape}")
        h = (x - self.in_mean) / self.in_std
        for i, (w, b) in enumerate(self._np_layers):
            h = h @ w + b
            if i < len(self._np_layers) - 1:
                h = _elu(h)
        return (0.5 + 0.5 * np.tanh(0.5 * h)).astype(float)  # the sigmoid, without overflow

    def predict_from_sensordata(self, layout, sensordata: np.ndarray) -> np.ndarray:
        """Returns G_pred (n, 4) from one sensor reading, as at the start of an episode."""
        history = self.new_history(len(sensordata))
        return self(history.push(layout, sensordata, fresh=np.ones(len(sensordata), bool)))

    def _sync_numpy(self) -> None:
        """Copies the torch weights into the numpy forward pass."""
        linears = [m for m in self.net if hasattr(m, "weight")]
        self._np_layers = [(m.weight.detach().numpy().T.astype(np.float32).copy(),
                            m.bias.detach().numpy().astype(np.float32).copy()) for m in linears]

    # --- weights: what is sent to the environments --------------------------------------------
    def state(self) -> dict:
        """Returns the weights and the input normalization as a dict of numpy arrays (copies)."""
        out = {f"net.{k}": v.detach().numpy().copy() for k, v in self.net.state_dict().items()}
        out["in_mean"] = self.in_mean.copy()
        out["in_std"] = self.in_std.copy()
        return out

    def set_state(self, state: dict) -> None:
        """Loads weights from `state()` of an estimator with the same configuration."""
        import torch

        net_state = {k[4:]: torch.as_tensor(np.asarray(v)) for k, v in state.items()
                     if k.startswith("net.")}
        self.net.load_state_dict(net_state)
        self.in_mean = np.asarray(state["in_mean"], dtype=np.float32).copy()
        self.in_std = np.asarray(state["in_std"], dtype=np.float32).copy()
        self.normalization_fitted = True
        self._sync_numpy()

    # --- training -----------------------------------------------------------------------------
    def fit_normalization(self, inputs: np.ndarray) -> None:
        """Sets the input normalization from data (n, input_size)."""
        x = np.asarray(inputs, dtype=np.float64)
        self.in_mean = x.mean(axis=0).astype(np.float32)
        self.in_std = np.maximum(x.std(axis=0), _MIN_STD).astype(np.float32)
        self.normalization_fitted = True
        self._sync_numpy()

    def mse(self, inputs: np.ndarray, targets: np.ndarray) -> float:
        """Returns the mean squared error of G_pred against `targets` (n, 4)."""
        return float(np.mean((self(inputs) - np.asarray(targets)) ** 2))

    def fit(self, inputs: np.ndarray, targets: np.ndarray, epochs: int | None = None) -> dict:
        """Trains on (inputs (n, input_size), G_sim targets (n, 4)) with MSE; returns loss stats.

        The first call also fits the input normalization. Adam's state persists across calls (the
        online curriculum calls this once per PPO rollout).
        """
        import torch

        x = np.asarray(inputs, dtype=np.float32)
        y = np.asarray(targets, dtype=np.float32)
        if x.shape[0] != y.shape[0] or y.shape[1:] != (c.N_LEGS,):
            raise ObservationError(f"fit needs inputs (n, {self.input_size}) and targets (n, 4); "
                                   f"got {x.shape} and {y.shape}")
        if not self.normalization_fitted:
            self.fit_normalization(x)
        if self._optimizer is None:
            self._optimizer = torch.optim.Adam(self.net.parameters(), lr=self.config.learning_rate)
        mse_before = self.mse(x, y)
        xt = torch.as_tensor((x - self.in_mean) / self.in_std)
        yt = torch.as_tensor(y)
        n, bs = len(x), self.config.batch_size
        losses = []
        for _ in range(self.config.epochs if epochs is None else epochs):
            order = torch.as_tensor(self._rng.permutation(n))
            for start in range(0, n, bs):
                idx = order[start:start + bs]
                pred = torch.sigmoid(self.net(xt[idx]))
                loss = torch.mean((pred - yt[idx]) ** 2)
                self._optimizer.zero_grad()
                loss.backward()
                self._optimizer.step()
                losses.append(float(loss.detach()))
        self._sync_numpy()
        self.info["updates"] += 1
        self.info["samples_seen"] += int(n) * (self.config.epochs if epochs is None else epochs)
        return {"mse_before": mse_before, "mse_after": self.mse(x, y),
                "train_loss_last_epoch": float(np.mean(losses[-max(1, -(-n // bs)):])) if losses else np.nan}

    # --- files --------------------------------------------------------------------------------
    def save(self, folder, extra: dict | None = None) -> Path:
        """Writes `grf_estimator.pt` (weights) and `grf_estimator.json` (config, inputs, info)."""
        import torch

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        torch.save({k: torch.as_tensor(v) for k, v in self.state().items()}, folder / ESTIMATOR_FILE)
        sidecar = {
            "kind": "grf_estimator",
            "config": dataclasses.asdict(self.config),
            "inputs": {"frame": ["joint_angles - home (12, rad)", "joint_velocities (12, rad/s)",
                                 f"contact (4, touch > {self.contact_threshold_n} N)"],
                       "history_steps": self.history_steps, "order": "newest first, 10 ms apart",
                       "input_size": self.input_size},
            "output": "normalized GRF G (4, RF LF RH LH) in [0, 1], sigmoid",
            "rate_hz": 100,
            "info": self.info,
            **(extra or {}),
        }
        (folder / ESTIMATOR_SIDECAR).write_text(json.dumps(sidecar, indent=2, default=float))
        return folder / ESTIMATOR_FILE

    @classmethod
    def load(cls, folder) -> "GrfEstimator":
        """Reads an estimator written by `save` from `folder`."""
        import torch

        folder = Path(folder)
        for name in (ESTIMATOR_FILE, ESTIMATOR_SIDECAR):
            if not (folder / name).exists():
                raise CheckpointError(f"GRF estimator folder {folder} lacks {name}")
        sidecar = json.loads((folder / ESTIMATOR_SIDECAR).read_text())
        est = cls(config_from_dict(sidecar["config"]))
        state = torch.load(folder / ESTIMATOR_FILE, map_location="cpu", weights_only=True)
        try:
            est.set_state({k: v.numpy() for k, v in state.items()})
        except RuntimeError as err:
            raise CheckpointError(f"{folder / ESTIMATOR_FILE} does not match its sidecar: {err}") from err
        est.info = sidecar.get("info", est.info)
        est.sidecar = sidecar
        return est


# -------------------------------------------------------------------------------------- data

def collect_dataset(policy, n_envs: int = 16, seconds: float = 10.0, seed: int = 0,
                    task_config=None, history_steps: int = EstimatorConfig.history_steps,
                    contact_threshold_n: float = CONTACT_THRESHOLD_N, estimator=None,
                    target_lead_s: float = 0.0) -> dict:
    """Runs `policy` on `n_envs` robots for `seconds` and returns (inputs, G_sim) pairs.

    The robots follow the training distribution of the policy's task config (random commands,
    domain randomization, auto-reset on falls and at the episode end), or `task_config`. A policy
    trained with the 'predicted' source runs with `estimator` (or its `grf_estimator`) at rho = 1.
    Returns a dict: 'inputs' (N, 28 H), 'targets' (N, 4) the simulated G `target_lead_s` after the
    reading (`lead_target`), 'targets_now' (N, 4) the simulated G of the same reading, 'env' (N,)
    the robot index, 'step' (N,) the control step, 'vx_cmd' and 'freq_hz' (N,).
    """
    from mw_lib.tasks.phase_tracking import BatchedPhaseTracking

    cfg = task_config if task_config is not None else policy.task_config
    env = BatchedPhaseTracking(n_envs, cfg, seed=seed)
    if cfg.grf_source == "predicted":
        est = estimator if estimator is not None else getattr(policy, "grf_estimator", None)
        if est is None:
            raise CheckpointError("collecting with the 'predicted' G source needs an estimator")
        env.core.set_grf_estimator(est, rho=1.0)
    history = InputHistory(n_envs, history_steps, contact_threshold_n)
    obs = env.reset()
    fresh = np.ones(n_envs, bool)
    n_steps = int(round(seconds / c.CONTROL_TIMESTEP))
    out = {k: [] for k in ("inputs", "targets", "targets_now", "env", "step", "vx_cmd", "freq_hz")}
    for step in range(n_steps):
        out["inputs"].append(history.push(env.layout, env.sensordata, fresh))
        g_now = env.layout.normalized_grf(env.sensordata).copy()
        out["targets_now"].append(g_now)
        out["env"].append(np.arange(n_envs))
        out["step"].append(np.full(n_envs, step))
        out["vx_cmd"].append(env.core.vx_cmd.copy())
        out["freq_hz"].append(env.core.freq_hz.copy())
        obs, _, terminated, truncated = env.step(policy(obs))
        # The physics steps just taken are those over which a prediction from this reading is held.
        out["targets"].append(lead_target(g_now, env.substep_grf_sim, target_lead_s))
        fresh = terminated | truncated
        if np.any(fresh):
            obs = env.reset(np.flatnonzero(fresh))
    return {k: np.concatenate(v, axis=0) for k, v in out.items()}


def rollout_predictions(policy, estimator, freq_hz: float = 2.0, vx_mps: float = 0.8,
                        seconds: float = 4.0, grf_source: str | None = None, seed: int = 0) -> dict:
    """Runs one robot at fixed commands (no randomization) and returns G_sim and G_pred per step.

    The oscillators are fed `grf_source` (the policy's own by default; 'predicted' uses
    `estimator` at rho = 1). Returns 't' (T,), 'g_sim' (T, 4) and 'g_pred' (T, 4) at 100 Hz, the
    prediction made from the reading whose simulated G is beside it.
    """
    from mw_lib.tasks.phase_tracking import NO_RANDOMIZATION, BatchedPhaseTracking

    cfg = dataclasses.replace(policy.task_config, randomization=NO_RANDOMIZATION,
                              episode_seconds=seconds + 1.0)
    if grf_source is not None:
        cfg = dataclasses.replace(cfg, grf_source=grf_source)
    env = BatchedPhaseTracking(1, cfg, seed=seed)
    if cfg.grf_source == "predicted":
        env.core.set_grf_estimator(estimator, rho=1.0)
    env.reset()
    env.set_commands(vx_mps, freq_hz)
    history = estimator.new_history(1)
    obs = env.observe(noise=False)
    g_sim, g_pred = [], []
    for step in range(int(round(seconds / c.CONTROL_TIMESTEP))):
        g_pred.append(estimator(history.push(env.layout, env.sensordata, np.array([step == 0])))[0])
        g_sim.append(env.layout.normalized_grf(env.sensordata)[0].copy())
        obs, _, terminated, _ = env.step(policy(obs))
        if terminated[0]:
            break
    t = np.arange(len(g_sim)) * c.CONTROL_TIMESTEP
    return {"t": t, "g_sim": np.array(g_sim), "g_pred": np.array(g_pred)}

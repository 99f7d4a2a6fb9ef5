"""Robustness of the low-level policy in randomized worlds (docs/protocols.md, robustness).

`robustness_episodes(policy, randomization, n_episodes)` walks the policy for `seconds` per
episode at v_x = 0.8 m/s and a stepping frequency drawn uniformly in 1.5-4 Hz, with the world and
sensing drawn from a `DomainRandomization` set, and returns one row per episode: the frequency,
whether and when it fell and why, the measured deviation of the RF stepping frequency, and the
randomization actually applied (read back from each MuJoCo model, not from the ranges).
`summarize` turns the rows into the counts the issue's goals are stated in.

The named sets (`RANDOMIZATION_SETS`):

- `train`: the low level's standard training randomization (`DomainRandomization()`, the shipped
  sim policy's; the same worlds for every policy);
- `wide`: friction x0.4-1.5, trunk mass -1 to +2.5 kg, motor strength x0.8-1.2, latency 0-40 ms,
  pushes up to 0.5 m/s every ~3 s, the training's sensor noise;
- `slope`: a uniform slope of 0-6 degrees in any direction, nothing else randomized, the IMU
  reading the true (tilted) gravity; `slope-level`: the same with the IMU's gravity computed
  against the world's vertical (biased by the slope angle);
- `rough`: mildly rough ground, bumps 0.2 m apart of a peak-to-peak height drawn in 0-4 cm
  (`mw_lib.go1.terrain`; the feet swing 7 cm high), nothing else randomized.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mw_lib.errors import CheckpointError, MwError
from mw_lib.evaluation import metrics as analysis
from mw_lib.go1 import constants as c
from mw_lib.paper import TEST_VX_MPS
from mw_lib.tasks.phase_tracking import BatchedPhaseTracking, DomainRandomization

# Frequency range of the episodes (Hz): the paper's test range.
FREQ_RANGE_HZ = (1.5, 4.0)
# Seconds excluded from the deviation statistics (the gait settles from standing).
WARMUP_S = 3.0
# The wider randomization of the robustness goal (issue: low level without force sensors).
WIDE = DomainRandomization(friction_range=(0.4, 1.5), added_mass_range_kg=(-1.0, 2.5),
                           motor_strength_range=(0.8, 1.2), latency_range_s=(0.0, 0.04),
                           push_interval_s=3.0, push_velocity_mps=0.5)
# Slopes alone: everything else nominal and noise-free.
_QUIET = dict(friction_range=(1.0, 1.0), added_mass_range_kg=(0.0, 0.0), motor_strength_range=(1.0, 1.0),
              latency_range_s=(0.0, 0.0), gyro_noise=0.0, gravity_noise=0.0, joint_angle_noise=0.0,
              joint_velocity_noise=0.0, push_interval_s=1e9, push_velocity_mps=0.0)
SLOPE_MAX_DEG = 6.0
SLOPE = DomainRandomization(slope_range_deg=(0.0, SLOPE_MAX_DEG), gravity_reading="true", **_QUIET)
SLOPE_LEVEL = DomainRandomization(slope_range_deg=(0.0, SLOPE_MAX_DEG), gravity_reading="level", **_QUIET)
ROUGH_MAX_M = 0.04
ROUGH = DomainRandomization(rough_height_range_m=(0.0, ROUGH_MAX_M), **_QUIET)
RANDOMIZATION_SETS = ("train", "wide", "slope", "slope-level", "rough")
# Seeds of the episode draws: choices (checkpoints, training changes) are made on validation
# draws; the test draws are run once per shipped policy (docs/protocols.md, what chose what).
VALIDATION_SEED = 1
TEST_SEED = 2026


# The low level's standard training randomization (the shipped sim policy's; the defaults).
TRAIN = DomainRandomization()


def randomization_set(name: str, policy=None) -> DomainRandomization:
    """The named randomization set. 'train' is the standard training randomization (`TRAIN`, the
    shipped sim policy's), the same for every policy, so that policies trained with a wider one
    are compared on the same worlds; `policy` is accepted for symmetry and not read."""
    sets = {"train": TRAIN, "wide": WIDE, "slope": SLOPE, "slope-level": SLOPE_LEVEL, "rough": ROUGH}
    if name not in sets:
        raise MwError(f"unknown randomization {name!r}; choose one of {RANDOMIZATION_SETS}")
    return sets[name]


def applied_randomization(env: BatchedPhaseTracking) -> list[dict]:
    """What each environment's world is, read back from its MuJoCo model and the task's state:
    floor friction (x nominal), trunk mass added (kg), motor strength (x nominal Kp), action
    latency (s), slope angle (deg) and its azimuth (deg, the downhill direction in the world),
    and the rough ground's peak-to-peak height (m; 0 on the flat floor)."""
    from mw_lib.go1 import terrain

    f0 = env._nominal_friction
    out = []
    for i, m in enumerate(env.models):
        heights = terrain.heights_of(m)
        g = np.asarray(m.opt.gravity, float)
        slope = float(np.degrees(np.arccos(np.clip(-g[2] / np.linalg.norm(g), -1.0, 1.0))))
        out.append({
            "friction_scale": float(m.geom_friction[env.layout.floor_geom, 0] / f0),
            "added_mass_kg": float(m.body_mass[env.layout.trunk_body] - env._nominal_trunk_mass),
            "motor_strength": float(m.actuator_gainprm[0, 0] / env._nominal_gain[0]),
            "latency_s": float(env.core.latency_substeps[i] * c.PHYSICS_TIMESTEP),
            "slope_deg": slope,
            "slope_azimuth_deg": float(np.degrees(np.arctan2(g[1], g[0]))) if slope > 1e-9 else 0.0,
            "rough_height_m": 0.0 if heights is None else float(heights.max() - heights.min()),
        })
    return out


def _batch(policy, randomization, freqs, seconds, vx_mps, seed, warmup_s, on_step=None):
    cfg = dataclasses.replace(policy.task_config, randomization=randomization,
                              episode_seconds=seconds + 1.0)
    env = BatchedPhaseTracking(len(freqs), cfg, seed=seed)
    if cfg.grf_source == "predicted":  # deployment: G_pred alone (rho = 1)
        estimator = getattr(policy, "grf_estimator", None)
        if estimator is None:
            raise CheckpointError("grf_source 'predicted' needs the policy's GRF estimator")
        env.core.set_grf_estimator(estimator, rho=1.0)
    env.reset()
    env.set_commands(vx_mps, freqs)
    applied = applied_randomization(env)
    n_steps = int(round(seconds / c.CONTROL_TIMESTEP))
    dt = float(env.models[0].opt.timestep)
    grf = []
    fell = np.zeros(len(freqs), bool)
    fall_step = np.full(len(freqs), n_steps)
    cause = [None] * len(freqs)
    obs = env.observe(noise=True)
    for step in range(n_steps):
        obs, _, terminated, _, rec = env.step(policy(obs), record=True)
        grf.append(rec["grf"][:, :, 0])
        if on_step is not None:
            on_step(step, env)
        newly = np.flatnonzero(terminated & ~fell)
        if newly.size:
            low = env.base_height()[newly] < cfg.fall_height_m
            for j, is_low in zip(newly, low):
                cause[j] = "height" if is_low else "tilt"
            fall_step[newly] = step
        fell |= terminated
        if fell.all():
            break
    g_rf = np.concatenate(grf, axis=1)
    per_step = int(round(c.CONTROL_TIMESTEP / dt))
    start = int(round(warmup_s / dt))
    rows = []
    for i, f in enumerate(freqs):
        end = (fall_step[i] + 1) * per_step if fell[i] else g_rf.shape[1]
        dev = analysis.frequency_deviation(g_rf[i, start:end], dt, f) if end > start + 1 else \
            {"freq_hz_measured": np.nan, "deviation_mean_hz": np.nan, "deviation_var": np.nan, "n_cycles": 0}
        rows.append({"freq_hz_cmd": float(f), "fell": bool(fell[i]),
                     "fall_time_s": float((fall_step[i] + 1) * c.CONTROL_TIMESTEP) if fell[i] else np.nan,
                     "fall_cause": cause[i], **dev, **applied[i]})
    return rows


def robustness_episodes(policy, randomization: DomainRandomization, n_episodes: int, seconds: float = 20.0,
                        vx_mps: float = TEST_VX_MPS, freq_range_hz=FREQ_RANGE_HZ, seed: int = 0,
                        batch_size: int = 50, warmup_s: float = WARMUP_S, progress: bool = True,
                        on_step=None):
    """Runs `n_episodes` randomized episodes (in batches of robots simulated together) and returns
    a DataFrame, one row per episode: episode, freq_hz_cmd, fell, fall_time_s, fall_cause
    ('height': the trunk under the fall height; 'tilt': tilted past the limit), the RF stepping
    statistics after `warmup_s` up to a fall (freq_hz_measured, deviation_mean_hz, deviation_var,
    n_cycles) and the applied randomization (`applied_randomization`).

    Seeds: the frequencies come from `np.random.default_rng(seed)`; batch b's world draws from
    the environment seed `seed * 1000 + b`, so a run is reproduced by its seed and batch size.
    `on_step(batch, step, env)`, when given, is called after every control step of every batch
    (e.g. to keep the states before a fall, tools/rough_falls.py); it changes nothing.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    if n_episodes < 1:
        raise MwError(f"n_episodes must be at least 1, got {n_episodes}")
    if seconds <= warmup_s + 1.0:
        raise MwError(f"seconds {seconds} leaves under 1 s after the {warmup_s}-s warm-up")
    lo, hi = freq_range_hz
    freqs = np.random.default_rng(seed).uniform(lo, hi, n_episodes)
    rows = []
    starts = range(0, n_episodes, batch_size)
    for b, s in enumerate(tqdm(starts, desc="robustness batches", disable=not progress)):
        hook = None if on_step is None else (lambda step, env, b=b: on_step(b, step, env))
        rows += _batch(policy, randomization, freqs[s:s + batch_size], seconds, vx_mps,
                       seed * 1000 + b, warmup_s, hook)
    table = pd.DataFrame(rows)
    table.insert(0, "episode", np.arange(n_episodes))
    return table


def summarize(table, bins_hz=(1.5, 2.0, 2.5, 3.0, 3.5, 4.0)) -> dict:
    """Falls (count, share, per frequency bin, by cause) and the |deviation| statistics (Hz) of
    the episodes that did not fall."""
    stood = table[~table["fell"]]
    dev = stood["deviation_mean_hz"].abs()
    edges = np.asarray(bins_hz, float)
    labels = [f"{a:.1f}-{b:.1f}" for a, b in zip(edges[:-1], edges[1:])]
    binned = np.clip(np.digitize(table["freq_hz_cmd"], edges) - 1, 0, len(labels) - 1)
    falls_by_bin = {lab: int(table["fell"][binned == k].sum()) for k, lab in enumerate(labels)}
    return {"episodes": int(len(table)), "falls": int(table["fell"].sum()),
            "fall_share": float(table["fell"].mean()),
            "falls_by_freq_hz": falls_by_bin,
            "falls_by_cause": {k: int(v) for k, v in table.loc[table["fell"], "fall_cause"]
                               .value_counts().items()},
            "fall_freqs_hz": [round(float(f), 3) for f in table.loc[table["fell"], "freq_hz_cmd"]],
            "deviation_abs_median_hz": float(dev.median()) if len(dev) else float("nan"),
            "deviation_abs_p90_hz": float(dev.quantile(0.9)) if len(dev) else float("nan"),
            "deviation_var_median": float(stood["deviation_var"].median()) if len(dev) else float("nan")}


def robustness_table(policies: dict, sets=RANDOMIZATION_SETS, n_episodes: int = 100, seconds: float = 20.0,
                     seed: int = TEST_SEED, progress: bool = True):
    """Every policy ({label: policy}) in every randomization set: returns (summary, episodes),
    DataFrames with one row per (policy, set) (`summarize`'s keys) and one per episode."""
    import pandas as pd
    from tqdm.auto import tqdm

    summary, episodes = [], []
    jobs = [(label, name) for label in policies for name in sets]
    for label, name in tqdm(jobs, desc="robustness (policy x randomization)", disable=not progress):
        policy = policies[label]
        table = robustness_episodes(policy, randomization_set(name, policy), n_episodes, seconds=seconds,
                                    seed=seed, progress=False)
        table.insert(0, "randomization", name)
        table.insert(0, "policy", label)
        episodes.append(table)
        s = summarize(table)
        summary.append({"policy": label, "randomization": name, "seed": seed, "seconds": seconds,
                        **{k: v for k, v in s.items() if not isinstance(v, (dict, list))},
                        "falls_by_freq_hz": json_dumps(s["falls_by_freq_hz"]),
                        "fall_freqs_hz": json_dumps(s["fall_freqs_hz"])})
    return pd.DataFrame(summary), pd.concat(episodes, ignore_index=True)


def json_dumps(value) -> str:
    import json

    return json.dumps(value)


def estimator_errors(policy, estimators: dict, randomization: DomainRandomization, n_episodes: int = 40,
                     seconds: float = 15.0, vx_mps: float = TEST_VX_MPS, freq_range_hz=FREQ_RANGE_HZ,
                     seed: int = VALIDATION_SEED, skip_s: float = 1.0) -> dict:
    """Mean squared error of GRF estimators ({name: GrfEstimator}) on the same rollouts.

    `policy` walks (with its own `grf_estimator` feeding the oscillators, rho = 1) in
    `randomization` at v_x = `vx_mps` and frequencies drawn uniformly in `freq_range_hz`; every
    estimator reads the same inputs each control step and is scored against its own training
    target (G_sim `target_lead_s` after the reading, `grf_estimator.lead_target`), over the
    robots still standing, after the first `skip_s` seconds. Every estimator must read the
    driving one's inputs (history and contact threshold). Returns {name: MSE} (G is
    dimensionless) and 'falls' (robots that fell)."""
    from mw_lib.policies.grf_estimator import lead_target

    drive = getattr(policy, "grf_estimator", None)
    if drive is None:
        raise CheckpointError("estimator_errors needs a policy with its GRF estimator")
    for name, est in estimators.items():
        if (est.config.history_steps, est.config.contact_threshold_n) != \
                (drive.config.history_steps, drive.config.contact_threshold_n):
            raise MwError(f"estimator {name!r} reads other inputs than the driving policy's "
                          f"(history {est.config.history_steps}, threshold {est.config.contact_threshold_n} N)")
    freqs = np.random.default_rng(seed).uniform(*freq_range_hz, n_episodes)
    cfg = dataclasses.replace(policy.task_config, randomization=randomization, grf_source="predicted",
                              episode_seconds=seconds + 1.0)
    env = BatchedPhaseTracking(n_episodes, cfg, seed=seed * 1000)
    env.core.set_grf_estimator(drive, rho=1.0)
    env.reset()
    env.set_commands(vx_mps, freqs)
    sq = {name: 0.0 for name in estimators}
    count = 0
    fell = np.zeros(n_episodes, bool)
    obs = env.observe(noise=True)
    for step in range(int(round(seconds / c.CONTROL_TIMESTEP))):
        obs, _, terminated, _ = env.step(policy(obs))
        fell |= terminated
        if (step + 1) * c.CONTROL_TIMESTEP <= skip_s or fell.all():
            continue
        up = ~fell
        x = env.core.grf_inputs[up]
        targets = {lead: lead_target(env.core.grf_target, env.substep_grf_sim, lead)[up]
                   for lead in {est.config.target_lead_s for est in estimators.values()}}
        for name, est in estimators.items():
            sq[name] += float(((est(x) - targets[est.config.target_lead_s]) ** 2).sum())
        count += int(up.sum()) * c.N_LEGS
    out = {name: (v / count if count else float("nan")) for name, v in sq.items()}
    out["falls"] = int(fell.sum())
    return out

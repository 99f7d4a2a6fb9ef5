"""The real-time hierarchical controller (paper section IV-C), run against the simulator.

One loop, one 10-ms tick per `env.step`, each tick started at k * 10 ms on the controller's
clock (`WallClock`: sleeping to the monotonic clock; `SimClock`: no sleeping, exact rates):

    1. audio     poll the stream, push the arrived audio into the online tracker (one tick-length
                 piece per tick with spread_blocks, the default; else each block whole);
                 the watchdog updates the music state (walk, hold at the last tempo, stand)
    2. 20 Hz     every 5th tick: the music phase for the current time, `tracker phase at
                 (now + latency)` with compensation on, then the modulator's inference;
                 omega_tilde = omega_m + delta_omega is written to the oscillators
    3. 100 Hz    the low-level policy (TorchScript) on the latest observation; the GRF estimator
                 (TorchScript) on the latest proprioception (it feeds the oscillators with
                 grf='predicted', else it runs beside them so that its cost is measured)
    4. 1000 Hz   env.step: 5 physics steps of 2 ms, the oscillators integrated at 1 kHz inside

A tick that ends after its deadline is a deadline miss; the next tick then starts at once (the
simulation catches up with the music instead of drifting behind it).

`run_realtime(audio, ...)` is the public entry point (the `dance --realtime` command): it streams
the audio in timestamped blocks, runs the controller, and scores the footfalls against the
music's beats (offline analysis of the same audio, or `reference_beats`) like `mw_lib.rhythm.dance`.
"""

from __future__ import annotations

import dataclasses
import gc
import time
from pathlib import Path

import numpy as np

from mw_lib import oscillator as osc
from mw_lib.errors import MwError, TempoError
from mw_lib.go1 import constants as c
from mw_lib.music.online import WINDOW_S
from mw_lib.realtime import audio as rt_audio
from mw_lib.realtime.clock import make_clock
from mw_lib.realtime.music import HOLD_S, SILENCE_RMS, SILENCE_S, UNDERRUN_S, MusicFollower
from mw_lib.realtime.timing import RateTimer, machine_load
from mw_lib.tasks import phase_modulation as pm

# The paper's rates (Hz) and the loop's tick (s).
OSCILLATOR_HZ = 1000
LOW_LEVEL_HZ = 100
HIGH_LEVEL_HZ = 20
TICK_S = c.CONTROL_TIMESTEP
HIGH_EVERY = pm.LOW_STEPS_PER_HIGH  # ticks per high-level step (5)
PHYSICS_PER_TICK = int(round(c.CONTROL_TIMESTEP / c.PHYSICS_TIMESTEP))  # 5
# A tick ending this much after its deadline counts as a miss (s): absorbs float rounding.
_MISS_EPS = 1e-6
# Seconds after the robot starts walking that the metrics leave out (mw_lib.rhythm.WARMUP_S).
WARMUP_S = 4.0


@dataclasses.dataclass(frozen=True)
class RealtimeConfig:
    """Configuration of a real-time run (every field documented)."""

    seconds: float = 20.0
    """seconds of music to run for (at most the audio's length)"""
    latency_s: float = 0.0
    """extra capture/transport latency (s): the tracker hears the music this late"""
    compensate: bool = True
    """ask the tracker for the phase at now + latency_s (the known latency added back)"""
    block_s: float = rt_audio.BLOCK_S
    """length of the audio blocks (s)"""
    spread_blocks: bool = True
    """push each block into the tracker in tick-length pieces, one per tick (a 20-ms block's two
    frames in the two ticks it spans: `MusicFollower` piece_s), not whole in the tick it
    arrives in"""
    stream: str = "auto"
    """'clock' (blocks delivered by the clock), 'thread' (a producer thread), 'mic', 'auto'
    ('clock' on the simulated clock, 'thread' on the wall clock)"""
    median_of: int = 5
    """length of the tracker's median filter over tempo estimates (1: no filter)"""
    tracker_window_s: float = WINDOW_S
    """trailing window (s) over which the classic tracker estimates tempo and phase"""
    tracker: str = "ours"
    """online beat tracker: 'ours' (the shipped one, `neural.online_tracker`), 'ours-causal'
    (causal TCN + HMM forward filter), 'ours-lookback' (the look-back decoder) or 'classic'
    (envelope)"""
    underrun_s: float = UNDERRUN_S
    """no block for this long (s) is an underrun"""
    silence_s: float = SILENCE_S
    """blocks quieter than `silence_rms` for this long (s) are silence"""
    silence_rms: float = SILENCE_RMS
    """block RMS under which a block is silent"""
    hold_s: float = HOLD_S
    """after an underrun or silence, walk on at the last tempo this long (s), then stand"""
    dropouts: tuple = ()
    """music-time windows ((start_s, end_s), ...) whose blocks never arrive (underrun tests)"""
    warmup_s: float = WARMUP_S
    """seconds after the robot starts walking left out of the metrics"""
    grf: str = "sim"
    """G fed to the oscillators: 'sim' (foot sensors) or 'predicted' (the GRF estimator)"""
    seed: int = 0
    """seed of the simulated robot's reset"""

    def __post_init__(self):
        if self.seconds <= 0:
            raise MwError(f"seconds must be positive, got {self.seconds}")
        if not np.isfinite(self.latency_s) or self.latency_s < 0:
            raise MwError(f"latency_s must be >= 0, got {self.latency_s}")
        if self.grf not in ("sim", "predicted"):
            raise MwError(f"grf must be 'sim' or 'predicted', got {self.grf!r}")
        if self.median_of < 1:
            raise MwError(f"median_of must be >= 1, got {self.median_of}")
        if self.tracker not in ("ours", "ours-causal", "ours-lookback", "classic"):
            raise MwError(f"tracker must be 'ours', 'ours-causal', 'ours-lookback' or 'classic', "
                          f"got {self.tracker!r}")


class RealtimeController:
    """The hierarchical controller's loop on one simulated robot (see the module docstring)."""

    def __init__(self, high_policy, low_policy, config: RealtimeConfig, clock, sr: int,
                 low_level_folder=None):
        import torch

        from mw_lib.realtime.deploy import grf_estimator_torchscript, low_level_torchscript
        from mw_lib.tasks.phase_tracking import NO_RANDOMIZATION, BatchedPhaseTracking

        self.config = config
        self.clock = make_clock(clock)
        self.high = high_policy
        self.low_ts = low_level_torchscript(low_policy, low_level_folder)
        from mw_lib.rhythm import modulation_config_for

        # What the modulator was trained with: its bound, speed and footfall-phase calibration.
        self.modulation = modulation_config_for(high_policy)
        self.delta_omega_max = float(self.modulation.delta_omega_max)
        # The same filter between command and oscillators as in training (if any).
        self._filter = pm.DeltaOmegaFilter(1, self.modulation)
        self.vx_mps = float(self.modulation.vx_mps)
        task_cfg = dataclasses.replace(low_policy.task_config, randomization=NO_RANDOMIZATION,
                                       episode_seconds=config.seconds + 10.0, grf_source=config.grf)
        self.env = BatchedPhaseTracking(1, task_cfg, seed=config.seed)
        self.core = self.env.core
        estimator = getattr(low_policy, "grf_estimator", None)
        if config.grf == "predicted" and estimator is None:
            raise MwError("grf='predicted' needs a low-level policy with a GRF estimator "
                          "(load_low_level('predicted'))")
        self.grf_note = "feeds the oscillators" if config.grf == "predicted" else (
            "runs beside the oscillators (its G is not fed to them)")
        if estimator is None:
            estimator = _shipped_estimator()
            self.grf_note = ("the low-level policy has no GRF estimator; the shipped one of "
                             "low_level_predicted runs beside the oscillators" if estimator is not None
                             else "no GRF estimator shipped (low_level_predicted/grf_estimator.pt)")
        self.grf_ts = grf_estimator_torchscript(estimator) if estimator is not None else None
        self.follower = MusicFollower(
            sr, latency_s=config.latency_s, compensate=config.compensate, median_of=config.median_of,
            underrun_s=config.underrun_s, silence_s=config.silence_s,
            silence_rms=config.silence_rms, hold_s=config.hold_s, block_s=config.block_s,
            tracker=config.tracker, window_s=config.tracker_window_s,
            piece_s=TICK_S if config.spread_blocks else None)
        self.timers = {
            "oscillator": RateTimer("oscillator", OSCILLATOR_HZ),
            "low_level": RateTimer("low_level", LOW_LEVEL_HZ),
            "grf_estimator": RateTimer("grf_estimator", LOW_LEVEL_HZ),
            "high_level": RateTimer("high_level", HIGH_LEVEL_HZ),
            "env_step": RateTimer("env_step", LOW_LEVEL_HZ),
            # One tracker push per block, or per tick-length piece of it (spread_blocks).
            "audio": RateTimer("audio", 1.0 / (self.follower.piece_s or config.block_s)),
            "tick": RateTimer("tick", LOW_LEVEL_HZ),
        }
        self._wrap_oscillators()
        self._torch = torch

    def _wrap_oscillators(self) -> None:
        """Times and counts the 1-kHz oscillator sub-steps inside each physics step (through the
        core's `oscillator_timer` hook)."""
        timer = self.timers["oscillator"]
        self.core.oscillator_timer = lambda seconds, n: timer.add(seconds / n, count=n)

    # -- modes -----------------------------------------------------------------------------
    def _walk(self, freq_hz: float) -> None:
        """Switches the robot to walking (the oscillators restart from the load, eq. 7)."""
        self.env.set_commands(self.vx_mps, freq_hz)

    def _stand(self) -> None:
        """Switches the robot to standing: v_x = 0, the oscillators' stand mode."""
        self.env.set_commands(0.0, float(self.core.freq_hz[0]))

    def _high_level(self, now: float, rec: dict) -> None:
        query = self.follower.query(now)
        omega = float(osc.mode_parameters(self.core.vx_cmd, 2 * np.pi * self.core.freq_hz)[0][0])
        if query is not None:
            # The modulator observes the music phase shifted by its footfall calibration (as in
            # training: the RF kinematic beat, not phi_RF = 3 pi / 2, belongs on the beat).
            shift = float(pm.phase_shift(self.modulation, query.step_freq_hz))
            obs = pm.modulator_observation(query.step_freq_hz, query.theta + shift, self.core.phi)
            action = float(np.clip(np.asarray(self.high(obs)).reshape(-1)[0], -1.0, 1.0))
            delta = float(self._filter(self.delta_omega_max * action, query.step_freq_hz)[0])
            f_tilde = float(osc.modulated_frequency_hz(query.step_freq_hz, delta))
            omega = 2 * np.pi * f_tilde
            self.core.set_frequency(f_tilde)
            rec["query"].append(query)
            rec["query_now"].append(now)
            rec["delta_omega"].append(delta)
        rec["omega_tilde"].append(omega)
        rec["high_t"].append(now)

    # -- the loop --------------------------------------------------------------------------
    def run(self, stream) -> dict:
        """Runs the loop for `config.seconds` on `stream`; returns the traces and the timing."""
        threads = self._torch.get_num_threads()
        self._torch.set_num_threads(1)  # tiny networks: one thread is fastest, more only contend
        # No cyclic garbage collection inside the loop (its pauses are the worst latency spikes
        # of a Python control loop); reference counting still frees everything the loop drops.
        gc_was_enabled = gc.isenabled()
        gc.collect()
        gc.disable()
        self._filter.reset()
        try:
            return self._run(stream)
        finally:
            if gc_was_enabled:
                gc.enable()
            self._torch.set_num_threads(threads)
            stream.close()

    def _run(self, stream) -> dict:
        cfg, env, core, clock, follower = self.config, self.env, self.core, self.clock, self.follower
        timers = self.timers
        env.reset()
        self._stand()
        obs = env.observe()
        grf_history = self.grf_ts.new_history(1) if self.grf_ts is not None else None
        if cfg.grf == "predicted":
            core.set_grf_estimator(_TimedEstimator(self.grf_ts, timers["grf_estimator"]), rho=1.0)
        n_ticks = int(round(cfg.seconds / TICK_S))
        rec = {k: [] for k in ("grf_rf", "phi_rf", "base_height", "omega_tilde", "high_t", "query",
                               "query_now", "delta_omega", "vx_cmd", "lag_s", "g_pred_rf",
                               "g_sim_rf", "qpos")}
        fell_at, walking, walk_start = None, False, None
        misses, high_ticks, n_blocks = 0, 0, 0
        wall0 = time.perf_counter()
        clock.start()
        stream.start(clock)
        for k in range(n_ticks):
            deadline = k * TICK_S
            clock.sleep_until(deadline)
            t0 = clock.now()
            tic = time.perf_counter()
            rec["lag_s"].append(t0 - deadline)
            # 1. audio
            blocks = stream.poll(t0)
            n_before = len(follower.block_costs_s)
            follower.ingest(blocks, t0)  # also pushes a pending piece when no block arrived
            for cost in follower.block_costs_s[n_before:]:
                timers["audio"].add(cost)
            n_blocks += len(blocks)
            follower.update(t0)
            if follower.walking and not walking:
                query = follower.query(t0)
                self._walk(query.step_freq_hz)
                obs = env.observe()
                walking = True
                walk_start = t0 if walk_start is None else walk_start
            elif walking and not follower.walking:
                self._stand()
                obs = env.observe()
                walking = False
            # 2. high level, 20 Hz
            if k % HIGH_EVERY == 0:
                high_ticks += 1
                timers["high_level"].time(self._high_level, clock.now(), rec)
            # 3. low level and GRF estimator, 100 Hz
            action = timers["low_level"].time(self.low_ts, obs)
            if grf_history is not None and cfg.grf == "sim":
                inputs = grf_history.push(self.env.layout, env.sensordata, fresh=core.steps == 0)
                g_pred = timers["grf_estimator"].time(self.grf_ts, inputs)
                rec["g_pred_rf"].append(float(g_pred[0, pm.RF]))
                rec["g_sim_rf"].append(float(self.env.layout.normalized_grf(env.sensordata)[0, pm.RF]))
            # 4. physics and oscillators
            out = timers["env_step"].time(env.step, action, record=True, compute_reward=False)
            obs, terminated, trace = out[0], out[2], out[4]
            if terminated[0] and fell_at is None:
                fell_at = (k + 1) * TICK_S
            rec["grf_rf"].append(trace["grf"][0, :, pm.RF])
            rec["phi_rf"].append(trace["phi"][0, :, pm.RF])
            rec["base_height"].append(trace["base_height"][0])
            rec["vx_cmd"].append(float(core.vx_cmd[0]))
            rec["qpos"].append(env.qpos[0].copy())
            timers["tick"].add(time.perf_counter() - tic)
            if clock.now() > deadline + TICK_S + _MISS_EPS:
                misses += 1
        clock.sleep_until(n_ticks * TICK_S)  # the last tick's period runs out
        wall = time.perf_counter() - wall0
        sim_seconds = n_ticks * TICK_S
        lag = np.asarray(rec["lag_s"])
        timing = {name: t.summary() for name, t in timers.items()}
        timing["grf_estimator"]["note"] = self.grf_note
        if rec["g_pred_rf"]:
            g_pred, g_sim = np.asarray(rec["g_pred_rf"]), np.asarray(rec["g_sim_rf"])
            timing["grf_estimator"]["mse_rf_vs_sim"] = float(np.mean((g_pred - g_sim) ** 2))
        timing.update(
            real_time_factor=sim_seconds / wall if wall > 0 else None,
            deadline_misses=int(misses), ticks=n_ticks, high_level_ticks=high_ticks,
            high_level_inferences=len(rec["query"]), physics_steps=n_ticks * PHYSICS_PER_TICK,
            oscillator_substeps=timers["oscillator"].count, audio_blocks=n_blocks,
            audio_blocks_dropped=int(getattr(stream, "dropped", 0)),
            lag_median_s=float(np.median(lag)), lag_max_s=float(lag.max()),
            simulated_seconds=sim_seconds, wall_seconds=wall, clock=type(clock).__name__,
            low_level_source=getattr(self.low_ts, "source", None), machine=machine_load())
        return {"rec": rec, "timing": timing, "fell_at_s": fell_at, "walk_start_s": walk_start,
                "seconds": sim_seconds}


def _shipped_estimator():
    """The GRF estimator shipped with the 'predicted' low level, or None."""
    from mw_lib.policies.grf_estimator import ESTIMATOR_FILE, GrfEstimator
    from mw_lib.policies.registry import low_level_dir

    folder = low_level_dir("predicted")
    return GrfEstimator.load(folder) if (folder / ESTIMATOR_FILE).exists() else None


class _TimedEstimator:
    """The TorchScript estimator as the task's 'predicted' G source, timed per call."""

    def __init__(self, estimator, timer: RateTimer):
        self.estimator, self.timer = estimator, timer

    def new_history(self, n):
        return self.estimator.new_history(n)

    def __call__(self, inputs):
        return self.timer.time(self.estimator, inputs)


# ---------------------------------------------------------------------------------------------
# Scoring and the public entry point.
# ---------------------------------------------------------------------------------------------

def _step_beats(beats: np.ndarray, fold: float, queries) -> np.ndarray:
    """The beats the RF foot should land on for `fold`; for fold < 1 the parity the controller
    chose (the one nearest to the step beats its phase pointed at)."""
    if fold >= 1:
        return pm.fold_beats(beats, fold)
    every = int(round(1.0 / fold))
    aimed = np.array([q.t_s + np.mod(osc.STAND_PHI0 - q.theta, 2 * np.pi) / (2 * np.pi * q.step_freq_hz)
                      for q in queries[-40:]])
    best, best_err = beats[::every], np.inf
    for offset in range(every):
        cand = beats[offset::every]
        if cand.size == 0 or aimed.size == 0:
            continue
        err = np.median(np.min(np.abs(cand[None, :] - aimed[:, None]), axis=1))
        if err < best_err:
            best, best_err = cand, err
    return best


def score(run: dict, reference_beats, warmup_s: float = WARMUP_S) -> dict:
    """Returns the beat-alignment metrics of a run (docs/metrics.md) against the music's beats.

    The window starts `warmup_s` after the robot started walking. Keys: tempo_bpm, freq_hz, fold
    (of the last inference), dt_max_s, dt_mean_s, beat_f_measure, omega_std, kinematic_beats,
    step_beats, window_s, n_beats_scored, music_phase_error_rad (mean |theta used - theta of the
    reference beats| over the window's inferences), music_phase_error_signed_s; and
    metrics_skipped (why, or None).
    """
    from mw_lib import rhythm
    from mw_lib.evaluation import metrics as analysis
    from mw_lib.music.features import beat_phase

    rec, seconds = run["rec"], run["seconds"]
    queries = rec["query"]
    out = {"tempo_bpm": None, "freq_hz": None, "fold": None, "dt_max_s": None, "dt_mean_s": None,
           "beat_f_measure": None, "omega_std": None, "n_beats_scored": 0, "window_s": None,
           "music_phase_error_rad": None, "music_phase_error_signed_s": None, "step_beats": [],
           "metrics_skipped": None}
    grf = np.concatenate(rec["grf_rf"]) if rec["grf_rf"] else np.zeros(0)
    out["kinematic_beats"] = analysis.kinematic_beats(grf, c.PHYSICS_TIMESTEP)
    if queries:
        last = queries[-1]
        out.update(tempo_bpm=last.tempo_bpm, freq_hz=last.step_freq_hz, fold=last.fold)
    if run["walk_start_s"] is None or not queries:
        out["metrics_skipped"] = "the robot never walked: no tempo was found in the stream"
        return out
    if reference_beats is None or len(reference_beats) < 2:
        out["metrics_skipped"] = "no reference beats to score against"
        return out
    beats = np.asarray(reference_beats, dtype=float)
    steps = _step_beats(beats, out["fold"], queries)
    steps = steps[steps < seconds]
    out["step_beats"] = steps
    start = run["walk_start_s"] + warmup_s
    try:
        m = rhythm.rhythm_metrics(grf, c.PHYSICS_TIMESTEP, steps, rec["omega_tilde"], seconds,
                                  warmup_s=start)
    except TempoError as err:
        out["metrics_skipped"] = (f"{err} (the robot started walking at "
                                  f"{run['walk_start_s']:.2f} s; run longer)")
        return out
    out.update(dt_max_s=m["dt_max_s"], dt_mean_s=m["dt_mean_s"], beat_f_measure=m["beat_f_measure"],
               omega_std=m["omega_std"], n_beats_scored=m["n_beats"], window_s=m["window_s"])
    now = np.asarray(rec["query_now"])
    theta = np.array([q.theta for q in queries])
    f = np.array([q.step_freq_hz for q in queries])
    window = (now >= m["window_s"][0]) & (now <= m["window_s"][1])
    if window.any() and steps.size >= 2:
        # The phase the high level should have seen: that of the music at the inference's time.
        true = beat_phase(steps, now[window])
        err = np.angle(np.exp(1j * (theta[window] - true)))
        out["music_phase_error_rad"] = float(np.mean(np.abs(err)))
        out["music_phase_error_signed_s"] = float(np.mean(err / (2 * np.pi * f[window])))
    return out


def _load_audio(audio_path_or_array, sr):
    """Returns mono float32 audio and its rate; silence is allowed (the controller handles it)."""
    from mw_lib.errors import AudioError
    from mw_lib.music.audio import as_mono, load_audio

    if isinstance(audio_path_or_array, (str, Path)):
        audio, sr = load_audio(audio_path_or_array)
    else:
        if sr is None:
            raise AudioError("an audio array needs its sample rate: pass sr=...")
        audio = as_mono(audio_path_or_array, sr)
    if audio.size == 0:
        raise AudioError("audio is empty (0 samples)")
    if not np.all(np.isfinite(audio)):
        raise AudioError("audio has non-finite samples (NaN or inf)")
    return audio, int(sr)


def run_realtime(audio_path_or_array, sr=None, seconds: float = 20.0, latency_s: float = 0.0,
                 compensate: bool = True, clock="wall", reward: str = "rhythm", *,
                 high_policy=None, low_policy=None, reference_beats=None, warmup_s: float = WARMUP_S,
                 seed: int = 0, config: RealtimeConfig | None = None, return_traces: bool = False,
                 **config_overrides) -> dict:
    """Walks the robot to an audio stream with the real-time controller; returns the result dict.

    audio_path_or_array: a file (wav, flac, ogg, mp3) or a mono array with `sr`, played in
        real time in timestamped blocks; None with stream='mic' (the default input device through
        the optional sounddevice, wall clock; no metrics unless `reference_beats`).
        `config_overrides` (or `config`) set the rest of `RealtimeConfig` (block_s, stream,
        median_of, tracker_window_s, hold_s, dropouts, grf, ...).
    clock: 'wall' (real time, sleeping to the monotonic clock) or 'sim' (simulated: no sleeping,
        exact rates, deterministic; measures the algorithm, not the machine).
    reward: which shipped modulator (`mw_lib.rhythm.load_high_level`) unless `high_policy`.
    reference_beats: beat times (s) to score against; default the offline analysis of the audio.

    Keys: tempo_bpm, freq_hz, fold (the tracker's, at the last inference), dt_max_s, dt_mean_s,
    beat_f_measure, omega_std, fell, music_beats, kinematic_beats, step_beats, timing (per
    component rate_hz, budget_s, median_s, p99_s, max_s, over_budget; real_time_factor,
    deadline_misses, counts of ticks, inferences, physics and oscillator steps, machine load),
    audio (state, events, messages of the stream watchdog), walk_start_s, window_s,
    music_phase_error_rad, metrics_skipped, latency_s, compensate, clock, reward, seconds;
    with return_traces, 'traces' (20-Hz inference times, theta, tempo, omega_tilde; 500-Hz G_RF
    and phi_RF; 100-Hz v_x command and qpos, for rendering a video).
    Metrics are None (and metrics_skipped says why) when the robot never walked.
    """
    from mw_lib import rhythm

    if config_overrides.get("stream", getattr(config, "stream", None)) == "mic":
        if audio_path_or_array is not None:
            raise MwError("stream='mic' listens to the microphone: pass None as the audio")
        audio, sr = None, int(sr or 22050)
    else:
        audio, sr = _load_audio(audio_path_or_array, sr)
        seconds = min(float(seconds), audio.size / sr)
    if config is None:
        config = RealtimeConfig(seconds=seconds, latency_s=latency_s, compensate=compensate,
                                warmup_s=warmup_s, seed=seed, **config_overrides)
    elif config_overrides:
        config = dataclasses.replace(config, **config_overrides)
    if high_policy is None:
        high_policy = rhythm.load_high_level(reward)
    folder = None
    if low_policy is None:
        low_policy = rhythm.low_level_for(high_policy)
        folder = _low_level_folder(high_policy, config.grf)
    clock_obj = make_clock(clock)
    stream = rt_audio.make_stream(config.stream, audio, sr, config.block_s, config.latency_s,
                                  config.dropouts, getattr(clock_obj, "simulated", False))
    controller = RealtimeController(high_policy, low_policy, config, clock_obj, sr, folder)
    run = controller.run(stream)
    if reference_beats is None and audio is not None:
        reference_beats = _offline_beats(audio, sr)
    metrics = score(run, reference_beats, config.warmup_s)
    music = np.asarray(reference_beats if reference_beats is not None else [], dtype=float)
    result = {
        **{k: v for k, v in metrics.items()},
        "fell": run["fell_at_s"] is not None, "fell_at_s": run["fell_at_s"],
        "music_beats": np.round(music[music < run["seconds"]], 4),
        "kinematic_beats": np.round(metrics["kinematic_beats"], 4),
        "step_beats": np.round(np.asarray(metrics["step_beats"], dtype=float), 4),
        "timing": run["timing"], "audio": controller.follower.summary(),
        "walk_start_s": run["walk_start_s"], "latency_s": config.latency_s,
        "compensate": config.compensate, "median_of": config.median_of,
        "tracker_window_s": config.tracker_window_s, "tracker": config.tracker,
        "clock": "sim" if getattr(clock_obj, "simulated", False) else "wall",
        "stream": type(stream).__name__, "reward": reward, "seconds": run["seconds"],
    }
    if return_traces:
        rec = run["rec"]
        result["traces"] = {
            "high_t": np.asarray(rec["high_t"]), "omega_tilde": np.asarray(rec["omega_tilde"]),
            "query_now": np.asarray(rec["query_now"]),
            "query_t": np.array([q.t_s for q in rec["query"]]),
            "theta": np.array([q.theta for q in rec["query"]]),
            "tempo_bpm": np.array([q.tempo_bpm for q in rec["query"]]),
            "step_freq_hz": np.array([q.step_freq_hz for q in rec["query"]]),
            "delta_omega": np.asarray(rec["delta_omega"]),
            "vx_cmd": np.asarray(rec["vx_cmd"]),
            "grf_rf": np.concatenate(rec["grf_rf"]) if rec["grf_rf"] else np.zeros(0),
            "phi_rf": np.concatenate(rec["phi_rf"]) if rec["phi_rf"] else np.zeros(0),
            "base_height": np.concatenate(rec["base_height"]) if rec["base_height"] else np.zeros(0),
            "qpos": np.asarray(rec["qpos"]),  # (T, nq) after each 10-ms tick (for rendering)
            "dt": c.PHYSICS_TIMESTEP, "tracker_estimates": [
                dataclasses.asdict(e) for e in controller.follower.tracker.estimates]}
    return result


def _low_level_folder(high_policy, grf: str):
    """The folder `rhythm.low_level_for` loads the low level from (for its TorchScript export)."""
    from mw_lib import REPO_ROOT
    from mw_lib.policies.registry import low_level_dir

    folder = (getattr(high_policy, "sidecar", None) or {}).get("low_level", {}).get("folder")
    if folder:
        path = Path(folder) if Path(folder).is_absolute() else REPO_ROOT / folder
        if (path / "policy.zip").exists():
            return path
    return low_level_dir(grf)


def _offline_beats(audio, sr):
    """Beat times of the offline analysis, or None where it finds none (silence)."""
    from mw_lib.errors import AudioError
    from mw_lib.music import analyze

    try:
        return analyze(audio, sr).beat_times
    except (AudioError, TempoError):
        return None

"""Evaluation protocols of the low-level policy (docs/metrics.md, docs/protocols.md).

`evaluate_frequency_tracking(policy, freqs_hz, vx_mps=0.8, seconds, warmup_s)` runs one robot per
commanded frequency (in one batch, no domain randomization), records G_RF, base height and
velocity at 500 Hz, and returns the per-frequency metrics of the paper's Fig. 6 and 7.
`frequency_tracking_by_source` runs it for each G source (notebook 05) into one data frame, and
`source_tracking_metrics` reduces that table to the worst case per source.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mw_lib.errors import CheckpointError
from mw_lib.evaluation import metrics as analysis
from mw_lib.go1 import constants as c
from mw_lib.paper import TEST_FREQS_HZ, TEST_VX_MPS
from mw_lib.tasks.phase_tracking import NO_RANDOMIZATION, BatchedPhaseTracking

# The paper's six test frequencies (Hz) and forward-velocity command (m/s).
PAPER_FREQS_HZ = TEST_FREQS_HZ
PAPER_VX_MPS = TEST_VX_MPS


def rollout_low_level(policy, freqs_hz, vx_mps=PAPER_VX_MPS, seconds=8.0, seed=0,
                      grf_source=None, feet_only=None, keep_states=False, prepare=None):
    """Runs the policy at fixed commands; returns per-physics-step traces and fall flags.

    `prepare(env)`, when given, is called on the new environment before its first reset (e.g.
    to change one model parameter, `mw_lib.evaluation.model_variants`).

    Returns a dict: 'dt' (s), 'grf' (n, T, 4) simulated G, 'phi' (n, T, 4), 'base_height' (n, T),
    'base_velocity' (n, T, 3), 'base_x' (n, T_control), 'fell' (n,) and 'fall_step' (n,), and with
    `keep_states` the full-physics states after every control step 'states' (n, T_control, nstate).
    """
    freqs = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
    cfg = dataclasses.replace(policy.task_config, randomization=NO_RANDOMIZATION,
                              episode_seconds=seconds + 1.0)
    if grf_source is not None:
        cfg = dataclasses.replace(cfg, grf_source=grf_source)
    if feet_only is not None:
        cfg = dataclasses.replace(cfg, feet_only=feet_only)
    env = BatchedPhaseTracking(len(freqs), cfg, seed=seed)
    if prepare is not None:
        prepare(env)
    if cfg.grf_source == "predicted":  # deployment: G_pred alone (rho = 1)
        estimator = getattr(policy, "grf_estimator", None)
        if estimator is None:
            raise CheckpointError("grf_source 'predicted' needs the policy's GRF estimator "
                                  "(policy.grf_estimator; mw_lib.policies.registry.load_low_level attaches it)")
        env.core.set_grf_estimator(estimator, rho=1.0)
    env.reset()
    env.set_commands(vx_mps, freqs)
    n_steps = int(round(seconds / c.CONTROL_TIMESTEP))
    traces = {k: [] for k in ("grf", "phi", "base_height", "base_velocity")}
    base_x, states = [], []
    fell = np.zeros(len(freqs), dtype=bool)
    fall_step = np.full(len(freqs), n_steps)
    obs = env.observe(noise=False)
    for step in range(n_steps):
        obs, _, terminated, _, rec = env.step(policy(obs), record=True)
        for k in traces:
            traces[k].append(rec[k])
        base_x.append(env.qpos[:, 0].copy())
        if keep_states:
            states.append(env.state.copy())
        newly = terminated & ~fell
        fall_step[newly] = step
        fell |= terminated
    out = {k: np.concatenate(v, axis=1) for k, v in traces.items()}
    out["base_x"] = np.stack(base_x, axis=1)
    if keep_states:
        out["states"] = np.stack(states, axis=1)
    out["dt"] = float(env.models[0].opt.timestep)
    out["fell"] = fell
    out["fall_step"] = fall_step
    out["freqs_hz"] = freqs
    out["vx_mps"] = vx_mps
    return out


def oscillator_frequency(phi, dt: float) -> float:
    """Returns the frequency (Hz) an oscillator actually ran at over a phase trace (rad, sampled
    every `dt` s): its unwrapped phase advance / (2 pi x duration). The GRF feedback of eq. 5 makes
    it differ from omega_tilde / 2 pi; touchdowns that follow the oscillator step at this rate, so
    `freq_hz_measured` - this is the legs' own tracking error. NaN for fewer than two samples."""
    phi = np.unwrap(np.asarray(phi, dtype=float))
    if len(phi) < 2:
        return float("nan")
    return float((phi[-1] - phi[0]) / ((len(phi) - 1) * dt) / (2 * np.pi))


def frequency_tracking_metrics(traces: dict, warmup_s: float = 3.0, window_s: float = 5.0) -> list:
    """Returns one metrics dict per commanded frequency from `rollout_low_level` traces.

    The window is `window_s` seconds (2500 samples at 500 Hz) after `warmup_s`; the deviation is
    measured over the whole post-warm-up trace when it is longer (more cycles at low f).
    """
    dt = traces["dt"]
    start = int(round(warmup_s / dt))
    window = int(round(window_s / dt))
    per_step = int(round(c.CONTROL_TIMESTEP / dt))
    rows = []
    for i, f in enumerate(traces["freqs_hz"]):
        # A robot that fell is measured up to its fall (afterwards the trace is not a gait).
        end = (traces["fall_step"][i] + 1) * per_step if traces["fell"][i] else traces["grf"].shape[1]
        g_rf = traces["grf"][i, start:end, 0]
        dev = analysis.frequency_deviation(g_rf, dt, f)
        height = traces["base_height"][i, start:min(start + window, max(end, start + 1))]
        x = traces["base_x"][i, :max(end // per_step, start // per_step + 2)]
        c0 = start // per_step
        progress = (x[-1] - x[c0]) / ((len(x) - 1 - c0) * c.CONTROL_TIMESTEP)
        # Forward speed: the trunk's velocity along its own heading (base frame x), averaged; the
        # world-x progress is lower when the heading drifts.
        speed = traces["base_velocity"][i, start:max(end, start + 1), 0].mean()
        rows.append({"freq_hz_cmd": float(f), **dev,
                     "oscillator_freq_hz": oscillator_frequency(traces["phi"][i, start:end, 0], dt),
                     "speed_mps": float(speed),
                     "progress_x_mps": float(progress),
                     **analysis.base_height_stats(height), "fell": bool(traces["fell"][i])})
    return rows


def evaluate_frequency_tracking(policy, freqs_hz=PAPER_FREQS_HZ, vx_mps=PAPER_VX_MPS, seconds=20.0,
                                warmup_s=3.0, seed=0, grf_source=None, with_traces=True) -> dict:
    """Runs the Fig. 6 / 7 protocol; returns {'per_freq': [metrics...], 'traces': ...}."""
    traces = rollout_low_level(policy, freqs_hz, vx_mps, seconds=seconds, seed=seed,
                               grf_source=grf_source)
    out = {"per_freq": frequency_tracking_metrics(traces, warmup_s=warmup_s),
           "vx_mps": vx_mps, "seconds": seconds, "warmup_s": warmup_s, "seed": seed}
    if with_traces:
        out["traces"] = traces
    return out


# Columns of `frequency_tracking_by_source` after 'grf_source' (keys of the per-frequency metrics).
SOURCE_TABLE_COLUMNS = ("freq_hz_cmd", "freq_hz_measured", "deviation_mean_hz", "deviation_var",
                        "n_cycles", "speed_mps", "base_height_mean_m", "base_height_range_m", "fell")


def frequency_tracking_by_source(policies: dict, freqs_hz=PAPER_FREQS_HZ, vx_mps=PAPER_VX_MPS,
                                 seconds=20.0, warmup_s=3.0, seed=0, progress=True):
    """Runs the Fig. 6 protocol (`evaluate_frequency_tracking`) for each policy of `policies`
    ({grf_source: policy}, in order), each with the G source its key names.

    Returns (table, traces): a DataFrame with one row per (source, frequency) and the columns
    'grf_source' and SOURCE_TABLE_COLUMNS, and {grf_source: the `rollout_low_level` traces}.
    `progress`: a tqdm bar over the sources.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    rows, traces = [], {}
    for source, policy in tqdm(policies.items(), desc="G sources", disable=not progress):
        ev = evaluate_frequency_tracking(policy, freqs_hz, vx_mps=vx_mps, seconds=seconds,
                                         warmup_s=warmup_s, grf_source=source, seed=seed)
        traces[source] = ev["traces"]
        rows += [{"grf_source": source, **{k: r[k] for k in SOURCE_TABLE_COLUMNS}}
                 for r in ev["per_freq"]]
    return pd.DataFrame(rows, columns=["grf_source", *SOURCE_TABLE_COLUMNS]), traces


def source_tracking_metrics(table) -> dict:
    """Returns, for each G source of a `frequency_tracking_by_source` table (in its order),
    '{source}_max_abs_deviation_hz' (the worst |mean deviation| over the frequencies),
    '{source}_max_deviation_var' and '{source}_falls'."""
    out = {}
    for source, sel in table.groupby("grf_source", sort=False):
        out[f"{source}_max_abs_deviation_hz"] = float(sel["deviation_mean_hz"].abs().max())
        out[f"{source}_max_deviation_var"] = float(sel["deviation_var"].max())
        out[f"{source}_falls"] = int(sel["fell"].sum())
    return out


def film_strip_frames(policy, freq_hz, vx_mps=PAPER_VX_MPS, start_s=4.0, n_frames=5,
                      every_n_frames=10, video_fps=60.0, seed=0, height=240, width=320):
    """Returns the frames of the paper's Fig. 5 protocol: `n_frames` images, every `every_n_frames`
    frames of a `video_fps` video, from `start_s` seconds into a walk at `freq_hz`."""
    from mw_lib.plots.render import StateRenderer

    times = start_s + np.arange(n_frames) * every_n_frames / video_fps
    traces = rollout_low_level(policy, [freq_hz], vx_mps, seconds=times[-1] + 0.05, seed=seed,
                               keep_states=True)
    steps = np.round(times / c.CONTROL_TIMESTEP).astype(int) - 1
    renderer = StateRenderer(height=height, width=width)
    try:
        return [renderer.render(traces["states"][0, k]) for k in steps], times
    finally:
        renderer.close()

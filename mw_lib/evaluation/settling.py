"""How fast the gait settles into a steady trot after a walk command from standing.

The paper (section II-B) argues that without an initial-phase intervention the oscillators' relative
phases must be "guided" into a trot by the GRF feedback alone, which takes seconds, and that the
M-based initial phases (pi / 2 for the lower-load diagonal pair M, 3 pi / 2 for the others) make
the gait converge quickly. `settling_experiment` measures it:

1. every robot is reset and stands for `stand_s` seconds under the stand command (v_x = 0: the
   stand-mode oscillators hold every phase near 3 pi / 2);
2. the walk command (v_x, f) arrives; with `initial='M'` the phases restart from the load as in
   eq. 7 (`oscillator.initial_phases`, what the task does on a stand -> walk switch); with
   `initial='stand'` they are left where standing put them (no intervention);
3. the trot error is recorded at 500 Hz and the settle time is measured from the command.

Steady trot (the definition used in the outputs): both diagonal pairs in phase and the two pairs
in anti-phase *in time*, i.e. the three relative-phase errors

    d(psi_RF - psi_LH),  d(psi_LF - psi_RH),  d(psi_RF - psi_LF - pi)

near 0 (d wraps an angle to (-pi, pi]), psi being timing phases. The oscillator phase phi itself
turns at a varying rate (the feedback term -sigma G cos phi depends on where a leg is on the ring),
so legs half a cycle apart in time ripple around pi apart in phi (by up to 1 / f rad with
G = 0.25). Leg j's timing phase counts its cycles between the times c_k its oscillator passes pi
(the gait clock's touch-down), linearly in time: psi_j = 2 pi (k + (t - c_k) / (c_{k+1} - c_k)),
extended before the first and after the last crossing at the first and last cycles' rates. The
trot error e(t) is the largest of the three errors' magnitudes. The
gait is a steady trot from the first time e stays below `TROT_TOLERANCE_RAD` for `TROT_HOLD_S`
seconds without a break; that time, counted from the walk command, is the settle time (NaN if no
such stretch completes within the run).

`settling_by_source` runs the experiment for each (G source, initial mode) of notebook 05 and
returns the per-frequency summary as a data frame; `settling_metrics` reduces its runs to the
median settle time and the share settled per (source, initial).
"""

from __future__ import annotations

import dataclasses
from itertools import product

import numpy as np

from mw_lib import oscillator as osc
from mw_lib.go1 import constants as c

# Largest trot error (rad) that still counts as a trot: 45 degrees of phase (1/8 of a cycle).
TROT_TOLERANCE_RAD = np.pi / 4
# How long the trot error must stay within the tolerance (s).
TROT_HOLD_S = 1.0
# Ways of starting the oscillators at the walk command.
INITIAL_MODES = ("M", "stand")
# Columns of the `summarize` rows (and of the `settling_by_source` table).
SUMMARY_COLUMNS = ("grf_source", "initial", "freq_hz", "runs", "settled_share", "settle_median_s",
                   "settle_max_s", "fell")


def _angle(x):
    """Returns the angle(s) wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(x, dtype=float), osc.TWO_PI)


def trot_phase_errors(phi) -> np.ndarray:
    """Returns the three signed relative-phase errors (3, ...) of phases (..., 4) (RF, LF, RH, LH)."""
    phi = np.asarray(phi, dtype=float)
    rf, lf, rh, lh = (phi[..., i] for i in range(4))
    return np.stack([_angle(rf - lh), _angle(lf - rh), _angle(rf - lf - np.pi)])


def trot_error(phi) -> np.ndarray:
    """Returns the instantaneous trot error (rad, in [0, pi]) of phases (..., 4)."""
    return np.max(np.abs(trot_phase_errors(phi)), axis=0)


def timing_phases(phi: np.ndarray, dt: float, level: float = np.pi) -> np.ndarray:
    """Returns the timing phases psi (T, 4) of an oscillator-phase trace (T, 4); NaN where undefined.

    psi_j rises by 2 pi between consecutive times leg j's phase passes `level` (linear in time;
    crossing times interpolated between samples), extended before the first and after the last
    crossing at the first and last cycles' rates; NaN for a leg that passes `level` fewer than
    twice. Phases must advance (walk mode, f > 1 Hz).
    """
    phi = np.asarray(phi, dtype=float)
    t = np.arange(phi.shape[0]) * dt
    out = np.full(phi.shape, np.nan)
    for j in range(phi.shape[1]):
        x = np.unwrap(phi[:, j])
        cycle = np.floor((x - level) / osc.TWO_PI)
        idx = np.flatnonzero(np.diff(cycle) > 0)
        if len(idx) < 2:
            continue
        target = level + osc.TWO_PI * cycle[idx + 1]
        crossings = t[idx] + dt * (target - x[idx]) / (x[idx + 1] - x[idx])
        out[:, j] = np.interp(t, crossings, osc.TWO_PI * np.arange(len(crossings)))
        # Before the first and after the last crossing: the first and last cycles' rates.
        before, after = t < crossings[0], t > crossings[-1]
        out[before, j] = osc.TWO_PI * (t[before] - crossings[0]) / (crossings[1] - crossings[0])
        out[after, j] = osc.TWO_PI * (len(crossings) - 1 + (t[after] - crossings[-1])
                                      / (crossings[-1] - crossings[-2]))
    return out


def timing_trot_error(phi: np.ndarray, dt: float) -> np.ndarray:
    """Returns the trot error e(t) (T,) of the timing phases of a trace (T, 4); pi where undefined."""
    err = trot_error(timing_phases(phi, dt))
    return np.where(np.isfinite(err), err, np.pi)


def settle_time(error: np.ndarray, dt: float, tolerance: float = TROT_TOLERANCE_RAD,
                hold_s: float = TROT_HOLD_S) -> float:
    """Returns the first time (s) from which `error` (T,) stays below `tolerance` for `hold_s`."""
    ok = np.asarray(error) < tolerance
    hold = max(1, int(round(hold_s / dt)))
    if len(ok) < hold:
        return float("nan")
    # Length of the run of True ending at each sample; a stretch of `hold` ends at the first index
    # whose run reaches `hold`.
    run = np.zeros(len(ok), dtype=int)
    count = 0
    for i, v in enumerate(ok):
        count = count + 1 if v else 0
        run[i] = count
    hits = np.flatnonzero(run >= hold)
    return float("nan") if len(hits) == 0 else float((hits[0] - hold + 1) * dt)


def settling_experiment(policy, freqs_hz, vx_mps: float = 0.8, initial: str = "M",
                        n_seeds: int = 4, stand_s: float = 1.0, seconds: float = 8.0,
                        grf_source: str | None = None, seed: int = 0,
                        tolerance: float = TROT_TOLERANCE_RAD, hold_s: float = TROT_HOLD_S) -> dict:
    """Runs n_seeds robots per frequency from standing into a walk; returns settle times and errors.

    The robots carry the task's physical randomization and sensor noise (so the runs differ) but
    no pushes. `grf_source` defaults to the policy's; 'predicted' uses `policy.grf_estimator`.
    Returns 'freqs_hz' (n,), 'settle_s' (n,) (NaN: never settled), 'error' (n, T) the
    trot error of the timing phases at 500 Hz from the walk command, 'error_instant' (n, T) without the
    timing phases (of the oscillator phases themselves), 'fell' (n,), 'dt', 'phi0' (n, 4) the phases at the command,
    and the settings.
    """
    from mw_lib.tasks.phase_tracking import BatchedPhaseTracking

    if initial not in INITIAL_MODES:
        raise ValueError(f"initial must be one of {INITIAL_MODES}, got {initial!r}")
    freqs = np.repeat(np.asarray(freqs_hz, dtype=float), n_seeds)
    n = len(freqs)
    dr = dataclasses.replace(policy.task_config.randomization, push_interval_s=1e9)
    cfg = dataclasses.replace(policy.task_config, randomization=dr,
                              episode_seconds=stand_s + seconds + 1.0)
    if grf_source is not None:
        cfg = dataclasses.replace(cfg, grf_source=grf_source)
    env = BatchedPhaseTracking(n, cfg, seed=seed)
    if cfg.grf_source == "predicted":
        env.core.set_grf_estimator(policy.grf_estimator, rho=1.0)
    obs = env.reset()
    env.set_commands(0.0, freqs)
    fell = np.zeros(n, dtype=bool)
    for _ in range(int(round(stand_s / c.CONTROL_TIMESTEP))):
        obs, _, terminated, _ = env.step(policy(obs))
        fell |= terminated
    idx = np.arange(n)
    env.core.set_commands(idx, vx_mps, freqs)
    if initial == "M":
        env.core.phi[:] = osc.initial_phases(env.core.vx_cmd, env.layout.foot_forces(env.sensordata))
    phi0 = env.core.phi.copy()
    obs = env.observe()
    phis = []
    for _ in range(int(round(seconds / c.CONTROL_TIMESTEP))):
        obs, _, terminated, _, rec = env.step(policy(obs), record=True)
        phis.append(rec["phi"])
        fell |= terminated
    phi = np.concatenate(phis, axis=1)  # (n, T, 4), after every physics step
    dt = float(env.models[0].opt.timestep)
    error = np.stack([timing_trot_error(p, dt) for p in phi])
    settle = np.array([settle_time(e, dt, tolerance, hold_s) for e in error])
    settle[fell] = np.nan
    return {"freqs_hz": freqs, "settle_s": settle, "error": error, "error_instant": trot_error(phi),
            "fell": fell, "dt": dt,
            "phi0": phi0, "initial": initial, "vx_mps": vx_mps, "stand_s": stand_s,
            "seconds": seconds, "grf_source": cfg.grf_source, "tolerance_rad": tolerance,
            "hold_s": hold_s}


def summarize(result: dict) -> list:
    """Returns one row per frequency: median and max settle time, share settled, falls."""
    rows = []
    for f in np.unique(result["freqs_hz"]):
        sel = result["freqs_hz"] == f
        s = result["settle_s"][sel]
        ok = np.isfinite(s)
        rows.append({"grf_source": result["grf_source"], "initial": result["initial"],
                     "freq_hz": float(f), "runs": int(sel.sum()),
                     "settled_share": float(ok.mean()),
                     "settle_median_s": float(np.median(s[ok])) if ok.any() else float("nan"),
                     "settle_max_s": float(np.max(s[ok])) if ok.any() else float("nan"),
                     "fell": int(result["fell"][sel].sum())})
    return rows


def settling_by_source(policies: dict, freqs_hz, vx_mps: float = 0.8, initial_modes=INITIAL_MODES,
                       n_seeds: int = 4, stand_s: float = 1.0, seconds: float = 8.0, seed: int = 0,
                       progress: bool = True):
    """Runs `settling_experiment` for every (G source, initial mode), sources outermost: each
    policy of `policies` ({grf_source: policy}) with the G source its key names, `n_seeds` robots
    per frequency of `freqs_hz`, the same `seed` for every run.

    Returns (table, results): a DataFrame of the `summarize` rows of every run (SUMMARY_COLUMNS:
    one row per (source, initial, frequency)) and the list of `settling_experiment` results in
    run order (for `mw_lib.plots.grf.settling` and `settling_metrics`). `progress`: a tqdm bar
    over the runs.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    results, rows = [], []
    runs = list(product(policies, initial_modes))
    for source, initial in tqdm(runs, desc="settling runs", disable=not progress):
        res = settling_experiment(policies[source], freqs_hz, vx_mps=vx_mps, initial=initial,
                                  n_seeds=n_seeds, stand_s=stand_s, seconds=seconds,
                                  grf_source=source, seed=seed)
        results.append(res)
        rows += summarize(res)
    return pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS)), results


def settling_metrics(results: list) -> dict:
    """Returns 'settle_{source}_{initial}_median_s' (the median settle time of the robots that
    settled; NaN if none did) and '..._settled_share' for each `settling_experiment` result."""
    out = {}
    for res in results:
        key = f"settle_{res['grf_source']}_{res['initial']}"
        s = res["settle_s"]
        out[key + "_median_s"] = float(np.nanmedian(s)) if np.isfinite(s).any() else float("nan")
        out[key + "_settled_share"] = float(np.isfinite(s).mean())
    return out

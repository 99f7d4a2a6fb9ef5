"""The experiments of notebook 08 on the real-time controller, as functions returning data frames.

- `timing_table`: a run's per-component compute time against its budget, one row per component.
- `latency_sweep`: dt_max and the music-phase error for added latencies, with and without latency
  compensation, on the simulated clock (the algorithm, not the machine).
- `median_filter_tracker`: the music follower alone on a track with noise bursts, classic
  tracker (default and short window) and ours, with and without the median of the last 5 tempos.
- `median_filter_robot`: the robot walking to the noisy track, with and without the median.

Every run is on the simulated clock (`clock='sim'`, deterministic) except the wall-clock timing
run that `timing_table` reads.
"""

from __future__ import annotations

import numpy as np

from mw_lib.realtime.plots import TIMING_COMPONENTS, component_label

# Columns of `timing_table` (index: 'component', the component's label).
TIMING_COLUMNS = ("calls", "budget_ms", "median_ms", "p99_ms", "max_ms", "over_budget",
                  "p99_of_budget")
# Columns of `latency_sweep`.
LATENCY_COLUMNS = ("track", "latency_ms", "compensate", "dt_max_s", "dt_mean_s", "beat_f_measure",
                   "music_phase_error_signed_s", "music_phase_error_rad", "fell", "tempo_bpm")
# A tempo estimate further than this fraction from the true tempo is "off" (4 %).
TEMPO_OFF_FRACTION = 0.04
# A query whose music phase is further than this from the true beats' phase is "off" (rad).
PHASE_OFF_RAD = 0.5
# The classic tracker's default trailing window (s), the long window of `median_filter_tracker`.
LONG_WINDOW_S = 8.0
# Medians compared: 1 (no filter) and the paper's median of the last 5 estimates.
MEDIANS = (1, 5)
# Columns of `median_filter_tracker`.
TRACKER_COLUMNS = ("tracker", "burst_s", "window_s", "median_of", "estimates", "estimates_off_4pct",
                   "tempo_min_bpm", "tempo_max_bpm", "phase_off_0.5rad_share", "phase_error_mean_rad")
# Columns of `median_filter_robot`.
ROBOT_COLUMNS = ("median_of", "dt_max_s", "dt_mean_s", "beat_f_measure", "omega_std",
                 "step_freq_range_hz", "fell")


def timing_table(timing: dict):
    """Returns a DataFrame indexed by component label (TIMING_COMPONENTS order) with TIMING_COLUMNS
    in milliseconds from a `run_realtime` result's 'timing'; components never called (no median,
    e.g. the GRF estimator of a sim-fed policy) are left out."""
    import pandas as pd

    rows = []
    for name, label in TIMING_COMPONENTS:
        r = timing[name]
        if r["median_s"] is None:
            continue
        rows.append({"component": component_label(label, r), "calls": r["count"], "budget_ms": 1e3 * r["budget_s"],
                     "median_ms": 1e3 * r["median_s"], "p99_ms": 1e3 * r["p99_s"],
                     "max_ms": 1e3 * r["max_s"], "over_budget": r["over_budget"],
                     "p99_of_budget": r["budget_fraction_p99"]})
    return pd.DataFrame(rows, columns=["component", *TIMING_COLUMNS]).set_index("component")


def latency_sweep(high_policy, low_policy, tracks, latencies_ms, seconds: float = 24.0,
                  warmup_s: float = 6.0, seed: int = 0, progress: bool = True):
    """Walks the robot to each stand-in track (`mw_lib.music.standin_track`, scored against its
    true beats) for every added latency (ms), with compensation and without, on the simulated
    clock; returns a DataFrame with one row per (track, latency, compensate), LATENCY_COLUMNS.

    At zero latency compensation changes nothing: the uncompensated row copies the compensated
    one (one run, not two). `progress`: a tqdm bar over the runs.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    from mw_lib.music import standin_track
    from mw_lib.realtime.controller import run_realtime

    runs = [(track, lat, comp) for track in tracks for lat in latencies_ms for comp in (True, False)]
    rows, loaded = [], {}
    for track, lat, comp in tqdm(runs, desc="latency sweep", disable=not progress):
        if lat == 0 and not comp:
            rows.append({**rows[-1], "compensate": False})  # identical at zero latency
            continue
        if track not in loaded:
            loaded[track] = standin_track(track)
        audio, sr, beats = loaded[track]
        r = run_realtime(audio, sr, seconds=seconds, latency_s=lat / 1e3, compensate=comp,
                         clock="sim", high_policy=high_policy, low_policy=low_policy,
                         reference_beats=beats, warmup_s=warmup_s, seed=seed)
        rows.append({"track": track, "latency_ms": lat, "compensate": comp, "dt_max_s": r["dt_max_s"],
                     "dt_mean_s": r["dt_mean_s"], "beat_f_measure": r["beat_f_measure"],
                     "music_phase_error_signed_s": r["music_phase_error_signed_s"],
                     "music_phase_error_rad": r["music_phase_error_rad"], "fell": r["fell"],
                     "tempo_bpm": r["tempo_bpm"]})
    return pd.DataFrame(rows, columns=list(LATENCY_COLUMNS))


def median_filter_tracker(clean, sr: int, beats, true_bpm: float, burst_times_s,
                          burst_durations_s, short_window_s: float = 4.0, seconds: float | None = None,
                          seed: int = 0, progress: bool = True):
    """Runs the music follower alone (`mw_lib.realtime.music.follow`) on `clean` with white-noise
    bursts (std 1 of full scale, `add_noise_bursts(..., seed=seed)`) at `burst_times_s`, for each
    burst length, each tracker (classic with the default LONG_WINDOW_S window, classic with
    `short_window_s`, ours: no trailing window) and each of MEDIANS, in that nesting order.

    Returns (table, runs). table: one row per run, TRACKER_COLUMNS: the tempo estimates made, those
    more than TEMPO_OFF_FRACTION from `true_bpm`, their range, the share of 20-Hz queries whose
    phase is more than PHASE_OFF_RAD from the phase of the true `beats`, and the mean |phase
    error| (rad); window_s is None (NaN) for ours. runs: {median_of: {'heard_s', 'tempo_bpm',
    'query_now', 'phase_error_rad'}} of the classic short-window tracker on the first burst
    length (for `mw_lib.realtime.plots.plot_median_filter`). `progress`: a tqdm bar over the runs.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    from mw_lib.music.features import beat_phase
    from mw_lib.realtime.audio import add_noise_bursts
    from mw_lib.realtime.music import follow

    seconds = clean.size / sr if seconds is None else seconds
    trackers = (("classic", LONG_WINDOW_S), ("classic", short_window_s), ("ours", None))
    runs_todo = [(burst_s, tracker, window, m) for burst_s in burst_durations_s
                 for tracker, window in trackers for m in MEDIANS]
    runs, rows, noisy = {}, [], {}
    for burst_s, tracker, window, m in tqdm(runs_todo, desc="median filter", disable=not progress):
        if burst_s not in noisy:
            noisy[burst_s] = add_noise_bursts(clean, sr, burst_times_s, duration_s=burst_s,
                                              amplitude=1.0, seed=seed)
        kw = {"window_s": window} if window else {}
        fol, queries = follow(noisy[burst_s], sr, seconds, median_of=m, tracker=tracker, **kw)
        est = fol.tracker.estimates
        tempo = np.array([e.tempo_bpm for e in est])
        now = np.array([n for n, _ in queries])
        err = np.angle(np.exp(1j * (np.array([q.theta for _, q in queries]) - beat_phase(beats, now))))
        off = np.abs(tempo - true_bpm) > TEMPO_OFF_FRACTION * true_bpm
        if tracker == "classic" and window == short_window_s and burst_s == burst_durations_s[0]:
            runs[m] = {"heard_s": np.array([e.heard_s for e in est]), "tempo_bpm": tempo,
                       "query_now": now, "phase_error_rad": err}
        rows.append({"tracker": tracker, "burst_s": burst_s, "window_s": window, "median_of": m,
                     "estimates": len(est),
                     "estimates_off_4pct": int(np.sum(off)),
                     "tempo_min_bpm": tempo.min(), "tempo_max_bpm": tempo.max(),
                     "phase_off_0.5rad_share": float(np.mean(np.abs(err) > PHASE_OFF_RAD)),
                     "phase_error_mean_rad": float(np.abs(err).mean())})
    return pd.DataFrame(rows, columns=list(TRACKER_COLUMNS)), runs


def median_filter_robot(audio, sr: int, beats, high_policy, low_policy, seconds: float,
                        window_s: float = 4.0, warmup_s: float = 4.0, seed: int = 0,
                        progress: bool = True):
    """Walks the robot to `audio` (e.g. the noisy track of `median_filter_tracker`) with the
    classic tracker of window `window_s`, for each of MEDIANS, on the simulated clock, scored
    against `beats`; returns a DataFrame with one row per median, ROBOT_COLUMNS (the range of the
    step frequency the tracker asked for, Hz; None if it never walked). `progress`: a tqdm bar."""
    import pandas as pd
    from tqdm.auto import tqdm

    from mw_lib.realtime.controller import run_realtime

    rows = []
    for m in tqdm(MEDIANS, desc="robot runs", disable=not progress):
        r = run_realtime(audio, sr, seconds=seconds, clock="sim", high_policy=high_policy,
                         low_policy=low_policy, reference_beats=beats, warmup_s=warmup_s, seed=seed,
                         median_of=m, tracker_window_s=window_s, tracker="classic", return_traces=True)
        f = r["traces"]["step_freq_hz"]
        rows.append({"median_of": m, "dt_max_s": r["dt_max_s"], "dt_mean_s": r["dt_mean_s"],
                     "beat_f_measure": r["beat_f_measure"], "omega_std": r["omega_std"],
                     "step_freq_range_hz": float(np.ptp(f)) if f.size else None, "fell": r["fell"]})
    return pd.DataFrame(rows, columns=list(ROBOT_COLUMNS))

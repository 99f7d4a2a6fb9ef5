"""Metrics of docs/metrics.md: stepping frequency, kinematic beats, beat alignment, omega_std.

All times in seconds. A G trace is the normalized GRF of the RF leg sampled at a fixed rate.
"""

from __future__ import annotations

import numpy as np

# G_RF threshold whose rising crossings are touchdowns (dimensionless, docs/metrics.md).
TOUCHDOWN_THRESHOLD = 0.05
# A rising crossing counts as a touchdown only after the foot was unloaded (G below the threshold)
# for at least this long (s): a foot that leaves the ground for less has not taken a step (contact
# bounce, a dragged toe). The paper marks "the first upward moment of each cycle"; the shortest
# real swing here lasts ~100 ms (4 Hz), so 50 ms separates steps from bounces at every f in [1, 4].
MIN_UNLOADED_S = 0.05
# mir_eval's F-measure window for beat alignment (s).
BEAT_F_WINDOW_S = 0.07


def touchdown_indices(grf: np.ndarray, threshold: float = TOUCHDOWN_THRESHOLD,
                      min_unloaded_samples: int = 0) -> np.ndarray:
    """Returns the sample indices where G rises through `threshold` (first sample above it).

    With `min_unloaded_samples`, only rises that follow at least that many samples at or below the
    threshold count (a trace's first rise counts when the trace starts unloaded for that long).
    """
    g = np.asarray(grf, dtype=float)
    rises = np.flatnonzero((g[1:] > threshold) & (g[:-1] <= threshold)) + 1
    if min_unloaded_samples <= 1 or len(rises) == 0:
        return rises
    above = np.flatnonzero(g > threshold)
    keep = []
    for r in rises:
        previous = above[above < r]
        last_loaded = previous[-1] if len(previous) else -1
        unloaded = r - last_loaded - 1 if last_loaded >= 0 else r
        if unloaded >= min_unloaded_samples:
            keep.append(r)
    return np.asarray(keep, dtype=int)


def touchdown_times(grf: np.ndarray, dt: float, threshold: float = TOUCHDOWN_THRESHOLD,
                    t0: float = 0.0, min_unloaded_s: float = MIN_UNLOADED_S) -> np.ndarray:
    """Returns the touchdown times (s) of a G trace sampled every `dt` seconds from `t0`."""
    return t0 + touchdown_indices(grf, threshold, int(round(min_unloaded_s / dt))) * dt


def per_cycle_frequency(touchdowns_s: np.ndarray) -> np.ndarray:
    """Returns 1 / (time between consecutive touchdowns) (Hz), one value per gait cycle."""
    t = np.asarray(touchdowns_s, dtype=float)
    return 1.0 / np.diff(t) if len(t) > 1 else np.zeros(0)


def frequency_deviation(grf: np.ndarray, dt: float, freq_cmd_hz: float,
                        threshold: float = TOUCHDOWN_THRESHOLD) -> dict:
    """Returns the stepping-frequency metrics of one G_RF trace against the commanded f.

    Keys: `freq_hz_measured` (mean per-cycle frequency), `deviation_mean_hz` and `deviation_var`
    (mean and variance of per-cycle frequency - command), `n_cycles`. With fewer than two
    touchdowns the frequency is 0 and the deviation is -f (the leg never stepped).
    """
    freqs = per_cycle_frequency(touchdown_times(grf, dt, threshold))
    if len(freqs) == 0:
        return {"freq_hz_measured": 0.0, "deviation_mean_hz": -float(freq_cmd_hz),
                "deviation_var": 0.0, "n_cycles": 0}
    dev = freqs - freq_cmd_hz
    return {"freq_hz_measured": float(freqs.mean()), "deviation_mean_hz": float(dev.mean()),
            "deviation_var": float(dev.var()), "n_cycles": int(len(freqs))}


def kinematic_beats(grf: np.ndarray, dt: float, threshold: float = TOUCHDOWN_THRESHOLD,
                    t0: float = 0.0) -> np.ndarray:
    """Returns the kinematic beats (s): the time of the maximum of G_RF within each gait cycle.

    A gait cycle runs from one touchdown to the next; the last, unfinished cycle counts only if
    the foot has lifted off again (G back under the threshold) before the trace ends.
    """
    g = np.asarray(grf, dtype=float)
    td = touchdown_indices(g, threshold, int(round(MIN_UNLOADED_S / dt)))
    if len(td) == 0:
        return np.zeros(0)
    bounds = list(td) + [len(g)]
    beats = []
    for start, end in zip(bounds[:-1], bounds[1:]):
        segment = g[start:end]
        if end == len(g) and not np.any(segment <= threshold):
            break  # still in stance at the end: the peak may lie ahead
        beats.append(t0 + (start + int(np.argmax(segment))) * dt)
    return np.asarray(beats)


def beat_alignment(music_beats_s: np.ndarray, kinematic_beats_s: np.ndarray,
                   window_s: float = BEAT_F_WINDOW_S) -> dict:
    """Returns `dt_max_s`, `dt_mean_s` and `beat_f_measure` of kinematic against music beats.

    For every music beat, dt = signed time from the beat to the nearest kinematic beat
    (positive: the foot is late); dt_max is the max |dt|, dt_mean the mean |dt|. The F-measure is
    mir_eval's (reference = music beats, estimate = kinematic beats, +-`window_s`).
    """
    import mir_eval

    music = np.asarray(music_beats_s, dtype=float)
    kin = np.asarray(kinematic_beats_s, dtype=float)
    if len(music) == 0:
        raise ValueError("no music beats in the evaluation window")
    if len(kin) == 0:
        return {"dt_max_s": float("inf"), "dt_mean_s": float("inf"), "beat_f_measure": 0.0,
                "dt_s": np.full(len(music), np.inf)}
    nearest = kin[np.argmin(np.abs(kin[None, :] - music[:, None]), axis=1)]
    dt = nearest - music
    f = mir_eval.beat.f_measure(music, kin, f_measure_threshold=window_s)
    return {"dt_max_s": float(np.max(np.abs(dt))), "dt_mean_s": float(np.mean(np.abs(dt))),
            "beat_f_measure": float(f), "dt_s": dt}


def omega_std(omega_tilde: np.ndarray) -> float:
    """Returns the standard deviation (rad/s) of omega_tilde samples (taken at 20 Hz)."""
    return float(np.std(np.asarray(omega_tilde, dtype=float)))


def base_height_stats(height_m: np.ndarray) -> dict:
    """Returns `base_height_mean_m` and `base_height_range_m` (max - min) of a height trace."""
    h = np.asarray(height_m, dtype=float)
    return {"base_height_mean_m": float(h.mean()), "base_height_range_m": float(h.max() - h.min())}

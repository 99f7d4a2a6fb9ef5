"""Offline beat tracking on the 100 fps grid: tempo (tempo.py), librosa's dynamic programme at
that tempo, then a constant-tempo grid fitted to the beats when the music is steady."""

from __future__ import annotations

import librosa
import numpy as np

from mw_lib.errors import TempoError
from mw_lib.music.envelope import FPS, tracking_envelope
from mw_lib.music.tempo import estimate_tempo

# Tightness of librosa's beat DP (its default is 100; higher keeps the tempo steadier).
DP_TIGHTNESS = 300.0
# A DP beat within this distance (s) of the fitted grid counts as on the grid.
GRID_TOLERANCE_S = 0.05
# The grid replaces the DP beats when at least this fraction of DP beats lies on it.
GRID_MIN_FRACTION = 0.9
# Search half-width of the grid refinement: period (fraction) and phase (seconds).
GRID_PERIOD_SPAN = 0.01
GRID_PHASE_SPAN_S = 0.03


def fit_grid(beats: np.ndarray, period_s: float) -> tuple[float, float, np.ndarray]:
    """Least-squares constant-tempo grid t0 + n T through beats; returns (t0, T, index n)."""
    index = np.round((beats - beats[0]) / period_s).astype(int)
    for _ in range(2):
        A = np.stack([np.ones_like(beats), index.astype(float)], axis=1)
        (t0, period), *_ = np.linalg.lstsq(A, beats, rcond=None)
        index = np.round((beats - t0) / period).astype(int)
    return float(t0), float(period), index


def refine_grid(x: np.ndarray, t0: float, period: float, n_beats: int) -> tuple[float, float]:
    """Fine search of (t0, T) maximizing the envelope summed at the grid (linear interpolation)."""
    frames = np.arange(x.size)
    best = (-np.inf, t0, period)
    for p in period * (1 + np.linspace(-GRID_PERIOD_SPAN, GRID_PERIOD_SPAN, 41)):
        # Keep the grid's middle beat fixed so period and phase are not coupled.
        mid = n_beats // 2
        t_mid0 = t0 + mid * period
        for dt in np.linspace(-GRID_PHASE_SPAN_S, GRID_PHASE_SPAN_S, 13):
            grid = t_mid0 + dt + (np.arange(n_beats) - mid) * p
            s = np.interp(grid * FPS, frames, x, left=0, right=0).sum()
            if s > best[0]:
                best = (s, t_mid0 + dt - mid * p, p)
    return best[1], best[2]


def track_beats(env: np.ndarray, duration_s: float, prior: bool = True, octave: bool = True,
                grid: bool = True) -> dict:
    """Beats of an onset envelope at FPS frames/s.

    Returns {'tempo_bpm', 'beat_times', 'steady' (grid used), 'octave_moves'}.
    """
    x = tracking_envelope(env)
    est = estimate_tempo(x, prior=prior, octave=octave)
    bpm = est["tempo_bpm"]
    _, frames = librosa.beat.beat_track(onset_envelope=x, sr=FPS, hop_length=1, start_bpm=bpm,
                                        bpm=bpm, tightness=DP_TIGHTNESS, trim=True)
    beats = np.asarray(frames, float) / FPS
    if beats.size < 2:
        raise TempoError("no beats found in the audio (the beat tracker placed fewer than 2)")
    steady = False
    if grid and beats.size >= 4:
        t0, period, index = fit_grid(beats, 60.0 / bpm)
        on_grid = np.abs(beats - (t0 + index * period)) <= GRID_TOLERANCE_S
        if on_grid.mean() >= GRID_MIN_FRACTION and period > 0:
            first = t0 - np.floor(t0 / period) * period  # earliest grid beat >= 0
            n_beats = int(np.floor((duration_s - first) / period)) + 1
            t_first, period = refine_grid(x, first, period, n_beats)
            grid_beats = t_first + np.arange(n_beats + 1) * period
            # Keep grid beats inside the span the DP found beats in (no beats in silence).
            keep = (grid_beats >= beats[0] - 0.5 * period) & (grid_beats <= beats[-1] + 0.5 * period)
            keep &= (grid_beats >= 0) & (grid_beats <= duration_s)
            beats, bpm, steady = grid_beats[keep], 60.0 / period, True
    if not steady:
        bpm = 60.0 / float(np.median(np.diff(beats)))
    return {"tempo_bpm": float(bpm), "beat_times": beats, "steady": steady,
            "octave_moves": est["octave_moves"]}

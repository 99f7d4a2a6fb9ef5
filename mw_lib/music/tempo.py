"""Tempo from an onset envelope: autocorrelation, a comb over multiples, a dance-music prior and
an explicit choice between metrical levels; and the fold of a tempo into a stepping frequency."""

from __future__ import annotations

import numpy as np

from mw_lib.errors import TempoError
from mw_lib.music.envelope import FPS

# Tempo search range (BPM).
MIN_BPM = 50.0
MAX_BPM = 220.0
# Dance-music tempo prior: log-normal, centre (BPM) and spread (octaves).
PRIOR_CENTER_BPM = 120.0
PRIOR_SIGMA_OCT = 1.0
# Multiples of a period the comb sums (its autocorrelation at m * lag, m = 1..COMB_TERMS).
COMB_TERMS = 4
# Metrical levels compared with the comb's first tempo (tempo factors).
LEVEL_FACTORS = (1 / 3, 0.5, 1.0, 2.0, 3.0)
# Exponent of the prior in the level choice (0: salience alone).
PRIOR_POWER = 1.0
# The level twice as fast is taken when its salience reaches this fraction of the chosen one's.
FASTER_LEVEL_RATIO = 0.9
# Below this comb score (mean normalized autocorrelation) the envelope has no tempo: white
# noise scores about 0.06, synthesized beats about 0.9.
MIN_PERIODICITY = 0.1
# Candidate tempo grid (BPM), log spaced.
_BPM_GRID = np.exp(np.linspace(np.log(MIN_BPM), np.log(MAX_BPM), 1200))


def autocorrelation(x: np.ndarray, max_lag: int) -> np.ndarray:
    """Autocorrelation of x - mean(x), normalized to 1 at lag 0 and unbiased (per overlap)."""
    x = np.asarray(x, np.float64) - np.mean(x)
    n = x.size
    nfft = int(2 ** np.ceil(np.log2(2 * n)))
    spec = np.fft.rfft(x, nfft)
    acf = np.fft.irfft(spec * np.conj(spec), nfft)[: max_lag + 1]
    acf /= np.maximum(n - np.arange(max_lag + 1), 1)
    return acf / acf[0] if acf[0] > 0 else np.zeros_like(acf)


def tempo_prior(bpm) -> np.ndarray:
    """Weight of a tempo under the dance prior (1 at the centre)."""
    return np.exp(-0.5 * (np.log2(np.asarray(bpm) / PRIOR_CENTER_BPM) / PRIOR_SIGMA_OCT) ** 2)


def comb_score(acf: np.ndarray, lags) -> np.ndarray:
    """Mean autocorrelation at the first COMB_TERMS multiples of each (fractional) lag."""
    lags = np.asarray(lags, np.float64)
    grid = np.arange(acf.size)
    total = np.zeros_like(lags)
    count = np.zeros_like(lags)
    for m in range(1, COMB_TERMS + 1):
        ok = m * lags <= acf.size - 1
        total[ok] += np.interp(m * lags[ok], grid, acf)
        count[ok] += 1
    return np.where(count > 0, total / np.maximum(count, 1), 0.0)


def peak_acf(acf: np.ndarray, lag: float, width: float = 0.03) -> float:
    """Largest autocorrelation within +-width (relative) of a lag; 0 beyond the computed lags."""
    lo, hi = int(np.floor(lag * (1 - width))), int(np.ceil(lag * (1 + width)))
    if lo < 1 or hi >= acf.size:
        return 0.0
    return float(acf[lo:hi + 1].max())


def level_salience(acf: np.ndarray, lag: float) -> float:
    """Periodicity of one metrical level: autocorrelation at its odd multiples (1, 3), which a
    faster level (the level's subdivision) does not share with it."""
    terms = [peak_acf(acf, m * lag) for m in (1, 3) if m * lag < acf.size - 1]
    return float(np.mean(terms)) if terms else 0.0


def estimate_tempo(env: np.ndarray, prior: bool = True, octave: bool = True) -> dict:
    """Tempo of an envelope at FPS frames/s: {'tempo_bpm', 'score', 'octave_moves'}.

    The comb over multiples, weighted by the dance prior, gives a first tempo; with `octave`,
    the metrical level is then chosen among x1/2, x1, x2 (and x1/3, x3) of it by the salience
    of each level (its odd multiples only) times the prior. Raises TempoError when nothing is
    periodic.
    """
    max_lag = int(np.ceil(COMB_TERMS * 60.0 * FPS / MIN_BPM)) + 2
    max_lag = min(max_lag, env.size - 1)
    acf = autocorrelation(env, max_lag)
    lags = 60.0 * FPS / _BPM_GRID
    score = comb_score(acf, lags)
    if not np.isfinite(score).all() or np.max(score) < MIN_PERIODICITY:
        raise TempoError("no periodic beat found in the audio (onset envelope has no tempo)")
    weighted = score * (tempo_prior(_BPM_GRID) if prior else 1.0)
    best = int(np.argmax(weighted))
    bpm0 = bpm = float(_BPM_GRID[best])
    moves = 0
    if octave:
        cands = [bpm0 * f for f in LEVEL_FACTORS if MIN_BPM <= bpm0 * f <= MAX_BPM]
        sal = [level_salience(acf, 60.0 * FPS / c) * (tempo_prior(c) if prior else 1.0) ** PRIOR_POWER
               for c in cands]
        bpm = float(cands[int(np.argmax(sal))])
        # Ties go to the faster level: equal salience means the slower level only groups beats.
        while bpm * 2 <= MAX_BPM and (level_salience(acf, 30.0 * FPS / bpm)
                                      >= FASTER_LEVEL_RATIO * level_salience(acf, 60.0 * FPS / bpm)):
            bpm *= 2
        moves = int(round(np.log2(bpm / bpm0))) if bpm != bpm0 else 0
    return {"tempo_bpm": refine_tempo(acf, bpm), "score": float(score[best]), "octave_moves": moves}


def refine_tempo(acf: np.ndarray, bpm: float) -> float:
    """Sharpens a tempo with parabolic peaks of the autocorrelation at multiples of its lag."""
    lag = 60.0 * FPS / bpm
    estimates, weights = [], []
    for m in range(1, COMB_TERMS + 1):
        centre = m * lag
        lo, hi = int(np.floor(centre - 0.15 * lag)), int(np.ceil(centre + 0.15 * lag))
        if lo < 1 or hi >= acf.size - 1:
            continue
        i = lo + int(np.argmax(acf[lo:hi + 1]))
        if i in (lo, hi) or i < 1 or i >= acf.size - 1:
            continue
        a, b, c = acf[i - 1], acf[i], acf[i + 1]
        denom = a - 2 * b + c
        offset = 0.5 * (a - c) / denom if denom < 0 else 0.0
        estimates.append((i + offset) / m)
        weights.append(m)
    if not estimates:
        return float(bpm)
    refined = float(np.average(estimates, weights=weights))
    if abs(refined - lag) > 0.1 * lag:
        return float(bpm)
    return 60.0 * FPS / refined


# Lowest stepping frequency (Hz) a dance to *tracked* beats folds to (`dance`, `dance_against_truth`):
# a tracked tempo under 105 BPM is stepped in double time. A tracker that halves the tempo (a
# reel heard in half time) then still puts a footfall on every true beat, and a right one only
# adds a step between beats. Chosen on validation by the ideal-footfall dt_max
# (`mw_lib.music.train_beats.select_dance_fold`, results/tables/dance_fold_selection.md; a test
# checks that this value is the table's choice): with the third tracker on the split alone, and
# again with the fourth on both validation sets. Known beats (Table I, training) keep fmin 1 Hz.
DANCE_FMIN_HZ = 1.75


def tempo_to_step_freq(tempo_bpm: float, fmin: float = 1.0, fmax: float = 4.0) -> tuple[float, float]:
    """One RF footfall per beat, folded by powers of two into [fmin, fmax] Hz.

    Returns (freq_hz, fold) with freq_hz = tempo_bpm / 60 * fold, fold a power of two
    (fold 0.5: one footfall every two beats). Raises TempoError if it cannot be folded.
    """
    try:
        tempo = float(tempo_bpm)
    except (TypeError, ValueError) as err:
        raise TempoError(f"tempo must be a number, got {tempo_bpm!r}") from err
    if not np.isfinite(tempo) or tempo <= 0:
        raise TempoError(f"tempo must be a positive finite number of BPM, got {tempo_bpm}")
    if not (np.isfinite(fmin) and np.isfinite(fmax)) or fmin <= 0 or fmax < 2 * fmin:
        raise TempoError(f"frequency range [{fmin}, {fmax}] Hz cannot take a fold by two "
                         "(needs 0 < fmin and fmax >= 2 fmin)")
    freq, fold = tempo / 60.0, 1.0
    while freq < fmin:
        freq, fold = freq * 2.0, fold * 2.0
    while freq > fmax:
        freq, fold = freq / 2.0, fold / 2.0
    return freq, fold

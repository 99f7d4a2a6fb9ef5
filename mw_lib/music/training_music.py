"""The modulator's training and validation music (beat times only: the modulator observes tempo
and phase, never the audio).

- `training_tracks()` / `training_bank()`: what the high level trains on: N_SYNTHETIC synthetic
  beat tracks over the whole trained frequency range (with tempo drift and tempo changes) and the
  stand-in AIST library, keeping the three Table I stand-ins (`mw_lib.paper.TABLE1_IDS`) and the
  real-music set out.
- `validation_bank()`: the steady synthetic tempos (VALIDATION_BPM) the training settings and
  the shipped seeds are chosen on (`mw_lib.training.modulator_selection`).
- `start_phase_tracks()`: any tracks from evenly spread start phases (antiphase included).
- `synthetic_beats()`: the beat times of one synthesized track (`mw_lib.music.synth`'s clock).
"""

from __future__ import annotations

import numpy as np

from mw_lib.music.bank import MusicBank
from mw_lib.paper import TABLE1_IDS

# Synthetic training tracks: count, length (s) and tempo range (BPM, 1.05-3.9 Hz at fold 1).
N_SYNTHETIC = 60
SYNTHETIC_SECONDS = 30.0
SYNTHETIC_BPM = (63.0, 234.0)
# Largest relative tempo drift and tempo step of a synthetic track.
SYNTHETIC_DRIFT = 0.02
SYNTHETIC_TEMPO_STEP = 0.15


def synthetic_beats(tempo_bpm, seconds, seed, drift=0.0, tempo_changes=None) -> np.ndarray:
    """Returns the beat times (s) of a synthesized track (`mw_lib.music.synth`'s beat clock; the
    audio is not needed: the modulator observes only tempo and phase)."""
    from mw_lib.music.synth import SR, beat_clock

    rng = np.random.default_rng(seed)
    first_beat = 0.1 + 0.4 * rng.random()
    t_grid, pos = beat_clock(tempo_bpm, seconds, first_beat, drift, tempo_changes, rng, SR)
    n_beats = int(np.floor(np.interp(seconds, t_grid, pos))) + 1
    beats = np.interp(np.arange(n_beats), pos, t_grid)
    return beats[(beats >= 0) & (beats < seconds)]


def training_tracks(n_synthetic: int = N_SYNTHETIC, n_standins: int | None = None, seed: int = 0):
    """Returns the training tracks [(name, beat_times_s, seconds)].

    n_synthetic synthetic tracks, tempos log-uniform over SYNTHETIC_BPM, each with a slow drift
    (up to 2 %) and every second one with a tempo step (up to 15 %) at a random time; then the
    stand-in AIST library (all 60 ids but TABLE1_IDS; n_standins limits it, None: all).
    """
    from mw_lib.music.standins import STANDIN_SECONDS, aist_ids, standin_track

    rng = np.random.default_rng(seed)
    lo, hi = np.log(SYNTHETIC_BPM[0]), np.log(SYNTHETIC_BPM[1])
    tracks = []
    for i in range(n_synthetic):
        tempo = float(np.exp(rng.uniform(lo, hi)))
        drift = float(rng.uniform(0, SYNTHETIC_DRIFT))
        changes = None
        if i % 2 == 1:
            new = tempo * (1 + rng.uniform(-SYNTHETIC_TEMPO_STEP, SYNTHETIC_TEMPO_STEP))
            changes = [(float(rng.uniform(5, SYNTHETIC_SECONDS - 5)),
                        float(np.clip(new, *SYNTHETIC_BPM)))]
        beats = synthetic_beats(tempo, SYNTHETIC_SECONDS, seed=1000 + 7919 * seed + i, drift=drift,
                                tempo_changes=changes)
        tracks.append((f"synth{i:02d}_{tempo:.0f}bpm", beats, SYNTHETIC_SECONDS))
    ids = [a for a in aist_ids() if a not in TABLE1_IDS]
    for aist_id in ids[:n_standins] if n_standins is not None else ids:
        _, _, beats = standin_track(aist_id)
        tracks.append((f"standin_{aist_id}", beats, STANDIN_SECONDS))
    return tracks


# Validation tracks for choosing training settings: steady synthetic tempos across the folded range
# (1.4-2.9 Hz steps), beat clocks seeded apart from the training tracks' (seeds 1000 + ...), 20 s
# each. Neither the Table I stand-ins nor the real-music set is used to choose anything.
VALIDATION_BPM = (84.0, 100.0, 126.0, 150.0, 176.0)
VALIDATION_SECONDS = 20.0
_VALIDATION_SEED = 50_000


def start_phase_tracks(tracks, n_offsets: int, step_bpm=None) -> list:
    """Returns each track of [(name, beat_times_s, seconds)] n_offsets times, its beats delayed by
    k / n_offsets of a step period (k = 0 .. n_offsets - 1; beats past `seconds` dropped), named
    <name>_o<k>: the robot then starts at evenly spread phase errors, antiphase included, instead
    of the one the track's first beat happens to give. The step period is that of the folded tempo
    (`mw_lib.music.tempo_to_step_freq`) of the median beat interval, the one the RF foot steps at,
    unless the step rates `step_bpm` (steps per minute, one per track) are given. With
    n_offsets = 1 the tracks keep their names and beats (those before `seconds`)."""
    from mw_lib.music import tempo_to_step_freq

    if n_offsets < 1:
        raise ValueError(f"n_offsets must be at least 1, got {n_offsets}")
    if n_offsets == 1:
        return [(name, np.asarray(beats, dtype=float)[np.asarray(beats) < seconds], seconds)
                for name, beats, seconds in tracks]
    out = []
    for i, (name, beats, seconds) in enumerate(tracks):
        beats = np.asarray(beats, dtype=float)
        if step_bpm is not None:
            rate = float(step_bpm[i])
        else:
            tempo = 60.0 / float(np.median(np.diff(beats)))
            rate = tempo * tempo_to_step_freq(tempo)[1]
        for k in range(n_offsets):
            shifted = beats + k / n_offsets * 60.0 / rate
            out.append((f"{name}_o{k}", shifted[shifted < seconds], seconds))
    return out


def validation_bank(n_offsets: int = 1) -> MusicBank:
    """Returns the validation tracks (VALIDATION_BPM) as a `MusicBank` with their true beats; with
    n_offsets > 1 each from n_offsets start phases (`start_phase_tracks`)."""
    tracks = []
    for i, bpm in enumerate(VALIDATION_BPM):
        beats = synthetic_beats(bpm, VALIDATION_SECONDS, seed=_VALIDATION_SEED + i)
        tracks.append((f"val_{bpm:.0f}", beats, VALIDATION_SECONDS))
    # Shifted by fractions of the nominal beat period (every validation tempo steps at fold 1).
    return MusicBank.from_tracks(start_phase_tracks(tracks, n_offsets, VALIDATION_BPM))


def training_bank(n_synthetic: int = N_SYNTHETIC, n_standins: int | None = None,
                  seed: int = 0) -> MusicBank:
    """Returns the training tracks as a `MusicBank` (each folded by its median tempo)."""
    return MusicBank.from_tracks(training_tracks(n_synthetic, n_standins, seed))

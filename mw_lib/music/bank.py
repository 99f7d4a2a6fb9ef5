"""The music as the high-level task reads it: tracks folded to stepping and laid end to end as
per-frame arrays at 100 fps (`MusicBank`), and the tempo fold of beat times (`fold_beats`).

Built by `mw_lib.music.training_music` (training and validation banks) and the evaluations (test
banks), and read by `mw_lib.tasks.phase_modulation` and the real-time controller. Conventions:
docs/conventions.md (music phase, tempo fold)."""

from __future__ import annotations

import dataclasses

import numpy as np

from mw_lib import oscillator as osc
from mw_lib.music.envelope import FPS

# Frames per second of the bank (one frame per 10-ms low-level step: the feature rate).
MUSIC_FPS = FPS


def fold_beats(beat_times, fold: float) -> np.ndarray:
    """Returns the beats the RF foot steps on for a tempo fold (a power of two, docs/conventions.md, tempo fold).

    fold 1: the beats themselves; fold 2^k: 2^k - 1 evenly spaced steps inserted in every
    inter-beat interval; fold 1 / 2^k: every 2^k-th beat, starting with the first.
    """
    beats = np.asarray(beat_times, dtype=float)
    if fold <= 0 or not np.isclose(np.log2(fold), np.round(np.log2(fold))):
        raise ValueError(f"fold must be a power of two, got {fold}")
    if fold >= 1:
        k = int(round(fold))
        if k == 1 or beats.size < 2:
            return beats.copy()
        frac = np.arange(k) / k
        inner = beats[:-1, None] + np.diff(beats)[:, None] * frac[None, :]
        return np.concatenate([inner.ravel(), beats[-1:]])
    return beats[::int(round(1.0 / fold))].copy()


def fold_by_segments(beat_times, segments_s, fmin_hz: float) -> tuple[np.ndarray, list[dict]]:
    """The steps of a file cut at its tempo changes (`sections`, v14b): each segment's beats
    ([start, end) s) folded by their own tempo into [fmin_hz, 4] Hz (`tempo_to_step_freq`), so that
    a slow section is stepped in double time and a fast one is not stepped above 4 Hz, where one
    fold for the file would do either. Beats outside every segment are kept as they are; at a seam
    a step closer than half the shorter step interval to the one before it is dropped
    (`sections.stitch`). Returns (steps in s, [{'start_s', 'end_s', 'tempo_bpm', 'freq_hz',
    'fold'}] of the segments with at least two beats)."""
    from mw_lib.music.neural import tempo_of_beats
    from mw_lib.music.sections import stitch
    from mw_lib.music.tempo import tempo_to_step_freq

    beats = np.asarray(beat_times, dtype=float)
    pieces, info = [], []
    covered = np.zeros(beats.size, bool)
    for start, end in segments_s:
        inside = (beats >= start) & (beats < end)
        covered |= inside
        seg = beats[inside]
        if seg.size < 2:
            pieces.append(seg)
            continue
        tempo = tempo_of_beats(seg)
        freq, fold = tempo_to_step_freq(tempo, fmin=fmin_hz)
        pieces.append(fold_beats(seg, fold))
        info.append({"start_s": float(start), "end_s": float(end), "tempo_bpm": float(tempo),
                     "freq_hz": float(freq), "fold": float(fold)})
    rest = beats[~covered]
    if rest.size:
        pieces.append(rest)
        pieces.sort(key=lambda p: p[0] if p.size else np.inf)
    return stitch(pieces), info


@dataclasses.dataclass
class MusicBank:
    """Tracks laid end to end as per-frame arrays at 100 fps (frame k of the bank at k / 100 s).

    The arrays hold what the task needs of the music once folded to stepping: theta (rad) of
    the step beats, the smoothed step-beat train B, and the local step frequency f_m (Hz).
    `beat_times` are the step beats in bank seconds. Segments never cross a track boundary.
    """

    theta: np.ndarray
    """music phase per frame (rad), 3 pi / 2 on each step beat"""
    beat_smoothed: np.ndarray
    """smoothed step-beat train per frame (peak ~1 on the beats)"""
    step_freq_hz: np.ndarray
    """local stepping frequency f_m per frame (Hz), fold * local tempo / 60"""
    beat_times: np.ndarray
    """step beats (s from the bank's start)"""
    track_names: list
    """names of the tracks in order"""
    track_starts: np.ndarray
    """first frame of each track"""
    track_frames: np.ndarray
    """frames of each track"""
    folds: np.ndarray
    """tempo fold of each track"""

    @classmethod
    def from_tracks(cls, tracks, fold=None) -> "MusicBank":
        """Builds the bank from [(name, beat_times_s, seconds)]; each track folded by its median tempo
        into [1, 4] Hz, or by `fold` if given (one power of two for every track, or one per track)."""
        from mw_lib.music import tempo_to_step_freq
        from mw_lib.music.features import beat_phase, smoothed_beat_train, tempo_curve

        theta, smooth, freq, beats, starts, frames, folds, names = [], [], [], [], [], [], [], []
        offset = 0
        tracks = list(tracks)
        if fold is not None and np.ndim(fold) > 0 and len(fold) != len(tracks):
            raise ValueError(f"{len(fold)} folds for {len(tracks)} tracks")
        for j, (name, beat_times, seconds) in enumerate(tracks):
            bt = np.asarray(beat_times, dtype=float)
            n = int(round(seconds * MUSIC_FPS))
            tempo = 60.0 / float(np.median(np.diff(bt)))
            k = (tempo_to_step_freq(tempo)[1] if fold is None
                 else float(fold[j]) if np.ndim(fold) > 0 else float(fold))
            steps = fold_beats(bt, k)
            times = np.arange(n) / MUSIC_FPS
            theta.append(beat_phase(steps, times))
            smooth.append(smoothed_beat_train(steps, n))
            freq.append(osc.clip_frequency_hz(tempo_curve(steps, times) / 60.0))
            beats.append(steps[(steps >= 0) & (steps < n / MUSIC_FPS)] + offset / MUSIC_FPS)
            starts.append(offset)
            frames.append(n)
            folds.append(k)
            names.append(name)
            offset += n
        return cls(theta=np.concatenate(theta), beat_smoothed=np.concatenate(smooth),
                   step_freq_hz=np.concatenate(freq), beat_times=np.concatenate(beats),
                   track_names=names, track_starts=np.asarray(starts), track_frames=np.asarray(frames),
                   folds=np.asarray(folds, dtype=float))

    def __len__(self) -> int:
        return self.theta.size

    def sample_starts(self, k: int, segment_frames: int, random: np.random.Generator) -> np.ndarray:
        """Returns k random segment starts (frames), each segment inside one track (tracks long
        enough for a segment are drawn in proportion to their number of possible starts)."""
        room = np.maximum(self.track_frames - segment_frames - 1, -1) + 1
        if room.sum() <= 0:
            raise ValueError(f"no track holds a {segment_frames}-frame segment")
        track = random.choice(len(room), size=k, p=room / room.sum())
        return self.track_starts[track] + random.integers(0, room[track])

"""A small dance-track synthesizer with exact ground-truth beats (drums, bass, chords, swing,
syncopation, tempo drift and changes, noise), deterministic from a seed."""

from __future__ import annotations

import numpy as np

from mw_lib.errors import TempoError

# Default output sample rate (Hz).
SR = 22050
# Drum patterns per style: beats per bar and, per instrument, onsets in beats within the bar
# (fractions are subdivisions; swing delays the off-beat eighths).
STYLES = {
    "house": {"meter": 4, "kick": [0, 1, 2, 3], "snare": [1, 3], "hat": [0.5, 1.5, 2.5, 3.5],
              "bass": [0, 1, 2, 3], "chord": [0, 2]},
    "hiphop": {"meter": 4, "kick": [0, 1, 2, 3], "snare": [1, 3],
               "hat": [0, 0.5, 1, 1.5, 2, 2.5, 3, 3.5], "bass": [0, 1, 2, 3], "chord": [0]},
    "pop": {"meter": 4, "kick": [0, 1, 2, 3], "snare": [1, 3],
            "hat": [0.5, 1.5, 2.5, 3.5], "bass": [0, 1, 2, 3], "chord": [0, 1, 2, 3]},
    "breakbeat": {"meter": 4, "kick": [0, 1, 2, 3], "snare": [1, 3],
                  "hat": [0.5, 1.5, 2.5, 3.5], "bass": [0, 1, 2, 3, 2.5], "chord": [0]},
    "jazz": {"meter": 4, "kick": [0, 1, 2, 3], "snare": [1, 3], "hat": [0.5, 1.5, 2.5, 3.5],
             "bass": [0, 1, 2, 3], "chord": [0, 2]},
    "waltz": {"meter": 3, "kick": [0, 1, 2], "snare": [1, 2], "hat": [0.5, 1.5, 2.5],
              "bass": [0, 1, 2], "chord": [1, 2]},
}
# Relative levels of the instruments.
LEVELS = {"kick": 0.9, "snare": 0.5, "hat": 0.12, "bass": 0.35, "chord": 0.18}
# Extra syncopated kicks (beat positions within a 4-beat bar) drawn with probability `syncopation`.
SYNCOPATED_KICKS = [0.75, 1.5, 2.75, 3.5]
# Chord progression (semitones of the root above the key) and triad intervals.
PROGRESSION = [0, 9, 5, 7]
TRIAD = [0, 4, 7]


def _midi_hz(note: float) -> float:
    return 440.0 * 2.0 ** ((note - 69) / 12.0)


def _kick(sr, rng):
    t = np.arange(int(0.25 * sr)) / sr
    f0, f1 = 140 + 20 * rng.random(), 48 + 6 * rng.random()
    freq = f1 + (f0 - f1) * np.exp(-t / 0.03)
    phase = 2 * np.pi * np.cumsum(freq) / sr
    click = np.exp(-t / 0.002) * rng.standard_normal(t.size) * 0.3
    return (np.sin(phase) * np.exp(-t / 0.12) + click)


def _snare(sr, rng):
    t = np.arange(int(0.2 * sr)) / sr
    noise = rng.standard_normal(t.size)
    noise = np.diff(noise, prepend=0)  # brighten
    tone = np.sin(2 * np.pi * 190 * t)
    return 0.7 * noise * np.exp(-t / 0.05) + 0.5 * tone * np.exp(-t / 0.03)


def _hat(sr, rng):
    t = np.arange(int(0.06 * sr)) / sr
    noise = np.diff(np.diff(rng.standard_normal(t.size), prepend=0), prepend=0)
    return noise * np.exp(-t / 0.012) * 0.5


def _tone(sr, freq, dur, attack=0.003, decay=0.25, harmonics=(1.0, 0.5, 0.25)):
    t = np.arange(int(dur * sr)) / sr
    env = np.minimum(t / attack, 1.0) * np.exp(-t / decay)
    wave = sum(a * np.sin(2 * np.pi * freq * (h + 1) * t) for h, a in enumerate(harmonics))
    return wave * env


def beat_clock(tempo_bpm, seconds, first_beat_s, drift, tempo_changes, rng, sr):
    """Time grid (1 ms) and the beat position at each time (beat n happens at position n)."""
    dt = 0.001
    t = np.arange(0.0, seconds + 1.0, dt)
    bpm = np.full(t.size, float(tempo_bpm))
    for t_change, new_bpm in sorted(tempo_changes or []):
        bpm[t >= t_change] = float(new_bpm)
    if drift:
        period = 12.0 + 12.0 * rng.random()
        bpm *= 1.0 + drift * np.sin(2 * np.pi * t / period + 2 * np.pi * rng.random())
    pos = np.concatenate([[0.0], np.cumsum(bpm[:-1] / 60.0 * dt)])
    pos -= np.interp(first_beat_s, t, pos)
    return t, pos


def synthesize_track(tempo_bpm: float, seconds: float, seed: int = 0, style: str = "house",
                     swing: float = 0.0, drift: float = 0.0, tempo_changes=None,
                     noise: float = 0.0, syncopation: float = 0.0, sr: int = SR):
    """A dance-like track with known beats; returns (audio float32, sr, beat_times seconds).

    swing: delay of the off-beat eighths as a fraction of a beat (1/6 is triplet swing);
    drift: relative amplitude of a slow sinusoidal tempo modulation (0.02 is +-2 %);
    tempo_changes: [(time_s, new_bpm), ...] steps; noise: white-noise std relative to the
    mix's RMS; syncopation: probability of extra off-beat kicks per bar position.
    """
    if style not in STYLES:
        raise ValueError(f"unknown style {style!r}; choose from {sorted(STYLES)}")
    if not np.isfinite(tempo_bpm) or tempo_bpm <= 0:
        raise TempoError(f"tempo must be positive, got {tempo_bpm}")
    rng = np.random.default_rng(seed)
    pattern = STYLES[style]
    meter = pattern["meter"]
    first_beat = 0.1 + 0.4 * rng.random()
    t_grid, pos = beat_clock(tempo_bpm, seconds, first_beat, drift, tempo_changes, rng, sr)
    n_beats = int(np.floor(np.interp(seconds, t_grid, pos))) + 1
    beat_times = np.interp(np.arange(n_beats), pos, t_grid)
    beat_times = beat_times[(beat_times >= 0) & (beat_times < seconds)]

    n = int(seconds * sr)
    out = np.zeros(n + sr, np.float64)
    sounds = {"kick": _kick(sr, rng), "snare": _snare(sr, rng), "hat": _hat(sr, rng)}
    key = 40 + int(rng.integers(0, 12))  # bass key (MIDI)

    def place(sample, beat_pos, level):
        frac = beat_pos - np.floor(beat_pos)
        if swing and abs(frac - 0.5) < 1e-9:
            beat_pos += swing
        start = int(round(np.interp(beat_pos, pos, t_grid) * sr))
        if 0 <= start < n:
            seg = sample[: out.size - start]
            out[start:start + seg.size] += level * seg

    n_bars = n_beats // meter + 2
    for bar in range(n_bars):
        b0 = bar * meter
        root = key + PROGRESSION[bar % len(PROGRESSION)]
        kicks = list(pattern["kick"])
        if meter == 4:
            kicks += [p for p in SYNCOPATED_KICKS if rng.random() < syncopation]
        for p in kicks:
            place(sounds["kick"], b0 + p, LEVELS["kick"] * (1.0 if p in pattern["kick"] else 0.6))
        for p in pattern["snare"]:
            place(sounds["snare"], b0 + p, LEVELS["snare"])
        for p in pattern["hat"]:
            place(sounds["hat"], b0 + p, LEVELS["hat"] * (0.8 + 0.4 * rng.random()))
        beat_s = 60.0 / tempo_bpm
        for p in pattern["bass"]:
            place(_tone(sr, _midi_hz(root), 0.9 * beat_s, decay=0.3 * beat_s), b0 + p, LEVELS["bass"])
        for p in pattern["chord"]:
            chord = sum(_tone(sr, _midi_hz(root + 24 + i), 1.5 * beat_s, attack=0.005,
                              decay=0.6 * beat_s, harmonics=(1.0, 0.3)) for i in TRIAD)
            place(chord, b0 + p, LEVELS["chord"])
    audio = out[:n]
    if noise:
        rms = np.sqrt(np.mean(audio ** 2))
        audio = audio + noise * rms * rng.standard_normal(n)
    audio = 0.9 * audio / max(np.max(np.abs(audio)), 1e-9)
    return audio.astype(np.float32), sr, beat_times

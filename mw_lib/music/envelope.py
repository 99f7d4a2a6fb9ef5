"""Onset-strength envelope at 100 frames per second, computed at any sample rate.

Frame k is centred at t_k = k / FPS. The window length is fixed in seconds, so the envelope is
(nearly) the same whatever the sample rate. The same per-frame code serves the offline analysis
(all frames at once) and the online tracker (a frame as soon as its window has been heard).
"""

from __future__ import annotations

import librosa
import numpy as np

# Feature frames per second (docs/conventions.md, music features).
FPS = 100
# Analysis window (seconds) of each frame.
WINDOW_S = 0.064
# Mel bands and their range (Hz); the top is capped at Nyquist.
N_MELS = 64
FMIN_HZ = 30.0
FMAX_HZ = 8000.0
# Spectral flux compares frame k with frame k - FLUX_LAG (20 ms).
FLUX_LAG = 2
# Floor of the mel power before taking decibels.
POWER_FLOOR = 1e-4


class EnvelopeExtractor:
    """Log-mel spectral flux (librosa mel filters) at FPS frames per second for one sample rate."""

    def __init__(self, sr: int):
        self.sr = int(sr)
        self.n_win = int(round(WINDOW_S * self.sr))
        self.n_fft = int(2 ** np.ceil(np.log2(self.n_win)))
        self.window = np.hanning(self.n_win).astype(np.float32)
        fmax = min(FMAX_HZ, self.sr / 2.0)
        self.mel = librosa.filters.mel(sr=self.sr, n_fft=self.n_fft, n_mels=N_MELS,
                                       fmin=FMIN_HZ, fmax=fmax).astype(np.float32)
        # The sample a frame's window starts at, relative to its centre.
        self.half = self.n_win // 2

    def centre_sample(self, k):
        """Index of the sample at the centre of frame k (k may be an array)."""
        return np.round(np.asarray(k) * self.sr / FPS).astype(np.int64)

    def mel_power(self, frames: np.ndarray) -> np.ndarray:
        """Mel power of windowed frames, shape (n_frames, n_win) -> (n_frames, N_MELS)."""
        spec = np.fft.rfft(frames * self.window, n=self.n_fft, axis=1)
        power = (spec.real ** 2 + spec.imag ** 2).astype(np.float32)
        return power @ self.mel.T

    def mel_db(self, frames: np.ndarray) -> np.ndarray:
        """Mel power in dB of windowed frames, shape (n_frames, n_win) -> (n_frames, N_MELS)."""
        return power_to_db(self.mel_power(frames), self.n_win)

    def n_frames(self, n_samples: int) -> int:
        """Number of frames whose centre lies inside n_samples of audio."""
        return int(np.floor((n_samples - 1) * FPS / self.sr)) + 1

    def mel_powers(self, audio: np.ndarray, chunk: int = 2000) -> np.ndarray:
        """Mel power of every frame of a whole signal (zero padded at both ends), (n, N_MELS)."""
        n = self.n_frames(audio.size)
        padded = np.concatenate([np.zeros(self.half, np.float32), audio.astype(np.float32),
                                 np.zeros(self.n_win, np.float32)])
        out = np.empty((n, N_MELS), np.float32)
        offsets = np.arange(self.n_win)
        for start in range(0, n, chunk):
            ks = np.arange(start, min(start + chunk, n))
            idx = self.centre_sample(ks)[:, None] + offsets[None, :]
            out[ks] = self.mel_power(padded[idx])
        return out

    def offline(self, audio: np.ndarray, chunk: int = 2000) -> np.ndarray:
        """Envelope of a whole signal (zero padded at both ends): one value per frame."""
        return flux(power_to_db(self.mel_powers(audio, chunk), self.n_win).astype(np.float32))


def power_to_db(mel_power: np.ndarray, n_win: int) -> np.ndarray:
    """The envelope's dB of mel power (floored at POWER_FLOOR per sample squared)."""
    return 10.0 * np.log10(mel_power + POWER_FLOOR * n_win ** 2)


def flux(mel_db: np.ndarray) -> np.ndarray:
    """Half-wave rectified log-mel difference over FLUX_LAG frames, averaged over bands."""
    env = np.zeros(mel_db.shape[0], np.float32)
    if mel_db.shape[0] > FLUX_LAG:
        diff = mel_db[FLUX_LAG:] - mel_db[:-FLUX_LAG]
        env[FLUX_LAG:] = np.maximum(diff, 0.0).mean(axis=1)
    return env


def onset_envelope(audio: np.ndarray, sr: int) -> np.ndarray:
    """Onset-strength envelope of mono audio at FPS frames per second (frame k at k / FPS s)."""
    return EnvelopeExtractor(sr).offline(np.asarray(audio, np.float32))


def tracking_envelope(env: np.ndarray, causal: bool = False) -> np.ndarray:
    """The envelope with its local mean (1 s) removed, rectified and scaled to unit std.

    Offline uses a centred mean; the online tracker a trailing (causal) one.
    """
    width = FPS
    kernel = np.ones(width) / width
    if causal:
        local = np.convolve(env, kernel)[: env.size]
    else:
        local = np.convolve(env, kernel, mode="same")
    out = np.maximum(env - local, 0.0)
    std = out.std()
    return out / std if std > 0 else out

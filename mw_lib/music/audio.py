"""Loading and checking audio: every bad input becomes an `AudioError` that names the problem."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import soundfile as sf

from mw_lib.errors import AudioError

# Shortest audio (seconds) from which a tempo can be estimated: a few periods at 60 BPM.
MIN_SECONDS = 3.0
# Peak amplitude below which audio counts as silent (about -80 dBFS).
SILENCE_PEAK = 1e-4


def load_audio(path) -> tuple[np.ndarray, int]:
    """Reads an audio file as mono float32 at its own sample rate; returns (audio, sr)."""
    path = Path(path)
    if not path.exists():
        raise AudioError(f"audio file not found: {path}")
    if path.is_dir():
        raise AudioError(f"audio path is a folder, not a file: {path}")
    if path.stat().st_size == 0:
        raise AudioError(f"audio file is empty (0 bytes): {path}")
    try:
        audio, sr = sf.read(str(path), dtype="float32", always_2d=True)
    except Exception as sf_err:  # soundfile cannot read it (mp3 on old libsndfile, corrupt...)
        try:
            import librosa

            audio, sr = librosa.load(str(path), sr=None, mono=False)
            audio = np.atleast_2d(audio).T
        except Exception as err:
            raise AudioError(f"cannot decode audio file {path}: {sf_err}; {err}") from err
    return as_mono(audio, sr), int(sr)


def as_mono(audio, sr) -> np.ndarray:
    """Converts an array (samples,), (samples, channels) or (channels, samples) to mono float32."""
    audio = np.asarray(audio)
    if audio.dtype.kind not in "fiu":
        raise AudioError(f"audio must be numeric, got dtype {audio.dtype}")
    if audio.dtype.kind in "iu":  # integer PCM
        audio = audio.astype(np.float64) / float(np.iinfo(audio.dtype).max)
    if audio.ndim == 2:
        # The channel axis is the short one (a few channels, many samples).
        channel_axis = 0 if audio.shape[0] < audio.shape[1] else 1
        audio = audio.mean(axis=channel_axis)
    elif audio.ndim != 1:
        raise AudioError(f"audio must be 1-D (mono) or 2-D (multi-channel), got shape {audio.shape}")
    return np.asarray(audio, dtype=np.float32)


def check_audio(audio, sr, min_seconds: float = MIN_SECONDS, what: str = "audio") -> np.ndarray:
    """Validates mono audio for a tempo estimate; returns it as float32 or raises `AudioError`."""
    if sr is None or not np.isfinite(sr) or sr <= 0:
        raise AudioError(f"sample rate must be a positive number, got {sr}")
    audio = as_mono(audio, sr)
    if audio.size == 0:
        raise AudioError(f"{what} is empty (0 samples)")
    bad = ~np.isfinite(audio)
    if bad.any():
        raise AudioError(f"{what} has {int(bad.sum())} non-finite samples (NaN or inf), "
                         f"first at {np.flatnonzero(bad)[0] / sr:.3f} s")
    seconds = audio.size / sr
    if seconds < min_seconds:
        raise AudioError(f"{what} is too short for a tempo estimate: {seconds:.2f} s "
                         f"(needs at least {min_seconds:.1f} s)")
    if np.max(np.abs(audio)) < SILENCE_PEAK:
        raise AudioError(f"{what} is silent (peak {np.max(np.abs(audio)):.1e}): no beats found, "
                         "no tempo to report")
    return audio


def get_audio(audio_or_path, sr=None, min_seconds: float = MIN_SECONDS) -> tuple[np.ndarray, int]:
    """Accepts a path or an array (with its `sr`); returns checked mono (audio, sr)."""
    if isinstance(audio_or_path, (str, Path)):
        audio, file_sr = load_audio(audio_or_path)
        what = f"audio file {audio_or_path}"
        sr = file_sr
    else:
        if sr is None:
            raise AudioError("an audio array needs its sample rate: pass sr=...")
        audio, what = audio_or_path, "audio"
    return check_audio(audio, sr, min_seconds=min_seconds, what=what), int(sr)

"""Stand-in music named by AIST ids (synthesized, exact beats) and a loader for user-supplied
AIST++ audio. docs/protocols.md, music data."""

from __future__ import annotations

import json
import os
import re
import zlib
from pathlib import Path

import numpy as np
import soundfile as sf

from mw_lib import DATA_DIR
from mw_lib.errors import AudioError
from mw_lib.music.audio import load_audio
from mw_lib.music.synth import synthesize_track
from mw_lib.paper import TABLE1_BPM

# Where generated stand-ins are cached (gitignored).
STANDIN_DIR = DATA_DIR / "generated" / "standins"
# Environment variable naming a folder of AIST++ music (mBR0.wav ...).
AIST_ENV = "MW_AIST_DIR"
# AIST genres (id prefix) and the synthesizer style that stands in for each.
GENRE_STYLE = {"mBR": "breakbeat", "mPO": "pop", "mLO": "hiphop", "mMH": "hiphop", "mLH": "hiphop",
               "mHO": "house", "mWA": "pop", "mKR": "breakbeat", "mJS": "jazz", "mJB": "jazz"}
# The paper's three tracks at the tempos it reports (tracker estimates on a 100 fps grid).
PAPER_TEMPOS = TABLE1_BPM
# Length (s) of a stand-in.
STANDIN_SECONDS = 30.0
_ID = re.compile(r"^m([A-Z]{2})(\d)$")


def official_tempo(aist_id: str) -> float:
    """Official AIST tempo: 80 + 10 * digit BPM, House (mHO) 110 + 5 * digit."""
    m = _ID.match(aist_id)
    if not m or f"m{m.group(1)}" not in GENRE_STYLE:
        raise AudioError(f"not an AIST music id: {aist_id!r} (expected e.g. mLO1, genres "
                         f"{sorted(GENRE_STYLE)})")
    digit = int(m.group(2))
    return 110.0 + 5 * digit if m.group(1) == "HO" else 80.0 + 10 * digit


def aist_ids() -> list[str]:
    """The 60 AIST music ids (10 genres x digits 0-5)."""
    return [f"{g}{d}" for g in GENRE_STYLE for d in range(6)]


def standin_tempo(aist_id: str) -> float:
    """Stand-in tempo: the paper's estimate for its three tracks, else the official tempo."""
    return PAPER_TEMPOS.get(aist_id, official_tempo(aist_id))


def standin_track(aist_id: str, seconds: float = STANDIN_SECONDS, cache: bool = True):
    """A synthesized stand-in for an AIST track: (audio, sr, beat_times), cached on disk."""
    tempo = standin_tempo(aist_id)
    genre = aist_id[:3]
    path = STANDIN_DIR / f"{aist_id}_{seconds:g}s.wav"
    beats_path = path.with_suffix(".json")
    if cache and path.exists() and beats_path.exists():
        audio, sr = load_audio(path)
        return audio, sr, np.asarray(json.loads(beats_path.read_text())["beat_times"])
    seed = zlib.crc32(aist_id.encode())
    swing = 1 / 6 if genre in ("mJS", "mJB") else 0.0
    audio, sr, beats = synthesize_track(tempo, seconds, seed=seed, style=GENRE_STYLE[genre],
                                        swing=swing, drift=0.003, syncopation=0.2, noise=0.02)
    if cache:
        STANDIN_DIR.mkdir(parents=True, exist_ok=True)
        sf.write(path, audio, sr, subtype="PCM_16")
        beats_path.write_text(json.dumps({"aist_id": aist_id, "tempo_bpm": tempo,
                                          "beat_times": np.round(beats, 6).tolist()}))
    return audio, sr, beats


def aist_folder(folder=None) -> Path | None:
    """The user's AIST++ music folder (argument, else $MW_AIST_DIR), or None when not supplied."""
    folder = folder or os.environ.get(AIST_ENV)
    if not folder:
        return None
    folder = Path(folder)
    if not folder.is_dir():
        raise AudioError(f"AIST++ music folder not found: {folder} (set {AIST_ENV} to a folder of mXXn.wav)")
    return folder


def aist_files(folder=None) -> dict[str, Path]:
    """AIST id -> audio file in the user's folder (wav or mp3); empty when no folder is given."""
    folder = aist_folder(folder)
    if folder is None:
        return {}
    found = {}
    for path in sorted(folder.iterdir()):
        if path.suffix.lower() in (".wav", ".mp3") and _ID.match(path.stem):
            found.setdefault(path.stem, path)
    return found


def music_track(aist_id: str, folder=None):
    """The real AIST++ track when the user supplied it, else the stand-in.

    Returns (audio, sr, beat_times or None, source) - real audio has no ground-truth beats.
    """
    files = aist_files(folder)
    if aist_id in files:
        audio, sr = load_audio(files[aist_id])
        return audio, sr, None, "aist"
    audio, sr, beats = standin_track(aist_id)
    return audio, sr, beats, "standin"

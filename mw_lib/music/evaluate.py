"""Beat-tracking evaluation: ours (neural) offline and online, the classic envelope trackers,
librosa's default `beat_track` and, where installed, madmom, against ground truth, with
mir_eval's F-measure, CMLt and AMLt (docs: metric definitions)."""

from __future__ import annotations

import time

import mir_eval
import numpy as np

from mw_lib.errors import MwError

# Tracker names as they appear in the table.
OURS_OFFLINE = "ours offline"      # neural: centred TCN + Viterbi (mw_lib.music.neural)
OURS_ONLINE = "ours online"        # neural: causal TCN + forward filter, fed 20-ms blocks
CLASSIC_OFFLINE = "classic offline"  # the earlier envelope + comb + DP tracker (tracker.py)
CLASSIC_ONLINE = "classic online"    # the earlier causal envelope tracker (online.py)
LIBROSA = "librosa default"
MADMOM_OFFLINE = "madmom offline"  # RNNBeatProcessor + DBNBeatTrackingProcessor (optional)
MADMOM_ONLINE = "madmom online"    # the same with online=True (optional)
# Ablations of the classic offline tracker: each switches one improvement off.
ABLATIONS = {"classic, no grid fit": {"grid": False},
             "classic, no level choice": {"octave": False},
             "classic, no prior": {"prior": False}}


def madmom_available() -> str | None:
    """Why madmom cannot be compared here, or None. madmom (BSD code; its models CC BY-NC-SA
    4.0) is an optional comparison, never a dependency: set MW_MADMOM_PYTHON to a Python that
    has it (it needs numpy < 2), e.g. a separate virtual environment."""
    import os
    import shutil

    py = os.environ.get("MW_MADMOM_PYTHON")
    if not py:
        return "MW_MADMOM_PYTHON is not set (a Python with madmom installed)"
    if shutil.which(py) is None and not os.path.exists(py):
        return f"MW_MADMOM_PYTHON={py} does not exist"
    return None


_MADMOM_SCRIPT = """
import sys, json, numpy as np
from madmom.features.beats import RNNBeatProcessor, DBNBeatTrackingProcessor
path, online = sys.argv[1], sys.argv[2] == '1'
act = RNNBeatProcessor(online=online)(path)
beats = DBNBeatTrackingProcessor(fps=100, online=online)(act)
print(json.dumps([float(b) for b in beats]))
"""


def run_madmom(audio, sr, online: bool) -> np.ndarray:
    """Beat times of madmom's RNN + DBN tracker, run in the Python named by MW_MADMOM_PYTHON."""
    import json
    import os
    import subprocess
    import tempfile

    import soundfile as sf

    reason = madmom_available()
    if reason:
        raise MwError(f"madmom is not available: {reason}")
    with tempfile.TemporaryDirectory() as tmp:
        wav = os.path.join(tmp, "x.wav")
        sf.write(wav, np.asarray(audio, np.float32), int(sr), subtype="PCM_16")
        proc = subprocess.run([os.environ["MW_MADMOM_PYTHON"], "-c", _MADMOM_SCRIPT, wav,
                               "1" if online else "0"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise MwError(f"madmom failed: {proc.stderr.strip()[-300:]}")
    return np.asarray(json.loads(proc.stdout.strip().splitlines()[-1]), float)


def run_tracker(name: str, audio: np.ndarray, sr: int) -> tuple[float, np.ndarray]:
    """(tempo_bpm, beat_times) of one tracker on one signal."""
    from mw_lib.music import analyze

    if name == OURS_OFFLINE:
        from mw_lib.music.neural import track_offline

        r = track_offline(audio, sr)
        return r.tempo_bpm, r.beat_times
    if name == OURS_ONLINE:
        from mw_lib.music.neural import track_online_neural

        tr = track_online_neural(audio, sr)
        return (tr.tempo_bpm or np.nan), np.asarray(tr.announced_beats)
    if name == CLASSIC_OFFLINE:
        f = analyze(audio, sr, tracker="classic")
        return f.tempo_bpm, f.beat_times
    if name == CLASSIC_ONLINE:
        from mw_lib.music.online import track_online

        tr = track_online(audio, sr)
        return (tr.tempo_bpm or np.nan), np.asarray(tr.announced_beats)
    if name == LIBROSA:
        import librosa

        y = librosa.resample(audio, orig_sr=sr, target_sr=22050) if sr != 22050 else audio
        tempo, beats = librosa.beat.beat_track(y=y, sr=22050, units="time")
        return float(np.atleast_1d(tempo)[0]), np.asarray(beats)
    if name in (MADMOM_OFFLINE, MADMOM_ONLINE):
        beats = run_madmom(audio, sr, online=name == MADMOM_ONLINE)
        tempo = 60.0 / float(np.median(np.diff(beats))) if beats.size > 1 else np.nan
        return tempo, beats
    if name in ABLATIONS:
        f = analyze(audio, sr, tracker="classic", **ABLATIONS[name])
        return f.tempo_bpm, f.beat_times
    raise ValueError(f"unknown tracker {name!r}")


def score_beats(reference, estimated) -> dict:
    """mir_eval metrics after its standard 5-s trim (the online tracker's warm-up)."""
    ref = mir_eval.beat.trim_beats(np.asarray(reference, float))
    est = mir_eval.beat.trim_beats(np.asarray(estimated, float))
    f = mir_eval.beat.f_measure(ref, est)
    _, cmlt, _, amlt = mir_eval.beat.continuity(ref, est) if est.size > 1 else (0, 0.0, 0, 0.0)
    return {"f_measure": f, "cmlt": cmlt, "amlt": amlt}


def evaluate(tracks, trackers=(OURS_OFFLINE, OURS_ONLINE, LIBROSA)):
    """One row per (track, tracker): metrics, tempo error (%) and seconds per minute of audio.

    tracks: iterable of (track_id, audio, sr, beat_times, set_name).
    """
    import pandas as pd

    rows = []
    for track_id, audio, sr, truth, set_name in tracks:
        true_tempo = 60.0 / float(np.median(np.diff(truth)))
        for name in trackers:
            tic = time.perf_counter()
            try:
                tempo, beats = run_tracker(name, audio, sr)
            except MwError:  # a tracker that finds nothing scores zero
                tempo, beats = np.nan, np.zeros(0)
            elapsed = time.perf_counter() - tic
            ratio = tempo / true_tempo
            rows.append({"set": set_name, "track": track_id, "tracker": name,
                         "true_tempo_bpm": true_tempo, "tempo_bpm": tempo,
                         "tempo_error_pct": 100 * abs(ratio - 1),
                         "octave_error": bool(np.isfinite(ratio) and any(
                             abs(ratio / k - 1) < 0.04 for k in (0.5, 2.0, 1 / 3, 3.0, 2 / 3, 1.5))),
                         "s_per_min": elapsed / (audio.size / sr / 60.0),
                         **score_beats(truth, beats)})
    return pd.DataFrame(rows)


def summary_table(rows):
    """Mean of each metric per set and tracker; tempo error as a median and the share within 4 %."""
    g = rows.groupby(["set", "tracker"], sort=False)
    table = g.agg(tracks=("track", "count"), f_measure=("f_measure", "mean"), cmlt=("cmlt", "mean"),
                  amlt=("amlt", "mean"),
                  tempo_error_median_pct=("tempo_error_pct", "median"),
                  tempo_within_4pct=("tempo_error_pct", lambda e: float(np.mean(e < 4))),
                  octave_errors=("octave_error", "sum"),
                  s_per_min_audio=("s_per_min", "mean")).reset_index()
    return table


def to_markdown(table, digits: int = 3) -> str:
    """A GitHub Markdown table (no extra dependency)."""
    cols = list(table.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for _, row in table.iterrows():
        cells = [f"{v:.{digits}f}" if isinstance(v, float) else str(v) for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_table(table, stem) -> tuple:
    """Writes <stem>.csv and <stem>.md; returns both paths."""
    from pathlib import Path

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    csv, md = stem.with_suffix(".csv"), stem.with_suffix(".md")
    table.to_csv(csv, index=False, float_format="%.4f")
    md.write_text(to_markdown(table))
    return csv, md

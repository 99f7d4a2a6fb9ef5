"""Beat-tracking evaluation: ours offline, ours online and librosa's default `beat_track`
against ground truth, with mir_eval's F-measure, CMLt and AMLt (DESIGN.md section 5)."""

from __future__ import annotations

import time

import mir_eval
import numpy as np

from mw_lib.errors import MwError

# Tracker names as they appear in the table.
OURS_OFFLINE = "ours offline"
OURS_ONLINE = "ours online"
LIBROSA = "librosa default"
# Ablations of the offline tracker: each switches one improvement off.
ABLATIONS = {"ours, no grid fit": {"grid": False},
             "ours, no level choice": {"octave": False},
             "ours, no prior": {"prior": False}}


def run_tracker(name: str, audio: np.ndarray, sr: int) -> tuple[float, np.ndarray]:
    """(tempo_bpm, beat_times) of one tracker on one signal."""
    from mw_lib.music import analyze
    from mw_lib.music.online import track_online

    if name == OURS_OFFLINE:
        f = analyze(audio, sr)
        return f.tempo_bpm, f.beat_times
    if name == OURS_ONLINE:
        tr = track_online(audio, sr)
        return (tr.tempo_bpm or np.nan), np.asarray(tr.announced_beats)
    if name == LIBROSA:
        import librosa

        y = librosa.resample(audio, orig_sr=sr, target_sr=22050) if sr != 22050 else audio
        tempo, beats = librosa.beat.beat_track(y=y, sr=22050, units="time")
        return float(np.atleast_1d(tempo)[0]), np.asarray(beats)
    if name in ABLATIONS:
        f = analyze(audio, sr, **ABLATIONS[name])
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

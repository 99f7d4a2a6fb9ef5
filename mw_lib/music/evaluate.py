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
OURS_ONLINE = "ours online"        # neural: the shipped online tracker (neural.online_tracker), 20-ms blocks
OURS_CAUSAL = "ours online, causal TCN"  # neural: causal TCN + forward filter
OURS_LOOKBACK = "ours online, look-back"  # neural: the look-back decoder (neural.lookback_tracker)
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
    if name == OURS_CAUSAL:
        from mw_lib.music.neural import track_online_neural

        tr = track_online_neural(audio, sr, causal=True)
        return (tr.tempo_bpm or np.nan), np.asarray(tr.announced_beats)
    if name == OURS_LOOKBACK:
        from mw_lib.music.neural import track_online_neural

        tr = track_online_neural(audio, sr, lookback=True)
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


def ideal_footfall_dt_max(beats, truth, fmin_hz: float, window_s=(5.0, 18.0)) -> float:
    """dt_max (s) a robot would reach if its RF foot landed exactly on the tracked beats folded
    by `tempo_to_step_freq(tempo, fmin=fmin_hz)`: the largest distance from a true beat in
    `window_s` to its nearest step. It isolates what the tempo fold adds to the dance
    (the controller itself follows its beats within about 0.01 s, notebook 07), and is cheap
    enough to score on every validation example. inf when fewer than 3 beats were tracked;
    NaN when no true beat falls in the window."""
    from mw_lib.music.bank import fold_beats
    from mw_lib.music.neural import tempo_of_beats
    from mw_lib.music.tempo import tempo_to_step_freq

    beats = np.asarray(beats, float)
    truth = np.asarray(truth, float)
    truth = truth[(truth >= window_s[0]) & (truth <= window_s[1])]
    if truth.size == 0:
        return float("nan")
    if beats.size < 3:
        return float("inf")
    _, fold = tempo_to_step_freq(tempo_of_beats(beats), fmin=fmin_hz)
    steps = fold_beats(beats, fold)
    return float(np.max(np.min(np.abs(truth[:, None] - steps[None, :]), axis=1)))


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


# -- recovery of the online trackers ---------------------------------------------------------
# A beat counts as hit when an announced beat lies within this distance (mir_eval's window).
RELOCK_TOLERANCE_S = 0.07
# Locked again: this many consecutive true beats hit.
RELOCK_BEATS = 4


def beats_hit(true_beats, announced, tolerance_s: float = RELOCK_TOLERANCE_S) -> np.ndarray:
    """For each true beat: whether an announced beat lies within tolerance_s of it."""
    truth = np.asarray(true_beats, float)
    est = np.asarray(announced, float)
    if est.size == 0:
        return np.zeros(truth.size, bool)
    return np.abs(truth[:, None] - est[None, :]).min(axis=1) <= tolerance_s


def relock_time(true_beats, announced, change_s: float, tolerance_s: float = RELOCK_TOLERANCE_S,
                n_consecutive: int = RELOCK_BEATS) -> float:
    """Seconds from `change_s` to the first true beat that starts a run of n_consecutive true
    beats each hit by an announced beat within tolerance_s (inf if it never locks)."""
    truth = np.asarray(true_beats, float)
    after = truth[truth >= change_s]
    if np.asarray(announced).size == 0 or after.size < n_consecutive:
        return float("inf")
    hit = beats_hit(after, announced, tolerance_s)
    for i in range(after.size - n_consecutive + 1):
        if hit[i:i + n_consecutive].all():
            return float(after[i] - change_s)
    return float("inf")


def held_share(true_beats, announced, change_s: float, after_s: float = 5.0,
               tolerance_s: float = RELOCK_TOLERANCE_S) -> float:
    """Share of the true beats from change_s + after_s on that an announced beat hits within
    tolerance_s (whether a tracker keeps the lock it regained; NaN without such beats)."""
    truth = np.asarray(true_beats, float)
    later = truth[truth >= change_s + after_s]
    return float(beats_hit(later, announced, tolerance_s).mean()) if later.size else float("nan")


def perturbed_tracks(bpm: float = 120.0, seconds: float = 30.0, change_s: float = 15.0,
                     step_bpm: float = 140.0, style: str = "house", seed: int = 11) -> dict:
    """Synthesized tracks with one perturbation at change_s: {'phase jump': half a beat cut out
    of the music, 'tempo step': bpm -> step_bpm}; each (audio, sr, true_beats, change_s)."""
    from mw_lib.music.synth import synthesize_track

    audio, sr, beats = synthesize_track(bpm, seconds + 1.0, seed=seed, style=style)
    period = 60.0 / bpm
    cut = int(round(change_s * sr))
    skip = int(round(0.5 * period * sr))
    jumped = np.concatenate([audio[:cut], audio[cut + skip:]])[: int(seconds * sr)]
    shift = skip / sr
    jb = np.concatenate([beats[beats < change_s], beats[beats >= change_s + shift] - shift])
    step, sr2, sb = synthesize_track(bpm, seconds, seed=seed, style=style,
                                     tempo_changes=[(change_s, step_bpm)])
    return {"phase jump": (jumped, sr, jb[jb < seconds], change_s),
            "tempo step": (step, sr2, sb, change_s)}


def recovery_table(trackers=(OURS_ONLINE, OURS_LOOKBACK, CLASSIC_ONLINE), **kwargs):
    """Re-lock time (s) of each online tracker after each perturbation of `perturbed_tracks`."""
    import pandas as pd

    rows = []
    for kind, (audio, sr, truth, change) in perturbed_tracks(**kwargs).items():
        for name in trackers:
            _, announced = run_tracker(name, audio, sr)
            before = truth[(truth > 6.0) & (truth < change)]
            locked_before = bool(beats_hit(before, announced).all()) if announced.size else False
            rows.append({"perturbation": kind, "tracker": name, "change_s": change,
                         "locked_before": locked_before,
                         "relock_s": relock_time(truth, announced, change)})
    return pd.DataFrame(rows)


def block_costs(audio, sr, block_s: float = 0.02, tracker: str = "ours") -> dict:
    """Per-block processing cost of an online tracker ('ours': the shipped one, 'ours-causal',
    'ours-lookback', 'classic') fed audio in blocks: `block_cost_stats` of its blocks. Fed faster
    than real time, the heard level's tracker waits for each offline decode at its frame (in real
    time the decode has `latency_s` of audio to run beside it): those waits are taken out of the
    blocks' costs and reported apart ('waits', 'wait_max_ms'; 0 for the other trackers)."""
    from mw_lib.music.neural import track_online_neural
    from mw_lib.music.online import track_online

    if tracker not in ("ours", "ours-causal", "ours-lookback", "classic"):
        raise ValueError(f"unknown online tracker {tracker!r}: 'ours', 'ours-causal', 'ours-lookback' "
                         "or 'classic'")
    if tracker == "classic":
        tr = track_online(audio, sr, block_s=block_s)
    else:
        tr = track_online_neural(audio, sr, block_s=block_s, causal=tracker == "ours-causal",
                                 lookback=tracker == "ours-lookback")
    costs = np.asarray(tr.block_costs_s, float)
    waits = getattr(tr, "decode_waits", None)  # the heard level's tracker only
    if waits is not None:
        costs = costs - np.asarray(tr.block_waits_s, float)
    else:
        waits = {"blocks": 0, "max_ms": 0.0}
    return {"tracker": tracker, **block_cost_stats(costs, block_s),
            "waits": waits["blocks"], "wait_max_ms": waits["max_ms"]}


def block_cost_stats(block_costs_s, block_s: float) -> dict:
    """Median, p99 and max cost (ms) of processing one block, against the block's own duration
    (the real-time budget)."""
    c = 1e3 * np.asarray(block_costs_s, float)
    return {"block_ms": 1e3 * block_s, "median_ms": float(np.median(c)),
            "p99_ms": float(np.percentile(c, 99)), "max_ms": float(c.max()),
            "median_budget_fraction": float(np.median(c) / (1e3 * block_s))}

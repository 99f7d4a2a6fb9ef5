"""The metrical level chosen section by section in long files.

Why: the offline decoder (`neural.offline_decode`) weighs the levels r x tempo of one free
Viterbi decode, each decoded again with its tempo held within `meter.BAND` of r times the free
decode's tempo over the whole file, and one level is picked for the file. The chooser was fit on
20-30-s examples. A file of several minutes (a game track, a medley) changes tempo and meter
between its sections, and then no held level fits every section: one pick either keeps the free
decode's error in some section (a jig at 3:2) or forces a tempo that holds in one section only.

How: a file longer than `MIN_FILE_FACTOR` x `section_s` is cut into windows of `section_s`
seconds, `section_s` / 2 apart (the last one ending at the file's end); each window is decoded
on its own slice of the activation (the network still hears the whole file) exactly as a short
file is, its level chosen by the chooser (or the dance's level), and each window keeps the beats
of the middle of its stretch: from the middle of its overlap with the previous window to the
middle of its overlap with the next, so every kept beat is at least a quarter window from its
decode's edges, where a Viterbi path is least sure. A beat closer to its predecessor than
`MIN_GAP_FRACTION` of the shorter of the two sides' median inter-beat intervals is dropped at a
seam. Files up to `MIN_FILE_FACTOR` x `section_s` decode as before (bit for bit), so the 20-30-s
validation and test excerpts do not change.

Chosen on validation data (docs/beat_tracking.md, v14; `tools/sections.py`) and shipped as
`sections.json` beside the offline model; without one, a file is decoded whole.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mw_lib.errors import CheckpointError

FILE = "sections.json"
# v14b, cuts at tempo changes: a beat where the median inter-beat interval of the CHANGE_BEATS
# intervals after it differs from that of the CHANGE_BEATS before it by more than CHANGE_RATIO
# (twice `meter.BAND`: more than one held level spans) starts a new segment; segments are at least
# MIN_SEGMENT_S long (the strongest changes first). Fixed before the study, not tuned.
CHANGE_RATIO = 1.08
CHANGE_BEATS = 8
MIN_SEGMENT_S = 10.0
# ... and only in files longer than this (s): the level chooser was fit on 20-30-s examples, so a
# file of that length is one example; a free decode that changes level inside one is left whole.
MIN_CUT_FILE_S = 45.0
# Files up to this many section lengths are decoded whole (a window would cover most of them).
MIN_FILE_FACTOR = 1.5
# At a seam, a beat closer than this fraction of the local inter-beat interval to the one before
# it is the same beat seen from two windows (or a level change's leftover) and is dropped.
MIN_GAP_FRACTION = 0.5
# The section lengths the study weighs (s; None: the whole file, the incumbent).
SECTION_GRID = (20.0, 30.0, 45.0, None)


def windows(n_frames: int, section_frames: int) -> list[tuple[int, int, int, int]]:
    """The windows of a sectioned decode: [(start, end, keep_from, keep_to)] in frames, windows of
    section_frames hopping section_frames // 2, the last ending at n_frames; each keeps
    [keep_from, keep_to) (the first from 0, the last to n_frames). One window (0, n, 0, n) when
    the file is not longer than MIN_FILE_FACTOR windows."""
    if section_frames <= 0:
        raise ValueError(f"section_frames must be positive, got {section_frames}")
    if n_frames <= MIN_FILE_FACTOR * section_frames:
        return [(0, n_frames, 0, n_frames)]
    hop = section_frames // 2
    starts = list(range(0, n_frames - section_frames + 1, hop))
    if starts[-1] != n_frames - section_frames:
        starts.append(n_frames - section_frames)
    ends = [s + section_frames for s in starts]
    out = []
    for i, (s, e) in enumerate(zip(starts, ends)):
        lo = 0 if i == 0 else (s + ends[i - 1]) // 2
        hi = n_frames if i == len(starts) - 1 else (starts[i + 1] + e) // 2
        out.append((s, e, lo, hi))
    return out


def change_segments(beats_s, n_frames: int, ratio: float = CHANGE_RATIO, k: int = CHANGE_BEATS,
                    min_s: float = MIN_SEGMENT_S) -> list[tuple[int, int]]:
    """The segments (start, end frames, covering [0, n_frames)) between the tempo changes of a
    decode's beats (s): a cut before beat i when the median of the k inter-beat intervals from it
    and that of the k before it differ by more than `ratio`; the strongest changes are taken first,
    each at least min_s from the file's ends and from every cut taken (at the midpoint between beat
    i - 1 and beat i). One segment when there is no such change or the file is not longer than
    MIN_CUT_FILE_S."""
    from mw_lib.music.envelope import FPS

    b = np.asarray(beats_s, float)
    if b.size < 2 * k + 1 or n_frames <= MIN_CUT_FILE_S * FPS:
        return [(0, n_frames)]
    ibi = np.diff(b)
    log_ibi = np.log(ibi)
    score = np.zeros(b.size)
    # The medians' change is flat over the beats near a step (a skipped beat does not move it);
    # the means' change peaks at the step itself and breaks those ties.
    peak = np.zeros(b.size)
    for i in range(k, b.size - k):
        score[i] = abs(np.log(np.median(ibi[i:i + k]) / np.median(ibi[i - k:i])))
        peak[i] = abs(log_ibi[i:i + k].mean() - log_ibi[i - k:i].mean())
    order = sorted((i for i in range(k, b.size - k) if score[i] > np.log(ratio)),
                   key=lambda i: (-round(float(score[i]), 9), -peak[i]))
    end_s = n_frames / FPS
    taken: list[int] = []
    for i in order:
        t = b[i]
        if t < min_s or t > end_s - min_s or any(abs(t - b[j]) < min_s for j in taken):
            continue
        taken.append(i)
    cuts = sorted(int(round(0.5 * (b[i - 1] + b[i]) * FPS)) for i in taken)
    edges = [0, *cuts, n_frames]
    return [(lo, hi) for lo, hi in zip(edges, edges[1:])]


def stitch(pieces: list[np.ndarray]) -> np.ndarray:
    """The windows' kept beats (s, each piece sorted and inside its own stretch, the pieces in
    time order) as one sequence; at each seam, the leading beats of a piece closer than
    MIN_GAP_FRACTION of the shorter median inter-beat interval of the two pieces to the last beat
    kept before them are dropped (within a piece nothing is dropped)."""
    out: list[float] = []
    prev_ibi = None
    for piece in pieces:
        piece = np.asarray(piece, float)
        if piece.size == 0:
            continue
        ibi = float(np.median(np.diff(piece))) if piece.size >= 2 else None
        known = [x for x in (ibi, prev_ibi) if x is not None]
        start = 0
        if out and known:
            gap = MIN_GAP_FRACTION * min(known)
            while start < piece.size and piece[start] - out[-1] < gap:
                start += 1
        out += [float(t) for t in piece[start:]]
        prev_ibi = ibi if ibi is not None else prev_ibi
    return np.asarray(out)


def save(folder: Path, section_s: float | None, record: dict, at_changes: bool = False) -> Path:
    """Writes FILE (the section length in s, null: decode files whole; whether files are cut at
    their tempo changes instead (v14b); and how it was chosen)."""
    path = Path(folder) / FILE
    path.write_text(json.dumps({"section_s": section_s, "at_changes": bool(at_changes), **record},
                               indent=1) + "\n")
    return path


def load_at_changes(folder) -> bool:
    """Whether the model in folder cuts files at their tempo changes (`change_segments`); False
    when it has no FILE or the record lacks the key (v14's records)."""
    path = Path(folder) / FILE
    if not path.exists():
        return False
    try:
        v = json.loads(path.read_text()).get("at_changes", False)
    except json.JSONDecodeError as err:
        raise CheckpointError(f"{path} is not a sections record ({err})") from err
    if not isinstance(v, bool):
        raise CheckpointError(f"{path}: at_changes must be true or false, got {v!r}")
    return v


def load_section_s(folder) -> float | None:
    """The shipped section length (s) of the model in folder; None (decode files whole) when it has
    no FILE or the record says null."""
    path = Path(folder) / FILE
    if not path.exists():
        return None
    try:
        s = json.loads(path.read_text())["section_s"]
    except (json.JSONDecodeError, KeyError) as err:
        raise CheckpointError(f"{path} is not a sections record ({err})") from err
    if s is None:
        return None
    if isinstance(s, bool) or not isinstance(s, (int, float)) or not s >= 5.0:
        raise CheckpointError(f"{path}: section_s must be null or a number of seconds >= 5, got {s!r}")
    return float(s)

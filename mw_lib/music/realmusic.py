"""Real music with exact ground truth: public-domain dance tunes from the music21 corpus (Ryan's
Mammoth Collection, 1883: reels, jigs, hornpipes, clogs, strathspeys) rendered with a General MIDI
soundfont by FluidSynth; beats come from the score. Built on first use and cached under data/.

The same generator renders a **test-like validation set** (`dance_validation`): the jigs, reels
and hornpipes of another collection, O'Neill's Music of Ireland (1850), with the tune types' tempo
ranges, swing and instruments of the test set, through the beat tracker's validation soundfonts.
The validation split of `beatdata` is mostly accompanied music and O'Neill's slow airs; on it the
tracker scored F 0.89 offline while the test set gave 0.57. Choices that the test set's texture
decides (the metrical level of unaccompanied dance tunes) are made on this set instead.
Ryan's Mammoth is never read for it."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import soundfile as sf

from mw_lib import DATA_DIR
from mw_lib.errors import AudioError
from mw_lib.music.audio import load_audio

# The committed manifest (what to render and its ground truth) and the audio cache.
MANIFEST_PATH = DATA_DIR / "real_music_manifest.json"
CACHE_DIR = DATA_DIR / "generated" / "real_music"
# General MIDI soundfonts installed by the Debian package fluid-soundfont-gm.
SOUNDFONTS = ["/usr/share/sounds/sf2/FluidR3_GM.sf2", "/usr/share/sounds/sf2/default-GM.sf2"]
# The test-like validation set: O'Neill's 1850 files whose tunes carry an `R:` (rhythm) field,
# grouped by the test set's tune types (slip jigs, 9/8, are left out: the test has none).
VALIDATION_COLLECTION = "oneills1850"
VALIDATION_FILES = {
    "Jig": ["0759-0810.abc", "0900-0950.abc", "1031-1115.abc"],
    "Reel": ["1176-1275.abc", "1276-1375.abc", "1476-1555.abc"],
    "Hornpipe": ["1556-1624.abc", "1701-1780.abc"],
}
VALIDATION_MANIFEST_PATH = DATA_DIR / "beat_training" / "dance_validation.json"
VALIDATION_CACHE_DIR = DATA_DIR / "generated" / "dance_validation"
VALIDATION_N = 48
VALIDATION_SEED = 2025
# The meter-mix validation set: the test set's tune types in the meters the first test-like set
# lacks (O'Neill's 1850 has no clogs or strathspeys and its reels are in 2/2, while the test's
# reels are mostly 2/4 and it has 2/2 clogs and 4/4 strathspeys; found from the manifests'
# metadata, not from any tracker's result). A type here is how the tune is *rendered* (the test
# generator's tempo range and swing for that type); the tunes are O'Neill's of that meter that the
# first set does not use, with a rhythm field that is empty or one of those listed. The test's
# 2/2 clogs and hornpipes are mostly written in dotted rhythm (7 of its 8; `score_texture`), O'Neill's
# rarely (5 of its 61), so the last group plays 2/2 tunes dotted, as such tunes are played
# (`render_tune`'s `dotted`).
MIX_TYPES = (  # (rendered as, meters, rhythm fields allowed ('' = none), tunes, dotted)
    ("Reel", ("2/4",), ("", "reel"), 12, False),
    ("Hornpipe", ("2/4",), ("hornpipe",), 12, False),
    ("Strathspey", ("C", "4/4"), ("",), 12, False),
    ("Clog", ("C|", "2/2"), ("", "hornpipe"), 12, False),
    ("Clog", ("C|", "2/2"), ("", "hornpipe"), 12, True),
)
MIX_MANIFEST_PATH = DATA_DIR / "beat_training" / "dance_validation_mix.json"
MIX_CACHE_DIR = DATA_DIR / "generated" / "dance_validation_mix"
MIX_SEED = 2026
# The second-source validation set: tunes of another collection than the other sets' (O'Neill's)
# and the test's (Ryan's), so that a choice is not made on one editor's way of writing tunes
# alone (the test-like set's direction failed to carry to the test offline with v6 and v8). The
# music21 corpus's miscFolk: The Northumbrian Minstrelsy (1882; ballads and pipe tunes) and
# the American fife tunes (their first parts, X < 100; X >= 100 repeats each title). Tunes in
# the meters the training's dance segment types (`beatdata.DANCE_TYPES_BY_METER`, slip jigs left
# out as the test has none) are rendered as a type drawn among those the meter allows, as the
# training's dance tunes are; `SECOND_SOURCE_GROUPS` draws the same number per meter group.
SECOND_SOURCE_FILES = ("miscFolk/northumbrianminstrelsyopus.abc", "miscFolk/americanfifeopus.abc")
SECOND_SOURCE_GROUPS = (("6/8",), ("2/4",), ("C", "4/4", "C|", "2/2"))  # meters of each group
SECOND_SOURCE_PER_GROUP = 24
SECOND_SOURCE_MANIFEST_PATH = DATA_DIR / "beat_training" / "dance_validation_second_source.json"
SECOND_SOURCE_CACHE_DIR = DATA_DIR / "generated" / "dance_validation_second_source"
SECOND_SOURCE_SEED = 2027
SR = 22050
EXCERPT_S = 30.0
# What `render_tune` makes of a spec: 1, beats on one grid from the first full bar and swing and
# dotting counted from it; 2, both follow the bars as played (`bar_beat_grid`). The audio cache's
# file names carry it, so that audio rendered by an earlier version is never read as this one's.
RENDER_VERSION = 2
N_EXCERPTS = 24
SEED = 2024
# Tune types, their tempo ranges (beats per minute of the meter's beat) and swing.
TUNE_TYPES = {"Reel": (95, 200, 0.0), "Jig": (60, 130, 0.0), "Hornpipe": (70, 160, 1 / 6),
              "Clog": (80, 170, 1 / 6), "Strathspey": (60, 120, 0.0)}
# GM programs the tunes are played on (violin, accordion, flute, piano, banjo, harmonica, fiddle).
PROGRAMS = [40, 21, 73, 0, 105, 22, 110]


def fluidsynth_available() -> str | None:
    """Why real music cannot be rendered here, or None when fluidsynth and a soundfont exist."""
    if shutil.which("fluidsynth") is None:
        return "fluidsynth is not installed (apt-get install fluidsynth fluid-soundfont-gm)"
    if not any(Path(p).exists() for p in SOUNDFONTS):
        return "no General MIDI soundfont (apt-get install fluid-soundfont-gm)"
    return None


def _soundfont() -> str:
    return next(p for p in SOUNDFONTS if Path(p).exists())


def select_tunes(n: int = N_EXCERPTS, seed: int = SEED, exclude_titles: set | None = None,
                 keep_first: int = 0) -> list[dict]:
    """Chooses n tunes (types in turn) and a tempo for each so that together they span 60-200 BPM.
    exclude_titles: normalized titles (`_normal_title`) a tune drawn after the first keep_first
    must not carry (it is skipped and the next tune of its type drawn), so that the first
    keep_first tunes are those of select_tunes(keep_first, seed) whatever is excluded."""
    import music21

    root = Path(music21.__file__).parent / "corpus" / "ryansMammoth"
    files = sorted(p.name for p in root.glob("*.abc"))
    rng = np.random.default_rng(seed)
    by_type = {t: [f for f in files if f.endswith(f"{t}.abc")] for t in TUNE_TYPES}
    for t in by_type:
        rng.shuffle(by_type[t])
    chosen, types = [], list(TUNE_TYPES)
    i = 0
    while len(chosen) < n:
        t = types[i % len(types)]
        while (exclude_titles and len(chosen) >= keep_first and by_type[t]
               and _file_titles(root / by_type[t][-1]) & exclude_titles):
            by_type[t].pop()
        if by_type[t]:
            lo, hi, swing = TUNE_TYPES[t]
            k = sum(1 for c in chosen if c["type"] == t)
            # Tempos of a type spread over its range (golden-ratio sequence).
            tempo = lo + (hi - lo) * ((0.5 + 0.618034 * k) % 1.0)
            chosen.append({"file": by_type[t].pop(), "type": t, "tempo_bpm": round(float(tempo), 1),
                           "swing": swing, "program": PROGRAMS[len(chosen) % len(PROGRAMS)]})
        i += 1
    return chosen


def abc_tunes(file: str) -> list[dict]:
    """The tunes of one ABC file of the music21 corpus: [{'x', 'rhythm', 'meter', 'text'}], read
    from the raw text (music21 parses a 100-tune file in about 15 s; one tune in well under 1 s)."""
    import music21

    path = Path(music21.__file__).parent / "corpus" / file
    if not path.exists():
        raise AudioError(f"no ABC file {file} in the music21 corpus ({path})")
    head, *blocks = re.split(r"(?m)^(?=X:)", path.read_text(errors="replace"))
    out = []
    for block in blocks:
        fields = dict(re.findall(r"(?m)^([XRM]):\s*(.*?)\s*$", block)[::-1])
        try:
            x = int(fields.get("X", ""))
        except ValueError:
            continue
        title = re.search(r"(?m)^T:\s*(.*?)\s*$", block)
        out.append({"x": x, "rhythm": fields.get("R", "").lower(), "meter": fields.get("M", ""),
                    "title": title.group(1) if title else "", "text": block})
    return out


def _parse_tune(spec: dict):
    """The music21 score of a spec: a Ryan's Mammoth file (`file`), or tune `x` of an ABC file
    of another collection (`file` = 'collection/name.abc')."""
    from music21 import converter, corpus

    if "x" not in spec:
        return corpus.parse(f"ryansMammoth/{spec['file']}")
    tune = next((t for t in abc_tunes(spec["file"]) if t["x"] == spec["x"]), None)
    if tune is None:
        raise AudioError(f"no tune X:{spec['x']} in {spec['file']}")
    return converter.parse(tune["text"], format="abc")


def _score_events(spec: dict):
    """(notes [(offset_ql, dur_ql, [midi])], beat_ql, downbeat_ql, tune_ql, meter, bar_ql) of a
    tune (`_score_events_and_bars` adds its bars)."""
    return _score_events_and_bars(spec)[:6]


def _score_events_and_bars(spec: dict):
    """`_score_events` plus the bars as music21 reads them: [(offset_ql, length_ql)]."""
    file = spec["file"]
    score = _parse_tune(spec)
    try:
        score = score.expandRepeats()
    except Exception:  # some tunes have repeat marks music21 cannot expand
        pass
    sigs = score.recurse().getElementsByClass("TimeSignature")
    if not sigs:
        raise AudioError(f"tune {file} has no time signature")
    ts = sigs[0]
    notes = []
    for n in score.flatten().notes:
        pitches = [p.midi for p in n.pitches]
        notes.append((float(n.offset), float(n.quarterLength), pitches))
    beat_ql = float(ts.beatDuration.quarterLength)
    # A downbeat: the start of the first complete bar (a pickup bar is shorter).
    bar_ql = float(ts.barDuration.quarterLength)
    part = score.parts[0] if score.parts else score
    downbeat = 0.0
    bars = [(float(m.offset), float(m.duration.quarterLength)) for m in part.getElementsByClass("Measure")]
    for offset, length in bars:
        if abs(length - bar_ql) < 1e-6:
            downbeat = offset
            break
    return notes, beat_ql, downbeat, float(score.highestTime), ts.ratioString, bar_ql, bars


def bar_beat_grid(bars, bar_ql: float, beat_ql: float, loop_ql: float, end_ql: float):
    """The beats of a tune looped every `loop_ql` quarter notes up to `end_ql`, read from its bars
    as rendered (`bars`: [(offset_ql, length_ql)] of one pass): (beats_ql, is_downbeat).

    Why not one grid from the first downbeat: some transcriptions have bars a note short or long
    (Ryan's Mammoth's Mason's Cap loses a sixteenth where its repeat is expanded, the Novelty
    Lancashire Clog has a 3/4 bar in 2/2), and the audio plays them so: after such a bar the music's
    pulse is shifted, and one grid would put every later label off the beat. Rules: a short bar
    followed by one that completes it (a repeat's last bar and the pickup of the next pass) is
    one bar; a short first bar, or a short bar after another short one, is a pickup (its beats
    counted back from its end), and so is a short bar of at most half a bar before a full one (a
    pickup that a repeat's expansion plays again after a first ending that already holds it, as in
    O'Neill's 1220); any other short or long bar starts on its bar line. Beats in
    a gap of more than 1.5 beats between bars (a loop's padding) continue the previous bar's pulse,
    and the grid is extended back to 0 from the first beat."""
    eps = 1e-6
    per_bar = max(int(round(bar_ql / beat_ql)), 1)
    one_pass = []  # (position, is_downbeat) of one pass
    i = 0
    while i < len(bars):
        offset, length = bars[i]
        short = length < bar_ql - eps
        if short and i + 1 < len(bars) and abs(length + bars[i + 1][1] - bar_ql) < eps:
            length, step = bar_ql, 2
        else:
            step = 1
        next_full = i + 1 < len(bars) and abs(bars[i + 1][1] - bar_ql) < eps
        pickup = short and step == 1 and (i == 0 or bars[i - 1][1] < bar_ql - eps
                                          or (length <= bar_ql / 2 + eps and next_full))
        if pickup:
            k = np.arange(int(np.floor(length / beat_ql + eps)), 0, -1)
            one_pass += [(offset + length - beat_ql * j, False) for j in k]
        else:
            n = int(np.ceil(length / beat_ql - eps))
            one_pass += [(offset + beat_ql * j, j == 0) for j in range(n)]
        i += step
    if not one_pass:  # a score music21 read without bars: one grid from its start
        one_pass = [(beat_ql * j, j % per_bar == 0)
                    for j in range(max(int(np.ceil(loop_ql / beat_ql - eps)), 1))]
    anchors, shift = [], 0.0
    while shift < end_ql:
        anchors += [(p + shift, d) for p, d in one_pass]
        shift += loop_ql
    beats, down, since = [], [], 0
    first = anchors[0][0]
    back = first - beat_ql * np.arange(int(np.floor(first / beat_ql + eps)), 0, -1)
    for p in back:
        beats.append(float(p)); down.append(False)
    for j, (p, d) in enumerate(anchors):
        beats.append(p); down.append(d)
        since = 0 if d else since + 1
        nxt = anchors[j + 1][0] if j + 1 < len(anchors) else end_ql + beat_ql
        q = p + beat_ql
        while nxt - p > 1.5 * beat_ql and q < nxt - 0.5 * beat_ql:
            since += 1
            beats.append(q); down.append(since % per_bar == 0)
            q += beat_ql
    beats, down = np.asarray(beats), np.asarray(down)
    keep = (beats >= -eps) & (beats < end_ql)
    return np.maximum(beats[keep], 0.0), down[keep]


def quarter_phase(offsets_ql, beats_ql, period_ql: float = 1.0) -> np.ndarray:
    """Where each onset sits in its quarter note (0 <= phase < 1; in quarter notes within a span
    of `period_ql` when given, e.g. the beat), counted from the latest beat of `beats_ql` at or
    before it (the first beat for onsets before it): the pulse of the bars as played
    (`bar_beat_grid`), so that swing and dotting follow the music after a short bar."""
    o = np.asarray(offsets_ql, float)
    b = np.sort(np.asarray(beats_ql, float))
    idx = np.clip(np.searchsorted(b, o + 1e-6, side="right") - 1, 0, len(b) - 1)
    phase = np.mod(o - b[idx] + 1e-6, period_ql) - 1e-6
    return np.where(phase < 0, 0.0, phase)


def one_pass_beats(bars, bar_ql: float, beat_ql: float, tune_ql: float) -> np.ndarray:
    """The beats (ql) of one pass of a tune (`bar_beat_grid` without looping)."""
    return bar_beat_grid(bars, bar_ql, beat_ql, tune_ql + 4 * bar_ql, tune_ql)[0]


def dot_eighth_pairs(notes, downbeat_ql: float = 0.0, beats_ql=None):
    """Plays pairs of even eighths dotted: an eighth on a quarter note followed by an eighth on its
    off-beat become a dotted eighth and a sixteenth (onsets 0 and 0.75 of the quarter), as
    hornpipes and clogs are played. `notes`: [(offset_ql, dur_ql, pitches)] sorted by onset;
    other notes are unchanged. Quarters are counted from `downbeat_ql`, or, when `beats_ql` is
    given, from the beats of the bars as played (`quarter_phase`)."""
    out = [list(n) for n in notes]
    offsets = [n[0] for n in notes]
    phase = (np.mod(np.asarray(offsets, float) - downbeat_ql, 1.0) if beats_ql is None
             else quarter_phase(offsets, beats_ql))
    for i in range(len(out) - 1):
        o, d, _ = out[i]
        o2, d2, _ = out[i + 1]
        on_quarter = min(phase[i], 1.0 - phase[i]) < 2e-6
        if on_quarter and abs(d - 0.5) < 1e-6 and abs(o2 - o - 0.5) < 1e-6 and abs(d2 - 0.5) < 1e-6:
            out[i][1], out[i + 1][0], out[i + 1][1] = 0.75, o + 0.75, 0.25
    return [tuple(n) for n in out]


# Meters `cut_time` re-bars (common time) or leaves as they are (cut time already).
CUT_TIME_METERS = ("4/4", "2/2")


def cut_time_beat(spec: dict, meter: str, bar_ql: float, beat_ql: float) -> float:
    """The beat (quarter lengths) a tune is rendered and labelled with: the score's, or with
    `spec['cut_time']` the half note of a tune in 4/4 or 2/2 (a common-time tune counted in two,
    as dance collections write reels, hornpipes and clogs: `beatdata`'s cut-time dance segment);
    AudioError for cut time in another meter."""
    if not spec.get("cut_time"):
        return beat_ql
    if meter not in CUT_TIME_METERS or abs(bar_ql - 4.0) > 1e-6:
        raise AudioError(f"{spec['file']}: cut_time needs a tune in {' or '.join(CUT_TIME_METERS)}, "
                         f"this one is in {meter}")
    return 2.0


def render_tune(spec: dict, seconds: float = EXCERPT_S) -> dict:
    """Renders one tune (`spec`: file [and x], tempo_bpm of the meter's beat, swing in quarter
    notes, GM program, optional soundfont, optional `dotted`: `dot_eighth_pairs`, optional
    `cut_time`: the half note as the beat of a 4/4 tune, `cut_time_beat`) looped to `seconds`, peak-normalized to 0.9:
    {'audio' (mono float), 'sr', 'beats' (s, from the score), 'downbeats' (s), 'meter',
    'beat_ql'}. The soundfont is `spec['soundfont']` when given, else the test set's (FluidR3_GM)."""
    from music21 import instrument, note, chord, stream, tempo as m21tempo

    notes, beat_ql, _, tune_ql, meter, bar_ql, bars = _score_events_and_bars(spec)
    beat_ql = cut_time_beat(spec, meter, bar_ql, beat_ql)
    # Swing and dotting follow the pulse of the bars as played (after a short bar too).
    pass_beats = one_pass_beats(bars, bar_ql, beat_ql, tune_ql)
    if spec.get("dotted"):
        notes = dot_eighth_pairs(notes, beats_ql=pass_beats)
    swung = np.abs(quarter_phase([n[0] for n in notes], pass_beats) - 0.5) < 1e-6
    quarter_bpm = spec["tempo_bpm"] * beat_ql
    ql_needed = seconds * quarter_bpm / 60.0 + 4 * beat_ql
    loop_ql = np.ceil(tune_ql / beat_ql) * beat_ql
    part = stream.Part()
    inst = instrument.Instrument()
    inst.midiProgram = spec["program"]
    part.insert(0, inst)
    part.insert(0, m21tempo.MetronomeMark(number=quarter_bpm))
    shift = 0.0
    while shift < ql_needed:
        for (off, dur, pitches), swing_it in zip(notes, swung):
            o = off + shift
            if spec["swing"] and swing_it:  # swung off-beat eighths
                o += spec["swing"]
            el = note.Note(pitches[0]) if len(pitches) == 1 else chord.Chord(pitches)
            el.quarterLength = max(min(dur, 4.0), 0.125)
            part.insert(o, el)
        shift += loop_ql
    score = stream.Score([part])
    font = spec.get("soundfont") or _soundfont()
    with tempfile.TemporaryDirectory() as tmp:
        mid = Path(tmp) / "tune.mid"
        score.write("midi", fp=str(mid))
        wav = Path(tmp) / "tune.wav"
        # Dynamic sample loading: only the samples the tune plays are read (a large soundfont
        # otherwise takes seconds to load); the audio is the same.
        cmd = ["fluidsynth", "-ni", "-q", "-o", "synth.dynamic-sample-loading=1", "-g", "0.6", "-r",
               str(SR), "-F", str(wav), font, str(mid)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0 or not wav.exists():
            raise AudioError(f"fluidsynth failed on {spec['file']}: {proc.stderr.strip()[:300]}")
        audio, sr = load_audio(wav)
    audio = audio[: int(seconds * sr)]
    audio = 0.9 * audio / max(float(np.max(np.abs(audio))), 1e-9)
    beats, downbeats = _beat_times(bars, bar_ql, beat_ql, tune_ql, spec["tempo_bpm"], seconds)
    return {"audio": audio, "sr": sr, "beats": beats, "downbeats": downbeats, "meter": meter,
            "beat_ql": beat_ql}


def _beat_times(bars, bar_ql, beat_ql, tune_ql, tempo_bpm, seconds):
    """(beats, downbeats) in s of a tune rendered by `render_tune`: from the score's bars as
    played (`bar_beat_grid`), looped as `render_tune` loops the notes."""
    quarter_bpm = tempo_bpm * beat_ql
    loop_ql = np.ceil(tune_ql / beat_ql) * beat_ql
    beats_ql, is_down = bar_beat_grid(bars, bar_ql, beat_ql, loop_ql, seconds * quarter_bpm / 60.0)
    beats = beats_ql * 60.0 / quarter_bpm
    return beats, beats[is_down]


def score_beat_times(spec: dict, seconds: float = EXCERPT_S) -> np.ndarray:
    """The beats (s) `render_tune` labels a spec with, read from the score alone (no rendering)."""
    _, beat_ql, _, tune_ql, meter, bar_ql, bars = _score_events_and_bars(spec)
    beat_ql = cut_time_beat(spec, meter, bar_ql, beat_ql)
    return _beat_times(bars, bar_ql, beat_ql, tune_ql, spec["tempo_bpm"], seconds)[0]


def relabel_manifest(path) -> dict:
    """Rewrites the beat labels of a committed manifest (`MANIFEST_PATH`, `VALIDATION_MANIFEST_PATH`,
    `MIX_MANIFEST_PATH`) from the scores with the current `render_tune` (audio is not rendered;
    each entry gets the `render_version` its audio is cached under). Returns {id: (old beats,
    new beats)} of the entries whose labels changed."""
    path = Path(path)
    doc = json.loads(path.read_text())
    changed = {}
    for e in doc["excerpts"]:
        new = np.round(score_beat_times(e, e["seconds"]), 6).tolist()
        if new != e["beat_times"]:
            changed[e["id"]] = (e["beat_times"], new)
        e["beat_times"] = new
        e["render_version"] = RENDER_VERSION
    path.write_text(json.dumps(doc, indent=1))
    return changed


def _wav_path(cache_dir: Path, excerpt_id: str) -> Path:
    return cache_dir / f"{excerpt_id}_r{RENDER_VERSION}.wav"


def build_excerpt(spec: dict, seconds: float = EXCERPT_S, cache_dir: Path = CACHE_DIR) -> dict:
    """Renders one tune to cache_dir/<id>_r<RENDER_VERSION>.wav; returns its manifest entry with
    the beats."""
    r = render_tune(spec, seconds)
    cache_dir.mkdir(parents=True, exist_ok=True)
    sf.write(_wav_path(cache_dir, spec["id"]), r["audio"], r["sr"], subtype="PCM_16")
    return {**spec, "meter": r["meter"], "beat_ql": r["beat_ql"], "seconds": seconds, "sr": r["sr"],
            "beat_times": np.round(r["beats"], 6).tolist(), "render_version": RENDER_VERSION}


def build_manifest(n: int = N_EXCERPTS, seed: int = SEED) -> list[dict]:
    """Selects and renders n excerpts and writes the manifest (needs fluidsynth)."""
    reason = fluidsynth_available()
    if reason:
        raise AudioError(f"cannot render real music: {reason}")
    entries = []
    for i, spec in enumerate(select_tunes(n, seed)):
        spec["id"] = f"rm{i:02d}_{spec['file'][:-4]}"
        entries.append(build_excerpt(spec))
    MANIFEST_PATH.write_text(json.dumps({"source": "music21 corpus ryansMammoth (public domain, 1883)",
                                         "soundfont": Path(_soundfont()).name, "seed": seed,
                                         "excerpts": entries}, indent=1))
    return entries


# -- the extended test set -----------------------------------------------------------------------
# 96 more of Ryan's tunes, drawn by `select_tunes` after the 24 of the test set (the same seed,
# types, tempo sequence and programs), none carrying a title of any tune in the collections the
# training and validation data read (`training_and_validation_titles`): the same melody under
# another collection's spelling would put training or validation music in the test set. Built to
# measure the shipped trackers with an interval half as wide as the 24 tunes allow (docs/protocols.md,
# "The extended test set"); test data like the 24, evaluated once per shipped model, chooses nothing.
EXTENDED_N = 96
EXTENDED_MANIFEST_PATH = DATA_DIR / "real_music_extended_manifest.json"
EXTENDED_CACHE_DIR = DATA_DIR / "generated" / "real_music_extended"


def training_and_validation_titles() -> set[str]:
    """Normalized titles of every tune in the ABC collections that training or validation data
    are drawn from: Aird's Airs (books 1-6), O'Neill's 1850 (every file), the second-source files
    and the training's Essen files."""
    import music21

    from mw_lib.music.beatdata import DANCE_FILES, MELODY_FILES

    corpus = Path(music21.__file__).parent / "corpus"
    paths = set((corpus / "oneills1850").glob("*.abc")) | set((corpus / "airdsAirs").glob("*.abc"))
    for name in [*MELODY_FILES["train"], *MELODY_FILES["validation"], *DANCE_FILES["train"],
                 *SECOND_SOURCE_FILES]:
        paths.add(corpus / name)
    titles = set()
    for p in sorted(paths):
        titles |= _file_titles(p)
    titles.discard("")
    return titles


def build_extended_manifest(n: int = EXTENDED_N, seed: int = SEED) -> list[dict]:
    """Selects and renders the extended test set (tunes N_EXCERPTS .. N_EXCERPTS + n - 1 of
    `select_tunes` with the training and validation titles excluded) and writes its manifest."""
    reason = fluidsynth_available()
    if reason:
        raise AudioError(f"cannot render real music: {reason}")
    specs = select_tunes(N_EXCERPTS + n, seed, training_and_validation_titles(), keep_first=N_EXCERPTS)
    test_files = [e["file"] for e in manifest()]
    if [s["file"] for s in specs[:N_EXCERPTS]] != test_files:
        raise AudioError("select_tunes no longer draws the committed test set's tunes first; the "
                         "extended set would not continue it")
    entries = []
    for i, spec in enumerate(specs[N_EXCERPTS:], start=N_EXCERPTS):
        spec["id"] = f"rm{i:03d}_{spec['file'][:-4]}"
        entries.append(build_excerpt(spec, cache_dir=EXTENDED_CACHE_DIR))
    EXTENDED_MANIFEST_PATH.write_text(json.dumps(
        {"source": "music21 corpus ryansMammoth (public domain, 1883)", "soundfont": Path(_soundfont()).name,
         "seed": seed, "follows": "data/real_music_manifest.json (its 24 tunes are drawn first)",
         "excluded": "titles of the training and validation collections "
                     "(realmusic.training_and_validation_titles)", "excerpts": entries}, indent=1))
    return entries


def real_music_extended(n: int | None = None):
    """The extended test set's first n excerpts as [(id, audio, sr, beat_times)] (rendered on
    first use from the committed manifest)."""
    if not EXTENDED_MANIFEST_PATH.exists():
        raise AudioError(f"extended test manifest missing: {EXTENDED_MANIFEST_PATH} "
                         "(run realmusic.build_extended_manifest())")
    entries = json.loads(EXTENDED_MANIFEST_PATH.read_text())["excerpts"]
    return _load_entries(entries[: n or None], EXTENDED_CACHE_DIR)


def manifest() -> list[dict]:
    """The committed manifest's excerpts."""
    if not MANIFEST_PATH.exists():
        raise AudioError(f"real-music manifest missing: {MANIFEST_PATH} (run build_manifest())")
    return json.loads(MANIFEST_PATH.read_text())["excerpts"]


def _load_entries(entries, cache_dir: Path):
    out = []
    for e in entries:
        if e.get("render_version", 1) != RENDER_VERSION:
            raise AudioError(f"{e['id']}: its labels are render_version {e.get('render_version', 1)}, "
                             f"this generator is {RENDER_VERSION} (relabel_manifest)")
        path = _wav_path(cache_dir, e["id"])
        if not path.exists():
            reason = fluidsynth_available()
            if reason:
                raise AudioError(f"cannot render real music: {reason}")
            keys = ("id", "file", "type", "tempo_bpm", "swing", "program", "x", "soundfont", "dotted")
            build_excerpt({k: e[k] for k in keys if k in e}, e["seconds"], cache_dir)
        audio, sr = load_audio(path)
        out.append((e["id"], audio, sr, np.asarray(e["beat_times"])))
    return out


def real_music(n: int | None = None):
    """The first n excerpts as [(id, audio, sr, beat_times)], rendering missing audio on first use."""
    return _load_entries(manifest()[: n or None], CACHE_DIR)


# -- the test-like validation set --------------------------------------------------------------
def select_validation_tunes(n: int = VALIDATION_N, seed: int = VALIDATION_SEED) -> list[dict]:
    """n O'Neill's tunes, the types in turn, each type's tempos spread over the test set's range
    for it (`TUNE_TYPES`), instruments from `PROGRAMS`, soundfonts alternating between the beat
    tracker's validation fonts. Only tunes whose `R:` field names the type and whose meter is
    the type's (6/8 jigs; 2/2, C|, C or 2/4 reels and hornpipes) are drawn."""
    from mw_lib.music.beatdata import SOUNDFONTS as BEAT_FONTS, check_allowed

    fonts = [f for f in BEAT_FONTS["validation"] if Path(f).exists()]
    if not fonts:
        raise AudioError("no validation soundfont installed (environment/apt.txt lists them)")
    meters = {"Jig": ("6/8",), "Reel": ("C|", "2/2", "C", "4/4", "2/4"),
              "Hornpipe": ("C|", "2/2", "C", "4/4", "2/4")}
    rng = np.random.default_rng(seed)
    pools = {}
    for kind, files in VALIDATION_FILES.items():
        pool = []
        for f in files:
            name = f"{VALIDATION_COLLECTION}/{f}"
            check_allowed(name)
            pool += [(name, t["x"]) for t in abc_tunes(name)
                     if kind.lower() in t["rhythm"] and "slip" not in t["rhythm"]
                     and t["meter"].replace(" ", "") in meters[kind]]
        rng.shuffle(pool)
        pools[kind] = pool
    chosen, kinds, i = [], list(VALIDATION_FILES), 0
    while len(chosen) < n and any(pools.values()):
        kind = kinds[i % len(kinds)]
        i += 1
        if not pools[kind]:
            continue
        name, x = pools[kind].pop()
        lo, hi, swing = TUNE_TYPES[kind]
        k = sum(1 for c in chosen if c["type"] == kind)
        tempo = lo + (hi - lo) * ((0.5 + 0.618034 * k) % 1.0)
        chosen.append({"id": f"dv{len(chosen):02d}_{kind.lower()}_{x}", "file": name, "x": int(x),
                       "type": kind, "tempo_bpm": round(float(tempo), 1), "swing": swing,
                       "program": PROGRAMS[len(chosen) % len(PROGRAMS)],
                       "soundfont": fonts[len(chosen) % len(fonts)]})
    return chosen


def build_validation_manifest(n: int = VALIDATION_N, seed: int = VALIDATION_SEED) -> list[dict]:
    """Selects and renders the test-like validation set and writes its manifest. A tune music21
    cannot render is skipped (and said so in the manifest's `skipped`)."""
    return _render_manifest(select_validation_tunes(n, seed), VALIDATION_CACHE_DIR, VALIDATION_MANIFEST_PATH,
                            {"source": "music21 corpus oneills1850 (O'Neill's Music of Ireland, 1850; "
                                       "public domain): jigs, reels and hornpipes",
                             "use": "validation (never test)", "seed": seed})


def _render_manifest(specs, cache_dir: Path, path: Path, meta: dict) -> list[dict]:
    """Renders validation tunes into cache_dir and writes their manifest (meta, then `excerpts`
    and `skipped`: a tune music21 cannot render is recorded there, not fatal); returns the excerpts."""
    reason = fluidsynth_available()
    if reason:
        raise AudioError(f"cannot render the validation tunes: {reason}")
    entries, skipped = [], []
    for spec in specs:
        try:
            entries.append(build_excerpt(spec, EXCERPT_S, cache_dir))
        except Exception as err:  # noqa: BLE001 - an unparseable tune is recorded, not fatal
            skipped.append({"id": spec["id"], "reason": str(err)[:200]})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({**meta, "excerpts": entries, "skipped": skipped}, indent=1))
    return entries


def validation_manifest() -> list[dict]:
    """The committed test-like validation manifest's excerpts."""
    return _read_manifest(VALIDATION_MANIFEST_PATH, "validation dance-tune", "build_validation_manifest")


def _read_manifest(path: Path, what: str, builder: str) -> list[dict]:
    """The excerpts of a committed manifest; a missing one names the function that builds it."""
    if not path.exists():
        raise AudioError(f"{what} manifest missing: {path} (run mw_lib.music.realmusic.{builder}())")
    return json.loads(path.read_text())["excerpts"]


def dance_validation(n: int | None = None):
    """The test-like validation set as [(id, audio, sr, beat_times)] (rendered on first use)."""
    return _load_entries(validation_manifest()[: n or None], VALIDATION_CACHE_DIR)


def _normal_title(title: str) -> str:
    return re.sub(r"[^a-z]", "", title.lower().replace("the ", ""))


def _file_titles(path: Path) -> set[str]:
    """The normalized titles (every `T:` field) of an ABC file."""
    return {_normal_title(t) for t in re.findall(r"(?m)^T:\s*(.*?)\s*$", path.read_text(errors="replace"))}


def test_titles() -> set[str]:
    """The normalized titles of the test tunes (Ryan's Mammoth, read for their `T:` field alone),
    so that no validation tune is the same tune under another collection's spelling."""
    import music21

    root = Path(music21.__file__).parent / "corpus" / "ryansMammoth"
    titles = set()
    for e in manifest():
        text = (root / e["file"]).read_text(errors="replace")
        titles |= {_normal_title(t) for t in re.findall(r"(?m)^T:\s*(.*?)\s*$", text)}
    return titles


def select_mix_tunes(seed: int = MIX_SEED) -> list[dict]:
    """The meter-mix validation set's tunes (`MIX_TYPES`): for each rendered type, O'Neill's
    tunes of its meters whose rhythm field is allowed, none of the first test-like set's and none
    titled as a test tune, drawn at random; tempos spread over the type's test range (the same
    golden-ratio sequence as the other sets), instruments from `PROGRAMS`, the validation fonts."""
    import music21

    from mw_lib.music.beatdata import SOUNDFONTS as BEAT_FONTS, check_allowed

    fonts = [f for f in BEAT_FONTS["validation"] if Path(f).exists()]
    if not fonts:
        raise AudioError("no validation soundfont installed (environment/apt.txt lists them)")
    used = {(e["file"], e["x"]) for e in validation_manifest()}
    banned = test_titles()
    root = Path(music21.__file__).parent / "corpus" / VALIDATION_COLLECTION
    tunes = []
    for path in sorted(root.glob("*.abc")):
        name = f"{VALIDATION_COLLECTION}/{path.name}"
        check_allowed(name)
        tunes += [(name, t) for t in abc_tunes(name)
                  if (name, t["x"]) not in used and _normal_title(t["title"]) not in banned]
    rng = np.random.default_rng(seed)
    chosen, taken = [], set()
    for kind, meters, rhythms, n, dotted in MIX_TYPES:
        pool = [(name, t["x"]) for name, t in tunes
                if t["meter"].replace(" ", "") in meters and t["rhythm"].strip() in rhythms
                and (name, t["x"]) not in taken]
        if len(pool) < n:
            raise AudioError(f"only {len(pool)} O'Neill's tunes for {kind} in {meters}, {n} wanted")
        lo, hi, swing = TUNE_TYPES[kind]
        for k, i in enumerate(rng.permutation(len(pool))[:n]):
            name, x = pool[i]
            taken.add((name, x))
            tempo = lo + (hi - lo) * ((0.5 + 0.618034 * k) % 1.0)
            chosen.append({"id": f"dm{len(chosen):02d}_{kind.lower()}{'_dotted' if dotted else ''}_{x}",
                           "file": name, "x": int(x),
                           "type": kind, "tempo_bpm": round(float(tempo), 1), "swing": swing,
                           "program": PROGRAMS[len(chosen) % len(PROGRAMS)],
                           "soundfont": fonts[len(chosen) % len(fonts)],
                           **({"dotted": True} if dotted else {})})
    return chosen


def build_mix_manifest(seed: int = MIX_SEED) -> list[dict]:
    """Selects and renders the meter-mix validation set and writes its manifest (a tune music21
    cannot render is skipped, and said so in `skipped`)."""
    return _render_manifest(
        select_mix_tunes(seed), MIX_CACHE_DIR, MIX_MANIFEST_PATH,
        {"source": "music21 corpus oneills1850 (O'Neill's Music of Ireland, 1850; public domain): "
                   "tunes in the test set's meters, rendered as its reels, hornpipes, strathspeys "
                   "and clogs (realmusic.MIX_TYPES)", "use": "validation (never test)", "seed": seed,
         "types": [[t[0], list(t[1]), list(t[2]), t[3], t[4]] for t in MIX_TYPES]})


def mix_manifest() -> list[dict]:
    """The committed meter-mix validation manifest's excerpts."""
    return _read_manifest(MIX_MANIFEST_PATH, "meter-mix validation", "build_mix_manifest")


def dance_validation_mix(n: int | None = None):
    """The meter-mix validation set as [(id, audio, sr, beat_times)] (rendered on first use)."""
    return _load_entries(mix_manifest()[: n or None], MIX_CACHE_DIR)


# -- the second-source validation set ----------------------------------------------------------
def select_second_source_tunes(per_group: int = SECOND_SOURCE_PER_GROUP,
                               seed: int = SECOND_SOURCE_SEED) -> list[dict]:
    """The second-source validation set's tunes (`SECOND_SOURCE_FILES`): per meter group of
    `SECOND_SOURCE_GROUPS`, `per_group` tunes drawn at random (fewer when the collections hold
    fewer), none titled as a test tune; each rendered as a type drawn among those its meter allows
    (`beatdata.DANCE_TYPES_BY_METER`), tempos spread over the type's test range (the golden-ratio
    sequence of the other sets), instruments from `PROGRAMS`, the validation soundfonts in turn."""
    from mw_lib.music.beatdata import DANCE_TYPES_BY_METER, SOUNDFONTS as BEAT_FONTS, check_allowed

    fonts = [f for f in BEAT_FONTS["validation"] if Path(f).exists()]
    if not fonts:
        raise AudioError("no validation soundfont installed (environment/apt.txt lists them)")
    banned = test_titles()
    tunes = []
    for name in SECOND_SOURCE_FILES:
        check_allowed(name)
        tunes += [(name, t) for t in abc_tunes(name)
                  if t["x"] < 100 and _normal_title(t["title"]) not in banned]
    rng = np.random.default_rng(seed)
    chosen, per_type = [], {}
    for meters in SECOND_SOURCE_GROUPS:
        pool = [(name, t) for name, t in tunes if t["meter"].replace(" ", "") in meters]
        for i in sorted(rng.permutation(len(pool))[:per_group]):
            name, t = pool[i]
            kind = str(rng.choice(DANCE_TYPES_BY_METER[t["meter"].replace(" ", "")]))
            lo, hi, swing = TUNE_TYPES[kind]
            k = per_type[kind] = per_type.get(kind, -1) + 1
            tempo = lo + (hi - lo) * ((0.5 + 0.618034 * k) % 1.0)
            short = "nm" if "northumbrian" in name else "af"
            chosen.append({"id": f"ds{len(chosen):02d}_{kind.lower()}_{short}{t['x']}", "file": name,
                           "x": int(t["x"]), "type": kind, "tempo_bpm": round(float(tempo), 1),
                           "swing": swing, "program": PROGRAMS[len(chosen) % len(PROGRAMS)],
                           "soundfont": fonts[len(chosen) % len(fonts)]})
    return chosen


def build_second_source_manifest(per_group: int = SECOND_SOURCE_PER_GROUP,
                                 seed: int = SECOND_SOURCE_SEED) -> list[dict]:
    """Selects and renders the second-source validation set and writes its manifest (a tune
    music21 cannot render is skipped, and said so in `skipped`)."""
    return _render_manifest(
        select_second_source_tunes(per_group, seed), SECOND_SOURCE_CACHE_DIR, SECOND_SOURCE_MANIFEST_PATH,
        {"source": "music21 corpus miscFolk: The Northumbrian Minstrelsy (1882) and American fife "
                   "tunes (public domain), rendered as dance tunes of a type their meter allows "
                   "(realmusic.select_second_source_tunes)", "use": "validation (never test)",
         "seed": seed, "groups": [list(g) for g in SECOND_SOURCE_GROUPS], "per_group": per_group})


def second_source_manifest() -> list[dict]:
    """The committed second-source validation manifest's excerpts."""
    return _read_manifest(SECOND_SOURCE_MANIFEST_PATH, "second-source validation",
                          "build_second_source_manifest")


def dance_validation_second_source(n: int | None = None):
    """The second-source validation set as [(id, audio, sr, beat_times)] (rendered on first use)."""
    return _load_entries(second_source_manifest()[: n or None], SECOND_SOURCE_CACHE_DIR)


# -- score texture: where the notes of a tune start within the beat ---------------------------------
# Positions of a note onset within its quarter note (quarter lengths mod 1) that name the rhythm:
# on the quarter, the off-beat eighth, the triplet (compound) eighths, and the sixteenths (0.25 and
# 0.75). A dotted eighth and a sixteenth (a hornpipe's broken rhythm, or a strathspey's) put the
# short note at 0.75 without one at 0.25, so `dotted` = share at 0.75 - share at 0.25.
ONSET_POSITIONS = {"on_quarter": (0.0,), "eighth_offbeat": (0.5,), "triplet": (1 / 3, 2 / 3),
                   "sixteenth_025": (0.25,), "sixteenth_075": (0.75,)}
DOTTED_TUNE = 0.15
"""a tune whose `dotted` share exceeds this is counted as written in dotted rhythm"""


def onset_shares(offsets_ql, downbeat_ql: float = 0.0) -> dict:
    """{name: share of the onsets} at each of ONSET_POSITIONS (within 1e-3 quarter), 'other', and
    'dotted' (sixteenth_075 - sixteenth_025) of note onsets `offsets_ql` (quarter lengths from the
    tune's start; positions are counted from `downbeat_ql`)."""
    pos = np.mod(np.asarray(offsets_ql, float) - downbeat_ql, 1.0)
    if pos.size == 0:
        raise AudioError("no note onsets to measure")
    pos = np.where(pos > 1 - 1e-3, 0.0, pos)
    out = {name: float(np.mean(np.any(np.abs(pos[:, None] - np.array(at)[None]) < 1e-3, axis=1)))
           for name, at in ONSET_POSITIONS.items()}
    out["other"] = 1.0 - sum(out.values())
    out["dotted"] = out["sixteenth_075"] - out["sixteenth_025"]
    return out


def score_texture(entries, set_name: str):
    """One row per tune of manifest `entries` (read from the scores alone, no audio and no
    tracker; a `dotted` entry as played): set, id, type, meter, notes per beat, `onset_shares` and
    whether it is dotted."""
    import pandas as pd

    rows = []
    for e in entries:
        notes, beat_ql, downbeat, tune_ql, meter, bar_ql, bars = _score_events_and_bars(e)
        if e.get("dotted"):  # the texture as played
            notes = dot_eighth_pairs(notes, beats_ql=one_pass_beats(bars, bar_ql, beat_ql, tune_ql))
        shares = onset_shares([o for o, _, _ in notes], downbeat)
        rows.append({"set": set_name, "id": e["id"], "type": e["type"], "meter": meter,
                     "notes_per_beat": len(notes) / (tune_ql / beat_ql), **shares,
                     "dotted_tune": shares["dotted"] > DOTTED_TUNE})
    return pd.DataFrame(rows)


"""Training and validation music with exact beat labels for the neural beat tracker.

Each example is an accompaniment from MMA (Musical MIDI Accompaniment: drums, bass, chords in one
of its groove styles) at a random tempo, optionally a tempo step at a bar line, with a folk melody
from the music21 corpus over it, mixed at random stem levels (drums, accompaniment, melody; any
may be silent, so melody-only and drums-only examples occur), rendered by FluidSynth through a
General MIDI soundfont and augmented (gain, EQ tilt, reverb, noise, lossy mp3 encoding).
Beat and downbeat times follow exactly from the MIDI tempo map.

Splits are by source, never by excerpt (`SPLITS`): MMA style files, melody collections and
soundfonts are each assigned to one split. The real-music set (`mw_lib.music.realmusic`, music21's
Ryan's Mammoth rendered with FluidR3_GM) is test data: that collection is never used here.
The music of the Debian packages openttd-openmsx, extremetuxracer-data, frozen-bubble-data,
hedgewars-data and supertux-data and the TimGM6mb soundfont are kept for independent evaluation
and refused here (`FORBIDDEN`).

What is kept is the generator and a manifest (`build_split` writes one JSON per split with
every example's recipe); the features (log-mel frames and labels) are cached under
`data/generated/beat_training/` and rebuilt from the manifest when missing.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from mw_lib import DATA_DIR
from mw_lib.errors import AudioError, MwError

CACHE_DIR = DATA_DIR / "generated" / "beat_training"
MANIFEST_DIR = DATA_DIR / "beat_training"
MMA_STDLIB = Path("/usr/share/mma/lib/stdlib")
SR = 22050
EXAMPLE_S = 20.0
TEMPO_RANGE_BPM = (60.0, 200.0)
# MIDI channel 10 (index 9) is General MIDI's percussion channel.
DRUM_CHANNEL = 9
MELODY_CHANNEL = 0
# Names (case-insensitive substrings of a path) that must never enter training or validation.
FORBIDDEN = ("timgm6mb", "openttd", "openmsx", "extremetuxracer", "frozen-bubble", "hedgewars",
             "supertux")
# Soundfonts per split (Debian packages fluid-soundfont-gm, opl3-soundfont,
# fluidr3mono-gm-soundfont, musescore-general-soundfont-lossless). FluidR3_GM renders the test set,
# so training never hears it; validation does, to choose for an unheard timbre.
SOUNDFONTS = {
    "train": ["/usr/share/sounds/sf2/MuseScore_General_Full.sf2",
              "/usr/share/sounds/sf2/OPL-3_FM_128M.sf2",
              "/usr/share/sounds/sf3/FluidR3Mono_GM.sf3"],
    "validation": ["/usr/share/sounds/sf2/FluidR3_GM.sf2",
                   "/usr/share/sounds/sf2/MuseScore_General_Full.sf2"],
}
# Melody collections of the music21 corpus per split (Ryan's Mammoth is the test set).
MELODY_FILES = {
    "train": ["essenFolksong/altdeu10.abc", "essenFolksong/ballad10.abc",
              "essenFolksong/ballad20.abc", "essenFolksong/kinder0.abc", "essenFolksong/erk10.abc",
              "airdsAirs/book1.abc", "airdsAirs/book3.abc"],
    "validation": ["oneills1850/0001-0050.abc", "oneills1850/0101-0200.abc"],
}
TEST_COLLECTION = "ryansMammoth"
# Every VALIDATION_EVERY-th MMA style file (sorted by name, offset 2) is a validation style.
VALIDATION_EVERY = 4
# Example counts per split of the shipped tracker: the first N_MIXED of each split draw every
# stem's level at random; the rest are solo melodies (no drums, no accompaniment), the texture of
# unaccompanied folk tunes, which the mixed draw gives only 6 % of the time (added in the second
# version of the recipe, after the first shipped model's test result: see docs/beat_tracking.md).
#
# The third version adds a third segment, N_METER examples of melodies in compound meter (6/8,
# 9/8, 12/8, 6/4: a beat is a dotted note, three subdivisions) and of swung simple-meter
# melodies, mostly solo. The first two versions read only simple meters, so a jig's beat (the
# dotted quarter, music21's `beatDuration`, the convention of every split's labels and of the
# real-music set) was never heard in training or validation. Added after the second version's
# test result: see docs/beat_tracking.md.
#
# The fourth version adds a fourth segment, N_DANCE unaccompanied dance tunes (jigs, reels,
# hornpipes, clogs, strathspeys) of Aird's Airs rendered by the real-music generator
# (`realmusic.render_tune`: one GM instrument, the tune looped at a constant tempo, swing for
# hornpipes and clogs) with each tune type's tempo range (`realmusic.TUNE_TYPES`), then augmented
# as the other segments. Aird's tunes carry no rhythm field, so the type is drawn among those its
# meter allows (`DANCE_TYPES_BY_METER`). Added after the third version's test result, when a
# test-like validation set (`realmusic.dance_validation`, O'Neill's dance tunes) showed the same
# failure (F 0.51 offline, 0.48 online: jigs at 3:2, reels at 1/3 or 2/3, beats on the off-beat)
# while the validation split scored 0.89: see docs/beat_tracking.md.
#
# A fifth segment (recipe v6, not in the shipped models: they read the first 2040 examples, which it
# leaves as they were), N_CUT_DANCE dance tunes counted in two: Aird's tunes in 4/4 or 2/2 typed
# Reel, Hornpipe or Clog, rendered with the half note as the beat (`realmusic.cut_time_beat`) at the
# type's tempo per half note. Why (found on validation with v5, results/tables/beat_meter_training_groups.md):
# the dance segment writes only 53 of its 480 tunes in cut time, while O'Neill's and Ryan's write
# their reels, hornpipes and clogs in 2/2 (29 of the test-like validation set's 48 tunes); a 4/4
# hornpipe counted in quarters at 150 BPM sounds like a 2/2 one counted in halves at 75, so the
# training split teaches the quarter as a hornpipe's beat, and v5's level chooser takes 9 of the 21
# cut-time hornpipes *of its own training split* at twice their tempo, as it does 7 of the 16
# test-like validation hornpipes.
N_MIXED = {"train": 900, "validation": 120}
N_SOLO = {"train": 300, "validation": 40}
N_METER = {"train": 360, "validation": 60}
N_DANCE = {"train": 480, "validation": 0}
N_CUT_DANCE = {"train": 240, "validation": 0}
N_EXAMPLES = {split: N_MIXED[split] + N_SOLO[split] + N_METER[split] + N_DANCE[split]
              + N_CUT_DANCE[split] for split in N_MIXED}
# Seed offsets of the solo, meter, dance and cut-time dance examples' generators.
SOLO_SEED_OFFSET = 100
METER_SEED_OFFSET = 200
DANCE_SEED_OFFSET = 300
CUT_DANCE_SEED_OFFSET = 400
# The cut-time segment's tune types and the meters (ABC M: without spaces) it reads.
CUT_DANCE_TYPES = ("Reel", "Hornpipe", "Clog")
CUT_DANCE_METERS = ("C", "4/4", "C|", "2/2")
# Dance segment: the training split's ABC collections (the validation split's dance tunes are
# `realmusic.dance_validation`, O'Neill's; the test set's are Ryan's Mammoth) and the tune types
# a meter allows (`M:` field, spaces removed).
DANCE_FILES = {"train": [f"airdsAirs/book{k}.abc" for k in range(1, 7)], "validation": []}
DANCE_TYPES_BY_METER = {"6/8": ("Jig",), "9/8": ("Jig",), "12/8": ("Jig",),
                        "2/2": ("Reel", "Hornpipe", "Clog"), "C|": ("Reel", "Hornpipe", "Clog"),
                        "2/4": ("Reel", "Hornpipe", "Clog"),
                        "4/4": ("Reel", "Hornpipe", "Strathspey"),
                        "C": ("Reel", "Hornpipe", "Strathspey")}
# Meter segment: share of compound-meter melodies (the rest simple and swung), share of solo
# examples, and the swing range (the off-beat eighth's delay, in beats; 1/6 is a triplet swing).
METER_COMPOUND_SHARE = 0.6
METER_SOLO_SHARE = 0.7
SWING_RANGE_BEATS = (0.06, 0.2)
SEEDS = {"train": 1, "validation": 2}
# Chord progressions (scale degrees in C major / A minor), one chord a bar.
PROGRESSIONS = [["C", "G", "Am", "F"], ["C", "F", "G", "C"], ["Am", "F", "C", "G"],
                ["C", "Am", "Dm", "G"], ["Am", "Dm", "E", "Am"], ["C", "C", "F", "G"],
                ["F", "G", "C", "Am"], ["Dm", "G", "C", "C"]]
# GM programs for melodies (piano, accordion, violin, flute, clarinet, sax, trumpet, guitar...).
MELODY_PROGRAMS = [0, 4, 21, 22, 24, 25, 40, 41, 56, 65, 68, 71, 73, 80, 105, 110]


def check_allowed(*names) -> None:
    """Raises MwError when a path or name belongs to the data kept for independent evaluation."""
    for name in names:
        low = str(name).lower()
        for bad in FORBIDDEN:
            if bad in low:
                raise MwError(f"{name} is kept for independent evaluation ({bad}): it may not be "
                              "used for training, validation or any choice")


def tools_missing() -> str | None:
    """Why examples cannot be rendered here, or None."""
    for tool, pkg in (("mma", "mma"), ("fluidsynth", "fluidsynth")):
        if shutil.which(tool) is None:
            return f"{tool} is not installed (apt-get install {pkg})"
    if not MMA_STDLIB.exists():
        return f"MMA's groove library is missing ({MMA_STDLIB})"
    for split, fonts in SOUNDFONTS.items():
        if not any(Path(f).exists() for f in fonts):
            return f"no soundfont for the {split} split (environment/apt.txt lists them)"
    return None


# -- MMA grooves ----------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Groove:
    style_file: str
    name: str
    beats_per_bar: int
    mma_per_beat: int = 1
    """MMA beats per labelled beat (3 for a 6/8 groove MMA counts in eighths)"""


def grooves(split: str) -> list[Groove]:
    """MMA grooves of one split: simple meters (2, 3 or 4 beats a bar), no intros or endings."""
    files = sorted(MMA_STDLIB.glob("*.mma"))
    out = []
    for i, path in enumerate(files):
        in_val = (i % VALIDATION_EVERY) == 2
        if (split == "validation") != in_val:
            continue
        time_sig, names = None, []
        for line in path.read_text(errors="replace").splitlines():
            m = re.match(r"^\s*Time\s+(\d+)", line, re.I)
            if m and time_sig is None:
                time_sig = int(m.group(1))
            m = re.match(r"^\s*DefGroove\s+(\S+)", line, re.I)
            if m:
                names.append(m.group(1))
        if time_sig not in (2, 3, 4):
            continue
        for n in names:
            if re.search(r"intro|end|fill|break", n, re.I):
                continue
            out.append(Groove(path.stem, n, time_sig))
    return out


def compound_grooves(split: str) -> list[Groove]:
    """Grooves of a split in compound meter (`Timesig 6 8`, 9/8, 12/8), their beat the dotted
    quarter: MMA counts either those beats (`Time 2` for 6/8: `mma_per_beat` 1) or the eighths
    (`Time 6`: `mma_per_beat` 3, every third MMA beat is a label beat)."""
    files = sorted(MMA_STDLIB.glob("*.mma"))
    out = []
    for i, path in enumerate(files):
        if (split == "validation") != ((i % VALIDATION_EVERY) == 2):
            continue
        text = path.read_text(errors="replace")
        sig = re.search(r"^\s*TimeSig\s+(\d+)\s*/?\s*8\b", text, re.I | re.M)
        time = re.search(r"^\s*Time\s+(\d+)", text, re.I | re.M)
        if not sig or not time or int(sig.group(1)) not in (6, 9, 12):
            continue
        eighths, mma_beats = int(sig.group(1)), int(time.group(1))
        if mma_beats not in (eighths // 3, eighths):
            continue
        for n in re.findall(r"^\s*DefGroove\s+(\S+)", text, re.I | re.M):
            if not re.search(r"intro|end|fill|break|metronome", n, re.I):
                out.append(Groove(path.stem, n, eighths // 3, mma_beats // (eighths // 3)))
    return out


def ensure_groove_database() -> None:
    """MMA needs its groove database (`mma -G`) once per installation."""
    if not (MMA_STDLIB / ".mmaDB").exists():
        proc = subprocess.run(["mma", "-G"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise MwError(f"mma -G failed (it writes {MMA_STDLIB}/.mmaDB; run it once as root): "
                          f"{proc.stderr.strip()[:300]}")


# -- melodies -------------------------------------------------------------------------------
def extract_melodies(split: str, meters: str = "simple") -> list[dict]:
    """Melodies of a split's collections in simple meters (`meters='simple'`: 2, 3 or 4 beats of
    1/den) or compound ones (`'compound'`: 6, 9 or 12 eighths or quarters, the dotted note a beat),
    transposed to C major / A minor, in beats from the first full bar:
    [{'id', 'beats_per_bar', 'notes': [[onset, dur, midi]], 'beats'}].
    Cached as JSON (parsing the corpus takes about a minute)."""
    if meters not in ("simple", "compound"):
        raise MwError(f"meters must be 'simple' or 'compound', not {meters!r}")
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    cache = CACHE_DIR / (f"melodies_{split}.json" if meters == "simple"
                         else f"melodies_{split}_{meters}.json")
    if cache.exists():
        return json.loads(cache.read_text())
    from music21 import corpus, interval, pitch

    out = []
    for name in MELODY_FILES[split]:
        check_allowed(name)
        if name.startswith(TEST_COLLECTION):
            raise MwError(f"{name} is in the test collection {TEST_COLLECTION}")
        parsed = corpus.parse(name)
        scores = list(parsed.scores) if hasattr(parsed, "scores") else [parsed]
        for k, score in enumerate(scores):
            try:
                mel = _melody_of(score, interval, pitch, compound=meters == "compound")
            except Exception:  # unparseable or unusual tunes are skipped
                mel = None
            if mel is not None:
                out.append({"id": f"{name}#{k}", **mel})
    cache.write_text(json.dumps(out))
    return out


def all_melodies(split: str) -> dict:
    """{id: melody} of a split, simple and compound meters."""
    return {m["id"]: m for kind in ("simple", "compound") for m in extract_melodies(split, kind)}


def _melody_of(score, interval, pitch, compound: bool = False):
    sigs = score.recurse().getElementsByClass("TimeSignature")
    if not sigs:
        return None
    ts = sigs[0]
    num, den = ts.numerator, ts.denominator
    if compound:
        if num not in (6, 9, 12) or den not in (4, 8):
            return None
        beat_ql, num = 3 * 4.0 / den, num // 3  # the dotted note is the beat
    else:
        if num not in (2, 3, 4) or den not in (2, 4, 8):  # simple meters only
            return None
        beat_ql = 4.0 / den
    try:
        score = score.expandRepeats()
    except Exception:
        pass
    key = score.analyze("key")
    tonic = "C" if key.mode == "major" else "A"
    shift = interval.Interval(key.tonic, pitch.Pitch(tonic)).semitones
    shift = ((shift + 6) % 12) - 6
    part = score.parts[0] if score.parts else score
    bar_ql = float(ts.barDuration.quarterLength)
    downbeat = 0.0
    for m in part.getElementsByClass("Measure"):
        if abs(float(m.duration.quarterLength) - bar_ql) < 1e-6:
            downbeat = float(m.offset)
            break
    notes = []
    for n in score.flatten().notes:
        off = (float(n.offset) - downbeat) / beat_ql
        if off < 0:
            continue
        midi = max(p.midi for p in n.pitches) + shift
        notes.append([round(off, 4), round(float(n.quarterLength) / beat_ql, 4), int(midi)])
    if len(notes) < 16:
        return None
    total = float(score.highestTime - downbeat) / beat_ql
    return {"beats_per_bar": num, "notes": notes, "beats": round(total, 3)}


# -- recipes --------------------------------------------------------------------------------
def make_recipe(split: str, index: int, groove_list, melody_list, rng, solo: bool = False) -> dict:
    """The random recipe of one example (everything needed to render it again); `solo`: the
    melody alone (drums and accompaniment silent)."""
    g = groove_list[int(rng.integers(len(groove_list)))]
    mels = [m for m in melody_list if (m["beats_per_bar"] == 3) == (g.beats_per_bar == 3)]
    lo, hi = TEMPO_RANGE_BPM
    tempo = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    change = None
    if rng.random() < 0.25:  # a tempo step at a bar line
        factor = float(np.exp(rng.uniform(np.log(0.8), np.log(1.25))))
        change = {"bar": int(rng.integers(3, 8)), "tempo_bpm": float(np.clip(tempo * factor, lo, hi))}
    # Stem levels (linear gain): each stem is silent with some probability; at least one sounds.
    while True:
        levels = {s: (0.0 if rng.random() < p else float(10 ** rng.uniform(-0.6, 0.0)))
                  for s, p in (("drums", 0.3), ("accompaniment", 0.2), ("melody", 0.3))}
        if solo:
            levels = {"drums": 0.0, "accompaniment": 0.0, "melody": float(10 ** rng.uniform(-0.6, 0.0))}
        if any(levels.values()):
            break
    fonts = [f for f in SOUNDFONTS[split] if Path(f).exists()] or SOUNDFONTS[split]
    extra = {"mma_per_beat": g.mma_per_beat} if g.mma_per_beat != 1 else {}
    return {**extra,
        "id": f"{split}{index:04d}", "split": split,
        "groove": g.name, "style_file": g.style_file, "beats_per_bar": g.beats_per_bar,
        "tempo_bpm": round(tempo, 3), "tempo_change": change,
        "progression": PROGRESSIONS[int(rng.integers(len(PROGRESSIONS)))],
        "melody": mels[int(rng.integers(len(mels)))]["id"] if mels else None,
        "melody_start_bar": int(rng.integers(0, 4)),
        "melody_transpose": int(rng.integers(-5, 7)),
        "melody_program": int(MELODY_PROGRAMS[int(rng.integers(len(MELODY_PROGRAMS)))]),
        "levels": levels,
        "soundfont": fonts[int(rng.integers(len(fonts)))],
        "seconds": EXAMPLE_S,
        "augment": augment_draw(rng),
    }


def augment_draw(rng) -> dict:
    """The random augmentation of one example (gain, EQ tilt, reverb, noise, mp3), see `augment`."""
    return {
        "gain_db": float(rng.uniform(-20, 0)),
        "tilt_db_per_oct": float(rng.uniform(-3, 3)),
        "reverb_mix": float(rng.uniform(0, 0.4)) if rng.random() < 0.5 else 0.0,
        "reverb_t60_s": float(rng.uniform(0.3, 2.0)),
        "noise_snr_db": float(rng.uniform(10, 40)) if rng.random() < 0.4 else None,
        "mp3_kbps": int(rng.choice([48, 64, 96, 128])) if rng.random() < 0.3 else None,
        "seed": int(rng.integers(2 ** 31)),
    }


def make_meter_recipe(split: str, index: int, groove_list, compound_list, melodies, compound_melodies,
                      rng) -> dict:
    """A recipe of the meter segment: a compound-meter melody (over a compound groove, or solo) or
    a swung simple-meter one, mostly solo (`METER_COMPOUND_SHARE`, `METER_SOLO_SHARE`)."""
    compound = bool(rng.random() < METER_COMPOUND_SHARE)
    solo = bool(rng.random() < METER_SOLO_SHARE) or (compound and not compound_list)
    grooves_here = compound_list if (compound and not solo) else groove_list
    rec = make_recipe(split, index, grooves_here, compound_melodies if compound else melodies, rng,
                      solo=solo)
    rec["melody_meter"] = "compound" if compound else "simple"
    rec["melody_swing"] = 0.0 if compound else round(float(rng.uniform(*SWING_RANGE_BEATS)), 4)
    return rec


def dance_tunes(split: str) -> list[tuple[str, int, tuple]]:
    """The dance segment's tune pool of a split: [(file, X number, allowed types)] of every tune
    whose meter `DANCE_TYPES_BY_METER` knows (read from the raw ABC text; fast)."""
    from mw_lib.music.realmusic import abc_tunes

    pool = []
    for name in DANCE_FILES[split]:
        check_allowed(name)
        if name.startswith(TEST_COLLECTION):
            raise MwError(f"{name} is in the test collection {TEST_COLLECTION}")
        for t in abc_tunes(name):
            types = DANCE_TYPES_BY_METER.get(t["meter"].replace(" ", ""))
            if types:
                pool.append((name, t["x"], types))
    return pool


def cut_time_tunes(split: str) -> list[tuple[str, int, tuple]]:
    """The cut-time segment's tune pool: [(file, X number, CUT_DANCE_TYPES)] of the split's dance
    collections' tunes in CUT_DANCE_METERS."""
    from mw_lib.music.realmusic import abc_tunes

    pool = []
    for name in DANCE_FILES[split]:
        check_allowed(name)
        for t in abc_tunes(name):
            if t["meter"].replace(" ", "") in CUT_DANCE_METERS:
                pool.append((name, t["x"], CUT_DANCE_TYPES))
    return pool


def make_dance_recipe(split: str, index: int, pool, rng, cut_time: bool = False) -> dict:
    """A recipe of the dance segment: one tune of the pool, a type its meter allows, a
    log-uniform tempo in that type's range, its swing, a GM instrument, a soundfont of the split,
    the augmentation."""
    from mw_lib.music.realmusic import TUNE_TYPES

    file, x, types = pool[int(rng.integers(len(pool)))]
    kind = types[int(rng.integers(len(types)))]
    lo, hi, swing = TUNE_TYPES[kind]
    tempo = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    fonts = [f for f in SOUNDFONTS[split] if Path(f).exists()] or SOUNDFONTS[split]
    return {"id": f"{split}{index:04d}", "split": split, "kind": "dance", "file": file, "x": int(x),
            "type": kind, "tempo_bpm": round(tempo, 3), "swing": swing,
            "program": int(MELODY_PROGRAMS[int(rng.integers(len(MELODY_PROGRAMS)))]),
            "soundfont": fonts[int(rng.integers(len(fonts)))], "seconds": EXAMPLE_S,
            "augment": augment_draw(rng), **({"cut_time": True} if cut_time else {})}


def midi_tempo(bpm: float) -> float:
    """The tempo MMA actually writes for `Tempo bpm`: it truncates the tempo to a whole BPM, and
    MIDI stores whole microseconds per quarter (65.864 -> 65.000065 BPM)."""
    return 60e6 / int(60e6 / int(bpm))


def beat_times(recipe: dict) -> tuple[np.ndarray, np.ndarray]:
    """(beats, downbeats) in seconds of a recipe's first `seconds` (exact, from the tempo map
    MMA writes: `midi_tempo` of the recipe's tempos)."""
    bpb = recipe["beats_per_bar"]
    mpb = recipe.get("mma_per_beat", 1)
    t1 = midi_tempo(recipe["tempo_bpm"] * mpb) / mpb
    change = recipe["tempo_change"]
    if change is not None:
        change = {**change, "tempo_bpm": midi_tempo(change["tempo_bpm"] * mpb) / mpb}
    n = int(recipe["seconds"] * TEMPO_RANGE_BPM[1] / 60.0) + 2 * bpb
    k = np.arange(n, dtype=float)
    if change is None:
        t = k * 60.0 / t1
    else:
        kc = change["bar"] * bpb
        t = np.where(k <= kc, k * 60.0 / t1, kc * 60.0 / t1 + (k - kc) * 60.0 / change["tempo_bpm"])
    keep = t < recipe["seconds"]
    beats = t[keep]
    return beats, beats[(np.arange(beats.size) % bpb) == 0]


def _mma_source(recipe: dict) -> str:
    bpb = recipe["beats_per_bar"]
    mpb = recipe.get("mma_per_beat", 1)
    bars = int(np.ceil(recipe["seconds"] * TEMPO_RANGE_BPM[1] / 60.0 / bpb)) + 2
    lines = [f"Tempo {recipe['tempo_bpm'] * mpb:.3f}", f"Groove {recipe['groove']}"]
    prog = recipe["progression"]
    change = recipe["tempo_change"]
    for b in range(bars):
        if change is not None and b == change["bar"]:
            lines.append(f"Tempo {change['tempo_bpm'] * mpb:.3f}")
        lines.append(f"{b + 1} {prog[b % len(prog)]}")
    return "\n".join(lines) + "\n"


def _midi(recipe: dict, melodies: dict, tmp: Path) -> Path:
    """The example's MIDI file: MMA's accompaniment with the melody added, stems scaled."""
    import mido

    ensure_groove_database()
    src = tmp / "song.mma"
    src.write_text(_mma_source(recipe))
    out = tmp / "song.mid"
    proc = subprocess.run(["mma", "-w", str(src), "-f", str(out)], capture_output=True, text=True)
    if proc.returncode != 0 or not out.exists():
        raise MwError(f"mma failed on groove {recipe['groove']}: {proc.stdout[-300:]} {proc.stderr[-300:]}")
    mid = mido.MidiFile(str(out))
    tempos = [60e6 / m.tempo for t in mid.tracks for m in t if m.type == "set_tempo"]
    mpb = recipe.get("mma_per_beat", 1)
    expected = [midi_tempo(recipe["tempo_bpm"] * mpb)] + (
        [midi_tempo(recipe["tempo_change"]["tempo_bpm"] * mpb)] if recipe["tempo_change"] else [])
    if not tempos or not np.allclose(sorted(set(np.round(tempos, 6))), sorted(set(np.round(expected, 6)))):
        raise MwError(f"MMA wrote tempos {tempos} for {recipe['id']}, the labels assume {expected}")
    lv = recipe["levels"]
    for track in mid.tracks:
        for msg in track:
            if msg.type == "note_on" and msg.velocity > 0:
                gain = lv["drums"] if msg.channel == DRUM_CHANNEL else lv["accompaniment"]
                msg.velocity = int(np.clip(round(msg.velocity * gain), 0, 127))
    mel = melodies.get(recipe["melody"]) if recipe["melody"] else None
    if mel is not None and lv["melody"] > 0:
        tpb = mid.ticks_per_beat * mpb  # MIDI ticks per labelled beat
        start = recipe["melody_start_bar"] * recipe["beats_per_bar"]
        events = []
        length = mel["beats"] if mel["beats"] > 0 else max(n[0] + n[1] for n in mel["notes"])
        need = recipe["seconds"] * TEMPO_RANGE_BPM[1] / 60.0 + 8
        shift = start
        while shift < need:
            swing = recipe.get("melody_swing", 0.0)
            for onset, dur, pitch in mel["notes"]:
                on = shift + onset
                if swing and abs(onset % 1.0 - 0.5) < 1e-6:  # a swung off-beat eighth
                    on += swing
                    dur = max(dur - swing, 0.1)
                p = int(np.clip(pitch + recipe["melody_transpose"] + 12 * (pitch < 55), 0, 127))
                vel = int(np.clip(round(100 * lv["melody"]), 1, 127))
                events.append((int(round(on * tpb)), 1, p, vel))
                events.append((int(round((on + max(min(dur, 4.0), 0.1) * 0.95) * tpb)), 0, p, 0))
            shift += np.ceil(length / recipe["beats_per_bar"]) * recipe["beats_per_bar"]
        events.sort(key=lambda e: (e[0], e[1]))
        track = mido.MidiTrack()
        track.append(mido.Message("program_change", channel=MELODY_CHANNEL,
                                  program=recipe["melody_program"], time=0))
        now = 0
        for tick, on, p, vel in events:
            track.append(mido.Message("note_on" if on else "note_off", channel=MELODY_CHANNEL,
                                      note=p, velocity=vel, time=tick - now))
            now = tick
        mid.tracks.append(track)
    path = tmp / "mixed.mid"
    mid.save(str(path))
    return path


def render(recipe: dict, melodies: dict) -> np.ndarray:
    """The example's audio: mono float32 at SR, `seconds` long, augmented."""
    check_allowed(recipe["soundfont"], recipe.get("melody") or "", recipe["groove"])
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        mid = _midi(recipe, melodies, tmp)
        wav = tmp / "out.wav"
        cmd = ["fluidsynth", "-ni", "-q", "-o", "synth.dynamic-sample-loading=1", "-g", "0.5", "-r", str(SR), "-F", str(wav),
               recipe["soundfont"], str(mid)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0 or not wav.exists():
            raise AudioError(f"fluidsynth failed on {recipe['id']}: {proc.stderr.strip()[:300]}")
        import soundfile as sf

        audio, sr = sf.read(str(wav), dtype="float32", always_2d=True)
        audio = audio.mean(axis=1)
        n = int(recipe["seconds"] * SR)
        audio = np.pad(audio[:n], (0, max(0, n - audio.size)))
        return augment(audio, recipe["augment"], tmp)


def augment(audio: np.ndarray, aug: dict, tmp: Path) -> np.ndarray:
    """Gain, spectral tilt, reverb, noise and lossy encoding of one example (seeded)."""
    rng = np.random.default_rng(aug["seed"])
    x = audio.astype(np.float64)
    peak = np.max(np.abs(x))
    if peak < 1e-6:
        return x.astype(np.float32)
    x = x / peak
    # Spectral tilt: a gain linear in log-frequency, applied in the frequency domain.
    spec = np.fft.rfft(x)
    f = np.fft.rfftfreq(x.size, 1.0 / SR)
    octaves = np.log2(np.maximum(f, 20.0) / 1000.0)
    spec *= 10 ** (aug["tilt_db_per_oct"] * octaves / 20.0)
    x = np.fft.irfft(spec, x.size)
    if aug["reverb_mix"] > 0:  # exponentially decaying noise impulse response
        n_ir = int(aug["reverb_t60_s"] * SR)
        ir = rng.standard_normal(n_ir) * np.exp(-6.9 * np.arange(n_ir) / n_ir)
        ir /= np.sqrt((ir ** 2).sum())
        wet = np.fft.irfft(np.fft.rfft(x, x.size + n_ir) * np.fft.rfft(ir, x.size + n_ir))[: x.size]
        x = (1 - aug["reverb_mix"]) * x + aug["reverb_mix"] * wet
    if aug["noise_snr_db"] is not None:
        noise = np.cumsum(rng.standard_normal(x.size)) * 0.02 + rng.standard_normal(x.size)
        noise -= np.convolve(noise, np.ones(256) / 256, mode="same")  # drop the random walk's drift
        p_sig = np.mean(x ** 2)
        noise *= np.sqrt(p_sig / max(np.mean(noise ** 2), 1e-12) / 10 ** (aug["noise_snr_db"] / 10))
        x = x + noise
    x = 0.9 * x / max(np.max(np.abs(x)), 1e-9) * 10 ** (aug["gain_db"] / 20.0)
    if aug["mp3_kbps"] is not None and shutil.which("ffmpeg"):
        import soundfile as sf

        src, enc, dec = tmp / "aug.wav", tmp / "aug.mp3", tmp / "aug_dec.wav"
        sf.write(src, x.astype(np.float32), SR, subtype="FLOAT")
        ok = subprocess.run(["ffmpeg", "-y", "-loglevel", "error", "-i", str(src), "-b:a",
                             f"{aug['mp3_kbps']}k", str(enc)], capture_output=True).returncode == 0
        ok = ok and subprocess.run(["ffmpeg", "-y", "-loglevel", "error", "-i", str(enc), "-ar",
                                    str(SR), "-ac", "1", str(dec)], capture_output=True).returncode == 0
        if ok:
            y, _ = sf.read(str(dec), dtype="float64")
            # mp3 encoders delay the signal; undo it by cross-correlation so the labels stay exact.
            lag = _delay(x, y)
            y = y[lag:] if lag >= 0 else np.pad(y, (-lag, 0))
            x = np.pad(y[: x.size], (0, max(0, x.size - y.size)))
    return x.astype(np.float32)


def _delay(ref: np.ndarray, y: np.ndarray, max_lag: int = 4000) -> int:
    n = min(ref.size, y.size, SR * 5)
    a, b = ref[:n], y[:n]
    spec = np.fft.rfft(b, 2 * n) * np.conj(np.fft.rfft(a, 2 * n))
    cc = np.fft.irfft(spec, 2 * n)
    cand = np.concatenate([cc[:max_lag], cc[-max_lag:]])
    lags = np.concatenate([np.arange(max_lag), np.arange(-max_lag, 0)])
    return int(lags[int(np.argmax(cand))])


# -- splits ---------------------------------------------------------------------------------
def recipes(split: str, n: int | None = None, seed: int | None = None) -> list[dict]:
    """The split's first n recipes (N_MIXED mixed, N_SOLO solo melodies, N_METER of the meter
    segment, `make_meter_recipe`, then N_DANCE dance tunes, `make_dance_recipe`, then N_CUT_DANCE
    dance tunes counted in two, `make_dance_recipe(cut_time=True)`): read from its committed
    manifest, or drawn anew when it holds fewer or another seed (drawing is deterministic, so
    the recipes a manifest already holds come out the same)."""
    n = N_EXAMPLES[split] if n is None else n
    seed = SEEDS[split] if seed is None else seed
    path = MANIFEST_DIR / f"{split}.json"
    held = []
    if path.exists():
        man = json.loads(path.read_text())
        if man["seed"] == seed:
            held = man["examples"][:n]
            if len(held) >= n:
                return held
    rng = np.random.default_rng(seed)
    gl = grooves(split)
    mels = extract_melodies(split)
    n_mixed = min(n, N_MIXED[split])
    n_solo = min(n, n_mixed + N_SOLO[split])
    out = [make_recipe(split, i, gl, mels, rng) for i in range(n_mixed)]
    solo_rng = np.random.default_rng(seed + SOLO_SEED_OFFSET)
    out += [make_recipe(split, i, gl, mels, solo_rng, solo=True) for i in range(n_mixed, n_solo)]
    n_meter = min(n, n_solo + N_METER[split])
    if n_meter > n_solo:
        meter_rng = np.random.default_rng(seed + METER_SEED_OFFSET)
        cl, cmels = compound_grooves(split), extract_melodies(split, "compound")
        out += [make_meter_recipe(split, i, gl, cl, mels, cmels, meter_rng)
                for i in range(n_solo, n_meter)]
    n_dance = min(n, n_meter + N_DANCE[split])
    if n_dance > n_meter:
        dance_rng = np.random.default_rng(seed + DANCE_SEED_OFFSET)
        pool = dance_tunes(split)
        if not pool:
            raise MwError(f"the {split} split has no dance tunes (DANCE_FILES)")
        out += [make_dance_recipe(split, i, pool, dance_rng) for i in range(n_meter, n_dance)]
    if n > n_dance:
        cut_rng = np.random.default_rng(seed + CUT_DANCE_SEED_OFFSET)
        pool = cut_time_tunes(split)
        if not pool:
            raise MwError(f"the {split} split has no tunes in {CUT_DANCE_METERS} (DANCE_FILES)")
        out += [make_dance_recipe(split, i, pool, cut_rng, cut_time=True) for i in range(n_dance, n)]
    # The recipes a shorter manifest holds are kept as written (a fresh draw can differ from
    # them in a float's last digit, which would change their cache keys).
    return held + out[len(held):]


def write_manifest(split: str, examples: list[dict], seed: int, path: Path | None = None) -> Path:
    path = path or MANIFEST_DIR / f"{split}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256(json.dumps(examples, sort_keys=True).encode()).hexdigest()[:16]
    path.write_text(json.dumps({"split": split, "seed": seed, "sr": SR, "sha256_16": digest,
                                "soundfonts": SOUNDFONTS[split], "melody_files": MELODY_FILES[split],
                                "dance_files": DANCE_FILES[split],
                                "styles": sorted({e["style_file"] for e in examples
                                                  if "style_file" in e}),
                                "examples": examples}, indent=0))
    return path


def example_features(recipe: dict, melodies: dict, cache_dir: Path = CACHE_DIR) -> dict:
    """Features and labels of one example, from the cache or rendered now:
    {'mel': (T, N_MELS) float16, 'beats': s, 'downbeats': s}."""
    from mw_lib.music.activation import FEATURE_VERSION, spectral_frames

    cache_dir.mkdir(parents=True, exist_ok=True)
    keyed = {**recipe, "features": FEATURE_VERSION}
    if recipe.get("kind") == "dance":  # its audio and labels are realmusic.render_tune's
        from mw_lib.music.realmusic import RENDER_VERSION

        keyed["render"] = RENDER_VERSION
    key = hashlib.sha256(json.dumps(keyed, sort_keys=True).encode()).hexdigest()[:16]
    path = cache_dir / f"{recipe['id']}_{key}.npz"
    if recipe.get("kind") == "dance":
        return _dance_features(recipe, path)
    # Labels are recomputed from the recipe on every read (they are exact and cheap; the cache
    # holds only what costs a rendering).
    beats, downbeats = beat_times(recipe)
    if path.exists():
        with np.load(path) as z:
            return {"mel": z["mel"], "beats": beats, "downbeats": downbeats}
    audio = render(recipe, melodies)
    mel = spectral_frames(audio, SR).astype(np.float16)
    np.savez(path, mel=mel)
    return {"mel": mel, "beats": beats, "downbeats": downbeats}


def _dance_features(recipe: dict, path: Path) -> dict:
    """A dance-segment example: rendered by `realmusic.render_tune`, augmented; its labels come
    from the score at rendering and are cached with the features."""
    from mw_lib.music.activation import spectral_frames
    from mw_lib.music.realmusic import render_tune

    if path.exists():
        with np.load(path) as z:
            return {"mel": z["mel"], "beats": z["beats"], "downbeats": z["downbeats"]}
    check_allowed(recipe["soundfont"], recipe["file"])
    r = render_tune(recipe, recipe["seconds"])
    if r["sr"] != SR:
        raise AudioError(f"{recipe['id']}: rendered at {r['sr']} Hz, expected {SR}")
    n = int(recipe["seconds"] * SR)
    audio = np.pad(r["audio"][:n], (0, max(0, n - r["audio"].size)))
    with tempfile.TemporaryDirectory() as tmpdir:
        audio = augment(audio, recipe["augment"], Path(tmpdir))
    mel = spectral_frames(audio, SR).astype(np.float16)
    np.savez(path, mel=mel, beats=r["beats"], downbeats=r["downbeats"])
    return {"mel": mel, "beats": r["beats"], "downbeats": r["downbeats"]}


def build_split(split: str, n: int | None = None, seed: int | None = None, workers: int = 2,
                cache_dir: Path = CACHE_DIR, manifest_path: Path | None = None,
                progress: bool = True) -> list[dict]:
    """Renders (or reads from the cache) every example of a split; writes its manifest.
    Returns [{'id', 'mel', 'beats', 'downbeats', 'recipe'}]."""
    reason = tools_missing()
    if reason:
        raise MwError(f"cannot build beat-training data: {reason}")
    seed = SEEDS[split] if seed is None else seed
    recs = recipes(split, n, seed)
    # A manifest that already holds these recipes (a longer one: a subset was asked for) is kept.
    path = Path(manifest_path) if manifest_path is not None else MANIFEST_DIR / f"{split}.json"
    held = json.loads(path.read_text()) if path.exists() else None
    if held is None or held.get("seed") != seed or held["examples"][:len(recs)] != recs:
        write_manifest(split, recs, seed, manifest_path)
    melodies = all_melodies(split) if len(recs) > N_MIXED[split] + N_SOLO[split] else \
        {m["id"]: m for m in extract_melodies(split)}
    from concurrent.futures import ProcessPoolExecutor

    from tqdm.auto import tqdm

    out = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        # Each task gets only its own melody (the whole dict is megabytes to pickle per task).
        futures = [pool.submit(example_features, r,
                               {r["melody"]: melodies[r["melody"]]} if r.get("melody") in melodies else {},
                               cache_dir) for r in recs]
        for r, fut in tqdm(zip(recs, futures), total=len(recs), desc=f"{split} examples",
                           disable=not progress):
            out.append({"id": r["id"], "recipe": r, **fut.result()})
    return out


# -- validation: the split and the test-like dance tunes ------------------------------------------
VALIDATION_SPLIT_SET = "validation split"
DANCE_VALIDATION_SET = "dance validation"
DANCE_VALIDATION_CACHE = CACHE_DIR / "dance_validation"


MIX_VALIDATION_SET = "meter-mix validation"
MIX_VALIDATION_CACHE = CACHE_DIR / "dance_validation_mix"
SECOND_SOURCE_VALIDATION_SET = "second-source validation"
SECOND_SOURCE_VALIDATION_CACHE = CACHE_DIR / "dance_validation_second_source"


def dance_validation_examples(n: int | None = None, progress: bool = True, mix: bool = False,
                              second_source: bool = False) -> list[dict]:
    """The test-like validation set (`realmusic.dance_validation`: O'Neill's dance tunes rendered
    as the test set is; with `mix`, the meter-mix set `realmusic.dance_validation_mix`; with
    `second_source`, the miscFolk tunes of `realmusic.dance_validation_second_source`) as
    examples: [{'id', 'mel', 'beats', 'downbeats' (empty: not labelled), 'set'}], features cached
    under DANCE_VALIDATION_CACHE (MIX_VALIDATION_CACHE, SECOND_SOURCE_VALIDATION_CACHE)."""
    from tqdm.auto import tqdm

    from mw_lib.music import realmusic
    from mw_lib.music.activation import FEATURE_VERSION, spectral_frames

    if mix and second_source:
        raise ValueError("dance_validation_examples: one set at a time (mix or second_source)")
    if mix:
        manifest, load, cache, name = (realmusic.mix_manifest, realmusic.dance_validation_mix,
                                       MIX_VALIDATION_CACHE, MIX_VALIDATION_SET)
    elif second_source:
        manifest, load, cache, name = (realmusic.second_source_manifest,
                                       realmusic.dance_validation_second_source,
                                       SECOND_SOURCE_VALIDATION_CACHE, SECOND_SOURCE_VALIDATION_SET)
    else:
        manifest, load, cache, name = (realmusic.validation_manifest, realmusic.dance_validation,
                                       DANCE_VALIDATION_CACHE, DANCE_VALIDATION_SET)
    entries = manifest()[: n or None]
    cache.mkdir(parents=True, exist_ok=True)
    out, missing = [], []
    for e in entries:
        key = hashlib.sha256(json.dumps({**e, "features": FEATURE_VERSION},
                                        sort_keys=True).encode()).hexdigest()[:16]
        path = cache / f"{e['id']}_{key}.npz"
        if path.exists():
            with np.load(path) as z:
                mel = z["mel"]
        else:
            missing.append(e["id"])
            mel = None
        out.append({"id": e["id"], "mel": mel, "beats": np.asarray(e["beat_times"]),
                    "downbeats": np.zeros(0), "set": name, "path": path})
    if missing:
        audio = {i: (a, sr) for i, a, sr, _ in load(len(entries))}
        for ex in tqdm(out, desc=f"{name} features", disable=not progress):
            if ex["mel"] is None:
                a, sr = audio[ex["id"]]
                ex["mel"] = spectral_frames(a, sr).astype(np.float16)
                np.savez(ex["path"], mel=ex["mel"])
    for ex in out:
        del ex["path"]
    return out


def validation_examples(n_split: int | None = None, n_dance: int | None = None,
                        progress: bool = True, n_mix: int = 0, n_second: int = 0) -> list[dict]:
    """Every validation example: the split's (`build_split('validation')`), unless n_dance is 0
    the test-like dance tunes (`dance_validation_examples`), when n_mix is not 0 the meter-mix
    tunes and when n_second is not 0 the second-source tunes (None: all); each has a `set`
    (VALIDATION_SPLIT_SET, DANCE_VALIDATION_SET, MIX_VALIDATION_SET or
    SECOND_SOURCE_VALIDATION_SET), and `set_balanced_mean` weighs the sets equally. The shipped
    models' choices were made before the meter-mix set existed (n_mix = 0) and the offline v8's
    before the second-source set existed (n_second = 0)."""
    out = [{**ex, "set": VALIDATION_SPLIT_SET}
           for ex in build_split("validation", n_split, progress=progress)]
    if n_dance != 0:
        out += dance_validation_examples(n_dance, progress=progress)
    if n_mix != 0:
        out += dance_validation_examples(n_mix, progress=progress, mix=True)
    if n_second != 0:
        out += dance_validation_examples(n_second, progress=progress, second_source=True)
    return out


def set_balanced_mean(values, examples) -> float:
    """The mean over validation sets of each set's mean value (each set counts equally, whatever
    its size): the score every choice on validation maximizes."""
    return float(np.mean(list(set_means(values, examples).values())))


def set_means(values, examples) -> dict:
    """{set: mean value} of validation examples, the sets in their first appearance's order (an
    example without a 'set' key belongs to the validation split)."""
    values = np.asarray(values, float)
    sets = np.array([ex.get("set", VALIDATION_SPLIT_SET) for ex in examples])
    return {s: float(values[sets == s].mean()) for s in dict.fromkeys(sets)}

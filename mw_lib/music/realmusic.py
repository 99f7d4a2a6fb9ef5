"""Real music with exact ground truth: public-domain dance tunes from the music21 corpus (Ryan's
Mammoth Collection, 1883: reels, jigs, hornpipes, clogs, strathspeys) rendered with a General MIDI
soundfont by FluidSynth; beats come from the score. Built on first use and cached under data/."""

from __future__ import annotations

import json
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
SR = 22050
EXCERPT_S = 30.0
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


def select_tunes(n: int = N_EXCERPTS, seed: int = SEED) -> list[dict]:
    """Chooses n tunes (types in turn) and a tempo for each so that together they span 60-200 BPM."""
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
        if by_type[t]:
            lo, hi, swing = TUNE_TYPES[t]
            k = sum(1 for c in chosen if c["type"] == t)
            # Tempos of a type spread over its range (golden-ratio sequence).
            tempo = lo + (hi - lo) * ((0.5 + 0.618034 * k) % 1.0)
            chosen.append({"file": by_type[t].pop(), "type": t, "tempo_bpm": round(float(tempo), 1),
                           "swing": swing, "program": PROGRAMS[len(chosen) % len(PROGRAMS)]})
        i += 1
    return chosen


def _score_events(file: str):
    """(notes [(offset_ql, dur_ql, [midi])], beat_ql, downbeat_ql, tune_ql, meter) of a tune."""
    from music21 import corpus

    score = corpus.parse(f"ryansMammoth/{file}")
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
    for m in part.getElementsByClass("Measure"):
        if abs(float(m.duration.quarterLength) - bar_ql) < 1e-6:
            downbeat = float(m.offset)
            break
    return notes, beat_ql, downbeat, float(score.highestTime), ts.ratioString


def build_excerpt(spec: dict, seconds: float = EXCERPT_S) -> dict:
    """Renders one tune to CACHE_DIR/<id>.wav; returns its manifest entry with the beats."""
    from music21 import instrument, note, chord, stream, tempo as m21tempo

    notes, beat_ql, downbeat, tune_ql, meter = _score_events(spec["file"])
    quarter_bpm = spec["tempo_bpm"] * beat_ql
    ql_needed = seconds * quarter_bpm / 60.0 + 4 * beat_ql
    loop_ql = np.ceil(tune_ql / beat_ql) * beat_ql
    part = stream.Part()
    inst = instrument.Instrument()
    inst.midiProgram = spec["program"]
    part.insert(0, inst)
    part.insert(0, m21tempo.MetronomeMark(number=quarter_bpm))
    shift, events = 0.0, 0
    while shift < ql_needed:
        for off, dur, pitches in notes:
            o = off + shift
            if spec["swing"] and abs(((o - downbeat) % 1.0) - 0.5) < 1e-6:  # swung off-beat eighths
                o += spec["swing"]
            el = note.Note(pitches[0]) if len(pitches) == 1 else chord.Chord(pitches)
            el.quarterLength = max(min(dur, 4.0), 0.125)
            part.insert(o, el)
            events += 1
        shift += loop_ql
    score = stream.Score([part])
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    out = CACHE_DIR / f"{spec['id']}.wav"
    with tempfile.TemporaryDirectory() as tmp:
        mid = Path(tmp) / "tune.mid"
        score.write("midi", fp=str(mid))
        wav = Path(tmp) / "tune.wav"
        cmd = ["fluidsynth", "-ni", "-g", "0.6", "-r", str(SR), "-F", str(wav), _soundfont(), str(mid)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0 or not wav.exists():
            raise AudioError(f"fluidsynth failed on {spec['file']}: {proc.stderr.strip()[:300]}")
        audio, sr = load_audio(wav)
    audio = audio[: int(seconds * sr)]
    audio = 0.9 * audio / max(float(np.max(np.abs(audio))), 1e-9)
    sf.write(out, audio, sr, subtype="PCM_16")
    # Beats from the score: every beat_ql from the (pickup-corrected) downbeat, looped.
    beat_s = 60.0 / spec["tempo_bpm"]
    first = downbeat * 60.0 / quarter_bpm
    k0 = int(np.ceil(-first / beat_s))
    beats = first + beat_s * np.arange(k0, k0 + int(seconds / beat_s) + 2)
    beats = beats[(beats >= 0) & (beats < seconds)]
    return {**spec, "meter": meter, "beat_ql": beat_ql, "seconds": seconds, "sr": sr,
            "beat_times": np.round(beats, 6).tolist()}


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


def manifest() -> list[dict]:
    """The committed manifest's excerpts."""
    if not MANIFEST_PATH.exists():
        raise AudioError(f"real-music manifest missing: {MANIFEST_PATH} (run build_manifest())")
    return json.loads(MANIFEST_PATH.read_text())["excerpts"]


def real_music(n: int | None = None):
    """The first n excerpts as [(id, audio, sr, beat_times)], rendering missing audio on first use."""
    entries = manifest()[: n or None]
    out = []
    for e in entries:
        path = CACHE_DIR / f"{e['id']}.wav"
        if not path.exists():
            reason = fluidsynth_available()
            if reason:
                raise AudioError(f"cannot render real music: {reason}")
            build_excerpt({k: e[k] for k in ("id", "file", "type", "tempo_bpm", "swing", "program")},
                          e["seconds"])
        audio, sr = load_audio(path)
        out.append((e["id"], audio, sr, np.asarray(e["beat_times"])))
    return out

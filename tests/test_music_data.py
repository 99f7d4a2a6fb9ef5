"""Music data: the synthesizer's ground truth, stand-ins, the real-music set, segments."""

import numpy as np
import pytest

from mw_lib.music import FPS, analyze, official_tempo, standin_track
from mw_lib.music.evaluate import score_beats
from mw_lib.music.realmusic import fluidsynth_available, manifest
from mw_lib.music.segments import SegmentSampler
from mw_lib.music.synth import STYLES, synthesize_track


@pytest.mark.parametrize("style", sorted(STYLES))
def test_synth_ground_truth_is_at_the_onsets(style):
    audio, sr, beats = synthesize_track(97.0, 8.0, seed=3, style=style, swing=0.15, drift=0.02)
    win = int(0.005 * sr)
    for b in beats:
        i = int(round(b * sr))
        before = np.sqrt(np.mean(audio[max(i - 2 * win, 0):i - win] ** 2)) if i > 2 * win else 0.0
        after = np.sqrt(np.mean(audio[i:i + win] ** 2))
        assert after > 1.5 * before + 1e-4, f"no onset at beat {b:.3f} s ({style})"


def test_synth_is_deterministic_and_follows_tempo_changes():
    a1, _, b1 = synthesize_track(120.0, 10.0, seed=9, tempo_changes=[(5.0, 90.0)])
    a2, _, b2 = synthesize_track(120.0, 10.0, seed=9, tempo_changes=[(5.0, 90.0)])
    np.testing.assert_array_equal(a1, a2)
    ibi = np.diff(b1)
    assert np.allclose(ibi[b1[1:] < 5.0], 0.5, atol=1e-3) and np.allclose(ibi[b1[:-1] > 5.0], 2 / 3, atol=1e-3)


def test_official_aist_tempos():
    assert official_tempo("mLO1") == 90.0 and official_tempo("mJB1") == 90.0
    assert official_tempo("mHO5") == 135.0 and official_tempo("mBR0") == 80.0


# The offline v9 level chooser (shipped 2026-12-24, chosen on validation) takes the mJB1 stand-in
# (beats at 181.8 BPM; AIST's official tempo for mJB1 is 90) at half tempo, 90.8 BPM, F 0.67: a
# regression on a stand-in, reported in README and docs/beat_tracking.md (the dance folds it to
# double time and meets its beats within 0.009 s). Strict, so a tracker that fixes it makes this
# test fail until the mark is removed.
HALVED = ("mJB1",)


@pytest.mark.parametrize("aist_id, bpm", [
    (a, b) if a not in HALVED else pytest.param(a, b, marks=pytest.mark.xfail(
        strict=True, reason="offline v9 takes the 181.8-BPM stand-in at half tempo"))
    for a, b in (("mLO1", 89.6), ("mJS4", 120.0), ("mJB1", 181.8))])
def test_paper_standins(aist_id, bpm):
    audio, sr, beats = standin_track(aist_id, cache=False)
    assert 60.0 / np.median(np.diff(beats)) == pytest.approx(bpm, rel=5e-3)
    feats = analyze(audio, sr)
    assert feats.tempo_bpm == pytest.approx(bpm, rel=0.01)
    assert score_beats(beats, feats.beat_times)["f_measure"] > 0.95


def test_real_music_manifest_spans_the_tempo_range():
    entries = manifest()
    tempos = [e["tempo_bpm"] for e in entries]
    assert len(entries) >= 20 and min(tempos) <= 70 and max(tempos) >= 190
    assert {"6/8"} & {e["meter"] for e in entries} and any(e["swing"] for e in entries)


@pytest.mark.skipif(fluidsynth_available() is not None, reason=f"{fluidsynth_available()}")
def test_real_music_renders_with_beats_on_notes():
    from mw_lib.music.realmusic import real_music

    (track_id, audio, sr, beats), = real_music(1)
    assert audio.size == pytest.approx(30.0 * sr, abs=sr * 0.05)
    from mw_lib.music.envelope import onset_envelope

    env = onset_envelope(audio, sr)  # the rendering is under test here, not a tracker
    idx = np.round(beats * FPS).astype(int)
    idx = idx[idx < env.size - 3]
    on = np.array([env[i - 2:i + 3].max() for i in idx])
    assert np.median(on) > 1.2 * np.median(env), f"{track_id}: beats not on note onsets"


def test_segments_are_cached_and_consistent(tmp_path, monkeypatch):
    import mw_lib.music.segments as seg

    monkeypatch.setattr(seg, "CACHE_DIR", tmp_path)
    tracks = []
    for i, bpm in enumerate([90.0, 128.0]):
        audio, sr, beats = synthesize_track(bpm, 15.0, seed=i)
        tracks.append((f"t{i}", audio, sr, beats))
    sampler = SegmentSampler(tracks, n=20, seed=1)
    assert sampler.path.exists()
    again = SegmentSampler(tracks, n=20, seed=1)
    s, s2 = sampler[3], again[3]
    np.testing.assert_array_equal(s["theta"], s2["theta"])
    assert s["theta"].shape == (10 * FPS,) and s["tempo_bpm"].shape == (10 * FPS,)
    # theta is 3 pi / 2 at the segment's beats.
    idx = np.round(s["beat_times"] * FPS).astype(int)
    idx = idx[idx < 10 * FPS]
    err = np.angle(np.exp(1j * (s["theta"][idx] - 1.5 * np.pi)))
    assert np.max(np.abs(err)) < 2 * np.pi * 0.006 / 0.45
    assert sampler.batch([0, 1, 2])["theta"].shape == (3, 10 * FPS)


def test_abc_tunes_read_x_rhythm_and_meter():
    from mw_lib.music.realmusic import abc_tunes

    tunes = abc_tunes("oneills1850/1176-1275.abc")
    assert [t["x"] for t in tunes][:2] == [1176, 1177]
    assert tunes[0]["rhythm"] == "reel" and tunes[0]["meter"] == "C|"
    with pytest.raises(Exception, match="no ABC file"):
        abc_tunes("oneills1850/none.abc")


def test_dance_validation_is_test_like_and_never_the_test_collection():
    from mw_lib.music.realmusic import TUNE_TYPES, validation_manifest

    entries = validation_manifest()
    assert len(entries) == 48
    assert all(e["file"].startswith("oneills1850/") for e in entries)
    assert {e["type"] for e in entries} == {"Jig", "Reel", "Hornpipe"}
    for e in entries:
        lo, hi, swing = TUNE_TYPES[e["type"]]
        assert lo <= e["tempo_bpm"] <= hi and e["swing"] == swing
        # Beats are the meter's beat at the entry's tempo.
        assert 60.0 / np.median(np.diff(e["beat_times"])) == pytest.approx(e["tempo_bpm"], rel=1e-4)
        assert e["beat_ql"] == {"6/8": 1.5, "2/2": 2.0, "2/4": 1.0, "4/4": 1.0}[e["meter"]]
    assert "/usr/share/sounds/sf2/FluidR3_GM.sf2" in {e["soundfont"] for e in entries}


def test_extended_test_set_continues_the_test_set_and_shares_no_title_with_training_or_validation():
    import json
    from pathlib import Path

    import music21

    from mw_lib.music import realmusic

    ext = json.loads(realmusic.EXTENDED_MANIFEST_PATH.read_text())["excerpts"]
    assert len(ext) == realmusic.EXTENDED_N
    test_files = [e["file"] for e in manifest()]
    assert not {e["file"] for e in ext} & set(test_files) and len({e["file"] for e in ext}) == len(ext)
    excluded = realmusic.training_and_validation_titles()
    root = Path(music21.__file__).parent / "corpus" / "ryansMammoth"
    assert not any(realmusic._file_titles(root / e["file"]) & excluded for e in ext)
    # the manifest is what the selection rule draws: the 24 first, then these, types in turn
    specs = realmusic.select_tunes(realmusic.N_EXCERPTS + len(ext), realmusic.SEED, excluded,
                                   keep_first=realmusic.N_EXCERPTS)
    assert [s["file"] for s in specs] == test_files + [e["file"] for e in ext]
    assert [s["tempo_bpm"] for s in specs[realmusic.N_EXCERPTS:]] == [e["tempo_bpm"] for e in ext]
    # an excluded title is skipped only after keep_first: the 24 are drawn whatever is excluded
    every = {t for f in test_files for t in realmusic._file_titles(root / f)}
    assert [s["file"] for s in realmusic.select_tunes(realmusic.N_EXCERPTS, realmusic.SEED, every,
                                                      keep_first=realmusic.N_EXCERPTS)] == test_files


@pytest.mark.skipif(fluidsynth_available() is not None, reason=f"{fluidsynth_available()}")
def test_render_tune_labels_bars_and_beats_from_the_score():
    from mw_lib.music.envelope import onset_envelope
    from mw_lib.music.realmusic import render_tune

    # A 6/8 jig at 100 dotted-quarter beats a minute: beats 0.6 s apart, a bar every 2 beats.
    spec = {"id": "t", "file": "oneills1850/0759-0810.abc", "x": 766, "tempo_bpm": 100.0,
            "swing": 0.0, "program": 0}
    r = render_tune(spec, seconds=10.0)
    assert r["meter"] == "6/8" and r["beat_ql"] == 1.5
    assert np.allclose(np.diff(r["beats"]), 0.6)
    assert np.allclose(np.diff(r["downbeats"]), 1.2) and set(r["downbeats"]) <= set(r["beats"])
    assert r["audio"].size == pytest.approx(10.0 * r["sr"], abs=r["sr"] * 0.05)
    env = onset_envelope(r["audio"], r["sr"])
    idx = np.round(r["beats"] * FPS).astype(int)
    idx = idx[(idx > 2) & (idx < env.size - 3)]
    assert np.median([env[i - 2:i + 3].max() for i in idx]) > 1.2 * np.median(env)


def test_onset_shares_of_a_hand_made_rhythm():
    from mw_lib.music.realmusic import onset_shares

    # Onsets (quarter lengths): on the quarter twice, an off-beat eighth, a sixteenth after a
    # dotted eighth, a triplet eighth; counted from a pickup downbeat at 0.5.
    s = onset_shares(np.array([0.0, 0.5, 1.0, 1.75, 2 + 1 / 3]) + 0.5, downbeat_ql=0.5)
    assert s["on_quarter"] == pytest.approx(2 / 5) and s["eighth_offbeat"] == pytest.approx(1 / 5)
    assert s["sixteenth_075"] == pytest.approx(1 / 5) and s["sixteenth_025"] == 0.0
    assert s["triplet"] == pytest.approx(1 / 5) and s["other"] == pytest.approx(0.0, abs=1e-12)
    assert s["dotted"] == pytest.approx(1 / 5)
    with pytest.raises(Exception, match="no note onsets"):
        onset_shares([])


def test_dot_eighth_pairs_dots_even_eighths_on_the_quarter_only():
    from mw_lib.music.realmusic import dot_eighth_pairs

    notes = [(0.0, 0.5, [60]), (0.5, 0.5, [62]), (1.0, 1.0, [64]), (2.5, 0.5, [65]), (3.0, 0.5, [67]),
             (3.5, 0.25, [69])]
    out = dot_eighth_pairs(notes)
    assert out[:2] == [(0.0, 0.75, [60]), (0.75, 0.25, [62])]
    assert out[2:] == notes[2:]  # a quarter, an off-beat pair start, an eighth before a sixteenth
    # Counted from a downbeat at 0.5, the pair starting at 2.5 is on the quarter.
    shifted = dot_eighth_pairs(notes, downbeat_ql=0.5)
    assert shifted[3] == (2.5, 0.75, [65]) and shifted[4] == (3.25, 0.25, [67])


def test_meter_mix_validation_covers_the_test_meters_without_its_tunes():
    """The committed meter-mix manifest is what `select_mix_tunes` draws: O'Neill's tunes of the
    meters each group names, none of the first test-like set's, none titled as a test tune, at
    the test types' tempo ranges and swing; the dotted group alone is played dotted."""
    from mw_lib.music.realmusic import (MIX_TYPES, TUNE_TYPES, abc_tunes, mix_manifest, select_mix_tunes,
                                        test_titles, validation_manifest, _normal_title)

    entries = mix_manifest()
    assert len(entries) == sum(t[3] for t in MIX_TYPES) == 60
    specs = select_mix_tunes()
    keys = ("id", "file", "x", "type", "tempo_bpm", "swing", "program", "soundfont", "dotted")
    assert [{k: e.get(k) for k in keys} for e in entries] == [{k: s.get(k) for k in keys} for s in specs]
    first = {(e["file"], e["x"]) for e in validation_manifest()}
    assert not first & {(e["file"], e["x"]) for e in entries}
    assert len({(e["file"], e["x"]) for e in entries}) == 60
    banned = test_titles()
    assert len(banned) >= 24  # every test tune has a title
    i = 0
    for kind, meters, rhythms, n, dotted in MIX_TYPES:
        for e in entries[i:i + n]:
            tune = next(t for t in abc_tunes(e["file"]) if t["x"] == e["x"])
            assert e["file"].startswith("oneills1850/") and "ryansMammoth" not in e["file"]
            assert tune["meter"].replace(" ", "") in meters and tune["rhythm"].strip() in rhythms
            assert _normal_title(tune["title"]) not in banned
            lo, hi, swing = TUNE_TYPES[kind]
            assert e["type"] == kind and lo <= e["tempo_bpm"] <= hi and e["swing"] == swing
            assert bool(e.get("dotted")) == dotted
            assert 60.0 / np.median(np.diff(e["beat_times"])) == pytest.approx(e["tempo_bpm"], rel=1e-4)
        i += n


@pytest.mark.skipif(fluidsynth_available() is not None, reason=f"{fluidsynth_available()}")
@pytest.mark.parametrize("which, feature_cache, audio_cache, manifest, set_name", [
    ("mix", "MIX_VALIDATION_CACHE", "MIX_CACHE_DIR", "mix_manifest", "MIX_VALIDATION_SET"),
    ("second_source", "SECOND_SOURCE_VALIDATION_CACHE", "SECOND_SOURCE_CACHE_DIR",
     "second_source_manifest", "SECOND_SOURCE_VALIDATION_SET")])
def test_each_extra_validation_set_is_a_set_of_its_own(tmp_path, monkeypatch, which, feature_cache,
                                                        audio_cache, manifest, set_name):
    """The meter-mix and second-source tunes render into their own caches and come back labelled
    with their own set name (so `set_balanced_mean` weighs each alone), from the cache the second time."""
    from mw_lib.music import beatdata, realmusic

    monkeypatch.setattr(beatdata, feature_cache, tmp_path / "features")
    monkeypatch.setattr(realmusic, audio_cache, tmp_path / "audio")
    entry = getattr(realmusic, manifest)()[0]
    ex, = beatdata.dance_validation_examples(1, progress=False, **{which: True})
    others = {beatdata.DANCE_VALIDATION_SET, beatdata.MIX_VALIDATION_SET,
              beatdata.SECOND_SOURCE_VALIDATION_SET} - {getattr(beatdata, set_name)}
    assert ex["set"] == getattr(beatdata, set_name) and ex["set"] not in others
    assert ex["id"] == entry["id"] and np.array_equal(ex["beats"], entry["beat_times"])
    assert ex["mel"].shape[0] == pytest.approx(entry["seconds"] * FPS, abs=2)
    assert (tmp_path / "audio" / f"{entry['id']}_r{realmusic.RENDER_VERSION}.wav").exists()
    again, = beatdata.dance_validation_examples(1, progress=False, **{which: True})  # from the cache
    assert np.array_equal(again["mel"], ex["mel"])
    with pytest.raises(ValueError, match="one set at a time"):
        beatdata.dance_validation_examples(1, progress=False, mix=True, second_source=True)


def test_second_source_validation_is_another_collection_drawn_per_meter_group():
    """The committed second-source manifest is what `select_second_source_tunes` draws: miscFolk
    tunes only (no O'Neill's, Ryan's or Aird's), first parts (X < 100), 24 per meter group, none
    titled as a test tune, each rendered as a type its meter allows at that type's tempo range
    and swing, the labels at the tempo asked for."""
    from mw_lib.music.beatdata import DANCE_TYPES_BY_METER
    from mw_lib.music.realmusic import (SECOND_SOURCE_FILES, SECOND_SOURCE_GROUPS, SECOND_SOURCE_PER_GROUP,
                                        TUNE_TYPES, abc_tunes, second_source_manifest,
                                        select_second_source_tunes, test_titles, _normal_title)

    entries = second_source_manifest()
    assert len(entries) == len(SECOND_SOURCE_GROUPS) * SECOND_SOURCE_PER_GROUP == 72
    keys = ("id", "file", "x", "type", "tempo_bpm", "swing", "program", "soundfont")
    assert [{k: e.get(k) for k in keys} for e in entries] == \
        [{k: s.get(k) for k in keys} for s in select_second_source_tunes()]
    assert len({(e["file"], e["x"]) for e in entries}) == 72
    banned = test_titles()
    for g, meters in enumerate(SECOND_SOURCE_GROUPS):
        for e in entries[g * SECOND_SOURCE_PER_GROUP:(g + 1) * SECOND_SOURCE_PER_GROUP]:
            assert e["file"] in SECOND_SOURCE_FILES and e["x"] < 100
            tune = next(t for t in abc_tunes(e["file"]) if t["x"] == e["x"])
            meter = tune["meter"].replace(" ", "")
            assert meter in meters and e["type"] in DANCE_TYPES_BY_METER[meter]
            assert _normal_title(tune["title"]) not in banned
            lo, hi, swing = TUNE_TYPES[e["type"]]
            assert lo <= e["tempo_bpm"] <= hi and e["swing"] == swing
            assert 60.0 / np.median(np.diff(e["beat_times"])) == pytest.approx(e["tempo_bpm"], rel=1e-4)


@pytest.mark.parametrize("bars,bar_ql,beat_ql,loop_ql,end_ql,beats,downbeats", [
    # 2/4 with a pickup of an eighth; a repeat's last bar (1.5) and the next pass's pickup (0.5)
    # make one bar: the pulse runs on unbroken.
    ([(0, .5), (.5, 2), (2.5, 2), (4.5, 1.5), (6, .5), (6.5, 2)], 2, 1, 100, 8.5,
     [.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5], [.5, 2.5, 4.5, 6.5]),
    # 2/2 (a beat is a half note) with a bar a quarter short: the next bar starts the new pulse.
    ([(0, 4), (4, 3), (7, 4)], 4, 2, 100, 11, [0, 2, 4, 6, 7, 9], [0, 4, 7]),
    # A quarter-long pickup played again after a full first ending: no beat of its own.
    ([(0, 4), (4, 1), (5, 4)], 4, 2, 100, 9, [0, 2, 5, 7], [0, 5]),
    # A bar looped every 4 quarters: the loop's padding continues the bar's pulse.
    ([(0, 2)], 2, 1, 4, 6, [0, 1, 2, 3, 4, 5], [0, 2, 4]),
    # A 7/8-long first bar in 4/4 is a pickup, counted back from its end.
    ([(0, 3.5), (3.5, 4)], 4, 1, 100, 7.5, [.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5], [3.5]),
])
def test_bar_beat_grid_follows_the_bars_as_played(bars, bar_ql, beat_ql, loop_ql, end_ql, beats, downbeats):
    from mw_lib.music.realmusic import bar_beat_grid

    got, down = bar_beat_grid(bars, bar_ql, beat_ql, loop_ql, end_ql)
    assert np.allclose(got, beats) and np.allclose(got[down], downbeats)


def test_quarter_phase_counts_from_the_latest_beat():
    from mw_lib.music.realmusic import quarter_phase

    assert np.allclose(quarter_phase([0.5, 2.5, 5.5, 6.0, 7.25], [0, 2, 5]), [0.5, 0.5, 0.5, 0.0, 0.25])


def test_labels_follow_a_transcription_that_loses_a_sixteenth():
    """Ryan's Mammoth's Mason's Cap Reel (2/4) loses a sixteenth where music21 expands its repeat:
    on one grid from the first bar, 16 % of the labelled beats had no note (and 60 % were more than
    70 ms off the beats read bar by bar); read bar by bar, every labelled beat starts a note."""
    from mw_lib.music import realmusic as rm

    spec = {"id": "t", "file": "MasonsCapReel.abc", "tempo_bpm": 172.3, "swing": 0.0, "program": 0}
    notes, beat_ql, _, tune_ql, _, bar_ql, bars = rm._score_events_and_bars(spec)
    assert any(abs(length - bar_ql) > 1e-6 for _, length in bars[1:])
    spq = 60.0 / (spec["tempo_bpm"] * beat_ql)
    beats_ql = rm.score_beat_times(spec, 30.0) / spq
    loop = np.ceil(tune_ql / beat_ql) * beat_ql
    onsets = np.concatenate([np.array([n[0] for n in notes]) + k * loop for k in range(3)])
    assert np.min(np.abs(beats_ql[:, None] - onsets[None]), axis=1).max() < 1e-6


def test_cached_labels_of_an_older_renderer_are_refused(tmp_path):
    from mw_lib.errors import AudioError
    from mw_lib.music import realmusic as rm

    entry = {**rm.manifest()[0], "render_version": 1}
    with pytest.raises(AudioError, match="relabel_manifest"):
        rm._load_entries([entry], tmp_path)

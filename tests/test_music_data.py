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


@pytest.mark.parametrize("aist_id, bpm", [("mLO1", 89.6), ("mJS4", 120.0),
                                          ("mJB1", 181.8)])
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

"""The neural beat tracker: the HMM against hand-built activations, the TCN's numpy, causal and
streaming forms against torch, the training data's labels and splits, and the shipped models
on synthesized music (never on the test or held-out music)."""

import json
import re
import subprocess
import sys

import mir_eval
import numpy as np
import pytest

from mw_lib.errors import CheckpointError, MwError, TempoError
from mw_lib.music import beatdata
from mw_lib.music.activation import ActivationModel, TCNConfig, build_torch_model, spectral_frames
from mw_lib.music.beat_hmm import BeatStateSpace, ForwardFilter, HMMConfig, tempo_candidates, viterbi
from mw_lib.music.neural import (CHECKPOINT_DIR, OnlineNeuralTracker, confidence_of, filter_track,
                                 online_tracker, tempo_of_beats, track_offline, viterbi_beats)
from mw_lib.music.train_beats import targets, timing_error


def pulse_activation(period, n=3000, first=13, noise=0.02, seed=0, jump_at=None, jump=0):
    """An activation with a peak every `period` frames (0.9 at the beat, 0.4 beside it)."""
    rng = np.random.default_rng(seed)
    act = np.full(n, 0.01) + noise * rng.random(n)
    beats = np.arange(first, n, period, dtype=float)
    if jump_at is not None:
        beats = np.where(beats >= jump_at, beats + jump, beats)
    for b in beats.astype(int):
        if 0 <= b < n:
            act[b] = 0.9
            for d in (-1, 1):
                if 0 <= b + d < n:
                    act[b + d] = max(act[b + d], 0.4)
    return np.clip(act, 0, 1), beats[beats < n]


# -- the HMM -------------------------------------------------------------------------------
def test_state_space_counts_and_transition_rows():
    sp = BeatStateSpace(HMMConfig(min_bpm=60, max_bpm=200))
    assert sp.intervals[0] == 30 and sp.intervals[-1] == 100  # 6000 / 200, 6000 / 60 frames
    assert sp.n_states == sum(range(30, 101))
    assert np.allclose(sp.trans.sum(axis=1), 1.0)
    assert np.all(sp.state_position[sp.first] == 0)
    # The beat region is centred on the beat: p = 0 is in it, the middle of the period is not.
    assert sp.beat_region[sp.first].all()
    assert not sp.beat_region[sp.first + sp.intervals // 2].any()


@pytest.mark.parametrize("period", [30, 47, 50, 83, 100])
def test_viterbi_puts_beats_on_the_peaks(period):
    act, beats = pulse_activation(period)
    frames, _ = viterbi(act, BeatStateSpace(HMMConfig()))
    assert np.array_equal(frames, beats.astype(int))


def test_timing_error_and_beat_offset():
    truth = [np.arange(0, 20, 0.5)]
    # Beats 12 ms early after 5 s (and wildly off before, which is skipped), one far miss.
    est = [np.concatenate([np.arange(0, 5, 0.5) + 0.2, np.arange(5, 20, 0.5) - 0.012, [7.25]])]
    assert timing_error(truth, est) == pytest.approx(-0.012)
    act = np.full(2000, 0.02)
    act[::50] = 1.0
    plain = viterbi_beats(act, HMMConfig())
    shifted = viterbi_beats(act, HMMConfig(beat_offset_s=0.012))
    assert np.allclose(shifted - plain, 0.012)
    assert np.allclose(filter_track(act, HMMConfig(beat_offset_s=-0.01))["beats"]
                       - filter_track(act, HMMConfig())["beats"], -0.01)


def test_forward_filter_finds_tempo_and_phase_and_stays_normalized():
    act, beats = pulse_activation(50)
    sp = BeatStateSpace(HMMConfig())
    f = ForwardFilter(sp)
    for a in act:
        alpha = f.step(a)
    assert alpha.sum() == pytest.approx(1.0)
    s = f.map_state()
    assert sp.state_interval[s] == 50
    assert sp.state_position[s] == (act.size - 1 - 13) % 50
    cands = tempo_candidates(f.tempo_posterior(), sp)
    assert cands[0]["bpm"] == pytest.approx(120.0) and cands[0]["weight"] > 0.5


def test_online_filter_relocks_after_a_phase_jump():
    # Half a period jump at frame 1500 (15 s): the reset probability lets the filter follow.
    act, beats = pulse_activation(50, n=3000, jump_at=1500, jump=25)
    out = filter_track(act, HMMConfig(reset=1e-4))
    late = beats[beats > 1500 + 300] / 100  # 3 s after the jump
    est = out["beats"]
    err = [np.min(np.abs(est - b)) for b in late]
    assert max(err) <= 0.02


def test_tempo_of_beats_averages_quantized_intervals():
    beats = np.round(np.arange(40) * (60 / 89.6) * 100) / 100  # 89.6 BPM on the 10-ms grid
    assert tempo_of_beats(beats) == pytest.approx(89.6, rel=0.002)


def test_confidence_is_the_activation_at_the_placed_beats():
    act = np.zeros(100)
    act[[10, 50]] = [0.8, 0.4]
    assert confidence_of(act, np.array([0.10, 0.51])) == pytest.approx(0.6)
    assert confidence_of(act, np.array([])) == 0.0


# -- the network ---------------------------------------------------------------------------
@pytest.mark.parametrize("causal,diff_input", [(False, False), (True, False), (False, True), (True, True)])
def test_numpy_inference_matches_torch(causal, diff_input):
    import torch

    cfg = TCNConfig(causal=causal, dropout=0.0, channels=8, n_blocks=5, diff_input=diff_input)
    net = build_torch_model(cfg).eval()
    x = np.random.default_rng(1).standard_normal((200, cfg.n_in)).astype(np.float32)
    with torch.no_grad():
        ref = net(torch.from_numpy(x.T[None]))[0].numpy().T
    assert np.allclose(ActivationModel.from_torch(cfg, net).logits(x), ref, atol=1e-4)


@pytest.mark.parametrize("diff_input", [False, True])
def test_causal_model_ignores_the_future_and_streams_exactly(diff_input):
    cfg = TCNConfig(causal=True, dropout=0.0, channels=8, n_blocks=5, diff_input=diff_input)
    m = ActivationModel.from_torch(cfg, build_torch_model(cfg))
    x = np.random.default_rng(2).standard_normal((150, cfg.n_in)).astype(np.float32)
    y = x.copy()
    y[100:] = 5.0  # change only the future of frame 99
    assert np.allclose(m.logits(x)[:100], m.logits(y)[:100])
    stream = m.stream()
    streamed = np.array([stream.step(f) for f in x])
    assert np.allclose(streamed, m.activations(x), atol=1e-5)
    offline = ActivationModel.from_torch(TCNConfig(dropout=0.0, channels=8, n_blocks=5),
                                         build_torch_model(TCNConfig(channels=8, n_blocks=5)))
    with pytest.raises(CheckpointError, match="causal"):
        offline.stream()


def test_model_save_load_roundtrip_and_missing_folder(tmp_path):
    cfg = TCNConfig(causal=True, channels=8, n_blocks=3)
    m = ActivationModel.from_torch(cfg, build_torch_model(cfg), {"seed": 1})
    m.save(tmp_path / "m")
    back = ActivationModel.load(tmp_path / "m")
    assert back.cfg == cfg and back.sidecar == {"seed": 1}
    x = np.random.default_rng(3).standard_normal((50, cfg.n_in)).astype(np.float32)
    assert np.allclose(back.logits(x), m.logits(x))
    with pytest.raises(CheckpointError, match="no beat activation model"):
        ActivationModel.load(tmp_path / "nothing")


def test_features_do_not_depend_on_the_sample_rate():
    t = np.arange(int(4 * 44100)) / 44100
    tone = (0.3 * np.sin(2 * np.pi * 440 * t) * (np.mod(t, 0.5) < 0.1)).astype(np.float32)
    a = spectral_frames(tone, 44100)
    b = spectral_frames(tone[::2], 22050)
    assert a.shape == b.shape
    loud = a > 0.5  # bands with signal (the floor sits at -1)
    assert np.median(np.abs(a[loud] - b[loud])) < 0.05  # under 1 dB


# -- the training data ---------------------------------------------------------------------
def test_widened_targets():
    y = targets(np.array([0.10, 0.505]), 100)
    assert y[10] == 1.0 and y[9] == 0.5 and y[11] == 0.5
    assert y[50] == 1.0 or y[51] == 1.0
    assert y.sum() == pytest.approx(4.0)


def test_beat_labels_follow_the_tempo_map():
    # MMA truncates tempos to whole BPM (120.7 plays at 120): the labels follow what it writes.
    rec = {"beats_per_bar": 4, "tempo_bpm": 120.7, "seconds": 10.0,
           "tempo_change": {"bar": 2, "tempo_bpm": 150.9}}
    assert beatdata.midi_tempo(65.864) == pytest.approx(65.000065, rel=1e-7)
    beats, downbeats = beatdata.beat_times(rec)
    # 8 beats at 0.5 s (bars 0 and 1), then 0.4 s from 4.0 s on.
    assert np.allclose(beats[:9], np.arange(9) * 0.5)
    assert np.allclose(beats[9:12], [4.4, 4.8, 5.2])
    assert np.allclose(downbeats[:4], [0.0, 2.0, 4.0, 5.6])
    assert beats[-1] < 10.0


def test_held_out_music_and_soundfonts_are_refused():
    for name in ("/usr/share/sounds/sf2/TimGM6mb.sf2", "supertux-data/music/x.ogg",
                 "/usr/share/games/openttd/baseset/openmsx/01.mid", "hedgewars-data"):
        with pytest.raises(MwError, match="independent evaluation"):
            beatdata.check_allowed(name)
    beatdata.check_allowed("/usr/share/sounds/sf2/FluidR3_GM.sf2")
    all_fonts = [f for fonts in beatdata.SOUNDFONTS.values() for f in fonts]
    assert not any("timgm" in f.lower() for f in all_fonts)
    # Training never hears the test set's soundfont or its tune collection.
    assert "/usr/share/sounds/sf2/FluidR3_GM.sf2" not in beatdata.SOUNDFONTS["train"]
    assert not any(f.startswith(beatdata.TEST_COLLECTION) for fs in beatdata.MELODY_FILES.values()
                   for f in fs)


@pytest.mark.skipif(not beatdata.MMA_STDLIB.exists(), reason="MMA is not installed")
def test_groove_styles_are_split_by_file():
    train = {g.style_file for g in beatdata.grooves("train")}
    val = {g.style_file for g in beatdata.grooves("validation")}
    assert train and val and not (train & val)
    assert all(g.beats_per_bar in (2, 3, 4) for g in beatdata.grooves("train"))


def test_shipped_manifests_are_split_by_source():
    man = {s: json.loads((beatdata.MANIFEST_DIR / f"{s}.json").read_text())
           for s in ("train", "validation")}
    assert not set(man["train"]["styles"]) & set(man["validation"]["styles"])
    melodies = {s: {e["melody"].split("#")[0] for e in m["examples"] if e.get("melody")}
                for s, m in man.items()}
    assert not melodies["train"] & melodies["validation"]
    # The dance segment's collection is a training one; the test-like validation tunes and the
    # validation melodies come from O'Neill's, the test set from Ryan's Mammoth.
    dance = {e["file"].split("/")[0] for e in man["train"]["examples"] if e.get("kind") == "dance"}
    validation = {m.split("/")[0] for m in melodies["validation"]}
    validation |= {e["file"].split("/")[0] for e in json.loads(
        (beatdata.MANIFEST_DIR / "dance_validation.json").read_text())["excerpts"]}
    assert not (dance | {m.split("/")[0] for m in melodies["train"]}) & validation
    assert beatdata.TEST_COLLECTION not in dance | validation
    fonts = {s: {e["soundfont"] for e in m["examples"]} for s, m in man.items()}
    assert "/usr/share/sounds/sf2/FluidR3_GM.sf2" not in fonts["train"]


@pytest.mark.skipif(beatdata.tools_missing() is not None, reason="mma / fluidsynth / soundfonts missing")
def test_a_rendered_example_has_onsets_on_its_labels(tmp_path):
    from mw_lib.music.envelope import onset_envelope

    rng = np.random.default_rng(5)
    rec = beatdata.make_recipe("validation", 0, [g for g in beatdata.grooves("validation")
                                                 if g.name == "68March"],
                               [], rng)
    rec.update(seconds=8.0, tempo_change=None, melody=None,
               levels={"drums": 1.0, "accompaniment": 0.5, "melody": 0.0},
               augment={**rec["augment"], "mp3_kbps": None, "noise_snr_db": None, "reverb_mix": 0.0})
    audio = beatdata.render(rec, {})
    beats, _ = beatdata.beat_times(rec)
    env = onset_envelope(audio, beatdata.SR)
    lags = np.arange(-10, 11)
    score = [env[np.clip(np.round(beats * 100).astype(int) + k, 0, env.size - 1)].mean() for k in lags]
    # The envelope (a 20-ms spectral difference) peaks 0-30 ms after each labelled beat.
    assert 0 <= lags[int(np.argmax(score))] <= 3


def test_compound_grooves_count_dotted_beats():
    # 6/8 grooves MMA counts in eighths (Time 6) have three MMA beats per labelled beat.
    for split in ("train", "validation"):
        for g in beatdata.compound_grooves(split):
            text = (beatdata.MMA_STDLIB / f"{g.style_file}.mma").read_text(errors="replace")
            assert re.search(r"TimeSig\s+(6|9|12)\s*/?\s*8", text, re.I)
            assert g.mma_per_beat in (1, 3) and g.beats_per_bar in (2, 3, 4)
    train = {g.style_file for g in beatdata.compound_grooves("train")}
    val = {g.style_file for g in beatdata.compound_grooves("validation")}
    assert not train & val


def test_labels_of_a_groove_counted_in_eighths():
    # 6/8 at 100 dotted-quarter BPM: MMA is told 300 eighths a minute; a beat every 0.6 s.
    rec = {"beats_per_bar": 2, "tempo_bpm": 100.0, "seconds": 6.0, "tempo_change": None,
           "mma_per_beat": 3}
    beats, downbeats = beatdata.beat_times(rec)
    assert np.allclose(beats, np.arange(10) * 0.6)
    assert np.allclose(downbeats, np.arange(5) * 1.2)
    # MMA truncates 100.4 * 3 = 301.2 to 301 eighths a minute, MIDI to whole microseconds an
    # eighth (199335): the beat is three of those.
    beats, _ = beatdata.beat_times({**rec, "tempo_bpm": 100.4})
    assert np.diff(beats)[0] == pytest.approx(3 * 199335e-6, rel=1e-9)


def test_compound_melodies_take_the_dotted_note_as_the_beat():
    music21 = pytest.importorskip("music21")
    from music21 import interval, pitch, stream

    part = music21.converter.parse("tinyNotation: 6/8 c8 d8 e8 f8 g8 a8 c'4. g4. c8 d8 e8 f8 g8 a8 "
                                  "c'4. g4. c8 d8 e8 f8 g8 a8 c'4. g4.")
    jig = stream.Score([part])
    assert beatdata._melody_of(jig, interval, pitch) is None  # not a simple meter
    mel = beatdata._melody_of(jig, interval, pitch, compound=True)
    assert mel["beats_per_bar"] == 2
    onsets = [n[0] for n in mel["notes"]]
    assert np.allclose(onsets[:7], [0, 1 / 3, 2 / 3, 1, 4 / 3, 5 / 3, 2], atol=1e-3)
    assert mel["notes"][6][1] == pytest.approx(1.0, abs=1e-3)  # the dotted quarter is one beat


@pytest.mark.skipif(beatdata.tools_missing() is not None, reason="mma / fluidsynth / soundfonts missing")
def test_meter_segment_recipes_and_swing(tmp_path):
    import mido

    recs = beatdata.recipes("validation")
    n0 = beatdata.N_MIXED["validation"] + beatdata.N_SOLO["validation"]
    meter = recs[n0:]
    assert len(meter) == beatdata.N_METER["validation"]
    assert {r["melody_meter"] for r in meter} == {"compound", "simple"}
    assert all(r["melody_swing"] == 0.0 for r in meter if r["melody_meter"] == "compound")
    assert all(beatdata.SWING_RANGE_BEATS[0] <= r["melody_swing"] <= beatdata.SWING_RANGE_BEATS[1]
               for r in meter if r["melody_meter"] == "simple")
    # The first two segments keep the recipes the second version trained on (no new keys).
    assert not any("melody_meter" in r for r in recs[:n0])
    # A swung melody: off-beat eighths land `melody_swing` beats late, on-beat notes on the beat.
    mel = {"id": "m", "beats_per_bar": 2, "beats": 4.0,
           "notes": [[0.0, 0.5, 60], [0.5, 0.5, 62], [1.0, 0.5, 64], [1.5, 0.5, 65],
                     [2.0, 1.0, 67], [3.0, 1.0, 67]] * 1}
    rec = {**meter[0], "melody": "m", "melody_start_bar": 0, "tempo_change": None, "tempo_bpm": 120.0,
           "groove": beatdata.grooves("validation")[0].name, "beats_per_bar": 2, "melody_swing": 0.15,
           "levels": {"drums": 0.0, "accompaniment": 0.0, "melody": 1.0}}
    rec.pop("mma_per_beat", None)
    mid = mido.MidiFile(str(beatdata._midi(rec, {"m": mel}, tmp_path)))
    t, ons = 0.0, []
    for msg in mid:
        t += msg.time
        if msg.type == "note_on" and msg.velocity > 0 and msg.channel == beatdata.MELODY_CHANNEL:
            ons.append(t)
    assert np.allclose(ons[:4], [0.0, (0.5 + 0.15) * 0.5, 0.5, (1.5 + 0.15) * 0.5], atol=2e-3)


# -- the shipped models on synthesized music -----------------------------------------------
# A shipped folder holds one network (weights.npz) or an ensemble (ensemble.json and members/);
# both have a sidecar.json.
shipped = pytest.mark.skipif(
    not all((CHECKPOINT_DIR / v / "sidecar.json").exists() for v in ("offline", "online")),
    reason="no shipped beat model")


def f_measure(ref, est):
    return mir_eval.beat.f_measure(mir_eval.beat.trim_beats(np.asarray(ref)),
                                   mir_eval.beat.trim_beats(np.asarray(est)))


@shipped
def test_shipped_sidecars_and_decoders():
    for variant in ("offline", "online"):
        side = json.loads((CHECKPOINT_DIR / variant / "sidecar.json").read_text())
        assert side["variant"] == variant
        if side.get("kind") == "beat_ensemble":  # each member is a trained network with its own sidecar
            for key in ("members", "n_train", "git_commit", "wall_clock_s", "chosen_by", "command"):
                assert key in side
            assert len(side["members"]) >= 2
            folders = [CHECKPOINT_DIR / variant / "members" / m["name"] for m in side["members"]]
        else:
            folders = [CHECKPOINT_DIR / variant]
        for folder in folders:
            member = json.loads((folder / "sidecar.json").read_text())
            assert member["tcn"]["causal"] == (variant == "online") and (folder / "weights.npz").is_file()
            for key in ("config", "seed", "git_commit", "frames_seen", "wall_clock_s", "validation_f",
                        "chosen_by", "train_manifest"):
                assert key in member
        hmm = json.loads((CHECKPOINT_DIR / variant / "hmm.json").read_text())
        assert "validation" in hmm["chosen_by"] and 0 < hmm["low_confidence"] < 1


@shipped
@pytest.mark.parametrize("bpm,style,variant", [
    (96.0, "house", "offline"), (96.0, "house", "online"), (96.0, "house", "causal"),
    (128.0, "hiphop", "offline"), (128.0, "hiphop", "online"), (128.0, "hiphop", "causal"),
    (175.0, "breakbeat", "offline"), (175.0, "breakbeat", "online"),
    (175.0, "breakbeat", "causal")])
def test_shipped_offline_and_online_on_standins(bpm, style, variant):
    """Slow house stand-ins (60-75 BPM) are a known regression, taken at double tempo: see
    tests/test_music_analysis.py."""
    from mw_lib.music.synth import synthesize_track

    audio, sr, truth = synthesize_track(bpm, 20.0, seed=3, style=style)
    if variant == "offline":
        off = track_offline(audio, sr)
        assert off.tempo_bpm == pytest.approx(bpm, rel=0.02)
        assert f_measure(truth, off.beat_times) > 0.9
        return
    # online: the shipped online tracker (what decoder.json names); causal: the causal TCN's.
    on = OnlineNeuralTracker(sr) if variant == "causal" else online_tracker(sr)
    n = int(0.02 * sr)
    for s in range(0, audio.size, n):
        on.push(audio[s:s + n], s / sr)
    assert f_measure(truth, on.announced_beats) > 0.85
    assert on.tempo_at(19.0) == pytest.approx(bpm, rel=0.03)


@shipped
def test_shipped_tracker_finds_no_beat_in_noise():
    from mw_lib.music import analyze

    for seed in range(3):
        noise = np.random.default_rng(seed).standard_normal(22050 * 8).astype(np.float32) * 0.1
        with pytest.raises(TempoError, match="no periodic beat"):
            analyze(noise, 22050)


@shipped
def test_beats_command_reports_confidence_and_candidates(tmp_path):
    import soundfile as sf

    from mw_lib.music.synth import synthesize_track

    audio, sr, truth = synthesize_track(110.0, 12.0, seed=4, style="house")
    path = tmp_path / "x.wav"
    sf.write(path, audio, sr)
    for extra in ([], ["--online"], ["--online", "--tracker", "ours-causal"],
                  ["--online", "--tracker", "ours-lookback"], ["--tracker", "classic"]):
        out = subprocess.run([sys.executable, "-m", "mw_lib", "beats", str(path), "--json", *extra],
                             capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        res = json.loads(out.stdout)
        assert res["tempo_bpm"] == pytest.approx(110.0, rel=0.03)
        if extra != ["--tracker", "classic"]:
            assert 0 < res["confidence"] <= 1
            assert res["tempo_candidates"][0]["bpm"] == pytest.approx(110.0, rel=0.05)
        # The metrical levels weighed (offline) or the level moves made (online), when the
        # shipped model has a chooser; a steady 110-BPM house track needs no move.
        if extra == [] and (CHECKPOINT_DIR / "offline" / "meter.json").exists():
            chosen = [lv for lv in res["metrical_levels"] if lv["chosen"]]
            assert len(chosen) == 1 and chosen[0]["bpm"] == pytest.approx(110.0, rel=0.05)
        if extra == ["--online"]:
            assert res["level_moves"] == [] or (CHECKPOINT_DIR / "online" / "meter.json").exists()
            shipped_decoder = json.loads((CHECKPOINT_DIR / "online" / "decoder.json").read_text())["decoder"]
            assert res["decoder"] == {"causal": "OnlineNeuralTracker", "heard": "OnlineNeuralTracker",
                                      "lookback": "OnlineLookbackTracker"}[shipped_decoder]
            assert res["heard_level"] == (shipped_decoder == "heard")
            if res["heard_level"]:  # the waits for late decodes lie within the longest block
                assert 0 <= res["decode_waits"]["max_ms"] <= res["max_block_ms"] + 1e-6
        if "ours-causal" in extra:
            assert res["decoder"] == "OnlineNeuralTracker" and not res["heard_level"]
        if "ours-lookback" in extra:
            assert res["decoder"] == "OnlineLookbackTracker"
    for name in ("ours-causal", "ours-lookback"):
        bad = subprocess.run([sys.executable, "-m", "mw_lib", "beats", str(path), "--tracker",
                              name, "--json"], capture_output=True, text=True)
        assert bad.returncode == 3 and "add --online" in bad.stderr
    bad = subprocess.run([sys.executable, "-m", "mw_lib", "beats", str(path), "--online",
                          "--tracker", "librosa", "--json"], capture_output=True, text=True)
    assert bad.returncode == 3 and "no online tracker" in bad.stderr


@pytest.mark.skipif(beatdata.tools_missing() is not None, reason="mma / fluidsynth / soundfonts missing")
def test_building_a_subset_keeps_the_longer_manifest(tmp_path):
    man = tmp_path / "validation.json"
    full = beatdata.recipes("validation")
    beatdata.write_manifest("validation", full, beatdata.SEEDS["validation"], man)
    before = man.read_text()
    # Two examples from the cache of the full split (rendered into tmp_path when not cached).
    beatdata.build_split("validation", 2, manifest_path=man, cache_dir=tmp_path / "cache", progress=False)
    assert man.read_text() == before


# -- the dance's tempo fold (tempo.DANCE_FMIN_HZ) -------------------------------------------------
def test_ideal_footfall_dt_max_hand_computed():
    """Tracked beats at 60 BPM against true beats at 120 BPM: stepping once a tracked beat misses
    every other true beat by half a tracked period (0.5 s); folded into [1.75, 4] Hz (double
    time) every true beat has a step on it. A 30-ms lag shows as 0.03 s."""
    from mw_lib.music.evaluate import ideal_footfall_dt_max

    tracked = np.arange(0.0, 20.0, 1.0)
    truth = np.arange(0.0, 20.0, 0.5)
    assert ideal_footfall_dt_max(tracked, truth, fmin_hz=1.0) == pytest.approx(0.5)
    assert ideal_footfall_dt_max(tracked, truth, fmin_hz=1.75) == pytest.approx(0.0, abs=1e-9)
    assert ideal_footfall_dt_max(tracked + 0.03, tracked, fmin_hz=1.0) == pytest.approx(0.03)
    assert ideal_footfall_dt_max(tracked[:2], truth, fmin_hz=1.0) == np.inf
    assert np.isnan(ideal_footfall_dt_max(tracked, truth[truth < 4], fmin_hz=1.0))


def test_dance_fmin_is_the_validation_choice():
    """The constant the dance folds with is the one the validation table chose."""
    import pandas as pd

    from mw_lib import RESULTS_DIR
    from mw_lib.music.tempo import DANCE_FMIN_HZ

    table = pd.read_csv(RESULTS_DIR / "tables" / "dance_fold_selection.csv")
    assert table["chosen"].sum() == 1
    assert float(table.loc[table["chosen"], "fmin_hz"].iloc[0]) == DANCE_FMIN_HZ


def test_music_bank_takes_one_fold_per_track():
    from mw_lib.music.bank import MusicBank

    tracks = [("a", np.arange(0, 10, 1.0), 10.0), ("b", np.arange(0, 10, 0.5), 10.0)]
    bank = MusicBank.from_tracks(tracks, fold=[2.0, 1.0])
    assert list(bank.folds) == [2.0, 1.0]
    # Both tracks then step at 2 Hz: track a gets a step between its beats (none after its last).
    steps_a = bank.beat_times[bank.beat_times < 10.0]
    steps_b = bank.beat_times[bank.beat_times >= 10.0] - 10.0
    np.testing.assert_allclose(steps_a, np.arange(0.0, 9.01, 0.5))
    np.testing.assert_allclose(steps_b, np.arange(0.0, 9.51, 0.5))
    with pytest.raises(ValueError, match="2 folds for 1 tracks"):
        MusicBank.from_tracks(tracks[:1], fold=[2.0, 1.0])


def test_dance_segment_recipes_follow_meter_and_type_ranges():
    from mw_lib.music.realmusic import TUNE_TYPES

    recs = beatdata.recipes("train")
    n0 = beatdata.N_MIXED["train"] + beatdata.N_SOLO["train"] + beatdata.N_METER["train"]
    dance = recs[n0:n0 + beatdata.N_DANCE["train"]]
    assert len(recs) == beatdata.N_EXAMPLES["train"]
    assert not any(r.get("cut_time") for r in dance)
    assert all(r["kind"] == "dance" and r["file"].startswith("airdsAirs/") for r in dance)
    assert not any("kind" in r for r in recs[:n0])  # the first three segments are unchanged
    assert {r["type"] for r in dance} == set(TUNE_TYPES)
    for r in dance:
        lo, hi, swing = TUNE_TYPES[r["type"]]
        assert lo <= r["tempo_bpm"] <= hi and r["swing"] == swing
        assert "FluidR3_GM.sf2" not in r["soundfont"]
    # A tune's type is one its meter allows.
    meters = {(t[0], t[1]): t[2] for t in beatdata.dance_tunes("train")}
    assert all(r["type"] in meters[(r["file"], r["x"])] for r in dance)


def test_cut_time_segment_counts_common_time_tunes_in_two_and_leaves_the_rest_as_it_was():
    """Recipe v6's fifth segment: dance tunes of Aird's in 4/4 or 2/2 typed Reel, Hornpipe or Clog,
    each with cut_time; the first 2040 recipes (the shipped models' training split) are the
    committed manifest's."""
    import json

    from mw_lib.music.realmusic import TUNE_TYPES, abc_tunes

    recs = beatdata.recipes("train")
    n1 = beatdata.N_EXAMPLES["train"] - beatdata.N_CUT_DANCE["train"]
    cut = recs[n1:]
    assert len(cut) == beatdata.N_CUT_DANCE["train"] == 240
    held = json.loads((beatdata.MANIFEST_DIR / "train.json").read_text())["examples"]
    assert recs[:2040] == held[:2040]
    meters = {(f, t["x"]): t["meter"].replace(" ", "") for f in beatdata.DANCE_FILES["train"]
              for t in abc_tunes(f)}
    assert all(r["kind"] == "dance" and r["cut_time"] is True for r in cut)
    assert {meters[(r["file"], r["x"])] for r in cut} <= set(beatdata.CUT_DANCE_METERS)
    assert {r["type"] for r in cut} == set(beatdata.CUT_DANCE_TYPES)
    for r in cut:
        lo, hi, swing = TUNE_TYPES[r["type"]]
        assert lo <= r["tempo_bpm"] <= hi and r["swing"] == swing
    assert len({r["id"] for r in recs}) == len(recs)


def test_cut_time_labels_the_half_note_of_a_common_time_tune():
    """A 4/4 tune counted in two: beats every half note at tempo_bpm per half note (so twice the
    interval of the same tune counted in quarters at that tempo), two beats a bar, each a beat of
    the quarter-note labelling; cut time in 6/8 is refused by name."""
    from mw_lib.errors import AudioError
    from mw_lib.music import realmusic

    spec = {"file": "airdsAirs/book1.abc", "x": next(t["x"] for t in realmusic.abc_tunes("airdsAirs/book1.abc")
                                                    if t["meter"].replace(" ", "") == "C"),
            "tempo_bpm": 80.0, "swing": 0.0, "program": 40}
    quarters = realmusic.score_beat_times(spec, 20.0)
    halves = realmusic.score_beat_times({**spec, "cut_time": True}, 20.0)
    assert np.median(np.diff(quarters)) == pytest.approx(60 / 80)
    assert np.median(np.diff(halves)) == pytest.approx(60 / 80)
    # At 80 half notes a minute the tune plays twice as fast: each half-note beat is a quarter-note
    # beat of the same tune at 160 quarters a minute.
    fast_quarters = realmusic.score_beat_times({**spec, "tempo_bpm": 160.0}, 20.0)
    assert np.isin(np.round(halves, 6), np.round(fast_quarters, 6)).all()
    assert halves.size == pytest.approx(fast_quarters.size / 2, abs=1)
    jig = {"file": "airdsAirs/book1.abc", "x": next(t["x"] for t in realmusic.abc_tunes("airdsAirs/book1.abc")
                                                   if t["meter"].replace(" ", "") == "6/8"),
           "tempo_bpm": 80.0, "swing": 0.0, "program": 40, "cut_time": True}
    with pytest.raises(AudioError, match="cut_time needs a tune in 4/4 or 2/2, this one is in 6/8"):
        realmusic.score_beat_times(jig, 10.0)


def test_set_balanced_mean_weighs_each_validation_set_equally():
    examples = [{"set": "a"}] * 3 + [{"set": "b"}]
    assert beatdata.set_balanced_mean([1.0, 1.0, 1.0, 0.0], examples) == pytest.approx(0.5)
    assert beatdata.set_means([1.0, 0.5, 0.0, 0.2], examples) == pytest.approx({"a": 0.5, "b": 0.2})
    assert beatdata.set_balanced_mean([0.2, 0.4], [{}, {}]) == pytest.approx(0.3)  # one set: its mean


def test_choose_with_margin_keeps_the_incumbent_unless_a_challenger_gains_the_margin():
    """The shipping rule of a costlier candidate (v7, v8): the highest validation F, except that
    the incumbent stays unless a challenger beats it by at least the margin."""
    from mw_lib.music.train_beats import choose_with_margin

    assert choose_with_margin({"v6": 0.80, "v7": 0.82}) == "v7"
    assert choose_with_margin({"v6": 0.80, "v7": 0.809}, "v6", 0.01) == "v6"
    assert choose_with_margin({"v6": 0.80, "v7": 0.8105}, "v6", 0.01) == "v7"
    # the best challenger decides; a lower one does not count
    assert choose_with_margin({"v7": 0.80, "a": 0.805, "b": 0.79}, "v7", 0.01) == "v7"
    assert choose_with_margin({"v7": 0.80, "a": 0.805, "b": 0.83}, "v7", 0.01) == "b"
    # the incumbent itself best: it stays at any margin
    assert choose_with_margin({"v7": 0.9, "a": 0.8}, "v7", 0.5) == "v7"
    # ties go to the earlier name
    assert choose_with_margin({"a": 0.8, "b": 0.8}) == "a"
    with pytest.raises(ValueError, match="incumbent 'v9' is not a candidate"):
        choose_with_margin({"v6": 0.8}, "v9", 0.01)
    with pytest.raises(ValueError, match="margin must be >= 0"):
        choose_with_margin({"v6": 0.8}, "v6", -0.1)
    with pytest.raises(ValueError, match="no candidates"):
        choose_with_margin({})

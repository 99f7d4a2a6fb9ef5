"""The metrical-level chooser (`mw_lib.music.meter`): candidate features against hand-built
activations, the grid fit, the conditional logistic fit, persistence and its errors, and the
offline and online decoders moving to the level a chooser picks."""

import numpy as np
import pytest

from mw_lib.errors import CheckpointError
from mw_lib.music import meter
from mw_lib.music.beat_hmm import HMMConfig
from mw_lib.music.envelope import FPS
from mw_lib.music.neural import CHECKPOINT_DIR, filter_track, offline_beats


def hornpipe_activation(period=74, n=3000, first=10, sub=0.6):
    """Peaks every `period` frames (0.9) with a weaker one (`sub`) half-way between: a tune whose
    half-beat draws almost the beat's activation (the hornpipe failure)."""
    act = np.full(n, 0.01)
    beats = np.arange(first, n, period)
    halves = beats + period // 2
    for centre, peak in ((beats, 0.9), (halves[halves < n], sub)):
        for d in (-1, 1):  # peaks three frames wide, as the network's are
            side = centre + d
            act[side[(side >= 0) & (side < n)]] = 0.4
        act[centre] = peak
    return act, beats


def flat_features(n):
    return np.zeros((n, 64), np.float32)


def chooser_preferring(feature: str, sign: float = 1.0) -> meter.MeterChooser:
    """A hand-set chooser whose score is sign x one standardized feature."""
    w = np.zeros(len(meter.FEATURES))
    w[meter.FEATURES.index(feature)] = sign
    return meter.MeterChooser(w, np.zeros(len(w)), np.ones(len(w)), l2=0.0)


def test_features_measure_the_subdivision_by_hand():
    act, beats = hornpipe_activation(period=80, sub=0.45)
    act[act == 0.4] = 0.01  # single-frame peaks: the +-2-frame reads see the peak values alone
    onset = np.ones_like(act)
    f = meter.candidate_features(beats, -100.0, -90.0, 1.0, act, np.zeros_like(act), onset)
    named = dict(zip(meter.FEATURES, f))
    eps = meter.EPS
    assert named["log_act_beat"] == pytest.approx(np.log(0.9 + eps))
    # Beat against half-beat: 0.9 against 0.45; thirds and quarters fall on the 0.01 floor
    # (quarters: the half-beat is one of the three positions, so their mean is (0.01+0.45+0.01)/3).
    assert named["act_vs_half"] == pytest.approx(np.log(0.9 + eps) - np.log(0.45 + eps))
    assert named["act_vs_thirds"] == pytest.approx(np.log(0.9 + eps) - np.log(0.01 + eps))
    assert named["act_vs_quarters"] == pytest.approx(np.log(0.9 + eps) - np.log(0.47 / 3 + eps))
    assert named["onset_vs_half"] == pytest.approx(0.0)
    assert named["log2_bpm"] == pytest.approx(np.log2(75.0 / 120.0))
    assert named["loglik_rate"] == pytest.approx(-10.0 / act.size * FPS)
    assert named["abs_log2_ratio"] == 0.0


def test_candidates_cover_the_related_levels_inside_the_tempo_range():
    act, beats = hornpipe_activation(period=74)
    cands = meter.candidates(act, np.zeros_like(act), flat_features(act.size), HMMConfig())
    # The free decode takes every peak (the half-beats too): 162 BPM, twice the true 81 BPM.
    free = next(c for c in cands if c["ratio"] == 1.0)
    assert free["bpm"] == pytest.approx(2 * 6000 / 74, rel=0.02)
    ratios = [c["ratio"] for c in cands]
    assert 0.5 in ratios and 3.0 not in ratios  # 486 BPM is outside 55-215
    half = next(c for c in cands if c["ratio"] == 0.5)
    # Held at half the tempo, the decode puts its beats on the strong peaks only.
    assert np.all(np.isin(half["beats_f"], beats))
    assert all(np.isfinite(c["features"]).all() for c in cands)


def test_best_grid_finds_period_phase_and_grid_candidates_follow_the_tempo():
    act, beats = hornpipe_activation(period=60, n=800, first=23, sub=0.05)
    gain = np.log(np.clip(act, 1e-6, 1)) - np.log((1 - np.clip(act, 1e-6, 1 - 1e-6)) / 15)
    _, phase = meter.best_grid(gain, 60.0)
    assert phase == 23
    cands = meter.grid_candidates(act, np.zeros_like(act), np.ones_like(act), 100.0, HMMConfig())
    one = next(c for c in cands if c["ratio"] == 1.0)
    assert np.array_equal(one["beats_f"], beats)
    assert one["bpm"] == pytest.approx(100.0)


def test_fit_learns_to_pick_the_labelled_candidate():
    rng = np.random.default_rng(0)
    k = len(meter.FEATURES)
    groups, labels = [], []
    for _ in range(200):
        g = rng.normal(size=(5, k))
        groups.append(g)
        labels.append(int(np.argmax(g[:, 0] - g[:, 3])))  # the rule to learn
    chooser = meter.fit(groups, labels, l2=1e-4)
    test = [rng.normal(size=(5, k)) for _ in range(100)]
    right = [int(np.argmax(chooser.scores([{"features": r} for r in g])))
             == int(np.argmax(g[:, 0] - g[:, 3])) for g in test]
    assert np.mean(right) > 0.9
    with pytest.raises(ValueError, match="no labelled examples"):
        meter.fit([], [], 1.0)


def test_labelled_keeps_sets_that_reach_the_label_f():
    f = np.zeros(len(meter.FEATURES))
    sets = [[{"features": f, "f": 0.3}, {"features": f, "f": 0.9}],
            [{"features": f, "f": 0.5}, {"features": f, "f": 0.6}], []]
    xs, ys = meter.labelled(sets)
    assert len(xs) == 1 and ys == [1]


def test_window_f_by_hand():
    truth = np.arange(0.0, 10.0, 0.5)
    est = np.concatenate([np.arange(2.0, 8.0, 0.5) + 0.03, [4.25]])
    # In [2, 8]: 13 true beats, 12 estimates hit (8.03 is outside), plus one miss.
    p, r = 12 / 13, 12 / 13
    assert meter.window_f(truth, est, 2.0, 8.0) == pytest.approx(2 * p * r / (p + r))
    assert meter.window_f(truth, [], 2.0, 8.0) == 0.0


def test_chooser_round_trips_and_refuses_other_features(tmp_path):
    c = chooser_preferring("abs_log2_ratio", -1.0)
    c.record = {"variant": "offline"}
    c.save(tmp_path)
    back = meter.MeterChooser.load(tmp_path)
    assert np.array_equal(back.weights, c.weights) and back.record["variant"] == "offline"
    assert meter.MeterChooser.load(tmp_path / "nowhere") is None
    text = (tmp_path / "meter.json").read_text().replace('"loglik_rate"', '"old_feature"')
    (tmp_path / "meter.json").write_text(text)
    with pytest.raises(CheckpointError, match="refit it"):
        meter.MeterChooser.load(tmp_path)


def test_offline_decoder_moves_to_the_level_the_chooser_picks():
    act, beats = hornpipe_activation(period=74)
    act2 = np.stack([act, np.zeros_like(act)], axis=1)
    free = offline_beats(act2, flat_features(act.size), HMMConfig())
    slow = offline_beats(act2, flat_features(act.size), HMMConfig(),
                         chooser_preferring("log2_ratio", -1.0))
    assert np.median(np.diff(free)) == pytest.approx(0.37, abs=0.011)
    assert np.allclose(slow, beats[(beats >= slow[0] * FPS - 1)][: slow.size] / FPS, atol=0.011)


def test_online_filter_moves_to_the_chosen_level_and_stays_causal():
    act, beats = hornpipe_activation(period=74, n=2500)
    down, feats = np.zeros_like(act), flat_features(act.size)
    plain = filter_track(act, HMMConfig())
    assert 6000 / np.median(plain["interval"][-500:]) == pytest.approx(162, rel=0.03)
    moved = filter_track(act, HMMConfig(), chooser_preferring("log2_ratio", -1.0), down, feats)
    # Two checks agree (8 s of frames, then 1 s apart): moved at 9 s, on the strong peaks after.
    assert np.median(moved["interval"][-500:]) == pytest.approx(74, abs=1)
    late = moved["beats"][moved["beats"] > 12.0]
    assert np.all(np.min(np.abs(late[:, None] - beats[None, :] / FPS), axis=1) <= 0.021)
    # Causal: a different future changes nothing before it.
    poisoned = act.copy()
    poisoned[1800:] = np.random.default_rng(1).random(700)
    early = filter_track(poisoned, HMMConfig(), chooser_preferring("log2_ratio", -1.0), down, feats)
    assert np.array_equal(early["interval"][:1800], moved["interval"][:1800])
    with pytest.raises(ValueError, match="downbeat activation and the input features"):
        filter_track(act, HMMConfig(), chooser_preferring("log2_ratio", -1.0))


def _moves(check, n=2500):
    """Frames and ratios of the level check's moves over the hornpipe activation, the chooser
    preferring the slower level by exactly 1 nat per halving (score -log2 r)."""
    from mw_lib.music.neural import ForwardFilter, LevelCorrector, state_space

    act, _ = hornpipe_activation(period=74, n=n)
    feats = flat_features(act.size)
    sp = state_space(HMMConfig())
    filt, level = ForwardFilter(sp), LevelCorrector(chooser_preferring("log2_ratio", -1.0), sp, check)
    for t, a in enumerate(act):
        filt.step(a)
        level.step(filt, a, 0.0, feats[t])
    return level.moves


def test_online_check_rules_move_when_the_evidence_says_so():
    # Checks at frames 799, 899, 999, ... (the window filled, then every second). Per check the
    # half level leads the current one by log p(1/2) - log p(1) = 1 nat (the softmax of -log2 r).
    assert _moves(meter.OnlineCheck()) == [(899, 0.5)]                    # two picks in a row
    assert _moves(meter.OnlineCheck(window_s=12.0)) == [(1299, 0.5)]      # 12 s of frames first
    # Evidence summed without forgetting: leads 1, 2, 3 nats; margin 2.5 is passed at the third.
    assert _moves(meter.OnlineCheck(memory_s=1e6, margin_nats=2.5)) == [(999, 0.5)]
    assert _moves(meter.OnlineCheck(memory_s=1e6, margin_nats=0.5)) == [(799, 0.5)]
    # Forgetting with memory 1 s: leads 1, 1 + e^-1 = 1.37, 1.50, ... -> 1.58; margin 1.5 is
    # passed at the third check, margin 1.6 never.
    assert _moves(meter.OnlineCheck(memory_s=1.0, margin_nats=1.5)) == [(999, 0.5)]
    assert _moves(meter.OnlineCheck(memory_s=1.0, margin_nats=1.6)) == []


def test_online_check_round_trips_in_meter_json_and_bad_values_fail_clearly(tmp_path):
    c = chooser_preferring("abs_log2_ratio", -1.0)
    assert c.online_check == meter.OnlineCheck()  # none stored: the old rule
    c.save(tmp_path)
    assert "online_check" not in (tmp_path / "meter.json").read_text()
    assert meter.MeterChooser.load(tmp_path).check is None
    c.check = meter.OnlineCheck(window_s=16.0, memory_s=10.0, margin_nats=2.0)
    c.save(tmp_path)
    back = meter.MeterChooser.load(tmp_path)
    assert back.online_check == c.check and "online_check" not in back.record
    text = (tmp_path / "meter.json").read_text().replace('"margin_nats": 2.0', '"margin_nats": -1')
    (tmp_path / "meter.json").write_text(text)
    with pytest.raises(CheckpointError, match="online_check .* is not a valid meter.OnlineCheck"):
        meter.MeterChooser.load(tmp_path)
    with pytest.raises(ValueError, match="window_s >= 2"):
        meter.OnlineCheck(window_s=1.0)
    assert [meter.grid_periods(w) for w in (4.0, 8.0, 12.0, 16.0, 24.0)] == [9, 9, 15, 19, 27]


def test_longer_windows_fit_the_right_grid():
    # A 24-s window of peaks every 74.3 frames, the tracker's tempo 0.3 % off: the 9 periods of
    # an 8-s window (1 % apart) drift up to 6 frames off the peaks over 32 beats; the 27 that
    # grid_periods gives a 24-s window land on every peak within a frame.
    period, n = 74.3, 2400
    beats = np.round(10 + np.arange(0, (n - 10) / period) * period).astype(int)
    act = np.full(n, 0.01)
    act[beats] = 0.9

    def worst_miss(n_periods):
        grid = meter.grid_candidates(act, np.zeros(n), np.ones(n), 6000 / period * 1.003,
                                     HMMConfig(), ratios=(1.0,), n_periods=n_periods)[0]["beats_f"]
        return np.max(np.min(np.abs(grid[:, None] - beats[None, :]), axis=1))

    assert worst_miss(None) <= 1 < 4 < worst_miss(meter.GRID_PERIODS)


@pytest.mark.parametrize("variant", ["offline", "online"])
def test_shipped_chooser_matches_this_code(variant):
    path = CHECKPOINT_DIR / variant / "meter.json"
    if not path.exists():
        pytest.skip(f"no chooser shipped for {variant} (validation kept the HMM alone)")
    c = meter.MeterChooser.load(CHECKPOINT_DIR / variant)
    assert c.features in meter.FEATURE_SETS.values()
    assert c.weights.shape == (len(c.features),)
    assert c.record["variant"] == variant
    assert c.record["validation_f"] > c.record["validation_f_without"]
    assert "validation" in c.record["chosen_on"] and "training split" in c.record["fit_on"]
    assert c.record["git_clean"] and len(c.record["git_commit"]) == 40
    assert c.record["meter_constants"]["ratios"] == list(meter.RATIOS)
    assert c.record["meter_constants"]["band"] == meter.BAND


def test_ablation_rescore_margin_and_tempo_prior():
    """The margin keeps the free decode's level unless another beats it by more; the prior
    takes weight x (octaves from its centre)^2 off each candidate."""
    from mw_lib.music import meter_ablation as ab

    class Fixed:
        def scores(self, cands):
            return np.array([c["s"] for c in cands])

    cands = [{"ratio": 1.0, "bpm": 120.0, "s": 1.0}, {"ratio": 0.5, "bpm": 60.0, "s": 1.4}]
    assert ab.rescore(Fixed(), cands) == 1
    assert ab.rescore(Fixed(), cands, margin=0.5) == 0          # 1.5 > 1.4
    assert ab.rescore(Fixed(), cands, margin=0.3) == 1          # 1.3 < 1.4
    # Centre 60 BPM: the 120-BPM level is one octave off and loses the weight.
    assert ab.rescore(Fixed(), [{**cands[0], "s": 2.0}, cands[1]], prior_weight=0.7,
                      prior_centre_bpm=60.0) == 1               # 2.0 - 0.7 < 1.4
    assert ab.rescore(Fixed(), [{**cands[0], "s": 2.0}, cands[1]], prior_weight=0.5,
                      prior_centre_bpm=60.0) == 0               # 1.5 > 1.4


def test_ablation_raw_weights_score_like_the_chooser():
    from mw_lib.music import meter_ablation as ab
    from mw_lib.music.meter import FEATURES, MeterChooser

    rng = np.random.default_rng(0)
    n = len(FEATURES)
    ch = MeterChooser(rng.normal(size=n), rng.normal(size=n), rng.uniform(0.5, 2, n), 1e-3)
    cands = [{"features": rng.normal(size=n)} for _ in range(5)]
    diff = ch.scores(cands) - ab.linear_chooser(ab.raw_weights(ch)).scores(cands)
    assert np.allclose(diff, diff[0])  # the same scores up to one constant


def test_candidates_try_only_the_levels_asked_for():
    act, _ = hornpipe_activation(period=74)
    cands = meter.candidates(act, np.zeros_like(act), flat_features(act.size), HMMConfig(),
                             ratios=(0.5, 0.75, 1.0))
    assert sorted(c["ratio"] for c in cands) == [0.5, 0.75, 1.0]
    three_q = next(c for c in cands if c["ratio"] == 0.75)
    assert three_q["bpm"] == pytest.approx(0.75 * 2 * 6000 / 74, rel=0.02)


def test_level_rows_free_chooser_and_oracle_by_hand():
    from mw_lib.music import meter_ablation as ab

    class Highest:  # picks the candidate with the highest 's'
        def choose(self, cands):
            return max(cands, key=lambda c: c["s"])

    sets = [
        # The 4:3 level is right but the chooser prefers 2:1; without 4:3 the best is F 0.5.
        [{"ratio": 1.0, "f": 0.2, "s": 0}, {"ratio": 2.0, "f": 0.5, "s": 2},
         {"ratio": 4 / 3, "f": 0.9, "s": 1}],
        [{"ratio": 1.0, "f": 1.0, "s": 3}, {"ratio": 3 / 4, "f": 0.1, "s": 5}],
    ]
    examples = [{"set": "validation split"}, {"set": "dance validation"}]
    rows = {(r["levels"], r["pick"]): r for r in ab.level_rows(Highest(), sets, examples, "offline")}
    shipped, ext = ab.LEVEL_SETS
    # The mean of the two sets' means (one example each).
    assert rows[(shipped, "free decode (ratio 1)")]["validation_f"] == pytest.approx((0.2 + 1.0) / 2)
    assert rows[(shipped, "chooser")]["validation_f"] == pytest.approx((0.5 + 1.0) / 2)
    assert rows[(shipped, "oracle (best candidate)")]["validation_f"] == pytest.approx((0.5 + 1.0) / 2)
    assert rows[(ext, "chooser")]["validation_f_dance_validation"] == pytest.approx(0.1)
    assert rows[(ext, "oracle (best candidate)")]["validation_f"] == pytest.approx((0.9 + 1.0) / 2)


def test_best_level_shares_and_tune_types():
    from mw_lib.music import meter_ablation as ab

    assert ab.tune_type("dv00_jig_1031") == "jig" and ab.tune_type("val0007") == "split"
    sets = [[{"ratio": 1.0, "f": 0.3}, {"ratio": 4 / 3, "f": 0.9}],
            [{"ratio": 1.0, "f": 0.95}], [{"ratio": 1.0, "f": 0.2}]]
    shares = {r["group"]: r for r in ab.best_level_shares(sets, ["reel", "reel", "jig"])}
    assert shares["reel"]["sets"] == 2 and shares["reel"]["4:3"] == 0.5 and shares["reel"]["1:1"] == 0.5
    assert shares["jig"]["none reaches F 0.8"] == 1.0


def test_training_groups_name_the_segment_and_the_dance_meter():
    from mw_lib.music import meter_ablation as ab
    from mw_lib.music.beatdata import N_MIXED

    meters = {("airdsAirs/book2.abc", 301): "C", ("airdsAirs/book1.abc", 7): "C|"}
    dance = {"kind": "dance", "type": "Hornpipe", "file": "airdsAirs/book2.abc", "x": 301}
    assert ab.training_group(dance, 1600, meters) == "dance Hornpipe C"
    assert ab.training_group({**dance, "cut_time": True}, 2100, meters) == "dance Hornpipe C in two"
    assert ab._common_time_hornpipe("dance Hornpipe C") and ab._common_time_hornpipe("dance Hornpipe 4/4")
    assert not ab._common_time_hornpipe("dance Hornpipe C|")
    assert not ab._common_time_hornpipe("dance Strathspey C")
    assert ab.training_group({"melody_meter": "compound"}, 1300, meters) == "meter"
    assert ab.training_group({}, 0, meters) == "mixed"
    assert ab.training_group({}, N_MIXED["train"], meters) == "solo"
    keep = ab.subset_keeps("no-4/4-hornpipes")
    assert keep("mixed") and keep("dance Hornpipe C|") and not keep("dance Hornpipe C")
    solo = ab.subset_keeps("solo")
    assert not solo("mixed") and solo("solo") and solo("dance Jig 6/8")
    with pytest.raises(ValueError, match="no training subset 'everything'; one of all"):
        ab.subset_keeps("everything")


def test_subset_rows_fit_only_the_subset_and_score_its_picks():
    """Two kinds of training sets teach opposite levels from the same feature; a chooser fit on
    one kind picks that kind's level on validation, so the rows differ in the right direction."""
    from mw_lib.music import meter_ablation as ab

    n = len(meter.FEATURES)
    k = meter.FEATURES.index("log2_bpm")

    def cand(ratio, bpm, f):
        x = np.zeros(n)
        x[k] = np.log2(bpm / 120.0)
        return {"ratio": ratio, "bpm": bpm, "features": x, "f": f}

    # "fast" sets: the faster level is right; "slow" sets: the slower one.
    fast = [[cand(1.0, 150, 1.0), cand(0.5, 75, 0.6)] for _ in range(10)]
    slow = [[cand(1.0, 150, 0.6), cand(0.5, 75, 1.0)] for _ in range(10)]
    train_sets, groups = fast + slow, ["mixed"] * 10 + ["solo"] * 10
    val_sets = [[cand(1.0, 140, 0.5), cand(0.5, 70, 1.0)]]
    val = [{"set": "validation split"}]
    subsets = {"mixed only": (lambda g: g == "mixed", ""), "solo only": (lambda g: g == "solo", "")}
    rows, fitted = ab.subset_rows(train_sets, groups, val_sets, val, subsets=subsets,
                                  level_sets={"shipped": meter.RATIOS}, grid=(1e-3,))
    by = {r["training"]: r for r in rows}
    assert by["-"]["validation_f"] == pytest.approx(0.5)       # the free decode
    assert by["mixed only"]["validation_f"] == pytest.approx(0.5)
    assert by["solo only"]["validation_f"] == pytest.approx(1.0)
    assert by["solo only"]["n_train_sets"] == 10
    assert set(fitted) == {("mixed only", "shipped", 1e-3), ("solo only", "shipped", 1e-3)}


def test_fit_meter_fits_on_the_named_training_subset_and_records_it(tmp_path, monkeypatch):
    """fit_meter with a training subset fits only on it (here the subset's examples teach the
    slower level, the others the faster one), scores every validation set, and its meter.json
    and table record the subset, the sets and the command that reproduces it."""
    import json

    from mw_lib.music import train_beats

    k = meter.FEATURES.index("log2_bpm")

    def cand(ratio, bpm, f):
        x = np.zeros(len(meter.FEATURES))
        x[k] = np.log2(bpm / 120.0)
        return {"ratio": ratio, "bpm": bpm, "features": x, "f": f}

    def fake_sets(job):  # mel[0, 0] says which level is right
        slow_right = bool(job[1][0, 0])
        return [[cand(1.0, 150, 0.6 if slow_right else 1.0), cand(0.5, 75, 1.0 if slow_right else 0.6)]]

    monkeypatch.setattr(train_beats, "_offline_candidate_sets", fake_sets)
    mel = lambda v: np.full((10, 2), float(v))  # noqa: E731
    # 12 mixed examples teach the faster level, 8 of the meter segment the slower one.
    train = [{"mel": mel(0), "beats": np.zeros(0), "recipe": {}} for _ in range(12)]
    train += [{"mel": mel(1), "beats": np.zeros(0), "recipe": {"melody_meter": "simple"}} for _ in range(8)]
    val = [{"mel": mel(1), "beats": np.zeros(0), "set": s}
           for s in ("validation split", "dance validation", "meter-mix validation")]
    res = train_beats.fit_meter(tmp_path, "offline", train, val, tmp_path / "t.md", workers=1,
                                progress=False, grid=(1e-3,), training_subset="solo")
    chosen = next(r for r in res["rows"] if r["chosen"])
    assert chosen["chooser"] == "l2 0.001" and chosen["validation_f"] == pytest.approx(1.0)
    assert chosen["n_train_sets"] == 8 and chosen["training"] == "solo"
    assert "validation_f_meter-mix_validation" in chosen
    rec = json.loads((tmp_path / "meter.json").read_text())
    assert rec["training_subset"] == "solo" and "training subset 'solo'" in rec["fit_on"]
    assert rec["validation_sets"] == ["validation split", "dance validation", "meter-mix validation"]
    assert rec["command"].endswith("--meter-training solo --mix-validation 1")
    assert "3 validation sets" in rec["chosen_by"]
    assert "| solo " in (tmp_path / "t.md").read_text()
    # Fit on every example, the faster level's 12 outvote the slower's 8.
    res_all = train_beats.fit_meter(tmp_path / "all", "offline", train, val, None, workers=1,
                                    progress=False, grid=(1e-3,))
    assert max(r["validation_f"] for r in res_all["rows"]) == pytest.approx(0.6)
    with pytest.raises(ValueError, match="no training subset"):
        train_beats.fit_meter(tmp_path, "offline", train, val, None, workers=1, progress=False,
                              training_subset="nope")


def test_group_rows_and_validation_groups_by_hand():
    from mw_lib.music import meter_ablation as ab

    class Highest:
        def choose(self, cands):
            return max(cands, key=lambda c: c["s"])

    sets = [[{"ratio": 1.0, "f": 0.67, "s": 2}, {"ratio": 0.5, "f": 1.0, "s": 1}],   # picks 2x
            [{"ratio": 1.0, "f": 1.0, "s": 2}, {"ratio": 0.5, "f": 0.5, "s": 1}],    # right
            [{"ratio": 1.0, "f": 0.5, "s": 0}, {"ratio": 0.5, "f": 1.0, "s": 1}]]    # right
    rows = {r["group"]: r for r in ab.group_rows(Highest(), sets, ["a", "a", "b"])}
    assert rows["a"]["sets"] == 2 and rows["a"]["share_at_2x"] == 0.5 and rows["a"]["share_at_half"] == 0
    assert rows["a"]["chooser_f"] == pytest.approx((0.67 + 1.0) / 2) and rows["a"]["oracle_f"] == 1.0
    assert rows["b"]["chooser_f"] == 1.0
    assert ab.validation_group({"id": "dv05_hornpipe_1576", "set": "dance validation"}) == \
        "dance validation: hornpipe"
    assert ab.validation_group({"id": "dm49_clog_dotted_1787", "set": "meter-mix validation"}) == \
        "meter-mix validation: clog dotted"
    assert ab.validation_group({"id": "validation0003", "set": "validation split"}) == "validation split"


def test_bar_contrast_by_hand():
    """One beat in two accented: contrast log((1 + eps) / eps) at k = 2, none at k = 3; too few
    bars say nothing."""
    from mw_lib.music import meter_bar

    v = np.array([1.0, 0.0] * 3)
    assert meter_bar.bar_contrast(v, 2) == pytest.approx(np.log((1 + meter_bar.EPS) / meter_bar.EPS))
    assert meter_bar.bar_contrast(v, 3) == pytest.approx(0.0, abs=1e-12)
    assert meter_bar.bar_contrast(v[:3], 2) == 0.0
    # The best phase wins: the accent on the second of every three.
    w = np.array([0.2, 0.8, 0.2] * 4)
    assert meter_bar.bar_contrast(w, 3) == pytest.approx(np.log((0.8 + 1e-3) / (0.2 + 1e-3)))


def test_bar_features_tell_a_jigs_beat_from_its_3_2_level():
    """A 6/8 bar of six eighths, downbeat on the first: beats every three eighths (the jig's beat)
    group two to a bar, beats every two eighths (3:2) three to a bar."""
    from mw_lib.music import meter_bar

    eighth, n = 20, 2400
    down = np.zeros(n)
    down[np.arange(0, n, 6 * eighth)] = 1.0
    flat = np.ones(n)
    beat, three_two = np.arange(0, n, 3 * eighth), np.arange(0, n, 2 * eighth)
    f_beat = dict(zip(meter_bar.BAR_FEATURES, meter_bar.bar_features(beat, flat, down, flat)))
    f_32 = dict(zip(meter_bar.BAR_FEATURES, meter_bar.bar_features(three_two, flat, down, flat)))
    assert f_beat["downbeat_bar2"] > 5 and abs(f_beat["downbeat_bar3"]) < 0.5
    assert f_32["downbeat_bar3"] > 5 and abs(f_32["downbeat_bar2"]) < 0.5
    assert f_beat["onset_bar2"] == pytest.approx(0.0) and f_beat["act_bar4"] == pytest.approx(0.0)


def test_mlp_chooser_learns_a_rule_no_linear_score_can_and_round_trips(tmp_path):
    """The right candidate is the one whose first two features agree in sign (no linear score of
    the features picks it); the hidden-layer chooser learns it, saves and loads it exactly, and a
    malformed hidden layer is refused."""
    rng = np.random.default_rng(1)
    names = meter.EXTENDED_FEATURES
    k = len(names)

    def rule(g):
        return int(np.argmax(g[:, 0] * g[:, 1]))

    def draw():  # two informative features; the others constant
        g = np.zeros((5, k))
        g[:, :2] = rng.normal(size=(5, 2))
        return g

    groups = [draw() for _ in range(300)]
    chooser = meter.fit_mlp(groups, [rule(g) for g in groups], l2=1e-3, features=names)
    linear = meter.fit(groups, [rule(g) for g in groups], l2=1e-3, features=names)
    test = [draw() for _ in range(200)]

    def hits(ch):
        return np.mean([int(np.argmax(ch.scores([{"features": r} for r in g]))) == rule(g) for g in test])

    assert hits(chooser) > 0.9 and hits(chooser) > hits(linear) + 0.3
    chooser.save(tmp_path)
    back = meter.MeterChooser.load(tmp_path)
    assert back.features == names and back.hidden is not None
    x = [{"features": r} for r in test[0]]
    np.testing.assert_allclose(back.scores(x), chooser.scores(x), rtol=1e-12)
    with pytest.raises(ValueError, match="carry"):
        back.scores([{"features": r[: len(meter.FEATURES)]} for r in test[0]])
    import json
    d = json.loads((tmp_path / "meter.json").read_text())
    d["hidden"]["w2"] = d["hidden"]["w2"][:-1]
    (tmp_path / "meter.json").write_text(json.dumps(d))
    with pytest.raises(CheckpointError, match="hidden layer"):
        meter.MeterChooser.load(tmp_path)


def test_an_ensemble_scores_the_mean_of_its_members_and_round_trips(tmp_path):
    """MLP choosers fit with different seeds merge into one chooser whose scores are the mean of
    theirs (exactly, and after a save and load); members fit differently are refused."""
    rng = np.random.default_rng(2)
    names = meter.FEATURES
    groups = [rng.normal(size=(4, len(names))) for _ in range(60)]
    labels = [int(np.argmax(g[:, 0] - g[:, 1])) for g in groups]
    members = [meter.fit_mlp(groups, labels, l2=1e-2, features=names, seed=s) for s in (0, 1, 2)]
    ens = meter.ensemble(members)
    x = [{"features": r} for r in rng.normal(size=(6, len(names)))]
    want = np.mean([m.scores(x) for m in members], axis=0)
    np.testing.assert_allclose(ens.scores(x), want, rtol=1e-12, atol=1e-12)
    assert np.asarray(ens.hidden["W1"]).shape == (len(names), 3 * 16)
    ens.save(tmp_path)
    np.testing.assert_allclose(meter.MeterChooser.load(tmp_path).scores(x), want, rtol=1e-12, atol=1e-12)
    other = meter.fit_mlp(groups, labels, l2=1e-1, features=names)
    with pytest.raises(ValueError, match="same weight decay"):
        meter.ensemble([members[0], other])
    with pytest.raises(ValueError, match="MLP choosers"):
        meter.ensemble([meter.fit(groups, labels, l2=1e-2, features=names)])


def test_offline_decoder_computes_the_bar_features_a_chooser_reads_and_online_refuses_it():
    """An extended chooser that prefers two beats to a bar: on a 6/8 activation (every eighth
    strong, the downbeat every six) the offline decode moves to the dotted-quarter level;
    the online level check, which computes the shipped features only, refuses that chooser."""
    from mw_lib.music.beat_hmm import BeatStateSpace
    from mw_lib.music.neural import LevelCorrector

    eighth, n = 15, 3000
    act = np.full(n, 0.01)
    down = np.zeros(n)
    act[np.arange(5, n, eighth)] = 0.8
    act[np.arange(5, n, 3 * eighth)] = 0.85  # the beats a little stronger: their phase is known
    down[np.arange(5, n, 6 * eighth)] = 0.9
    names = meter.EXTENDED_FEATURES
    w = np.zeros(len(names))
    w[names.index("downbeat_bar2")], w[names.index("downbeat_bar3")] = 1.0, -1.0
    chooser = meter.MeterChooser(w, np.zeros(len(w)), np.ones(len(w)), l2=0.0, features=names)
    act2 = np.stack([act, down], axis=1)
    free = offline_beats(act2, flat_features(n), HMMConfig())
    beats = offline_beats(act2, flat_features(n), HMMConfig(), chooser)
    assert np.median(np.diff(free)) == pytest.approx(2 * eighth / FPS, abs=0.011)  # 3:2
    assert np.median(np.diff(beats)) == pytest.approx(3 * eighth / FPS, abs=0.011)
    assert np.all(np.isin(np.round(beats * FPS), np.arange(5, n, 3 * eighth)))
    with pytest.raises(CheckpointError, match="online level check"):
        LevelCorrector(chooser, BeatStateSpace(HMMConfig()))


def test_shipped_offline_chooser_is_v9_and_records_what_chose_it():
    """The shipped offline chooser is v9 (tools/meter_features.py --write): it reads the bar
    features through a hidden layer, beat v8's linear chooser (kept beside it) by the declared
    margin on validation, records its data and rule, and decodes."""
    c = meter.MeterChooser.load(CHECKPOINT_DIR / "offline")
    assert c.features == meter.EXTENDED_FEATURES and c.hidden is not None
    assert c.record["validation_f"] >= c.record["validation_f_incumbent"] + 0.01
    assert c.record["validation_f"] > c.record["validation_f_without"]
    assert len(c.record["validation_sets"]) == 4 and "training split" in c.record["fit_on"]
    assert c.record["git_clean"] and len(c.record["git_commit"]) == 40
    assert c.record["meter_constants"]["ratios"] == list(meter.RATIOS)
    v8 = meter.MeterChooser.load(CHECKPOINT_DIR.parent / "beat_tracker_v8_chooser" / "offline")
    assert v8.features == meter.FEATURES and v8.hidden is None
    assert v8.record["validation_f"] > v8.record["validation_f_without"]
    act, _ = hornpipe_activation(period=74)
    beats = offline_beats(np.stack([act, np.zeros_like(act)], axis=1), flat_features(act.size),
                          HMMConfig(), c)
    assert beats.size > 10


def _middle_sets(n_sets=300, seed=0):
    """Candidate sets of three whose one feature is c - 1, c, c + 1 (shuffled), c drawn per set in
    -5 .. 5: the right candidate is the middle one, which only a comparison with the others finds."""
    rng = np.random.default_rng(seed)
    groups, labels = [], []
    for _ in range(n_sets):
        order = rng.permutation(3)
        x = (rng.uniform(-5, 5) + np.array([-1.0, 0.0, 1.0])[order])[:, None]
        groups.append(x)
        labels.append(int(np.flatnonzero(order == 1)[0]))
    return groups, labels


def test_context_adds_each_features_difference_from_the_set_mean():
    x = np.array([[1.0, 10.0], [3.0, 20.0], [5.0, 0.0]])
    np.testing.assert_allclose(meter.with_context(x), [[1, 10, -2, 0], [3, 20, 0, 10], [5, 0, 2, -10]])


def test_a_context_mlp_finds_the_middle_candidate_and_a_plain_one_does_not():
    groups, labels = _middle_sets()
    test_groups, test_labels = _middle_sets(200, seed=1)

    def accuracy(ch):
        return np.mean([int(np.argmax(ch.scores([{"features": r} for r in g]))) == y
                        for g, y in zip(test_groups, test_labels)])

    names = ("log_act_beat",)
    with_ctx = meter.fit_mlp(groups, labels, 1e-3, features=names, context=True)
    plain = meter.fit_mlp(groups, labels, 1e-3, features=names)
    assert with_ctx.context and with_ctx.mean.size == 2 and with_ctx.hidden["W1"].shape == (2, 16)
    assert accuracy(with_ctx) > 0.95
    assert accuracy(plain) < 0.8


def test_a_context_ensemble_and_its_saved_copy_score_as_the_mean_of_its_members(tmp_path):
    rng = np.random.default_rng(3)
    groups = [rng.normal(size=(int(rng.integers(2, 6)), len(meter.FEATURES))) for _ in range(60)]
    labels = [int(rng.integers(len(g))) for g in groups]
    members = [meter.fit_mlp(groups, labels, 1e-2, context=True, seed=s) for s in range(2)]
    ens = meter.ensemble(members)
    cands = [{"features": row} for row in groups[0]]
    np.testing.assert_allclose(ens.scores(cands), np.mean([m.scores(cands) for m in members], axis=0))
    ens.save(tmp_path)
    loaded = meter.MeterChooser.load(tmp_path)
    assert loaded.context
    np.testing.assert_allclose(loaded.scores(cands), ens.scores(cands))
    with pytest.raises(ValueError, match="same features"):
        meter.ensemble([members[0], meter.fit_mlp(groups, labels, 1e-2, seed=0)])

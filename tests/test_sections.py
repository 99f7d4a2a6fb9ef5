"""The metrical level chosen section by section in long files (`mw_lib.music.sections`, v14)."""

import json

import numpy as np
import pytest

from mw_lib.errors import CheckpointError
from mw_lib.music import sections
from mw_lib.music.envelope import FPS


def test_windows_cover_the_file_and_keep_a_partition_of_it():
    spans = sections.windows(12_000, 3000)
    starts = [s for s, _, _, _ in spans]
    assert starts[:3] == [0, 1500, 3000] and spans[-1][1] == 12_000
    assert all(e - s == 3000 for s, e, _, _ in spans)
    keeps = [(lo, hi) for _, _, lo, hi in spans]
    assert keeps[0][0] == 0 and keeps[-1][1] == 12_000
    assert all(a[1] == b[0] for a, b in zip(keeps, keeps[1:]))
    # every kept stretch lies inside its window, a quarter window from its inner edges
    for i, (s, e, lo, hi) in enumerate(spans):
        assert s <= lo < hi <= e
        if 0 < i < len(spans) - 1:
            assert lo - s >= 750 and e - hi >= 750
    # a last window that does not fall on the hop ends at the file's end
    odd = sections.windows(10_100, 3000)
    assert odd[-1][:2] == (7100, 10_100) and odd[-2][0] == 6000


def test_a_file_up_to_one_and_a_half_windows_is_one_window():
    assert sections.windows(4500, 3000) == [(0, 4500, 0, 4500)]
    assert len(sections.windows(4501, 3000)) > 1
    with pytest.raises(ValueError, match="positive"):
        sections.windows(100, 0)


def test_stitch_drops_the_beat_two_windows_share_and_nothing_inside_a_piece():
    a = np.array([1.0, 1.5, 2.0, 2.5])
    b = np.array([2.52, 3.0, 3.5])  # the seam's beat seen again 20 ms later
    assert np.allclose(sections.stitch([a, b]), [1.0, 1.5, 2.0, 2.5, 3.0, 3.5])
    # a level change at the seam: the new piece's first beat 0.1 s after the last is dropped,
    # the rest follow at the new interval
    c = np.array([2.6, 2.93, 3.27, 3.6])
    assert np.allclose(sections.stitch([a, c]), [1.0, 1.5, 2.0, 2.5, 2.93, 3.27, 3.6])
    # close beats inside one piece stay (only seams are cleaned)
    d = np.array([1.0, 1.1, 1.6, 2.1])
    assert np.allclose(sections.stitch([d]), d)
    assert sections.stitch([np.zeros(0), a]).tolist() == a.tolist()


class NearestTempoChooser:
    """A stand-in level chooser that prefers the candidate nearest `target_bpm` (so that a
    window's pick depends on its own free decode's tempo)."""

    def __init__(self, target_bpm):
        from mw_lib.music.meter import FEATURES

        self.features = FEATURES
        self.target = target_bpm

    def scores(self, cands):
        return -np.array([abs(np.log2(c["bpm"] / self.target)) for c in cands]) * 20.0

    def probabilities(self, cands):
        s = self.scores(cands)
        p = np.exp(s - s.max())
        return p / p.sum()


def _pulses(bpm_halves, seconds_each):
    """An activation with sharp beats at each half's tempo, and a small-noise mel spectrum."""
    act = np.full(int(len(bpm_halves) * seconds_each * FPS), 0.02)
    t0 = 0.3
    for i, bpm in enumerate(bpm_halves):
        end = (i + 1) * seconds_each
        t = t0
        while t < end:
            act[int(round(t * FPS))] = 0.95
            t += 60.0 / bpm
        t0 = t
    rng = np.random.default_rng(0)
    mel = (0.5 + 0.01 * rng.standard_normal((act.size, 64))).astype(np.float32)
    act2 = np.stack([act, np.full_like(act, 0.05)], axis=1)
    return act2, mel


def _local_bpm(beats, lo, hi):
    b = beats[(beats >= lo) & (beats < hi)]
    return 60.0 / float(np.median(np.diff(b)))


def test_each_section_chooses_its_own_level_where_one_pick_for_the_file_cannot():
    from mw_lib.music.beat_hmm import HMMConfig
    from mw_lib.music.neural import offline_decode

    # The levels nearest the chooser's 120 BPM: 3/2 x 80 = 120 in the first minute, 2/3 x 150 = 100
    # in the second; no one tempo held within 4 % is both.
    act2, mel = _pulses([80.0, 150.0], 60.0)
    chooser, cfg = NearestTempoChooser(120.0), HMMConfig()
    want = (120.0, 100.0)
    whole, _ = offline_decode(act2, mel, cfg, chooser)
    cut, levels = offline_decode(act2, mel, cfg, chooser, section_s=30.0)
    halves = ((15.0, 50.0), (75.0, 110.0))
    cut_bpm = [_local_bpm(cut, lo, hi) for lo, hi in halves]
    whole_bpm = [_local_bpm(whole, lo, hi) for lo, hi in halves]
    assert all(abs(b / w - 1) < 0.05 for b, w in zip(cut_bpm, want)), cut_bpm
    assert not all(abs(b / w - 1) < 0.05 for b, w in zip(whole_bpm, want)), whole_bpm
    # the levels say which window weighed them
    assert levels and all(len(x["section_s"]) == 2 for x in levels)
    assert {tuple(x["section_s"]) for x in levels} >= {(0.0, 30.0), (90.0, 120.0)}
    # a file up to 1.5 windows long is decoded whole, bit for bit
    short2, short_mel = act2[:4000], mel[:4000]
    assert np.array_equal(offline_decode(short2, short_mel, cfg, chooser, section_s=30.0)[0],
                          offline_decode(short2, short_mel, cfg, chooser)[0])
    # without a chooser there is no level to choose: the plain Viterbi decode
    assert np.array_equal(offline_decode(act2, mel, cfg, None, section_s=30.0)[0],
                          offline_decode(act2, mel, cfg, None)[0])


def test_the_record_round_trips_and_bad_records_are_named(tmp_path):
    assert sections.load_section_s(tmp_path) is None
    sections.save(tmp_path, 30.0, {"chosen_on": "x"})
    assert sections.load_section_s(tmp_path) == 30.0
    sections.save(tmp_path, None, {})
    assert sections.load_section_s(tmp_path) is None
    for bad in ("{", json.dumps({"x": 1}), json.dumps({"section_s": 2.0}), json.dumps({"section_s": "30"})):
        (tmp_path / sections.FILE).write_text(bad)
        with pytest.raises(CheckpointError, match=sections.FILE):
            sections.load_section_s(tmp_path)


def test_change_segments_cut_between_the_beats_where_the_tempo_steps():
    a = np.arange(0.0, 40.0, 0.5)  # 120 BPM for 40 s
    b = a[-1] + np.cumsum(np.full(80, 0.4))  # then 150 BPM: a step of 1.25
    segs = sections.change_segments(np.concatenate([a, b]), int(round(b[-1] * FPS)) + 50)
    assert len(segs) == 2 and segs[0][0] == 0 and segs[0][1] == segs[1][0]
    # the step is at the beat 39.5 s (the intervals before it are 0.5 s, after it 0.4 s): the cut
    # is half an interval before it, so the second segment starts on it
    assert abs(segs[0][1] / FPS - (a[-1] - 0.25)) <= 0.011
    # a step inside what one held level spans (4 %), a steady tempo, or too few beats: no cut
    c = a[-1] + np.cumsum(np.full(80, 0.5 / 1.03))
    assert len(sections.change_segments(np.concatenate([a, c]), 7000)) == 1
    assert sections.change_segments(a, 4000) == [(0, 4000)]
    assert sections.change_segments(a[:10], 500) == [(0, 500)]
    # a file up to MIN_CUT_FILE_S long is one example of the chooser's: never cut
    short = np.concatenate([np.arange(0.0, 20.0, 0.5), 19.5 + np.cumsum(np.full(50, 0.4))])
    assert sections.change_segments(short, 4000) == [(0, 4000)]
    assert len(sections.change_segments(short, 4600)) == 2
    # a change nearer than MIN_SEGMENT_S to the file's start is not cut
    d = np.arange(0.0, 6.0, 0.5)
    e = d[-1] + np.cumsum(np.full(100, 0.4))
    assert len(sections.change_segments(np.concatenate([d, e]), 5000)) == 1


def test_a_file_cut_at_its_tempo_change_chooses_a_level_in_each_segment():
    from mw_lib.music.beat_hmm import HMMConfig
    from mw_lib.music.neural import offline_decode

    act2, mel = _pulses([80.0, 150.0], 60.0)
    chooser, cfg = NearestTempoChooser(120.0), HMMConfig()
    cut, levels = offline_decode(act2, mel, cfg, chooser, at_changes=True)
    bpm = [_local_bpm(cut, lo, hi) for lo, hi in ((5.0, 55.0), (65.0, 115.0))]
    assert all(abs(b / w - 1) < 0.05 for b, w in zip(bpm, (120.0, 100.0))), bpm
    starts = sorted({x["section_s"][0] for x in levels})
    assert len(starts) == 2 and abs(starts[1] - 60.0) < 1.0
    # a steady file has no change: decoded whole, bit for bit
    steady2, steady_mel = _pulses([80.0, 80.0], 60.0)
    assert np.array_equal(offline_decode(steady2, steady_mel, cfg, chooser, at_changes=True)[0],
                          offline_decode(steady2, steady_mel, cfg, chooser)[0])


def test_the_at_changes_flag_round_trips_and_old_records_mean_no(tmp_path):
    assert sections.load_at_changes(tmp_path) is False
    sections.save(tmp_path, None, {}, at_changes=True)
    assert sections.load_at_changes(tmp_path) is True and sections.load_section_s(tmp_path) is None
    (tmp_path / sections.FILE).write_text(json.dumps({"section_s": 30.0}))
    assert sections.load_at_changes(tmp_path) is False
    (tmp_path / sections.FILE).write_text(json.dumps({"section_s": None, "at_changes": "yes"}))
    with pytest.raises(CheckpointError, match="at_changes"):
        sections.load_at_changes(tmp_path)


def test_the_shipped_record_is_v14b_chosen_on_validation_and_the_tracker_reads_it(monkeypatch):
    from mw_lib.music import neural

    folder = neural.CHECKPOINT_DIR / "offline"
    rec = json.loads((folder / sections.FILE).read_text())
    assert sections.load_at_changes(folder) is True and sections.load_section_s(folder) is None
    assert "validation" in rec["chosen_on"] and "test" not in rec["chosen_on"].replace("test-like", "")
    assert rec["validation_score_f"] >= rec["validation_score_f_incumbent"] + 0.01 and rec["git_clean"]
    # track_offline('shipped') hands the record to the decoder; None decodes whole
    seen = []

    def spy(act2, features, cfg, chooser, dance_delta=float("inf"), section_s=None, at_changes=False):
        seen.append((section_s, at_changes))
        return np.array([0.5, 1.0, 1.5]), []

    monkeypatch.setattr(neural, "offline_decode", spy)
    audio = np.zeros(22050 * 3, np.float32)
    neural.track_offline(audio, 22050)
    neural.track_offline(audio, 22050, section_s=None)
    assert seen == [(None, True), (None, False)]


def test_each_segment_is_folded_by_its_own_tempo_into_the_dance_band():
    from mw_lib.music.bank import fold_beats, fold_by_segments
    from mw_lib.music.tempo import DANCE_FMIN_HZ

    slow = np.arange(0.0, 30.0, 60.0 / 70.0)  # 70 BPM: 1.17 Hz, stepped in double time
    fast = slow[-1] + np.cumsum(np.full(60, 60.0 / 150.0))  # 150 BPM: 2.5 Hz, fold 1
    beats = np.concatenate([slow, fast])
    cut = 0.5 * (slow[-1] + fast[0]) - 0.2
    steps, segs = fold_by_segments(beats, [(0.0, cut), (cut, 60.0)], DANCE_FMIN_HZ)
    assert [g["fold"] for g in segs] == [2.0, 1.0]
    assert all(DANCE_FMIN_HZ <= g["freq_hz"] <= 4.0 for g in segs)
    first = steps[steps < cut]
    assert np.allclose(first, fold_beats(slow[slow < cut], 2.0))  # a step midway between beats
    assert np.allclose(steps[steps >= cut], beats[beats >= cut])
    # one fold for the file (its median tempo, 150 BPM: fold 1) would step the slow part at 1.17 Hz
    assert np.all(np.diff(steps) > 0) and np.median(np.diff(first)) < 0.5
    # beats outside every segment are kept as they are
    steps2, _ = fold_by_segments(beats, [(cut, 60.0)], DANCE_FMIN_HZ)
    assert np.allclose(steps2[steps2 < cut], slow[slow < cut])


def test_danced_segment_is_the_one_with_the_longest_overlap():
    from mw_lib.evaluation.dance import danced_segment

    segs = [{"start_s": 0.0, "end_s": 25.0}, {"start_s": 25.0, "end_s": 100.0}]
    assert danced_segment(segs) is segs[1]              # the whole file: the longer one
    assert danced_segment(segs, 20.0) is segs[0]        # 20 s danced, all in the first
    assert danced_segment(segs, 45.0) is segs[0]        # 25 s against 20 s
    assert danced_segment(segs, 60.0) is segs[1]        # 25 s against 35 s
    with pytest.raises(ValueError, match="at least one segment"):
        danced_segment([])


def test_the_dance_steps_on_segment_folds_only_for_a_cut_file():
    from mw_lib.evaluation.dance import dance_steps
    from mw_lib.music.features import MusicFeatures

    beats = np.concatenate([np.arange(0.0, 30.0, 60.0 / 70.0), 29.98 + np.arange(1, 61) * 0.4])
    env = np.zeros(6000)
    whole = MusicFeatures.from_beats(env, beats, segments_s=[])
    whole.tempo_bpm = 150.0
    steps, fold, segs = dance_steps(whole, fold_segments=True)
    assert np.array_equal(steps, beats) and fold == 1.0 and segs == []
    cut = MusicFeatures.from_beats(env, beats, segments_s=[(0.0, 29.8), (29.8, 60.0)])
    cut.tempo_bpm = 150.0
    steps, fold, segs = dance_steps(cut, fold_segments=True)
    assert len(segs) == 2 and steps.size > beats.size and fold == 1.0  # the longer segment's fold
    # a dance of the first 20 s is in the slow segment only: its fold (70 BPM: double time) is the
    # one reported, not the longer fast segment's
    assert dance_steps(cut, fold_segments=True, seconds=20.0)[1] == 2.0
    # the shipped dance (since v14d) folds each segment by its own tempo; False: one tempo
    assert len(dance_steps(cut)[2]) == 2
    steps, fold, segs = dance_steps(cut, fold_segments=False)
    assert np.array_equal(steps, beats) and segs == [] and fold == 1.0

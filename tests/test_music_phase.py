"""The phase-evidence instrument (`mw_lib.music.phase`) against hand-computed cases."""

import numpy as np
import pytest

from mw_lib.music import phase
from mw_lib.music.envelope import N_MELS


def test_the_half_beat_shift_takes_midpoints_and_the_ends_inside_the_signal():
    np.testing.assert_allclose(phase.half_shift(np.array([10.0, 20, 30, 40]), 50), [5, 15, 25, 35, 45])
    # The first shifted position (-3) and the last (27) fall outside 25 frames and are dropped.
    np.testing.assert_allclose(phase.half_shift(np.array([2.0, 12, 22]), 25), [7, 17])
    # Midpoints follow a changing tempo.
    np.testing.assert_allclose(phase.half_shift(np.array([10.0, 20, 40]), 41), [5, 15, 30])


def _dotted_tune(period=40, n_beats=12, n=None):
    """mel frames of a tune with a dotted rhythm: a long note (3/4 of the beat) on every beat,
    louder and with a low partial, and a short one (1/4) on the last quarter; each note a step up
    of the bands' level that decays."""
    n = n or period * n_beats
    mel = np.zeros((n, N_MELS), np.float32)
    onsets = []
    for b in range(n_beats):
        for off, level, low in ((0.0, 1.0, True), (0.75, 0.5, False)):
            t = int(round((b + off) * period))
            onsets.append(t)
            bands = slice(0, N_MELS) if low else slice(phase.LOW_BANDS, N_MELS)
            decay = np.exp(-np.arange(n - t) / 15.0)[:, None]
            mel[t:, bands] = np.maximum(mel[t:, bands], level * decay)
    return mel, np.arange(n_beats) * float(period), np.array(onsets)


def test_signals_find_the_onsets_and_the_low_bands_of_a_dotted_tune():
    mel, beats, onsets = _dotted_tune()
    sig = phase.Signals.of(np.zeros(len(mel)), np.zeros(len(mel)), mel)
    np.testing.assert_array_equal(sig.peaks, onsets[onsets > 0])  # frame 0 has no increment
    # Only the beat notes have a low partial: the low-band onset strength peaks at the beats.
    assert sig.onset_low[int(beats[3])] > 3 * sig.onset_low[int(beats[3] + 30)]


def test_every_cue_sides_with_the_beats_of_a_dotted_tune_against_their_shift():
    period = 40
    mel, beats, _ = _dotted_tune(period)
    act = np.zeros(len(mel))
    act[beats.astype(int)] = 0.9
    act[(beats + period / 2).astype(int)] = 0.3
    down = np.zeros(len(mel))
    down[beats[::2].astype(int)] = 0.8
    sig = phase.Signals.of(act, down, mel)
    on = phase.grid_features(sig, beats[1:], period)
    vals = dict(zip(phase.PHASE_FEATURES, on))
    assert vals["onset_hit"] == 1.0
    # Each beat note lasts until the short note 3/4 of a beat later.
    assert vals["note_length"] == pytest.approx(0.75, abs=1e-9)
    assert vals["log_act"] == pytest.approx(np.log(0.9 + phase.EPS))
    d = phase.pair_features(sig, beats)
    assert np.all(d < 0), dict(zip(phase.PHASE_FEATURES, d))
    # Decoded on the off-beat, the same cues say the shift (the beats) is on the beat.
    assert np.all(phase.pair_features(sig, phase.half_shift(beats, len(mel))) > 0)


def test_a_grid_of_fewer_than_three_beats_has_no_pair_features():
    sig = phase.Signals.of(np.zeros(100), np.zeros(100), np.zeros((100, N_MELS), np.float32))
    assert np.all(np.isnan(phase.pair_features(sig, np.array([10.0, 50.0]))))


def test_the_antisymmetric_fit_weighs_the_cue_that_separates_the_pairs():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(200, 3))
    d[:, 1] = -np.abs(d[:, 1]) - 0.5  # the truth always has more of cue 1 than its shift
    w, b, std = phase.fit(d, np.zeros(200), 1e-3, symmetric=True)
    # y = 1 would say the shift is on the beat: the less of cue 1 the shift has, the less likely.
    assert b == 0.0 and w[1] > 0 and abs(w[1]) > 3 * max(abs(w[0]), abs(w[2]))
    # With a bias, labels that are all 0 drive the bias down.
    _, b2, _ = phase.fit(d, np.zeros(200), 1e-1, symmetric=False)
    assert b2 < -1


def _jumping_activation(period=50, n=3000, jump_at=1500, shift=25):
    """A beat activation with a peak every `period` frames that moves by `shift` frames at
    `jump_at` (a bar that is half a beat short), and its true beat frames."""
    beats = np.concatenate([np.arange(0, jump_at, period), np.arange(jump_at + shift, n, period)])
    act = np.full(n, 0.05)
    for b in beats:
        act[max(b - 1, 0):b + 2] = 0.5
        act[b] = 0.9
    return act, beats


def _hits(est, truth, tol=1):
    return int(np.sum(np.min(np.abs(np.asarray(est)[:, None] - truth[None, :]), axis=0) <= tol))


def test_a_jump_too_costly_to_take_leaves_the_viterbi_path_as_it_was():
    from mw_lib.music.beat_hmm import BeatStateSpace, HMMConfig, viterbi

    act, _ = _jumping_activation()
    space = BeatStateSpace(HMMConfig(min_bpm=110, max_bpm=130, obs_lambda=8))
    plain, logp = viterbi(act, space)
    never, logp_never = viterbi(act, space, log_jump=-1e6)
    np.testing.assert_array_equal(never, plain)
    assert logp_never == logp
    # A jump worth taking raises the path's probability.
    assert viterbi(act, space, log_jump=-30.0)[1] > logp


def test_a_phase_jump_is_followed_at_once_with_jumps_and_not_without():
    from mw_lib.music.beat_hmm import HMMConfig

    act, truth = _jumping_activation()
    hmm = HMMConfig(obs_lambda=8)
    # The level as the chooser picked it (120 BPM, half the free decode's tempo), decoded again.
    jumps = phase.decode_level_with_jumps(act, hmm, 0.5, 120.0, -30.0)
    plain = phase.decode_level_with_jumps(act, hmm, 0.5, 120.0, -np.inf)
    # With jumps every true beat is found, within a frame, on both sides of the jump.
    assert _hits(jumps, truth) == truth.size
    assert abs(len(jumps) - truth.size) <= 1
    # Without them the path can only re-align through tempo changes (at most meter.BAND a beat):
    # it spreads the shift over the beats around the jump and misses some of them.
    assert _hits(plain, truth) <= truth.size - 3
    # Over the HMM's whole tempo range (a level of ratio 1) the jumps find every beat as well.
    assert _hits(phase.decode_level_with_jumps(act, hmm, 1.0, 120.0, -30.0), truth) == truth.size

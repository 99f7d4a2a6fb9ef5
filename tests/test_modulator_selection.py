"""The seed-selection rule of the shipped modulators, on hand-made scores."""

import json

import pytest

from mw_lib.training import modulator_selection as sel


def rows(dt_max, omega, fell=False):
    return [{"track": f"t{i}", "dt_max_s": d, "dt_mean_s": d / 2, "omega_std": w, "fell": fell}
            for i, (d, w) in enumerate(zip(dt_max, omega))]


def test_summary_takes_the_worst_start_and_the_means():
    s = sel.summarize(rows([0.01, 0.12, 0.02], [0.01, 0.30, 0.02]))
    assert s["max_dt_max_s"] == pytest.approx(0.12)
    assert s["max_omega_std"] == pytest.approx(0.30)
    assert s["mean_omega_std"] == pytest.approx(0.11)
    assert s["mean_dt_mean_s"] == pytest.approx(0.025)
    assert s["starts_over_0.05_s"] == 1 and s["falls"] == 0


def test_choose_prefers_the_smallest_worst_beat_then_the_smoothest():
    a = sel.summarize(rows([0.010, 0.014], [0.05, 0.05]))   # worst beat 14 ms
    b = sel.summarize(rows([0.012, 0.013], [0.02, 0.02]))   # worst beat 13 ms: chosen
    c = sel.summarize(rows([0.013, 0.013], [0.01, 0.01]))   # ties with b, smoother: chosen over b
    assert sel.choose({1: a, 2: b}) == 2
    assert sel.choose({1: a, 2: b, 3: c}) == 3
    fallen = sel.summarize(rows([0.001, 0.001], [0.0, 0.0], fell=True))
    assert sel.choose({1: a, 4: fallen}) == 1  # a fall disqualifies, however aligned
    with pytest.raises(ValueError):
        sel.choose({})


def test_load_scores_names_a_missing_candidate(tmp_path):
    (tmp_path / "rhythm_s1.json").write_text(json.dumps(sel.summarize(rows([0.01], [0.01]))))
    assert set(sel.load_scores("rhythm", seeds=(1,), scores_dir=tmp_path)) == {1}
    with pytest.raises(FileNotFoundError, match="rhythm_s2"):
        sel.load_scores("rhythm", seeds=(1, 2), scores_dir=tmp_path)


def test_start_phase_tracks_delay_the_beats_by_fractions_of_a_step_period():
    import numpy as np

    from mw_lib.music.training_music import start_phase_tracks

    beats = np.arange(0.0, 10.0, 0.5)  # 120 BPM: fold 1, 0.5-s steps
    tracks = start_phase_tracks([("t", beats, 9.8)], 4)
    assert [name for name, _, _ in tracks] == ["t_o0", "t_o1", "t_o2", "t_o3"]
    np.testing.assert_allclose(tracks[2][1], beats + 0.25)  # half a step period: antiphase
    assert tracks[2][1].size == beats.size and tracks[3][1].size == beats.size - 1  # 9.875 s: dropped
    slow = start_phase_tracks([("s", np.arange(0.0, 20.0, 1.2), 20.0)], 2)  # 50 BPM: fold 2
    np.testing.assert_allclose(slow[1][1][:3], [0.3, 1.5, 2.7])  # half of the 0.6-s step period
    same = start_phase_tracks([("t", beats, 9.6)], 1)
    assert same[0][0] == "t" and np.array_equal(same[0][1], beats[beats < 9.6])
    with pytest.raises(ValueError, match="n_offsets"):
        start_phase_tracks(tracks, 0)


def test_validation_bank_spreads_every_tempo_over_the_start_phases():
    import numpy as np

    from mw_lib.music.training_music import VALIDATION_BPM, validation_bank

    bank = validation_bank(2)
    assert len(bank.track_names) == 2 * len(VALIDATION_BPM)
    assert bank.track_names[:2] == ["val_84_o0", "val_84_o1"]
    per_track = np.split(bank.beat_times, np.searchsorted(bank.beat_times, bank.track_starts[1:] / 100.0))
    first = [b[0] - s / 100.0 for b, s in zip(per_track, bank.track_starts)]
    assert first[1] - first[0] == pytest.approx(0.5 * 60.0 / 84.0, abs=1e-9)

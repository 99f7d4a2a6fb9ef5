"""The seed-selection rule of the shipped modulators, on hand-made scores."""

import json

import pytest

from mw_lib import modulator_selection as sel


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

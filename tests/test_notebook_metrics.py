"""Key metrics the notebooks record in smoke mode, read back and checked with a tolerance."""

import pytest

from mw_lib.runner import load_metrics


@pytest.mark.notebook
@pytest.mark.slow
def test_03_torchscript_matches_and_training_ran(smoke_notebook):
    m = load_metrics("03_train_low_level", smoke_notebook("03_train_low_level.ipynb"))
    assert m["torchscript_max_diff"] < 1e-5
    assert m["env_steps"] >= 8192 and m["env_steps_per_s"] > 0


@pytest.mark.notebook
@pytest.mark.slow
def test_04_shipped_policy_tracks_frequency_in_the_smoke_run(smoke_notebook):
    m = load_metrics("04_frequency_tracking", smoke_notebook("04_frequency_tracking.ipynb"))
    rows = {r["freq_hz_cmd"]: r for r in m["per_freq"]}
    assert set(rows) == {1.5, 2.0, 2.5, 3.0, 3.5, 4.0}
    for f in (2.0, 2.5, 3.0, 3.5, 4.0):
        assert not rows[f]["fell"], f
        assert abs(rows[f]["deviation_mean_hz"]) < 0.1, rows[f]

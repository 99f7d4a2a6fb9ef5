"""The seed-spread tables of a low-level recipe (mw_lib.evaluation.seed_spread) on hand-made rows."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd

from mw_lib.evaluation import seed_spread as ss


def _rows():
    freqs = [1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
    rows = []
    for f in freqs:  # seed 1 within the bounds everywhere
        rows.append({"seed": 1, "freq_hz_cmd": f, "freq_hz_measured": f + 0.01, "deviation_mean_hz": 0.01,
                     "deviation_var": 0.001, "speed_mps": 0.8, "fell": False})
    for f in freqs:  # seed 2: too fast at 1.5 Hz, a large variance at 4 Hz, a fall at 3 Hz
        rows.append({"seed": 2, "freq_hz_cmd": f, "freq_hz_measured": f,
                     "deviation_mean_hz": 0.148 if f == 1.5 else -0.02,
                     "deviation_var": 0.02 if f == 4.0 else 0.001, "speed_mps": 0.8, "fell": f == 3.0})
    return pd.DataFrame(rows)


def test_summary_counts_each_bound():
    s = ss.seed_summary(_rows()).set_index("seed")
    assert s.loc[1, "meets_paper_bounds"] and s.loc[1, "freqs_within_bounds"] == 6
    assert not s.loc[2, "meets_paper_bounds"]
    # 1.5 Hz (mean), 3.0 Hz (fall) and 4.0 Hz (variance) are out: 3 of 6 remain.
    assert s.loc[2, "freqs_within_bounds"] == 3 and s.loc[2, "falls"] == 1
    assert np.isclose(s.loc[2, "max_abs_deviation_hz"], 0.148) and s.loc[2, "at_freq_hz"] == 1.5
    assert np.isclose(s.loc[2, "max_deviation_var"], 0.02)


def test_learning_curves_and_their_band(tmp_path):
    folders = {}
    for seed, scale in ((1, 1.0), (2, 3.0)):
        d = tmp_path / f"s{seed}"
        d.mkdir()
        steps = np.arange(1, 11) * 1000 + seed  # the logs' steps differ by a rollout
        pd.DataFrame({"time/total_timesteps": steps, "rollout/ep_rew_mean": scale * steps / 1000,
                      "other": 0}).to_csv(d / "progress.csv", index=False)
        folders[seed] = d
    curves = ss.learning_curves(folders)
    assert set(curves.columns) == {"seed", "env_steps", "ep_rew_mean"} and len(curves) == 20
    from mw_lib.plots.low_level import seed_learning_curves

    ax = seed_learning_curves(curves)
    mean = ax.get_lines()[0].get_ydata()
    x = ax.get_lines()[0].get_xdata() * 1e6
    # At 5,000 steps the two seeds read about 5 and 15: the mean is 10.
    assert np.isclose(np.interp(5000, x, mean), 10.0, atol=0.05)
    assert "2 seeds" in ax.get_legend().get_texts()[0].get_text()


def test_summary_per_recipe_keeps_recipes_apart():
    a, b = _rows().assign(recipe="prior"), _rows().assign(recipe="plain")
    b.loc[b["seed"] == 1, "deviation_mean_hz"] = 0.3  # plain seed 1 out at every f
    s = ss.seed_summary(pd.concat([a, b], ignore_index=True))
    assert list(zip(s["recipe"], s["seed"])) == [("prior", 1), ("prior", 2), ("plain", 1), ("plain", 2)]
    assert list(s["freqs_within_bounds"]) == [6, 3, 0, 3]


def test_seed_folders_finds_seed_one_and_its_siblings(tmp_path):
    base = tmp_path / "low_level_plain"
    for d in (base, tmp_path / "low_level_plain_s3"):
        d.mkdir()
        (d / "policy.zip").write_bytes(b"x")
    (tmp_path / "low_level_plain_s2").mkdir()  # no policy: not shipped
    assert ss.seed_folders(base) == {1: base, 3: tmp_path / "low_level_plain_s3"}

"""The report's Table I: the paper arm decides the paper's claims, the ours arm is reported as our
improvement, and without paper-arm results the claims are plainly not tested."""

import shutil

import pandas as pd
import pytest

from mw_lib import RESULTS_DIR
from mw_lib import report as rp

TRACKS = ("mLO1", "mJS4", "mJB1")
COLUMNS = ["arm", "reward", "seed", "track", "dt_max_s", "dt_mean_s", "beat_f_measure", "omega_std", "fell"]


def _inputs(dst):
    """The committed inputs (tables, metrics, figures, the sidecars) in a tmp folder."""
    for sub in ("tables", "metrics", "figures"):
        shutil.copytree(RESULTS_DIR / sub, dst / sub)
    for sidecar in (RESULTS_DIR / "checkpoints").glob("*/policy.json"):
        (dst / "checkpoints" / sidecar.parent.name).mkdir(parents=True, exist_ok=True)
        shutil.copy(sidecar, dst / "checkpoints" / sidecar.parent.name / "policy.json")
    (dst / "tables" / rp.ARMS_FILE).unlink(missing_ok=True)
    return dst


def _rows(arm, sigma, dt, seeds=(1, 2, 3), rewards=rp.REWARDS, fell=False):
    """Rows of a synthetic table1_arms.csv: sigma[reward], dt[reward] per seed (a small seed spread)."""
    return [{"arm": arm, "reward": r, "seed": s, "track": t, "dt_max_s": dt[r] + 0.001 * s,
             "dt_mean_s": dt[r] / 2, "beat_f_measure": 1.0, "omega_std": sigma[r] * (1 + 0.01 * s), "fell": fell}
            for t in TRACKS for r in rewards for s in seeds]


# The paper's shape: the rhythm reward smooth and aligned, the ablation rewards with large sigma.
PAPER_LIKE = dict(sigma={"rhythm": 0.03, "reward1": 2.0, "reward2": 0.9},
                  dt={"rhythm": 0.01, "reward1": 0.05, "reward2": 0.06})
# Ours-like: every reward smooth (the rhythm reward not the lowest sigma).
ALL_SMOOTH = dict(sigma={"rhythm": 0.04, "reward1": 0.03, "reward2": 0.035},
                  dt={"rhythm": 0.01, "reward1": 0.012, "reward2": 0.02})


def _build(root, rows, tmp_path):
    if rows is not None:
        pd.DataFrame(rows, columns=COLUMNS).to_csv(root / "tables" / rp.ARMS_FILE, index=False)
    out = tmp_path / "out" / "REPORT.md"
    result = rp.build_report(root, root, out)
    return result, out.read_text()


def _claims(result, key):
    return [(c["level"], c["reason"], c["setup"]) for c in result["claims"][key]]


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return _inputs(tmp_path_factory.mktemp("results"))


def test_without_the_arms_file_table1_is_not_tested_under_the_papers_setup(root, tmp_path):
    result, text = _build(root, None, tmp_path)
    assert result["verdicts"]["table1"] == "not tested"
    claims = _claims(result, "table1")
    ranking = [c for c in claims if c[1].startswith("ranking")]
    assert len(ranking) == 1 and ranking[0][0] == "not tested"
    assert "not tested under the paper's setup" in ranking[0][1]
    assert all(level == "not tested" for level, _, _ in claims)
    assert "table1_arms.csv is absent" in ranking[0][2]["model"]
    assert "**Not tested under the paper's setup**" in text
    # The shipped modulators (the ours arm, one seed each) are reported as our improvement.
    ours = _claims(result, "table1_ours")
    assert ours and all(reason.startswith("ours arm (our improvement)") for _, reason, _ in ours)
    assert all("arm ours" in setup["model"] and "seed" in setup["seeds"] for _, _, setup in ours)
    assert "| Table I, ours arm |" in text


def test_ours_rows_only_still_leave_the_papers_claims_not_tested(root, tmp_path):
    result, text = _build(root, _rows("ours", **ALL_SMOOTH), tmp_path)
    assert result["verdicts"]["table1"] == "not tested"
    assert "has no `paper` rows" in text
    ours = _claims(result, "table1_ours")
    ranking = [c for c in ours if "ranking" in c[1]]
    # All smooth: best dt on every track but not the lowest sigma -> close, from the seed means.
    assert ranking[0][0] == "close" and "seeds 1-3, mean over seeds" in ranking[0][2]["seeds"]
    assert "0.040 ± 0.000" in text or "0.041 ± 0.000" in text  # mean ± std over seeds in the arm's table


def test_the_paper_arm_decides_the_ranking_from_its_seed_means(root, tmp_path):
    rows = _rows("paper", **PAPER_LIKE) + _rows("ours", **ALL_SMOOTH)
    result, text = _build(root, rows, tmp_path)
    claims = _claims(result, "table1")
    ranking = [c for c in claims if c[1].startswith("paper arm, ranking")]
    assert ranking[0][0] == "reproduced"
    assert ranking[0][2]["model"].startswith("arm paper") and ranking[0][2]["seeds"] == "seeds 1-3, mean over seeds"
    ablation = [c for c in claims if "Reward1/Reward2" in c[1]]
    assert ablation[0][0] == "reproduced"
    assert result["verdicts"]["table1"] == "reproduced"
    # The ours arm's own verdicts, labelled as our improvement, do not decide the paper's section.
    ours = _claims(result, "table1_ours")
    assert [c[0] for c in ours if "ranking" in c[1]] == ["close"]
    assert [c[0] for c in ours if "Reward1/Reward2" in c[1]] == ["not reproduced"]
    assert result["verdicts"]["table1_ours"] == "not reproduced"
    assert "The paper arm (`mw_lib.training.high_level.arm_configs('paper')`" in text


def test_a_paper_arm_that_misses_the_ranking_is_not_reproduced(root, tmp_path):
    result, _ = _build(root, _rows("paper", **ALL_SMOOTH), tmp_path)
    claims = _claims(result, "table1")
    assert [c[0] for c in claims if "ranking" in c[1]] == ["close"]  # best dt, not lowest sigma
    worse = dict(sigma={"rhythm": 0.5, "reward1": 0.03, "reward2": 0.035},
                 dt={"rhythm": 0.2, "reward1": 0.012, "reward2": 0.02})
    result, _ = _build(root, _rows("paper", **worse), tmp_path)
    claims = _claims(result, "table1")
    assert [c[0] for c in claims if "ranking" in c[1]] == ["not reproduced"]
    assert result["verdicts"]["table1"] == "not reproduced"


def test_missing_paper_rows_make_that_claim_not_tested(root, tmp_path):
    rows = _rows("paper", **PAPER_LIKE, rewards=("rhythm", "reward1"))
    result, _ = _build(root, rows, tmp_path)
    claims = _claims(result, "table1")
    ranking = [c for c in claims if "ranking" in c[1]]
    assert ranking[0][0] == "not tested" and "mLO1/reward2" in ranking[0][1]
    per_track = [c for c in claims if "rhythm reward: Δt_max" in c[1]]
    assert len(per_track) == 3 and all(c[0] == "reproduced" for c in per_track)
    assert result["verdicts"]["table1"] == "not tested"


def test_a_paper_seed_that_fell_fails_its_track(root, tmp_path):
    rows = _rows("paper", **PAPER_LIKE)
    rows[0]["fell"] = True  # mLO1, rhythm, seed 1
    result, _ = _build(root, rows, tmp_path)
    mlo1 = [c for c in _claims(result, "table1") if c[1].startswith("paper arm, mLO1")]
    assert mlo1 and all(c[0] == "not reproduced" and "1 of 3 seeds fell" in c[1] for c in mlo1)

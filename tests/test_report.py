"""The reproduction report: regenerated from the shipped inputs, loud on a missing one, verdicts by rule."""

import re
import shutil

import pytest

from mw_lib import RESULTS_DIR
from mw_lib import report as rp

SHIPPED_REPORT = RESULTS_DIR / "REPORT.md"


def _copy_inputs(dst):
    """A copy of the shipped inputs (tables, metrics, figures) to mutate."""
    for sub in ("tables", "metrics", "figures"):
        shutil.copytree(RESULTS_DIR / sub, dst / sub)
    return dst


def test_report_regenerates_from_the_shipped_inputs(tmp_path):
    before = SHIPPED_REPORT.stat().st_mtime_ns if SHIPPED_REPORT.exists() else None
    out = tmp_path / "REPORT.md"
    result = rp.build_report(RESULTS_DIR, RESULTS_DIR, out, smoke=True)
    text = out.read_text()
    assert result["missing"] == []
    assert "not available" not in text
    for key in ("fig1", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "grf", "table1", "fig8",
                "realtime", "fig9"):
        assert result["verdicts"][key] in rp.VERDICTS, key
    assert "## Summary" in text and "## Beyond the paper" in text
    # Figure links are relative to the report and point at files that exist.
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert links and all((out.parent / link).resolve().is_file() for link in links)
    # The shipped report is not touched.
    after = SHIPPED_REPORT.stat().st_mtime_ns if SHIPPED_REPORT.exists() else None
    assert before == after


@pytest.mark.parametrize("rel", ["tables/frequency_tracking.csv", "metrics/02_oscillator.json",
                                 "tables/table1_rhythm_sync.csv", "metrics/08_realtime.json",
                                 "figures/fig7_base_height.png", "metrics/09_report.json"])
def test_a_missing_input_raises_naming_the_file(tmp_path, rel):
    root = _copy_inputs(tmp_path / "results")
    (root / rel).unlink()
    out = tmp_path / "out" / "REPORT.md"
    with pytest.raises(rp.MissingInputError, match=rel.split("/")[-1].replace(".", r"\.")):
        rp.build_report(root, root, out)
    assert not out.exists()  # nothing half-written, no stale page


def test_allow_missing_leaves_the_section_out_visibly(tmp_path):
    root = _copy_inputs(tmp_path / "results")
    (root / "tables/frequency_tracking.csv").unlink()
    out = tmp_path / "REPORT.md"
    result = rp.build_report(root, root, out, allow_missing=True)
    text = out.read_text()
    assert "not available: " in text and "frequency_tracking.csv missing" in text
    missing = {key for key, _ in result["missing"]}
    assert {"fig5", "fig6", "fig7"} <= missing
    assert "fig6" not in result["verdicts"]


def test_optional_inputs_may_be_absent(tmp_path):
    root = _copy_inputs(tmp_path / "results")
    seeds = root / "tables/rhythm_seeds.csv"
    if seeds.exists():
        seeds.unlink()
    out = tmp_path / "REPORT.md"
    rp.build_report(root, root, out)
    assert "only seed 1 of each modulator is shipped" in out.read_text()


def _rows(devs, var=0.0001, fell=False):
    return [{"deviation_mean_hz": d, "deviation_var": var, "fell": fell} for d in devs]


def test_frequency_verdict_thresholds():
    assert rp.freq_verdict(_rows([0.01, -0.04, 0.049]), "x").level == "reproduced"
    assert rp.freq_verdict(_rows([0.01, 0.06, 0.02]), "x").level == "close"  # one miss
    assert rp.freq_verdict(_rows([0.07, 0.08, 0.09]), "x").level == "close"  # all under 2x
    assert rp.freq_verdict(_rows([0.2, 0.3, 0.02]), "x").level == "not reproduced"
    assert rp.freq_verdict(_rows([0.01, 0.01], fell=True), "x").level == "not reproduced"
    assert rp.freq_verdict(_rows([0.01, 0.01], var=0.02), "x").level == "close"


def test_verdict_levels_and_worst():
    v = [rp.Verdict("reproduced", "a"), rp.Verdict("close", "b")]
    assert rp.worst(v) == "close"
    assert rp.worst(v + [rp.Verdict("not reproduced", "c")]) == "not reproduced"
    with pytest.raises(ValueError):
        rp.Verdict("fine", "d")


def test_markdown_tables_escape_pipes():
    lines = rp.md_table(["a"], [("|x|",)])
    assert lines[-1] == r"| \|x\| |"


@pytest.mark.notebook
@pytest.mark.slow
def test_notebook_09_smoke_writes_its_report_to_scratch(smoke_notebook):
    before = SHIPPED_REPORT.stat().st_mtime_ns if SHIPPED_REPORT.exists() else None
    artifacts = smoke_notebook("09_report.ipynb")
    text = (artifacts / "REPORT.md").read_text()
    assert "SMOKE run" in text and "## Summary" in text
    for name in ("fig1_two_gaits.png", "fig3_hierarchy.png", "fig9_beat_lamp.png"):
        assert (artifacts / "figures" / name).is_file()
    after = SHIPPED_REPORT.stat().st_mtime_ns if SHIPPED_REPORT.exists() else None
    assert before == after

"""The reproduction report: regenerated from the shipped inputs, loud on a missing one, verdicts by rule."""

import difflib
import re
import shutil

import pytest

from mw_lib import RESULTS_DIR
from mw_lib import report as rp

SHIPPED_REPORT = RESULTS_DIR / "REPORT.md"


def _copy_inputs(dst):
    """A copy of the shipped inputs (tables, metrics, figures, the checkpoints' sidecars) to mutate."""
    for sub in ("tables", "metrics", "figures"):
        shutil.copytree(RESULTS_DIR / sub, dst / sub)
    for sidecar in (RESULTS_DIR / "checkpoints").glob("*/policy.json"):
        (dst / "checkpoints" / sidecar.parent.name).mkdir(parents=True, exist_ok=True)
        shutil.copy(sidecar, dst / "checkpoints" / sidecar.parent.name / "policy.json")
    return dst


def test_report_regenerates_from_the_shipped_inputs(tmp_path):
    before = SHIPPED_REPORT.stat().st_mtime_ns if SHIPPED_REPORT.exists() else None
    out = tmp_path / "REPORT.md"
    result = rp.build_report(RESULTS_DIR, RESULTS_DIR, out, smoke=True)
    text = out.read_text()
    assert result["missing"] == []
    assert "not available" not in text
    for key in ("fig1", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "grf", "table1", "table1_ours",
                "fig8", "realtime", "fig9"):
        assert result["verdicts"][key] in rp.VERDICTS, key
    # Every verdict names its deciding setup, with its data, beside it on the page.
    for key, claims in result["claims"].items():
        for claim in claims:
            assert claim["setup"]["data"].strip(), (key, claim)
    assert text.count("· *setup:* ") == sum(len(c) for c in result["claims"].values())
    assert "## Summary" in text and "## Beyond the paper" in text
    # Figure links are relative to the report and point at files that exist.
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert links and all((out.parent / link).resolve().is_file() for link in links)
    # The shipped report is not touched.
    after = SHIPPED_REPORT.stat().st_mtime_ns if SHIPPED_REPORT.exists() else None
    assert before == after


# The one line of the page that carries the generation time and the git commit.
GENERATED = re.compile(re.escape(rp.GENERATED_PREFIX) + r"\d{4}-\d\d-\d\d \d\d:\d\d UTC, git `([0-9a-f]+|unknown)`\.")


def test_the_committed_report_is_what_build_report_makes_of_the_committed_results(tmp_path):
    """results/REPORT.md is build_report's page on the committed results, called as notebook 09 and
    `python -m mw_lib report --committed` call it (inputs and notebook 09's own outputs both
    results/, links relative to results/), line by line, apart from the line with the generation
    time and the git commit. Regenerate with: .venv/bin/python -m mw_lib report --committed"""
    out = tmp_path / "REPORT.md"
    rp.build_report(RESULTS_DIR, RESULTS_DIR, out, links_from=RESULTS_DIR)
    committed, rebuilt = SHIPPED_REPORT.read_text().splitlines(), out.read_text().splitlines()
    for lines in (committed, rebuilt):
        stamped = [line for line in lines if line.startswith(rp.GENERATED_PREFIX)]
        assert len(stamped) == 1 and GENERATED.fullmatch(stamped[0]), stamped  # not a smoke page either
    keep = [line for line in committed if not GENERATED.fullmatch(line)]
    new = [line for line in rebuilt if not GENERATED.fullmatch(line)]
    diff = list(difflib.unified_diff(keep, new, "results/REPORT.md (committed)", "build_report (now)",
                                     lineterm="", n=0))
    assert not diff, ("results/REPORT.md is stale: regenerate it with `.venv/bin/python -m mw_lib report "
                      "--committed`\n" + "\n".join(diff[:60]))


@pytest.mark.parametrize("rel", ["tables/frequency_tracking.csv", "metrics/02_oscillator.json",
                                 "tables/table1_rhythm_sync.csv", "metrics/08_realtime.json",
                                 "figures/fig7_base_height.png", "metrics/09_report.json",
                                 "checkpoints/high_level_rhythm/policy.json"])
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


FREQ_SETUP = {"model": "low level sim-G", "data": "the paper's six frequencies (test)", "seeds": "seed 1"}


def test_frequency_verdict_thresholds():
    assert rp.freq_verdict(_rows([0.01, -0.04, 0.049]), "x", FREQ_SETUP).level == "reproduced"
    assert rp.freq_verdict(_rows([0.01, 0.06, 0.02]), "x", FREQ_SETUP).level == "close"  # one miss
    assert rp.freq_verdict(_rows([0.07, 0.08, 0.09]), "x", FREQ_SETUP).level == "close"  # all under 2x
    assert rp.freq_verdict(_rows([0.2, 0.3, 0.02]), "x", FREQ_SETUP).level == "not reproduced"
    assert rp.freq_verdict(_rows([0.01, 0.01], fell=True), "x", FREQ_SETUP).level == "not reproduced"
    assert rp.freq_verdict(_rows([0.01, 0.01], var=0.02), "x", FREQ_SETUP).level == "close"


SETUP = rp.Setup(model="arm ours", data="Table I stand-ins (test)", seeds="seeds 1-3")


def _v(level):
    return rp.Verdict(level, level, SETUP)


def test_verdict_levels_and_worst():
    v = [_v("reproduced"), _v("close")]
    assert rp.worst(v) == "close"
    assert rp.worst(v + [_v("not reproduced")]) == "not reproduced"
    assert rp.worst(v + [_v("not tested")]) == "not tested"
    assert rp.worst([_v("not tested"), _v("not reproduced")]) == "not reproduced"
    with pytest.raises(ValueError):
        rp.Verdict("fine", "d", SETUP)


def test_illustrations_neither_decide_nor_mask():
    # A section of illustrations only is an illustration ...
    assert rp.worst([_v("illustration"), _v("illustration")]) == "illustration"
    # ... and beside claims an illustration counts for nothing: it masks no failure, lifts no success.
    assert rp.worst([_v("illustration"), _v("not reproduced")]) == "not reproduced"
    assert rp.worst([_v("not reproduced"), _v("illustration")]) == "not reproduced"
    assert rp.worst([_v("illustration"), _v("reproduced")]) == "reproduced"
    assert rp.worst([_v("illustration"), _v("close")]) == "close"
    section = rp.Section("x", "Fig. X: a diagram", "", [], [], [_v("illustration")])
    assert section.level == "illustration"
    assert "illustration" in _v("illustration").markdown()


@pytest.mark.parametrize("setup", [
    None, "", "Table I stand-ins", {"arm": "ours", "seeds": "1-3"},
    {"arm": "ours", "data": ""}, {"model": "x", "data": "  "}, {"data": "none"}, {"data": "unknown"},
    {"data": "x", "colour": "red"}])
def test_a_verdict_naming_no_data_is_refused(setup):
    with pytest.raises(ValueError):
        rp.Verdict("reproduced", "a claim", setup)


def test_a_setup_naming_no_data_is_refused():
    for data in ("", " ", "-", "None", "n/a"):
        with pytest.raises(ValueError):
            rp.Setup(data=data, model="arm ours", seeds="seed 1")
    with pytest.raises(TypeError):  # data is required
        rp.Setup(model="arm ours")
    with pytest.raises(TypeError):  # so is the setup of a verdict
        rp.Verdict("reproduced", "a claim")


def test_a_setup_as_a_dict_and_its_text():
    v = rp.Verdict("close", "a claim", {"arm": "arm paper", "data": "Table I stand-ins (test)", "seeds": "seeds 1-3"})
    assert v.setup == rp.Setup(model="arm paper", data="Table I stand-ins (test)", seeds="seeds 1-3")
    assert v.setup.text() == "arm paper; Table I stand-ins (test); seeds 1-3"
    assert v.markdown().endswith("· *setup:* arm paper; Table I stand-ins (test); seeds 1-3")
    assert rp.seeds_text([3, 1, 2]) == "seeds 1-3" and rp.seeds_text([2]) == "seed 2"
    assert rp.seeds_text([1, 3]) == "seeds 1, 3"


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

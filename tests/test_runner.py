"""The notebook runner: executes generated notebooks, injects parameters, names failures."""

import json

import nbformat
import pytest

from mw_lib.runner import (EXECUTED_DIR, NotebookError, list_notebooks, load_metrics,
                           record_metrics, run_notebooks)


def _write_notebook(path, *sources):
    """Writes a notebook: a markdown title, a `parameters` cell (SMOKE = False), then sources."""
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell("SMOKE = False")
    params.metadata["tags"] = ["parameters"]
    nb.cells = [nbformat.v4.new_markdown_cell(f"# {path.stem}"), params]
    nb.cells += [nbformat.v4.new_code_cell(src) for src in sources]
    nb.metadata["kernelspec"] = {"name": "mw_lib", "display_name": "Python (mw_lib)",
                                 "language": "python"}
    nbformat.write(nb, path)
    return path


@pytest.fixture
def notebooks(tmp_path):
    folder = tmp_path / "notebooks"
    folder.mkdir()
    return folder


def test_runs_in_order_injects_parameters_and_sets_environment(notebooks, tmp_path):
    log = tmp_path / "order.txt"
    for nn in ("02", "01"):
        _write_notebook(
            notebooks / f"{nn}_step.ipynb",
            "import json, os\n"
            f"with open({str(log)!r}, 'a') as f:\n"
            f"    f.write(json.dumps(['{nn}', SMOKE, os.environ['MUJOCO_GL']]) + '\\n')")
    _write_notebook(notebooks / "notes.ipynb", "raise RuntimeError('not numbered: never run')")
    out = tmp_path / "out"
    results = run_notebooks(smoke=True, out_dir=out, notebooks_dir=notebooks, verbose=False)
    assert [r.notebook for r in results] == ["01_step.ipynb", "02_step.ipynb"]
    assert [json.loads(line) for line in log.read_text().splitlines()] == [
        ["01", True, "egl"], ["02", True, "egl"]]
    executed = nbformat.read(out / "01_step.ipynb", as_version=4)
    tags = [c.metadata.get("tags", []) for c in executed.cells]
    assert ["injected-parameters"] in tags
    assert all(r.output_path.parent == out for r in results)


def test_only_selects_notebooks_by_prefix(notebooks):
    for nn in ("00", "01", "02"):
        _write_notebook(notebooks / f"{nn}_x.ipynb")
    assert [p.name for p in list_notebooks(notebooks, only=["2", "00"])] == [
        "00_x.ipynb", "02_x.ipynb"]
    with pytest.raises(NotebookError, match="07"):
        list_notebooks(notebooks, only=["07"])


def test_failure_names_notebook_cell_and_exception(notebooks, tmp_path):
    _write_notebook(notebooks / "01_ok.ipynb", "x = 1")
    # Cells: 0 markdown, 1 parameters, 2 the failing one, 3 never reached.
    _write_notebook(notebooks / "02_broken.ipynb",
                    "value = 41 + 1  # the failing cell\nraise ValueError(f'bad value {value}')",
                    "raise AssertionError('must not run')")
    _write_notebook(notebooks / "03_after.ipynb", "x = 3")
    with pytest.raises(NotebookError) as info:
        run_notebooks(smoke=True, out_dir=tmp_path / "out", notebooks_dir=notebooks,
                      verbose=False)
    err = info.value
    assert (err.notebook, err.cell_index, err.ename) == ("02_broken.ipynb", 2, "ValueError")
    message = str(err)
    assert "02_broken.ipynb" in message and "cell 2" in message
    assert "value = 41 + 1  # the failing cell" in message
    assert "ValueError: bad value 42" in message
    assert not (tmp_path / "out" / "03_after.ipynb").exists(), "the run stops at the failure"


def test_cell_timeout_names_the_cell(notebooks, tmp_path):
    # A cell after the slow one: the error names the cell that timed out, not the last one.
    _write_notebook(notebooks / "01_slow.ipynb", "x = 1", "import time\ntime.sleep(30)", "y = 2")
    with pytest.raises(NotebookError) as info:
        run_notebooks(out_dir=tmp_path / "out", notebooks_dir=notebooks, timeout_s=2,
                      verbose=False)
    assert (info.value.notebook, info.value.cell_index) == ("01_slow.ipynb", 3)
    assert "timed out" in str(info.value) and "import time" in str(info.value)


def test_smoke_run_refuses_to_overwrite_executed_results(notebooks):
    _write_notebook(notebooks / "01_x.ipynb")
    with pytest.raises(ValueError, match="executed"):
        run_notebooks(smoke=True, out_dir=EXECUTED_DIR, notebooks_dir=notebooks)


def test_smoke_metrics_go_to_the_scratch_folder(notebooks, tmp_path):
    _write_notebook(notebooks / "01_metrics.ipynb",
                    "from mw_lib.runner import record_metrics\n"
                    "record_metrics('01_metrics', {'dt_max_s': 0.05}, smoke=SMOKE)")
    out = tmp_path / "out"
    run_notebooks(smoke=True, out_dir=out, notebooks_dir=notebooks, verbose=False)
    assert load_metrics("01_metrics", out / "artifacts") == {"dt_max_s": 0.05}


def test_record_metrics_round_trip(tmp_path, monkeypatch):
    monkeypatch.setenv("MW_SCRATCH_DIR", str(tmp_path))
    path = record_metrics("99_x", {"a": 1.5}, smoke=True)
    assert path.parent == tmp_path / "metrics"
    assert load_metrics("99_x", tmp_path) == {"a": 1.5}


def test_kernel_of_another_environment_is_refused(monkeypatch):
    import sys

    from mw_lib import runner

    monkeypatch.setattr(sys, "executable", "/elsewhere/.venv/bin/python")
    with pytest.raises(NotebookError, match="make setup"):
        runner._check_kernel(runner.KERNEL_NAME)


def test_scrub_paths_makes_executed_notebooks_machine_independent(tmp_path):
    from mw_lib.runner import scrub_paths

    root, venv = tmp_path / "repo", tmp_path / "repo" / ".venv"
    nb = tmp_path / "x.ipynb"
    nb.write_text('{"input_path": "%s/notebooks/01.ipynb", "text": "%s/lib/site.py:3 warning; '
                  'cwd %s"}' % (root, venv, root))
    assert scrub_paths(nb, root=root, prefix=str(venv)) == 3
    text = nb.read_text()
    assert str(tmp_path) not in text
    assert '"notebooks/01.ipynb"' in text and "<venv>/lib/site.py" in text and "cwd ." in text


def test_committed_executed_notebooks_carry_no_absolute_paths():
    from mw_lib import REPO_ROOT

    for nb in sorted((REPO_ROOT / "results" / "executed").glob("*.ipynb")):
        text = nb.read_text()
        assert str(REPO_ROOT) not in text, f"{nb.name} names {REPO_ROOT}: run mw_lib.runner.scrub_paths"

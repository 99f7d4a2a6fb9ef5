"""Every numbered notebook in notebooks/ runs headless with SMOKE=True (through the runner)."""

import pytest

from mw_lib import NOTEBOOKS_DIR
from mw_lib.runner import list_notebooks

NOTEBOOKS = [path.name for path in list_notebooks(NOTEBOOKS_DIR)]


def test_there_are_notebooks():
    assert "00_overview.ipynb" in NOTEBOOKS


@pytest.mark.notebook
@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs_in_smoke_mode(name, smoke_notebook):
    artifacts = smoke_notebook(name)  # raises NotebookError naming the notebook and cell
    assert artifacts.parent.joinpath(name).is_file()


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_has_a_smoke_parameter(name):
    import nbformat

    nb = nbformat.read(NOTEBOOKS_DIR / name, as_version=4)
    tagged = [c for c in nb.cells if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(tagged) == 1, f"{name}: needs exactly one cell tagged `parameters`"
    assert "SMOKE = False" in tagged[0].source, f"{name}: its parameters cell sets SMOKE = False"

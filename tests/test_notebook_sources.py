"""The notebooks have one source: each is paired with a percent-format script in
notebooks/scripts/ (jupytext, notebooks/jupytext.toml), and the two agree; every code cell
parses; the first code cell is tagged `parameters` with SMOKE = False; one kernelspec; each
notebook ends with a computed 'what this shows'."""

import ast
import json
from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext")

NOTEBOOKS_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOKS_DIR.glob("[0-9][0-9]_*.ipynb"))


def _cells(nb):
    return [(c.cell_type, c.source.strip()) for c in nb.cells]


def test_every_notebook_has_its_script():
    scripts = {p.stem for p in (NOTEBOOKS_DIR / "scripts").glob("*.py")}
    assert NOTEBOOKS and {p.stem for p in NOTEBOOKS} == scripts


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_and_script_agree(path):
    script = NOTEBOOKS_DIR / "scripts" / f"{path.stem}.py"
    nb, py = jupytext.read(path), jupytext.read(script)
    assert _cells(nb) == _cells(py), (f"{path.name} and {script.name} differ: run "
                                      "`jupytext --sync notebooks/*.ipynb`")
    def tags(x):
        return [c.metadata.get("tags", []) for c in x.cells if c.cell_type == "code"]

    assert tags(nb) == tags(py)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_cells_parse_and_parameters_come_first(path):
    nb = json.loads(path.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    for c in code:
        src = "".join(c["source"])
        ast.parse("\n".join(l for l in src.splitlines() if not l.lstrip().startswith(("%", "!"))))
    first = code[0]
    assert "parameters" in first.get("metadata", {}).get("tags", [])
    assert "SMOKE = False" in "".join(first["source"])
    assert nb["metadata"]["kernelspec"]["name"] == "mw_lib"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_ends_with_what_it_showed(path):
    nb = json.loads(path.read_text())
    cells = nb["cells"]
    heads = [i for i, c in enumerate(cells) if c["cell_type"] == "markdown"
             and "what this shows" in "".join(c["source"]).lower()]
    assert heads, f"{path.name} has no 'What this shows' section"
    after = cells[heads[-1] + 1:]
    assert any(c["cell_type"] == "code" for c in after), \
        f"{path.name}: its 'What this shows' numbers must be computed by a code cell"


def test_one_kernelspec_for_every_notebook():
    """Every notebook, source and executed copy, names the same kernel."""
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    specs = {json.dumps(json.loads(p.read_text())["metadata"].get("kernelspec"), sort_keys=True): p.name
             for p in [*sorted((root / "notebooks").glob("*.ipynb")), *sorted((root / "results" / "executed").glob("*.ipynb"))]}
    assert len(specs) == 1, specs

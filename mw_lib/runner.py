"""Headless notebook runner: executes notebooks/NN_*.ipynb in order with papermill.

    python -m mw_lib.runner                      # every notebook, into results/executed/
    python -m mw_lib.runner --smoke --out scratch/smoke   # SMOKE=True, into a scratch folder
    python -m mw_lib.runner --only 01,02 --timeout 600

Each notebook runs on the Jupyter kernel `mw_lib` (registered into .venv by
environment/setup.sh), with MUJOCO_GL=egl, a per-cell timeout, its own folder as working
directory, and the given parameters injected after its cell tagged `parameters`. The executed
copy is written as OUT/NN_name.ipynb. The first failure stops the run with a `NotebookError`
naming the notebook, the cell (its index in the source notebook and the first line of its
source) and the exception.

Notebook conventions the runner relies on:
  - the parameters cell is tagged `parameters` and holds `SMOKE = False`; values derived from
    parameters are computed in a later cell (papermill injects after the tagged cell);
  - with SMOKE=True a notebook finishes in a few minutes on 2 CPU cores and writes nothing under
    results/: it writes its files to `output_dir(SMOKE)` (a scratch folder the runner names) and
    may record key metrics with `record_metrics(...)` for tests to read back;
  - every notebook runs on its own from the shipped files (data/, results/checkpoints/), so any
    subset can be run with --only.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from mw_lib import NOTEBOOKS_DIR, REPO_ROOT, RESULTS_DIR

# Name of the Jupyter kernel that environment/setup.sh registers (into .venv, --sys-prefix).
KERNEL_NAME = "mw_lib"
# Where full runs write their executed copies.
EXECUTED_DIR = RESULTS_DIR / "executed"
# Default scratch folder of smoke runs (git-ignored).
SMOKE_DIR = REPO_ROOT / "scratch" / "smoke"
# Per-cell timeouts in seconds: full runs (shipped checkpoints, no training) and smoke runs.
# Notebook 01's validation cells run six trackers over 48-60 tunes; with the three-network
# offline ensemble (v8) its test-like validation cell passed 1800 s on 2 cores (2026-12-24), so a
# full run allows 90 min per cell.
DEFAULT_TIMEOUT_S = 5400
# Smoke cells normally take seconds to a few minutes; on a slow, shared 2-core machine notebook
# 01's smoke training cell took 597 s and its test-set cell passed 600 s (CI of 18d29e3), so the
# limit is a safety net with room, not a target.
DEFAULT_SMOKE_TIMEOUT_S = 1200
# Seconds to wait for the kernel to start.
KERNEL_START_TIMEOUT_S = 120
# Environment variable through which the runner tells a notebook where smoke outputs go.
SCRATCH_ENV = "MW_SCRATCH_DIR"
# Glob of the numbered notebooks, run in sorted order.
NOTEBOOK_GLOB = "[0-9][0-9]_*.ipynb"


class NotebookError(RuntimeError):
    """A notebook that failed: names the notebook, the cell and the exception."""

    def __init__(self, notebook: str, cell_index: int | None, first_line: str, ename: str,
                 evalue: str, output_path: Path | None = None):
        self.notebook = notebook
        self.cell_index = cell_index
        self.first_line = first_line
        self.ename = ename
        self.evalue = evalue
        self.output_path = output_path
        where = "before any cell ran" if cell_index is None else (
            f"in cell {cell_index} (0-based index in the source notebook), "
            f"which starts with: {first_line!r}")
        message = f"notebook {notebook} failed {where}\n    {ename}: {evalue}"
        if output_path is not None:
            message += f"\n    executed copy with the traceback: {output_path}"
        super().__init__(message)


@dataclass
class NotebookResult:
    """One executed notebook."""

    notebook: str
    """file name of the source notebook"""
    output_path: Path
    """the executed copy"""
    seconds: float
    """wall time of its execution"""


# ---------------------------------------------------------------------------- helpers for notebooks

def output_dir(smoke: bool) -> Path:
    """Returns the folder a notebook writes its files to: results/ normally, scratch when smoke.

    A smoke run writes under `$MW_SCRATCH_DIR` (set by the runner to OUT/artifacts) or, when run
    by hand, under scratch/smoke/artifacts; it never overwrites the shipped results.
    """
    if not smoke:
        return RESULTS_DIR
    path = Path(os.environ.get(SCRATCH_ENV, SMOKE_DIR / "artifacts"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def record_metrics(name: str, metrics: dict, smoke: bool) -> Path:
    """Writes a notebook's key metrics as JSON to output_dir(smoke)/metrics/{name}.json."""
    path = output_dir(smoke) / "metrics" / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(metrics, indent=2, sort_keys=True, default=float) + "\n")
    return path


def load_metrics(name: str, root: Path) -> dict:
    """Reads metrics recorded by `record_metrics` under `root` (output_dir of that run)."""
    return json.loads((Path(root) / "metrics" / f"{name}.json").read_text())


# ---------------------------------------------------------------------------- the runner

def list_notebooks(notebooks_dir: Path = NOTEBOOKS_DIR, only=None) -> list[Path]:
    """Returns the numbered notebooks in order; `only` keeps those whose NN prefix is listed."""
    notebooks = sorted(Path(notebooks_dir).glob(NOTEBOOK_GLOB))
    if only:
        wanted = {str(o).strip().zfill(2) for o in only if str(o).strip()}
        notebooks = [nb for nb in notebooks if nb.name[:2] in wanted]
        found = {nb.name[:2] for nb in notebooks}
        missing = sorted(wanted - found)
        if missing:
            raise NotebookError(", ".join(f"{m}_*.ipynb" for m in missing), None, "",
                                "FileNotFoundError", f"no such notebook in {notebooks_dir}")
    return notebooks


def _check_kernel(kernel_name: str) -> None:
    """Checks that the kernel exists and, for ours, that it runs this interpreter's environment."""
    # Look in the venv's kernels before the user's (~/.local/share/jupyter), so that a `mw_lib`
    # kernel registered by another checkout cannot shadow this one.
    os.environ.setdefault("JUPYTER_PREFER_ENV_PATH", "1")
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        spec = KernelSpecManager().get_kernel_spec(kernel_name)
    except NoSuchKernel:
        raise NotebookError("(all)", None, "", "NoSuchKernel",
                            f"Jupyter kernel {kernel_name!r} is not registered; run "
                            "`make setup` (bash environment/setup.sh)") from None
    if kernel_name == KERNEL_NAME:
        kernel_bin = Path(os.path.abspath(spec.argv[0])).parent
        our_bin = Path(os.path.abspath(sys.executable)).parent
        if kernel_bin != our_bin:
            raise NotebookError("(all)", None, "", "KernelMismatch",
                                f"kernel {kernel_name!r} ({spec.resource_dir}) runs {spec.argv[0]}, "
                                f"not this environment's {sys.executable}; run `make setup` here")


def _source_cell_index(nb, index: int) -> int:
    """Maps a cell index of the executed notebook to its index in the source notebook."""
    injected = sum(
        1 for cell in nb.cells[:index]
        if "injected-parameters" in cell.get("metadata", {}).get("tags", [])
        or "papermill-error-cell-tag" in cell.get("metadata", {}).get("tags", []))
    return index - injected


def _first_line(source: str) -> str:
    for line in source.splitlines():
        if line.strip():
            return line.strip()
    return ""


def _failure_from_output(nb_name: str, output_path: Path, err: Exception) -> NotebookError:
    """Builds the error for an exception raised outside a cell (e.g. a cell timeout)."""
    import nbformat

    cell_index, first_line = None, ""
    try:
        nb = nbformat.read(output_path, as_version=4)
        # The cell that was running is the last one papermill started: after a timeout it marks
        # the cells it never reached 'completed' too, but without a start time.
        started = [i for i, cell in enumerate(nb.cells) if cell.cell_type == "code" and
                   cell.get("metadata", {}).get("papermill", {}).get("start_time") is not None]
        if started:
            cell = nb.cells[started[-1]]
            cell_index, first_line = _source_cell_index(nb, started[-1]), _first_line(cell.source)
    except Exception:  # noqa: BLE001 - the partial copy may be missing or unreadable
        pass
    summary = _first_line(str(err)) or repr(err)
    return NotebookError(nb_name, cell_index, first_line, type(err).__name__, summary,
                         output_path)


def scrub_paths(path: Path, root: Path = REPO_ROOT, prefix: str = sys.prefix) -> int:
    """Rewrites the absolute paths of this machine in an executed notebook (papermill's input and
    output paths, printed file names, warnings from site-packages): the virtual environment as
    `<venv>`, the checkout as repository-relative paths. Returns the number of replacements."""
    text = Path(path).read_text()
    count = 0
    for old, new in ((str(Path(prefix).resolve()), "<venv>"), (str(Path(root).resolve()) + "/", ""),
                     (str(Path(root).resolve()), ".")):
        count += text.count(old)
        text = text.replace(old, new)
    Path(path).write_text(text)
    return count


def run_notebook(path: Path, out_dir: Path, parameters: dict | None = None,
                 timeout_s: float = DEFAULT_TIMEOUT_S, kernel_name: str = KERNEL_NAME,
                 scratch_dir: Path | None = None) -> NotebookResult:
    """Executes one notebook into out_dir/<name>; raises NotebookError on failure."""
    import papermill as pm
    from papermill.exceptions import PapermillExecutionError

    path, out_dir = Path(path), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    output_path = out_dir / path.name
    env_before = {k: os.environ.get(k) for k in ("MUJOCO_GL", "PYOPENGL_PLATFORM", SCRATCH_ENV)}
    os.environ["MUJOCO_GL"] = "egl"
    os.environ["PYOPENGL_PLATFORM"] = "egl"
    if scratch_dir is not None:
        os.environ[SCRATCH_ENV] = str(scratch_dir)
    start = time.perf_counter()
    try:
        pm.execute_notebook(
            str(path), str(output_path), parameters=dict(parameters or {}),
            kernel_name=kernel_name, language="python", cwd=str(path.parent), progress_bar=False,
            start_timeout=KERNEL_START_TIMEOUT_S, execution_timeout=int(timeout_s))
    except PapermillExecutionError as err:
        import nbformat

        nb = nbformat.read(output_path, as_version=4)
        # The executed copy has papermill's error cells on top; find the failing cell by source.
        index = next((i for i, c in enumerate(nb.cells)
                      if c.get("metadata", {}).get("papermill", {}).get("exception")), None)
        cell_index = _source_cell_index(nb, index) if index is not None else err.cell_index
        raise NotebookError(path.name, cell_index, _first_line(err.source), err.ename,
                            err.evalue, output_path) from None
    except Exception as err:  # noqa: BLE001 - timeouts, dead kernels: report the running cell
        raise _failure_from_output(path.name, output_path, err) from err
    finally:
        for key, value in env_before.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        if output_path.exists():
            scrub_paths(output_path)
    return NotebookResult(path.name, output_path, time.perf_counter() - start)


def run_notebooks(smoke: bool = False, only=None, out_dir: Path | None = None,
                  timeout_s: float | None = None, notebooks_dir: Path = NOTEBOOKS_DIR,
                  parameters: dict | None = None, kernel_name: str = KERNEL_NAME,
                  notebooks=None, verbose: bool = True) -> list[NotebookResult]:
    """Executes the numbered notebooks in order and returns their results.

    smoke: inject SMOKE=True (small, fast runs; outputs go to a scratch folder).
    only: NN prefixes to run (e.g. ["01", "02"]); default every notebook.
    out_dir: where the executed copies go; default results/executed/ (smoke: scratch/smoke/).
    timeout_s: per-cell timeout; default DEFAULT_TIMEOUT_S (5400 s; smoke: 1200 s).
    parameters: further parameters to inject.
    notebooks: explicit notebook paths (instead of notebooks_dir and only).
    Stops at the first failing notebook with a NotebookError.
    """
    _check_kernel(kernel_name)
    if out_dir is None:
        out_dir = SMOKE_DIR if smoke else EXECUTED_DIR
    out_dir = Path(out_dir).resolve()
    if smoke and out_dir == EXECUTED_DIR.resolve():
        raise ValueError(f"smoke runs must not overwrite {EXECUTED_DIR}; pass another out_dir")
    if timeout_s is None:
        timeout_s = DEFAULT_SMOKE_TIMEOUT_S if smoke else DEFAULT_TIMEOUT_S
    params = {"SMOKE": bool(smoke), **(parameters or {})}
    scratch_dir = out_dir / "artifacts" if smoke else None
    paths = [Path(p) for p in notebooks] if notebooks is not None else list_notebooks(
        notebooks_dir, only)
    results = []
    for path in paths:
        if verbose:
            print(f"[runner] {path.name} (SMOKE={params['SMOKE']}) ...", flush=True)
        result = run_notebook(path, out_dir, params, timeout_s, kernel_name, scratch_dir)
        if verbose:
            print(f"[runner] {path.name} ok in {result.seconds:.1f} s -> {result.output_path}",
                  flush=True)
        results.append(result)
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m mw_lib.runner",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="inject SMOKE=True (fast runs)")
    parser.add_argument("--only", default="", help="comma-separated NN prefixes, e.g. 01,02")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for the executed copies (default results/executed/, "
                             "smoke: scratch/smoke/)")
    parser.add_argument("--timeout", type=float, default=None,
                        help=f"per-cell timeout in seconds (default {DEFAULT_TIMEOUT_S}, smoke {DEFAULT_SMOKE_TIMEOUT_S})")
    args = parser.parse_args(argv)
    only = [o for o in args.only.split(",") if o.strip()] or None
    start = time.perf_counter()
    try:
        results = run_notebooks(smoke=args.smoke, only=only, out_dir=args.out,
                                timeout_s=args.timeout)
    except NotebookError as err:
        print(f"[runner] FAILED: {err}", file=sys.stderr)
        return 1
    print(f"[runner] {len(results)} notebook(s) ok in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

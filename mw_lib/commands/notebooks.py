"""`python -m mw_lib notebooks [--only 01,07] [--smoke] [--out DIR] --json`: executes the numbered
notebooks headless with the notebook runner (`mw_lib.runner.run_notebooks`, also
`python -m mw_lib.runner`).

Without --smoke a notebook runs in full on the shipped checkpoints and writes its figures, tables
and metrics under results/ (that is what `make reproduce` does), its executed copy into --out
(default results/executed/). With --smoke it runs small and writes nothing under results/: the
executed copies and its files go to --out (default scratch/smoke/). A notebook that fails stops the
run with exit status 1, naming the notebook, the cell and the exception.
"""

from __future__ import annotations

import time
from pathlib import Path

NAME = "notebooks"
HELP = "execute the numbered notebooks headless (mw_lib.runner), in full or with --smoke"


def add_arguments(parser):
    from mw_lib import runner

    parser.add_argument("--only", default=None, metavar="NN,NN",
                        help="comma-separated NN prefixes of the notebooks to run, e.g. 01,07 "
                             "(default: every notebook)")
    parser.add_argument("--smoke", action="store_true",
                        help="inject SMOKE=True: small, fast runs that write into --out, never "
                             "under results/")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="folder for the executed copies (default: results/executed/, with "
                             "--smoke scratch/smoke/, in the repository)")
    parser.add_argument("--timeout", type=float, default=None, metavar="S",
                        help=f"per-cell timeout in seconds (default: {runner.DEFAULT_TIMEOUT_S}, "
                             f"with --smoke {runner.DEFAULT_SMOKE_TIMEOUT_S})")


def run(args) -> dict:
    from mw_lib import NOTEBOOKS_DIR, runner
    from mw_lib.commands._common import CommandFailed, stdout_to_stderr
    from mw_lib.errors import MwError

    only = [o.strip() for o in (args.only or "").split(",") if o.strip()] or None
    if only and not all(o.isdigit() and len(o) <= 2 for o in only):
        raise MwError(f"--only takes NN prefixes such as 01,07, got {args.only!r}")
    if args.timeout is not None and args.timeout <= 0:
        raise MwError(f"--timeout must be positive, got {args.timeout}")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise MwError(f"--out {args.out} is a file, not a folder")
    if args.smoke and args.out is not None and args.out.resolve() == runner.EXECUTED_DIR.resolve():
        raise MwError(f"--smoke runs must not overwrite {runner.EXECUTED_DIR}; pass another --out")
    try:
        notebooks = runner.list_notebooks(only=only)
    except runner.NotebookError as err:  # a prefix with no notebook: bad input
        raise MwError(f"--only {args.only}: no notebook {err.notebook} in {NOTEBOOKS_DIR}") from None
    out = args.out or (runner.SMOKE_DIR if args.smoke else runner.EXECUTED_DIR)
    start = time.perf_counter()
    try:
        with stdout_to_stderr():
            results = runner.run_notebooks(smoke=args.smoke, out_dir=out, timeout_s=args.timeout,
                                           notebooks=notebooks)
    except runner.NotebookError as err:
        raise CommandFailed(str(err)) from None
    out = Path(out).resolve()
    return {
        "smoke": bool(args.smoke),
        "out": str(out),
        # where the notebooks wrote their figures, tables and metrics
        "artifacts": str(out / "artifacts" if args.smoke else runner.output_dir(False)),
        "notebooks": [{"notebook": r.notebook, "executed": str(r.output_path), "seconds": r.seconds}
                      for r in results],
        "seconds": time.perf_counter() - start,
    }

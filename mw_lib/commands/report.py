"""`python -m mw_lib report [--out PATH | --committed] --json`: builds the reproduction report
(`mw_lib.report.build_report`) from the files the notebooks wrote under results/.

Every input is read from --inputs (notebooks 01-08's tables, metrics, figures) and --own (notebook
09's figures and metrics); a missing one is bad input (exit status 3, naming the file) unless
--allow-missing. The page goes to --out, a scratch path by default; the committed
results/REPORT.md is written only with --committed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mw_lib import RESULTS_DIR
from mw_lib.commands._common import RepoPath, repo_relative

NAME = "report"
HELP = "build the reproduction report (REPORT.md) from the notebooks' outputs (mw_lib.report)"
DEFAULT_OUT = RepoPath("scratch/report/REPORT.md")
DEFAULT_INPUTS = repo_relative(RESULTS_DIR)
COMMITTED = RESULTS_DIR / "REPORT.md"


def add_arguments(parser):
    from mw_lib.commands._common import param_default
    from mw_lib.report import build_report

    where = parser.add_mutually_exclusive_group()
    where.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="PATH",
                       help="where to write the Markdown page, not under results/ (see "
                            "--committed); the default is relative to the repository")
    where.add_argument("--committed", action="store_true",
                       help="write the committed report results/REPORT.md instead of --out")
    parser.add_argument("--inputs", type=Path, default=DEFAULT_INPUTS, metavar="DIR",
                        help="where notebooks 01-08 wrote tables/, metrics/, figures/ (the default "
                             "is relative to the repository)")
    parser.add_argument("--own", type=Path, default=DEFAULT_INPUTS, metavar="DIR",
                        help="where notebook 09 wrote its own figures and metrics (a smoke run's "
                             "artifacts folder for a smoke report)")
    parser.add_argument("--allow-missing", action=argparse.BooleanOptionalAction,
                        default=param_default(build_report, "allow_missing"),
                        help="replace a section whose inputs are missing by a 'not available' line "
                             "(drafts) instead of failing")
    parser.add_argument("--smoke", action=argparse.BooleanOptionalAction,
                        default=param_default(build_report, "smoke"),
                        help="label the page as built from a smoke run")


def run(args) -> dict:
    from mw_lib.commands._common import is_under, repo_path
    from mw_lib.errors import MwError
    from mw_lib.report import build_report

    out = COMMITTED if args.committed else repo_path(args.out)
    inputs, own = repo_path(args.inputs), repo_path(args.own)
    if not args.committed and is_under(out, RESULTS_DIR):
        raise MwError(f"--out {out} is under {RESULTS_DIR}; pass --committed to write the "
                      f"committed {COMMITTED.name}, or pick a path outside results/")
    if out.exists() and out.is_dir():
        raise MwError(f"--out {out} is a folder; give the path of the Markdown file")
    for flag, folder in (("--inputs", inputs), ("--own", own)):
        if not Path(folder).is_dir():
            raise MwError(f"{flag} {folder} is not a folder")
    result = build_report(inputs, own, out, allow_missing=args.allow_missing,
                          smoke=args.smoke)
    return {"path": str(result["path"]), "committed": bool(args.committed),
            "verdicts": result["verdicts"],
            "missing": [{"section": key, "error": err} for key, err in result["missing"]],
            "n_inputs": len(result["inputs"])}

"""`python -m mw_lib select-low --grf sim --candidate NAME=FOLDER ... --table PATH [--ship DEST]
--json`: choose a shipped low-level policy among candidate folders on validation data only
(`mw_lib.training.low_level_selection`): the validation frequencies and randomized worlds drawn
with the validation seed, never the six test frequencies or the test seed. Writes the table
(csv + md); with --ship, copies the chosen folder to DEST with the selection in its sidecar."""

from __future__ import annotations

NAME = "select-low"
HELP = "choose a low-level policy among candidate folders on validation data (and optionally ship it)"


def add_arguments(parser):
    from mw_lib.training import low_level_selection as sel

    parser.add_argument("--grf", choices=("sim", "predicted", "constant"), required=True,
                        help="G source the candidates are scored with (the deployment setting)")
    parser.add_argument("--candidate", action="append", required=True, metavar="NAME=FOLDER",
                        help="a candidate policy folder (policy.zip, vecnormalize.pkl, policy.json) "
                             "and its name in the table; repeat for each")
    parser.add_argument("--table", required=True, metavar="PATH",
                        help="where the table goes (PATH.md and PATH.csv)")
    parser.add_argument("--sets", nargs="+", default=list(sel.SETS),
                        help="randomization sets of mw_lib.evaluation.robustness to score on")
    parser.add_argument("--episodes", type=int, default=sel.EPISODES, help="episodes per set")
    parser.add_argument("--seconds", type=float, default=sel.SECONDS, help="seconds per episode")
    parser.add_argument("--workers", type=int, default=2, help="candidates scored in parallel")
    parser.add_argument("--validation-freqs", choices=sorted(sel.validation_freq_sets()),
                        default="standard",
                        help="validation frequencies: 'standard' (low_level.VALIDATION_FREQS_HZ) or "
                             "'slow-band' (adds 1.4 and 1.6 Hz, low_level.VALIDATION_FREQS_SLOW_BAND_HZ)")
    parser.add_argument("--scores", default=None, metavar="DIR",
                        help="keep each candidate's row in DIR (one JSON each, with the protocol); a "
                             "candidate already scored there by the same protocol is read, not "
                             "scored again (candidates trained at different times, chosen together)")
    parser.add_argument("--ship", default=None, metavar="DEST",
                        help="copy the chosen folder here (replacing it) with the selection record")


def run(args) -> dict:
    from pathlib import Path

    from mw_lib import REPO_ROOT
    from mw_lib.errors import MwError
    from mw_lib.evaluation.robustness import RANDOMIZATION_SETS
    from mw_lib.training import low_level_selection as sel

    candidates = {}
    for item in args.candidate:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            raise MwError(f"--candidate {item!r}: expected NAME=FOLDER")
        if name in candidates:
            raise MwError(f"--candidate {name!r} is given twice")
        if not (Path(folder) / "policy.zip").exists():
            raise MwError(f"--candidate {name}: {folder} has no policy.zip")
        candidates[name] = folder
    bad = [s for s in args.sets if s not in RANDOMIZATION_SETS]
    if bad:
        raise MwError(f"--sets {bad}: not randomization sets; choose from {list(RANDOMIZATION_SETS)}")
    if args.episodes < 1 or args.seconds <= 0 or args.workers < 1:
        raise MwError("--episodes and --workers must be at least 1 and --seconds positive")
    table = Path(args.table).with_suffix("")
    result = sel.compare_candidates(candidates, args.grf, table.with_suffix(".md"), args.episodes,
                                    args.seconds, tuple(args.sets), progress=not args.json,
                                    workers=args.workers,
                                    freqs_hz=sel.validation_freq_sets()[args.validation_freqs],
                                    scores_dir=args.scores)
    out = {"chosen": result["chosen"], "table": str(table.with_suffix(".md")), "rows": result["rows"]}
    if args.ship:
        path = table.with_suffix(".md").resolve()
        rel = str(path.relative_to(REPO_ROOT)) if path.is_relative_to(REPO_ROOT) else str(path)
        out["shipped_to"] = str(sel.ship_candidate(candidates[result["chosen"]], args.ship, result, rel))
    return out

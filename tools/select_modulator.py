"""Scores a modulator run on the validation tracks, or ships the seed chosen per reward
(`mw_lib.training.modulator_selection`: the rule, the tracks and where everything goes).

    python tools/select_modulator.py --evaluate runs/high_level_cyc_rhythm_s2   # -> runs/selection/
    python tools/select_modulator.py --ship 'runs/high_level_cyc_{reward}_s{seed}'
"""

import argparse
import json
from pathlib import Path

from mw_lib.training import modulator_selection as sel

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluate", type=Path, help="score this modulator folder")
    parser.add_argument("--ship", metavar="PATTERN", help="run folders, a pattern with {reward} and {seed}")
    parser.add_argument("--scores-dir", type=Path, default=sel.SCORES_DIR,
                        help="where the scores are written and read (default runs/selection)")
    args = parser.parse_args()
    if args.evaluate is not None:
        result = sel.score(args.evaluate, scores_dir=args.scores_dir)
        print(json.dumps({k: v for k, v in result.items() if k != "per_track"}, default=float))
    elif args.ship:
        print(sel.ship_selection(args.ship, scores_dir=args.scores_dir).to_string(index=False))
    else:
        parser.error("pass --evaluate FOLDER or --ship PATTERN")

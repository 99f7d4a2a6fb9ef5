"""Fits the GRF estimator of a finished predicted-G policy again, with a target lead
(`mw_lib.training.grf.refit_into`, docs/protocols.md): the policy files are copied unchanged, the
curriculum's estimator is kept in `curriculum_estimator/`, the new one replaces it, and the refit
(config, data, held-out MSE, commit, this command) goes into policy.json under `estimator_refit`.

    python tools/refit_grf_estimator.py SRC_FOLDER DEST_FOLDER [--lead-s 0.005] [--seed 11]

About 2.5 minutes on one core (64 robots x 20 s of rollouts).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from mw_lib.training.grf import EstimatorRefit, refit_into


def main(argv=None) -> int:
    defaults = EstimatorRefit()
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src", type=Path, help="predicted-G policy folder (policy.zip, grf_estimator.pt, ...)")
    ap.add_argument("dest", type=Path, help="folder written (replaced; may be SRC)")
    for field in ("lead_s", "n_envs", "seconds", "epochs", "seed"):
        value = getattr(defaults, field)
        ap.add_argument("--" + field.replace("_", "-"), type=type(value), default=value)
    args = ap.parse_args(argv)
    if not (args.src / "grf_estimator.pt").exists():
        print(f"{args.src} holds no predicted-G policy (no grf_estimator.pt)", file=sys.stderr)
        return 3
    refit = EstimatorRefit(lead_s=args.lead_s, n_envs=args.n_envs, seconds=args.seconds,
                           epochs=args.epochs, seed=args.seed)
    side = refit_into(args.src, args.dest, refit)
    side["estimator_refit"]["command"] = "python tools/refit_grf_estimator.py " + shlex.join(
        [str(args.src), str(args.dest)] + [f"--{k.replace('_', '-')}={getattr(refit, k)}"
                                           for k in ("lead_s", "n_envs", "seconds", "epochs", "seed")])
    (args.dest / "policy.json").write_text(json.dumps(side, indent=2, default=float))
    print(json.dumps(side["estimator_refit"]["heldout"], indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

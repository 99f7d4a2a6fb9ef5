"""Issue 18: why training the predicted-G policy on rough ground made it fall more there. The GRF
estimators of several policy folders are scored on the same rollouts (the first folder's policy
walking with its own estimator at rho = 1; `robustness.estimator_errors`), each against its own
training target, in three validation worlds: level ground with nothing randomized, the rough
validation set, and the standard training randomization (validation seed, 40 robots x 15 s).
Beside them, each folder's own curriculum record: the mean MSE on each new rollout before the
fit (`mse_before`) over its last 10 PPO iterations, i.e. on data the estimator had not seen.
With --swap, the first two folders' policies and estimators are also crossed (each policy with
each estimator) and walked in the rough validation set as `select-low` walks it
(`robustness.robustness_episodes`, 40 episodes x 20 s, validation seed): which part makes the falls.
Writes results/tables/grf_estimator_terrain_error.{csv,md}.

    python tools/grf_estimator_terrain_error.py [--episodes 40] [--seconds 15] [--swap] NAME=FOLDER ...

Validation worlds only; nothing is chosen or shipped here.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

TABLE = REPO_ROOT / "results/tables/grf_estimator_terrain_error.md"


def worlds() -> dict:
    from mw_lib.evaluation import robustness as rb

    return {"level": dataclasses.replace(rb.ROUGH, rough_height_range_m=(0.0, 0.0)),
            "rough": rb.ROUGH, "train": rb.TRAIN}


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.errors import MwError
    from mw_lib.evaluation import robustness as rb
    from mw_lib.policies.grf_estimator import GrfEstimator
    from mw_lib.policies.low_level import LowLevelPolicy
    from mw_lib.policies.registry import attach_grf_estimator

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", metavar="NAME=FOLDER")
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--swap", action="store_true",
                    help="also cross the first two folders' policies and estimators on the rough set")
    ap.add_argument("--table", type=Path, default=TABLE)
    args = ap.parse_args(argv)
    if args.swap and len(args.folders) < 2:
        raise MwError("--swap crosses the first two folders; give at least two")
    pairs = []
    for item in args.folders:
        if "=" not in item:
            raise MwError(f"{item!r}: give NAME=FOLDER")
        name, folder = item.split("=", 1)
        pairs.append((name, REPO_ROOT / folder))
    estimators = {name: GrfEstimator.load(folder) for name, folder in pairs}
    driver = LowLevelPolicy.load(pairs[0][1])
    attach_grf_estimator(driver, pairs[0][1], required=True)
    rows = {name: {"estimator": name, "folder": str(folder.relative_to(REPO_ROOT))} for name, folder in pairs}
    for name, folder in pairs:
        cur = json.loads((folder / "policy.json").read_text()).get("curriculum") or []
        rows[name]["curriculum_mse_before_last10"] = (float(np.mean([r["mse_before"] for r in cur[-10:]]))
                                                      if cur else float("nan"))
    falls = {}
    for world, rand in worlds().items():
        res = rb.estimator_errors(driver, estimators, rand, args.episodes, seconds=args.seconds)
        falls[world] = res.pop("falls")
        for name, mse in res.items():
            rows[name][f"mse_{world}"] = mse
        print(world, res, "falls", falls[world], flush=True)
    table = pd.DataFrame(list(rows.values()))
    swap_md = ""
    if args.swap:
        cross = []
        for pname, pfolder in pairs[:2]:
            for ename, efolder in pairs[:2]:
                policy = LowLevelPolicy.load(pfolder)
                policy.grf_estimator = GrfEstimator.load(efolder)
                ep = rb.robustness_episodes(policy, rb.ROUGH, 40, seconds=20.0, seed=rb.VALIDATION_SEED,
                                            progress=False)
                cross.append({"policy": pname, "estimator": ename, "rough_falls": int(ep["fell"].sum())})
                print(cross[-1], flush=True)
        swap_md = ("\n\nEach policy with each estimator in the rough validation set (40 episodes x 20 s, "
                   f"validation seed {rb.VALIDATION_SEED}, as `select-low` walks it):\n\n"
                   + pd.DataFrame(cross).to_markdown(index=False) + "\n")
    args.table.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.table.with_suffix(".csv"), index=False)
    args.table.write_text(
        "GRF estimators on the same validation rollouts (`python tools/grf_estimator_terrain_error.py "
        + " ".join(args.folders) + f"`): {pairs[0][0]}'s policy walks with its own estimator at "
        f"rho = 1, {args.episodes} robots x {args.seconds:g} s per world (validation seed "
        f"{rb.VALIDATION_SEED}, v_x = {rb.TEST_VX_MPS} m/s, f uniform in 1.5-4 Hz; falls: "
        + ", ".join(f"{w} {n}" for w, n in falls.items()) + "). MSE of G (dimensionless) against "
        "each estimator's own target over the robots standing, after the first second; "
        "`curriculum_mse_before_last10`: its own training's error on each new rollout before the "
        "fit, mean of the last 10 iterations. BLAS threads: OMP_NUM_THREADS="
        f"{os.environ.get('OMP_NUM_THREADS', 'unset')} (a fall count can move by one or two with it: "
        "floating point in the policy's and estimator's matrix products).\n\n" + table.to_markdown(index=False, floatfmt=".4f") + "\n"
        + swap_md)
    print(f"wrote {args.table}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Swing-foot clearance of low-level policies against the stepping frequency (issue 18's rough-ground
diagnosis; validation frequencies only). Each policy walks at v_x = 0.8 m/s on the flat floor, no
randomization, one robot per frequency (`frequency_tracking.rollout_low_level`, its own G source:
predicted G at rho = 1 for a predicted policy); from 4 s on, each foot's height above the floor
(the foot sphere's lowest point, m) is read after every control step, and the apex of each stepping
cycle is taken; the table gives the median apex per foot (cm). A foot that swings lower than the
rough ground's bumps (0-4 cm peak to peak in the `rough` set) can catch on them.

    python tools/swing_clearance.py [--policy NAME=FOLDER:SOURCE ...] [--out results/tables/low_level_swing_clearance]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

DEFAULT_POLICIES = ("predicted (shipped)=results/checkpoints/low_level_predicted:predicted",
                    "sim (shipped)=results/checkpoints/low_level_sim:sim")
START_S = 4.0
SECONDS = 8.0


def clearance_rows(name: str, folder: Path, source: str, freqs_hz) -> list[dict]:
    """One row per frequency: the median per-cycle apex of each foot (cm) and whether it fell."""
    import mujoco

    from mw_lib.evaluation.frequency_tracking import rollout_low_level
    from mw_lib.go1 import constants as c
    from mw_lib.policies.registry import load_low_level
    from mw_lib.tasks.phase_tracking import BatchedPhaseTracking

    policy = load_low_level(source, folder)
    traces = rollout_low_level(policy, freqs_hz, seconds=SECONDS, keep_states=True,
                               grf_source=source if source == "predicted" else None)
    model = BatchedPhaseTracking(1, policy.task_config).models[0]
    data = mujoco.MjData(model)
    feet = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in c.FOOT_NAMES]
    first = int(round(START_S / c.CONTROL_TIMESTEP))
    rows = []
    for i, f in enumerate(freqs_hz):
        z = []
        for state in traces["states"][i, first:]:
            mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            mujoco.mj_kinematics(model, data)
            z.append(data.geom_xpos[feet, 2] - c.FOOT_RADIUS)
        z = np.asarray(z)
        per_cycle = max(1, int(round(1.0 / f / c.CONTROL_TIMESTEP)))
        starts = range(0, len(z) - per_cycle + 1, per_cycle)
        apex = np.median([z[k:k + per_cycle].max(axis=0) for k in starts], axis=0)
        rows.append({"policy": name, "freq_hz": float(f), "fell": bool(traces["fell"][i]),
                     **{f"{leg}_apex_cm": 100 * float(a) for leg, a in zip(c.LEG_NAMES, apex)},
                     "front_apex_min_cm": 100 * float(apex[:2].min()),
                     "prior_swing_height_m": str(tuple(policy.task_config.prior_swing_height_m))})
    return rows


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.training.low_level import VALIDATION_FREQS_SLOW_BAND_HZ as VALIDATION_FREQS_HZ

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", action="append", metavar="NAME=FOLDER:SOURCE",
                        help=f"policy to measure (repeatable; default: {', '.join(DEFAULT_POLICIES)})")
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/low_level_swing_clearance"))
    args = parser.parse_args(argv)
    rows = []
    for spec in args.policy or DEFAULT_POLICIES:
        name, rest = spec.split("=", 1)
        folder, source = rest.rsplit(":", 1)
        rows += clearance_rows(name, REPO_ROOT / folder, source, VALIDATION_FREQS_HZ)
    df = pd.DataFrame(rows)
    out = Path(args.out)
    df.to_csv(out.with_suffix(".csv"), index=False)
    out.with_suffix(".md").write_text(
        "Swing-foot clearance against the stepping frequency (validation frequencies, flat floor, "
        f"v_x = 0.8 m/s, {START_S:g}-{SECONDS:g} s; `python tools/swing_clearance.py`): the median "
        "per-cycle apex of each foot above the floor (cm; legs RF, LF, RH, LH). The `rough` "
        "validation ground has bumps of 0-4 cm peak to peak.\n\n"
        + df.to_markdown(index=False, floatfmt=".2f") + "\n")
    print(df.to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

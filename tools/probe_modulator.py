"""Probes the modulator's training settings on the validation tracks (not Table I, not real music).

Each probe trains an r_Rhythm modulator (400 k high-level steps, seed 1, one rollout thread so two
probes can share the two cores) with the given discount, delta_omega regularizers and initial
policy noise, then walks it on `mw_lib.rhythm.validation_bank()` and writes one JSON row to
runs/probes/<name>.json. `--summarize` gathers the rows into results/tables/modulator_probes.{csv,md}.

    python tools/probe_modulator.py NAME --gamma 0.995 --rate-cost 1.0 --effort-cost 0.3 --log-std -1.5
    python tools/probe_modulator.py NAME --filter-s 0 --filter-cycles 1 --bound 3 --total-steps 800000
    python tools/probe_modulator.py NAME --evaluate FOLDER  # a modulator trained elsewhere, its sidecar's settings
    python tools/probe_modulator.py --summarize
"""

import argparse
import json
from pathlib import Path

from mw_lib.tasks.phase_modulation import DELTA_OMEGA_RATE_COST
from mw_lib.training.modulator_selection import per_track
from mw_lib.training.modulator_selection import summarize as summarize_tracks

ROOT = Path(__file__).resolve().parents[1]
PROBES = ROOT / "runs" / "probes"
# Columns of the probe table and the selection scores they show.
SUMMARY_COLUMNS = {"max dt_max_s": "max_dt_max_s", "mean dt_mean_s": "mean_dt_mean_s",
                   "max omega_std": "max_omega_std", "mean omega_std": "mean_omega_std",
                   "falls": "falls"}


def probe(name, gamma, rate_cost, effort_cost, log_std, total_steps, filter_s=0.0, filter_cycles=0.0,
          bound=None, jump_prob=0.0, n_offsets=1, potential=0.0, seed=1, relative_phases=True):
    """Trains a probe modulator into runs/probe_<name>/ and scores it (its sidecar holds the settings)."""
    from mw_lib.tasks import phase_modulation as pm
    from mw_lib.training.high_level import HighLevelConfig, train_high_level

    cfg = HighLevelConfig(n_threads=1, log_std_init=log_std, final_eval=False, gamma=gamma,
                          total_steps=total_steps, seed=seed, relative_phase_features=relative_phases)
    mod = pm.ModulationConfig(reward="rhythm", delta_omega_rate_cost=rate_cost,
                              delta_omega_cost=effort_cost, delta_omega_filter_s=filter_s,
                              delta_omega_filter_cycles=filter_cycles,
                              delta_omega_max=bound if bound is not None else pm.DELTA_OMEGA_MAX,
                              phase_jump_prob=jump_prob, phase_potential_scale=potential,
                              phase_potential_gamma=gamma)
    out = ROOT / "runs" / f"probe_{name}"
    train_high_level(cfg, mod, out, None, quiet=True)
    return evaluate(name, out, n_offsets)


def evaluate(name, folder, n_offsets=1):
    """Scores the modulator in `folder` on the validation tracks; writes runs/probes/<name>.json."""
    from mw_lib import rhythm

    high = rhythm.load_high_level(folder=folder)
    side = json.loads((Path(folder) / "policy.json").read_text())
    ppo, mod = side["ppo_config"], side["modulation_config"]
    rows = rhythm.evaluate_bank(high, rhythm.low_level_for(high), rhythm.validation_bank(n_offsets),
                                rhythm.VALIDATION_SECONDS)
    result = {"name": name, "gamma": ppo["gamma"], "rate_cost": mod.get("delta_omega_rate_cost", 0.0),
              "effort_cost": mod.get("delta_omega_cost", 0.0), "log_std_init": ppo["log_std_init"],
              "total_steps": ppo["total_steps"], "folder": str(folder),
              "filter_s": mod.get("delta_omega_filter_s", 0.0),
              "filter_cycles": mod.get("delta_omega_filter_cycles", 0.0),
              "bound": mod.get("delta_omega_max"), "jump_prob": mod.get("phase_jump_prob", 0.0),
              "starts_per_tempo": n_offsets, "potential": mod.get("phase_potential_scale", 0.0),
              "seed": side["seed"], "relative_phases": ppo.get("relative_phase_features", False),
              "per_track": per_track(rows)}
    PROBES.mkdir(parents=True, exist_ok=True)
    (PROBES / f"{name}.json").write_text(json.dumps(result, indent=1, default=float))
    return result


def summarize():
    import pandas as pd

    rows = []
    for path in sorted(PROBES.glob("*.json")):
        r = json.loads(path.read_text())
        scores = summarize_tracks(r["per_track"])
        rows.append({"probe": r["name"], "gamma": r["gamma"], "rate_cost": r["rate_cost"],
                     "effort_cost": r["effort_cost"], "log_std_init": r["log_std_init"],
                     "filter_s": r.get("filter_s", 0.0), "filter_cycles": r.get("filter_cycles", 0.0),
                     "bound": r.get("bound") or 2.0, "jump_prob": r.get("jump_prob", 0.0),
                     "potential": r.get("potential", 0.0), "seed": r.get("seed", 1),
                     "relative_phases": r.get("relative_phases", False),
                     "total_steps": r.get("total_steps"), "starts": r.get("starts_per_tempo", 1),
                     **{column: scores[key] for column, key in SUMMARY_COLUMNS.items()}})
    table = pd.DataFrame(rows).round(4)
    out = ROOT / "results" / "tables"
    table.to_csv(out / "modulator_probes.csv", index=False)
    (out / "modulator_probes.md").write_text(table.to_markdown(index=False) + "\n")
    print(table.to_string(index=False))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", nargs="?")
    parser.add_argument("--gamma", type=float, default=0.995)
    parser.add_argument("--rate-cost", type=float, default=DELTA_OMEGA_RATE_COST)
    parser.add_argument("--effort-cost", type=float, default=0.0)
    parser.add_argument("--log-std", type=float, default=-1.5)
    parser.add_argument("--filter-s", type=float, default=0.0, help="delta_omega low-pass time constant (s)")
    parser.add_argument("--filter-cycles", type=float, default=0.0,
                        help="delta_omega moving average, in step periods of the music")
    parser.add_argument("--bound", type=float, default=None, help="delta_omega bound (rad/s)")
    parser.add_argument("--jump-prob", type=float, default=0.0, help="music phase jumps per episode")
    parser.add_argument("--potential", type=float, default=0.0, help="phase-potential shaping scale")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-relative-phases", action="store_true",
                        help="plain MLP on the normalized observation (the modulators before the layer)")
    parser.add_argument("--offsets", type=int, default=1,
                        help="start phases per validation tempo (evenly spread over a beat period)")
    parser.add_argument("--total-steps", type=int, default=400_000)
    parser.add_argument("--evaluate", type=Path, default=None, help="score this modulator folder instead")
    parser.add_argument("--summarize", action="store_true")
    args = parser.parse_args()
    if args.summarize:
        summarize()
    else:
        result = (evaluate(args.name, args.evaluate, args.offsets) if args.evaluate is not None else
                  probe(args.name, args.gamma, args.rate_cost, args.effort_cost, args.log_std,
                        args.total_steps, args.filter_s, args.filter_cycles, args.bound,
                        args.jump_prob, args.offsets, args.potential, args.seed,
                        not args.no_relative_phases))
        for row in result["per_track"]:
            print(json.dumps(row, default=float))

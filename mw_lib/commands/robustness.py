"""`python -m mw_lib robustness [--policy sim|predicted|constant] [--episodes N] [--randomization
train|wide|slope|slope-level|rough] [--seed S] --json`: the shipped low-level policy in randomized worlds
(`mw_lib.evaluation.robustness`)."""

from __future__ import annotations

NAME = "robustness"
HELP = "walk the shipped low-level policy in randomized worlds and report falls and frequency deviations"


def add_arguments(parser):
    from mw_lib.evaluation.robustness import FREQ_RANGE_HZ, RANDOMIZATION_SETS, WARMUP_S

    parser.add_argument("--policy", choices=("sim", "predicted", "constant"), default="sim",
                        help="low-level policy by its G source (the shipped one of that source)")
    parser.add_argument("--checkpoint", default=None, help="policy folder instead of the shipped one")
    parser.add_argument("--episodes", type=int, default=20, help="number of episodes")
    parser.add_argument("--randomization", choices=RANDOMIZATION_SETS, default="train",
                        help="train: the standard training randomization (the shipped sim policy's, for every policy); wide: friction x0.4-1.5, mass -1..+2.5 kg, "
                             "motors x0.8-1.2, latency 0-40 ms, pushes 0.5 m/s every ~3 s; slope: "
                             "0-6 deg in any direction, IMU reads true gravity; slope-level: the "
                             "same, IMU gravity against the world vertical; rough: bumps 0.2 m "
                             "apart, 0-4 cm peak to peak (mw_lib.go1.terrain)")
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per episode")
    parser.add_argument("--vx", type=float, default=0.8, help="forward velocity command (m/s)")
    parser.add_argument("--freq-range", type=float, nargs=2, default=FREQ_RANGE_HZ, metavar=("LO", "HI"),
                        help="stepping-frequency command drawn uniformly in [LO, HI] Hz")
    parser.add_argument("--warmup", type=float, default=WARMUP_S, help="seconds excluded from the deviation")
    parser.add_argument("--batch-size", type=int, default=50, help="robots simulated together")
    parser.add_argument("--seed", type=int, default=0, help="seed of the frequencies and the world draws")
    parser.add_argument("--episodes-out", default=None, metavar="CSV",
                        help="also write one row per episode to this CSV file")
    parser.add_argument("--variant-sweep", action="store_true",
                        help="instead of randomized episodes: frequency tracking at the paper's six "
                             "frequencies on models that each differ in one contact or actuator "
                             "parameter (mw_lib.evaluation.model_variants.VARIANTS)")


def run(args) -> dict:
    from pathlib import Path

    from mw_lib import oscillator as osc
    from mw_lib.errors import MwError
    from mw_lib.evaluation import robustness as rb
    from mw_lib.policies.registry import load_low_level

    lo, hi = args.freq_range
    if not osc.FREQ_MIN_HZ <= lo <= hi <= osc.FREQ_MAX_HZ:
        raise MwError(f"--freq-range {lo} {hi} must lie in the trained range "
                      f"[{osc.FREQ_MIN_HZ}, {osc.FREQ_MAX_HZ}] Hz with LO <= HI")
    if args.batch_size < 1:
        raise MwError(f"--batch-size must be at least 1, got {args.batch_size}")
    policy = load_low_level(args.policy, args.checkpoint)
    if args.variant_sweep:
        from mw_lib.evaluation.model_variants import variant_sweep

        table = variant_sweep(policy, seconds=args.seconds, warmup_s=args.warmup, seed=args.seed,
                              progress=not args.json)
        if args.episodes_out:
            Path(args.episodes_out).parent.mkdir(parents=True, exist_ok=True)
            table.to_csv(args.episodes_out, index=False)
        return {"variants": table.to_dict(orient="records"), "policy": args.policy,
                "seconds": args.seconds, "seed": args.seed}
    dr = rb.randomization_set(args.randomization, policy)
    table = rb.robustness_episodes(policy, dr, args.episodes, seconds=args.seconds, vx_mps=args.vx,
                                   freq_range_hz=(lo, hi), seed=args.seed, batch_size=args.batch_size,
                                   warmup_s=args.warmup, progress=not args.json)
    if args.episodes_out:
        out = Path(args.episodes_out)
        out.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(out, index=False)
    falls = table[table["fell"]]
    return {**rb.summarize(table), "policy": args.policy, "randomization": args.randomization,
            "seed": args.seed, "seconds": args.seconds, "vx_mps": args.vx, "freq_range_hz": [lo, hi],
            "falls_detail": [{"freq_hz": round(float(r.freq_hz_cmd), 3), "time_s": float(r.fall_time_s),
                              "cause": r.fall_cause} for r in falls.itertuples()]}

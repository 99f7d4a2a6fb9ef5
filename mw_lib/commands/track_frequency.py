"""`python -m mw_lib track-frequency --freq-hz F`: the shipped low-level policy at one frequency."""

from __future__ import annotations

from mw_lib import oscillator as osc
from mw_lib.errors import MwError

NAME = "track-frequency"
HELP = "run the shipped low-level policy at a commanded stepping frequency and report the metrics"


def add_arguments(parser):
    parser.add_argument("--freq-hz", type=float, required=True, help="commanded stepping frequency (Hz)")
    parser.add_argument("--vx", type=float, default=0.8, help="forward velocity command (m/s)")
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated time (s)")
    parser.add_argument("--warmup", type=float, default=3.0, help="seconds excluded from the metrics")
    parser.add_argument("--grf", choices=("sim", "predicted", "constant"), default="sim",
                        help="G source of the oscillators (selects the matching policy)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--checkpoint", default=None, help="policy folder (default: the shipped one)")


def run(args) -> dict:
    from mw_lib.evaluation.frequency_tracking import evaluate_frequency_tracking
    from mw_lib.policies.registry import load_low_level

    if not osc.FREQ_MIN_HZ <= args.freq_hz <= osc.FREQ_MAX_HZ:
        raise MwError(f"--freq-hz {args.freq_hz} is outside the trained range "
                      f"[{osc.FREQ_MIN_HZ}, {osc.FREQ_MAX_HZ}] Hz")
    if abs(args.vx) <= osc.STAND_SPEED_MPS:
        raise MwError(f"--vx {args.vx} selects the oscillators' stand mode (|v_x| <= "
                      f"{osc.STAND_SPEED_MPS} m/s), which has no stepping frequency")
    if args.seconds <= args.warmup + 1.0:
        raise MwError(f"--seconds {args.seconds} leaves under 1 s after the {args.warmup}-s warm-up")
    policy = load_low_level(args.grf, args.checkpoint)
    grf_source = None if args.grf == "predicted" else args.grf
    result = evaluate_frequency_tracking(policy, [args.freq_hz], vx_mps=args.vx, seconds=args.seconds,
                                         warmup_s=args.warmup, seed=args.seed, grf_source=grf_source,
                                         with_traces=False)
    row = result["per_freq"][0]
    return {"freq_hz_cmd": row["freq_hz_cmd"], "freq_hz_measured": row["freq_hz_measured"],
            "deviation_mean_hz": row["deviation_mean_hz"], "deviation_var": row["deviation_var"],
            "speed_mps": row["speed_mps"], "base_height_mean_m": row["base_height_mean_m"],
            "base_height_range_m": row["base_height_range_m"], "fell": row["fell"],
            "n_cycles": row["n_cycles"], "grf": args.grf, "vx_mps": args.vx, "seconds": args.seconds}

"""What happens in the last half second before a low-level policy falls on rough ground, on the
validation draws only (`robustness --randomization rough --seed 1`, the draws its selection used).

For every fallen episode the states of the `--window` seconds before the fall are replayed
(MuJoCo kinematics and contacts, nothing simulated again) and read: the trunk's roll and pitch at
the fall, which way it went over, and per foot whether it was in swing (oscillator phase in
[0, pi)) and how it touched the ground: a **stub** is a swing foot carrying load (G > 0.05)
in the middle of its swing (phase 0.15 pi - 0.85 pi), i.e. the foot struck a bump on its way
forward; a **body contact** is any geom other than a foot touching the ground (none can in the
task the shipped policies walk in: only the feet collide, `TaskConfig.feet_only`). Also each foot's
clearance over the ground under it at mid-swing. Writes --out (.md, and .csv with one row per
fall).

    python tools/rough_falls.py [--policy predicted] [--episodes 100] [--seed 1] [--window 0.5]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

STUB_G = 0.05
MID_SWING = (0.15 * np.pi, 0.85 * np.pi)


def side_load(in_mid: np.ndarray, loaded: np.ndarray) -> float:
    """A window's side load: per leg (RF, LF, RH, LH) the share of its mid-swing steps that carry
    load, then the larger over the sides (RF-RH, LF-LH) of the smaller of the side's two legs;
    NaN when a leg had no mid-swing step in the window."""
    m = in_mid.sum(axis=0)
    if np.any(m == 0):
        return np.nan
    share = loaded.sum(axis=0) / m
    return float(max(min(share[0], share[2]), min(share[1], share[3])))


def fall_record(model, states: np.ndarray, grf: np.ndarray, phi: np.ndarray, layout) -> dict:
    """Reads one fall's window: states (T, nstate), G (T, 4), phases (T, 4), the last the fall."""
    import mujoco

    from mw_lib.go1 import constants as c
    from mw_lib.go1.physics import roll_pitch_deg
    from mw_lib.tasks.phase_tracking import _STATE_SPEC

    d = mujoco.MjData(model)
    foot_geoms = set()
    ground = {layout.floor_geom}
    from mw_lib.go1 import terrain

    ids = terrain.terrain_ids(model)
    if ids is not None:
        ground.add(ids[0])
    for leg in c.LEG_NAMES:
        foot_geoms.add(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, c.foot_name(leg)))
    stubs, body, clearance = [], set(), {leg: [] for leg in c.LEG_NAMES}
    dt = c.CONTROL_TIMESTEP
    t_end = states.shape[0] - 1
    for t in range(states.shape[0]):
        mujoco.mj_setState(model, d, states[t], _STATE_SPEC)
        mujoco.mj_forward(model, d)
        for k in range(d.ncon):
            g1, g2 = d.contact[k].geom1, d.contact[k].geom2
            other = g2 if g1 in ground else g1 if g2 in ground else None
            if other is not None and other not in foot_geoms:
                body.add(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, other) or f"geom{other}")
        for leg, name in enumerate(c.LEG_NAMES):
            p = phi[t, leg] % (2 * np.pi)
            foot = d.site_xpos[layout.foot_sites[leg]]
            if MID_SWING[0] <= p <= MID_SWING[1]:
                if grf[t, leg] > STUB_G:
                    stubs.append((name, round((t_end - t) * dt, 2)))
                if abs(p - np.pi / 2) < 0.1 * np.pi:
                    clearance[name].append(foot[2] - c.FOOT_RADIUS - terrain.height_at(model, foot[0], foot[1]))
    roll, pitch = roll_pitch_deg(states[-1, 1 + 3:1 + 7])  # qpos follows the time in the state
    first = {}
    for name, before in stubs:
        first[name] = max(first.get(name, 0.0), before)
    side = "right" if roll > 0 else "left"  # the side the trunk rolls down to
    on_side = [n for n in first if n.endswith("F") or n.endswith("H")]
    low = [n for n in on_side if (n[0] == "R") == (side == "right")]
    return {"roll_deg": roll, "pitch_deg": pitch, "low_side_stubbed": f"{len(low)} of {len(on_side)}",
            "over": ("roll right" if roll > 0 else "roll left") if abs(roll) >= abs(pitch) else
                    ("pitch down" if pitch > 0 else "pitch up"),
            "stubbed_feet": " ".join(f"{n}({first[n]:.2f}s)" for n in sorted(first, key=first.get, reverse=True)),
            "n_stub_steps": len(stubs),
            "body_contacts": " ".join(sorted(body)),
            **{f"clearance_{n}_cm": round(100 * float(np.median(v)), 1) if v else np.nan
               for n, v in clearance.items()}}


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.evaluation import robustness as rb
    from mw_lib.go1 import constants as c
    from mw_lib.music.train_beats import _git_commit
    from mw_lib.policies.registry import load_low_level

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="predicted", choices=("sim", "predicted"))
    parser.add_argument("--folder", default=None, help="a policy folder (default: the shipped one)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=rb.VALIDATION_SEED)
    parser.add_argument("--window", type=float, default=0.5, help="seconds read before each fall")
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/low_level_rough_falls.md"))
    args = parser.parse_args(argv)
    if args.seed == rb.TEST_SEED:
        raise SystemExit(f"seed {rb.TEST_SEED} is the test draw: this diagnosis runs on validation draws")
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    policy = load_low_level(args.policy, Path(args.folder) if args.folder else None)
    keep = {}
    n_win = int(round(args.window / c.CONTROL_TIMESTEP)) + 1

    def on_step(batch, step, env):
        buf = keep.setdefault(batch, {"env": env, "states": [], "grf": [], "phi": []})
        buf["env"] = env
        buf["states"].append(env.state.copy())
        buf["grf"].append(env.last_grf_sim.copy())
        buf["phi"].append(env.core.phi.copy())

    table = rb.robustness_episodes(policy, rb.randomization_set("rough"), args.episodes,
                                   seed=args.seed, on_step=on_step)
    # Stubs per second of every episode (after the warm-up, up to a fall): the base rate.
    rates, control_share, fall_share = [], [], []
    for _, ep in table.iterrows():
        b, i = divmod(int(ep.episode), 50)
        grf = np.stack(keep[b]["grf"])[:, i]
        phi = np.stack(keep[b]["phi"])[:, i] % (2 * np.pi)
        end = int(round(ep.fall_time_s / c.CONTROL_TIMESTEP)) if ep.fell else grf.shape[0]
        start = int(round(rb.WARMUP_S / c.CONTROL_TIMESTEP))
        mid = (phi >= MID_SWING[0]) & (phi <= MID_SWING[1]) & (grf > STUB_G)
        seconds = max(end - start, 1) * c.CONTROL_TIMESTEP
        rates.append({"fell": bool(ep.fell), "freq_hz_cmd": ep.freq_hz_cmd,
                      "stub_steps_per_s": float(mid[start:end].any(axis=1).sum() / seconds)})
        # The same read on every earlier window of the episode (after the warm-up, before any
        # fall's last window), the control for the fall windows.
        win = n_win - 1
        in_mid = (phi >= MID_SWING[0]) & (phi <= MID_SWING[1])
        if ep.fell:
            fall_share.append(side_load(in_mid[end - win:end], mid[end - win:end]))
        for lo in range(start, end - 2 * win if ep.fell else end - win + 1, win):
            control_share.append(side_load(in_mid[lo:lo + win], mid[lo:lo + win]))
    rates = pd.DataFrame(rates)
    control_share, fall_share = np.array(control_share), np.array(fall_share)
    q95 = float(np.nanquantile(control_share, 0.95)) if control_share.size else np.nan
    fast = rates.freq_hz_cmd >= 3.5
    base = (f"Steps with a stub per second after the {rb.WARMUP_S:g}-s warm-up: "
            f"episodes that fell {rates[rates.fell].stub_steps_per_s.mean():.2f}, the others "
            f"{rates[~rates.fell].stub_steps_per_s.mean():.2f} (at f >= 3.5 Hz: "
            f"{rates[rates.fell & fast].stub_steps_per_s.mean():.2f} / "
            f"{rates[~rates.fell & fast].stub_steps_per_s.mean():.2f}). **Side load** of a "
            f"{args.window:g}-s window: over the two sides, the larger of the smaller share of "
            "mid-swing steps loaded of the side's two feet (1: both feet of one side never lifted). "
            f"The last windows before the falls: mean {np.nanmean(fall_share):.2f}; every earlier window "
            f"({control_share.size}, after the warm-up): mean {np.nanmean(control_share):.2f}, 95th "
            f"percentile {q95:.2f}; fall windows above that percentile: "
            f"{int(np.sum(fall_share > q95))} of {fall_share.size}.")
    rows = []
    for _, ep in table[table.fell].iterrows():
        b, i = divmod(int(ep.episode), 50)
        buf = keep[b]
        step = int(round(ep.fall_time_s / c.CONTROL_TIMESTEP)) - 1
        lo = max(0, step - n_win + 1)
        env = buf["env"]
        states = np.stack(buf["states"][lo:step + 1])[:, i]
        grf = np.stack(buf["grf"][lo:step + 1])[:, i]
        phi = np.stack(buf["phi"][lo:step + 1])[:, i]
        rows.append({"episode": int(ep.episode), "freq_hz_cmd": round(ep.freq_hz_cmd, 2),
                     "fall_time_s": ep.fall_time_s, "fall_cause": ep.fall_cause,
                     "rough_height_cm": round(100 * ep.rough_height_m, 1),
                     **fall_record(env.models[i], states, grf, phi, env.layout)})
    df = pd.DataFrame(rows)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out.with_suffix(".csv"), index=False)
    n_stub = int((df.n_stub_steps > 0).sum()) if len(df) else 0
    out.write_text(
        f"The last {args.window:g} s before each fall of the {args.policy}-G low level "
        f"({args.folder or 'shipped'}) on rough ground, validation draws (seed {args.seed}, "
        f"{args.episodes} episodes: {len(df)} falls; `python tools/rough_falls.py --policy "
        f"{args.policy} --episodes {args.episodes} --seed {args.seed}`, commit {commit[:7]}"
        f"{'' if clean else ' + local changes'}, {(time.perf_counter() - t0) / 60:.0f} min). "
        "`low_side_stubbed`: how many of the stubbed feet are on the side the trunk rolls down to. "
        f"`stubbed_feet`: feet loaded in mid-swing (G > {STUB_G}, phase 0.15-0.85 pi), with how long "
        "before the fall they first were; `body_contacts`: geoms other than the feet touching the "
        "ground; `clearance_*_cm`: the foot's median height over the ground under it at "
        f"mid-swing. Falls with a stub: {n_stub} of {len(df)}. " + base + "\n\n"
        + (df.to_markdown(index=False, floatfmt=".1f") if len(df) else "No falls.") + "\n")
    print(out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

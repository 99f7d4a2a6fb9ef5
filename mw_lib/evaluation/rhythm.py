"""Walking to music and measuring it: the hierarchical controller on a bank of tracks
(`walk_to_music`, no domain randomization), the rhythm metrics of docs/metrics.md
(`rhythm_metrics`: dt_max, dt_mean, beat F-measure, omega_std from the RF kinematic beats), the
same against a recording's true beats (`score_against_truth`), and the experiment loops of
notebook 07 as functions returning data frames (`evaluate_policies` over arms x rewards x seeds,
`summarize_over_seeds`, `start_phase_summary`); also the footfall calibration of a low level
(`calibrate_kinematic_phase`: where its kinematic beat falls in the RF oscillator's cycle).
One audio file end to end (analysis, fold, walk, metrics) is `mw_lib.evaluation.dance`."""

from __future__ import annotations

import numpy as np

from mw_lib.errors import MwError, TempoError
from mw_lib.evaluation import metrics as analysis
from mw_lib.go1 import constants as c
from mw_lib.policies.high_level import HighLevelPolicy, ZeroModulator, modulation_config_for, seed_dir
from mw_lib.tasks import phase_modulation as pm

# Seconds excluded from the metrics at the start of a run: the gait starts from a stand and the
# modulator pulls the phase in (a half-cycle error takes 1.05 s at the bound).
WARMUP_S = 4.0
# Start (s) of the window in which footfalls are scored against a recording's true beats (the
# real-music goal: 5-20 s into each excerpt).
TRUTH_WARMUP_S = 5.0
# Physics samples per 10-ms control step.
N_PER_CONTROL = int(round(c.CONTROL_TIMESTEP / c.PHYSICS_TIMESTEP))


def walk_to_music(high_policy, low_policy, bank: pm.MusicBank, seconds: float, seed: int = 0,
                  record_qpos: bool = False, starts=None) -> dict:
    """Runs the hierarchical controller on every track of `bank` at once (one robot each, from its
    first frame, no domain randomization) for `seconds`; returns the traces.

    Keys: 'dt' (s, 500 Hz), 'grf' (n, T, 4), 'phi' (n, T, 4), 'base_height' (n, T), 'omega_tilde'
    (n, K) rad/s at 20 Hz, 'omega_m' (n, K), 'high_times' (K,) the start of each 50-ms step,
    'fell' (n,), 'qpos' (n, T_100Hz, nq) with record_qpos, 'step_beats' [n arrays of s].
    """
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # the networks are tiny: one thread is fastest, more only contend
    try:
        return _walk_to_music(high_policy, low_policy, bank, seconds, seed, record_qpos, starts)
    finally:
        torch.set_num_threads(threads)


def _walk_to_music(high_policy, low_policy, bank, seconds, seed, record_qpos, starts) -> dict:
    n = len(bank.track_names)
    frames_needed = int(round(seconds * pm.MUSIC_FPS))
    if np.any(bank.track_frames < frames_needed):
        raise MwError(f"tracks shorter than the {seconds} s asked for: "
                      f"{[nm for nm, f in zip(bank.track_names, bank.track_frames) if f < frames_needed]}")
    cfg = modulation_config_for(high_policy, segment_seconds=seconds, low_level_randomization=False,
                                phase_jump_prob=0.0)
    task = pm.BatchedPhaseModulation(low_policy, bank, n, cfg, seed=seed)
    starts = bank.track_starts if starts is None else np.asarray(starts, dtype=int)
    obs = task.reset(starts=starts)
    n_high = int(round(seconds / pm.HIGH_LEVEL_DT))
    traces = {k: [] for k in ("grf", "phi", "base_height", "qpos")}
    omega_tilde, omega_m = [], []
    fell = np.zeros(n, dtype=bool)
    for _ in range(n_high):
        omega_m.append(2 * np.pi * task._music(task.frame())[0])
        obs, _, terminated, _, rec = task.step(high_policy(obs)[:, 0], record=True)
        for k in ("grf", "phi", "base_height"):
            traces[k].append(rec[k])
        if record_qpos:
            traces["qpos"].append(rec["qpos"])
        omega_tilde.append(rec["omega_tilde"])
        fell |= terminated
    out = {k: np.concatenate(v, axis=1) for k, v in traces.items() if v}
    out["dt"] = c.PHYSICS_TIMESTEP
    out["omega_tilde"] = np.stack(omega_tilde, axis=1)
    out["omega_m"] = np.stack(omega_m, axis=1)
    out["high_times"] = np.arange(n_high) * pm.HIGH_LEVEL_DT
    out["fell"] = fell
    out["seconds"] = seconds
    # The RF phase after each 10-ms step and the music phase of that moment (100 Hz).
    out["phi_rf_100hz"] = out["phi"][:, N_PER_CONTROL - 1::N_PER_CONTROL, pm.RF]
    frames = starts[:, None] + 1 + np.arange(
        out["phi_rf_100hz"].shape[1])[None, :]
    out["theta_100hz"] = bank.theta[np.minimum(frames, len(bank) - 1)]
    out["step_beats"] = [bank.beat_times[(bank.beat_times >= s / pm.MUSIC_FPS)
                                         & (bank.beat_times < s / pm.MUSIC_FPS + seconds)]
                         - s / pm.MUSIC_FPS for s in starts]
    return out


def rhythm_metrics(grf_rf, dt, step_beats, omega_tilde, seconds, warmup_s: float = WARMUP_S,
                   high_dt: float = pm.HIGH_LEVEL_DT) -> dict:
    """Returns the metrics of one run: `dt_max_s`, `dt_mean_s`, `beat_f_measure`, `omega_std` and
    the events.

    The window runs from `warmup_s` to the end less half a step period (the last beat's footfall
    must fit in the trace); it holds the step beats scored and the 20-Hz omega_tilde samples.
    Kinematic beats are taken from the whole trace so that a beat at the window's edge finds its
    nearest footfall.
    """
    beats = np.asarray(step_beats, dtype=float)
    kin = analysis.kinematic_beats(grf_rf, dt)
    period = float(np.median(np.diff(beats))) if beats.size > 1 else 0.5
    end = seconds - 0.5 * period
    scored = beats[(beats >= warmup_s) & (beats <= end)]
    if scored.size == 0:
        raise TempoError(f"no beats between {warmup_s} s and {end:.2f} s to score")
    # Kinematic beats within half a period of the scored beats (so the F-measure counts no footfall
    # outside the window as a false positive; the nearest-beat dt still sees every footfall).
    near = kin[(kin >= scored[0] - 0.5 * period) & (kin <= scored[-1] + 0.5 * period)]
    align = analysis.beat_alignment(scored, near if near.size else kin)
    k = np.arange(len(omega_tilde)) * high_dt
    window = (k >= warmup_s) & (k <= end)
    return {"dt_max_s": align["dt_max_s"], "dt_mean_s": align["dt_mean_s"],
            "beat_f_measure": align["beat_f_measure"],
            "omega_std": analysis.omega_std(np.asarray(omega_tilde)[window]),
            "dt_signed_mean_s": float(np.mean(align["dt_s"])), "n_beats": int(scored.size),
            "kinematic_beats": kin, "window_s": (float(warmup_s), float(end))}


def evaluate_bank(high_policy, low_policy, bank: pm.MusicBank, seconds: float,
                  warmup_s: float = WARMUP_S, seed: int = 0, traces: dict | None = None) -> list[dict]:
    """Runs `walk_to_music` on every track (unless its `traces` are given) and returns one row of
    metrics per track."""
    if traces is None:
        traces = walk_to_music(high_policy, low_policy, bank, seconds, seed=seed)
    rows = []
    for i, name in enumerate(bank.track_names):
        m = rhythm_metrics(traces["grf"][i, :, pm.RF], traces["dt"], traces["step_beats"][i],
                           traces["omega_tilde"][i], seconds, warmup_s)
        rows.append({"track": name, "fold": float(bank.folds[i]), "fell": bool(traces["fell"][i]),
                     **{k: v for k, v in m.items() if k not in ("kinematic_beats",)}})
    return rows


# Metrics every table of the rhythm experiments keeps per walk.
METRIC_KEYS = ("dt_max_s", "dt_mean_s", "beat_f_measure", "omega_std", "fell")


def evaluate_policies(policies: dict, low_policy, bank: pm.MusicBank, seconds: float,
                      warmup_s: float = WARMUP_S, seed: int = 0, key_names=("name",),
                      progress: bool = True):
    """Walks every modulator of `policies` ({key: policy}; a key is a tuple named by `key_names`,
    or a single value) through every track of `bank`; returns a DataFrame with one row per
    (key, track): the key columns, 'track' and METRIC_KEYS. `progress`: a tqdm bar over the
    modulators."""
    import pandas as pd
    from tqdm.auto import tqdm

    rows = []
    for key, policy in tqdm(policies.items(), desc="modulators", disable=not progress):
        key = key if isinstance(key, tuple) else (key,)
        if len(key) != len(key_names):
            raise MwError(f"policy key {key} does not match the key names {key_names}")
        for row in evaluate_bank(policy, low_policy, bank, seconds, warmup_s, seed=seed):
            rows.append({**dict(zip(key_names, key)), "track": row["track"],
                         **{k: row[k] for k in METRIC_KEYS}})
    return pd.DataFrame(rows, columns=[*key_names, "track", *METRIC_KEYS])


def seed_policies(arms=("ours", "paper"), rewards=pm.REWARDS, seeds=(1, 2, 3)) -> tuple[dict, list]:
    """The shipped per-seed modulators of the arms: ({(arm, reward, seed): policy}, [missing
    folders])."""
    found, missing = {}, []
    for arm in arms:
        for reward in rewards:
            for seed in seeds:
                folder = seed_dir(reward, seed, arm)
                if (folder / "policy.zip").exists():
                    found[(arm, reward, seed)] = HighLevelPolicy.load(folder)
                else:
                    missing.append(str(folder))
    return found, missing


def summarize_over_seeds(table, by=("arm", "track", "reward")):
    """Mean, standard deviation (ddof 1) and count over seeds of METRIC_KEYS (falls: the number
    of seeds whose robot fell), grouped by `by`."""
    df = table.copy()
    df["fell"] = df["fell"].astype(int)
    metrics = [k for k in METRIC_KEYS if k != "fell"]
    out = df.groupby(list(by), sort=False).agg(
        **{f"{m}_mean": (m, "mean") for m in metrics}, **{f"{m}_std": (m, "std") for m in metrics},
        falls=("fell", "sum"), seeds=("seed", "nunique"))
    return out


def start_phase_summary(table):
    """Per (key..., track, reward) over start phases: median and worst dt_max, the starts whose
    worst beat is over 50 ms off, median and worst omega_std, the lowest F-measure, falls. `table`
    has a 'start' column (from `evaluate_policies` on `start_phase_tracks`, track names split)."""
    keys = [k for k in table.columns if k not in (*METRIC_KEYS, "start")]
    return table.groupby(keys, sort=False).agg(
        dt_max_median=("dt_max_s", "median"), dt_max_worst=("dt_max_s", "max"),
        starts_over_50ms=("dt_max_s", lambda x: int((x > 0.05).sum())),
        omega_std_median=("omega_std", "median"), omega_std_worst=("omega_std", "max"),
        beat_f_measure_min=("beat_f_measure", "min"), falls=("fell", "sum"), starts=("start", "count"))


def split_start_column(table):
    """Splits start-phase track names 'mJS4_o3' into track 'mJS4' and start 3."""
    df = table.copy()
    parts = df["track"].str.rsplit("_o", n=1)
    df["track"], df["start"] = parts.str[0], parts.str[1].astype(int)
    return df


def score_against_truth(grf_rf, dt, truth_beats, omega_tilde, seconds: float,
                        warmup_s: float = TRUTH_WARMUP_S) -> dict:
    """The run's metrics against the music's true beats (not the tracker's): each true beat
    (folded by the true tempo into the stepping range) in [warmup_s, seconds] to its nearest
    RF kinematic beat. For a fold below 1 (every other beat) the better of the two phases."""
    from mw_lib.music import tempo_to_step_freq

    truth = np.asarray(truth_beats, dtype=float)
    if truth.size < 2:
        raise TempoError("ground truth needs at least two beats")
    _, fold = tempo_to_step_freq(60.0 / float(np.median(np.diff(truth))))
    if fold >= 1:
        options = [pm.fold_beats(truth, fold)]
    else:
        k = int(round(1 / fold))
        options = [truth[i::k] for i in range(k)]
    best = None
    for steps in options:
        m = rhythm_metrics(grf_rf, dt, steps[steps < seconds], omega_tilde, seconds, warmup_s)
        if best is None or m["dt_max_s"] < best["dt_max_s"]:
            best = m
    return {**best, "fold": float(fold)}


def calibrate_kinematic_phase(low_policy, freqs_hz=(1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0),
                              seconds: float = 10.0, warmup_s: float = WARMUP_S, seed: int = 0):
    """Measures where the low level's kinematic beat falls in the RF oscillator's cycle (the
    footfall calibration `mw_lib.training.high_level` runs before each modulator's training).

    Walks one robot per frequency with delta_omega = 0 (no randomization) and returns
    (freqs_hz, phases_rad): the circular mean of phi_RF at the kinematic beats after `warmup_s`,
    for every frequency at which the robot stepped without falling (MwError if at none).
    """
    tracks = [(f"{f:g}Hz", np.arange(0.25, seconds + 1, 1.0 / f), seconds + 1) for f in freqs_hz]
    bank = pm.MusicBank.from_tracks(tracks, fold=1.0)
    tr = walk_to_music(ZeroModulator(), low_policy, bank, seconds, seed=seed)
    hz, phases = [], []
    for i, f in enumerate(freqs_hz):
        kin = analysis.kinematic_beats(tr["grf"][i, :, pm.RF], tr["dt"])
        idx = np.round(kin[kin >= warmup_s] / tr["dt"]).astype(int)
        idx = idx[idx < tr["phi"].shape[1]]
        if tr["fell"][i] or idx.size < 2:
            continue
        phi = tr["phi"][i, idx, pm.RF]
        hz.append(float(f))
        phases.append(float(np.mod(np.angle(np.mean(np.exp(1j * phi))), 2 * np.pi)))
    if not hz:
        raise MwError(f"the low level fell or made no footfall at every one of {list(freqs_hz)} Hz: "
                      "cannot calibrate its footfall phase")
    return tuple(hz), tuple(phases)

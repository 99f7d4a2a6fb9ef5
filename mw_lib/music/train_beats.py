"""Training the beat activation TCN on the generated MMA data (`mw_lib.music.beatdata`).

    python -m mw_lib train-beats --variant offline --out scratch/beat_tracker/offline
    python -m mw_lib train-beats --variant online  --out scratch/beat_tracker/online

(`mw_lib.commands.train_beats`, `docs/cli.md`; `--out results/checkpoints/beat_tracker/<variant>
--allow-results` retrains a shipped folder). `python -m mw_lib.music.train_beats ...`, the command
the shipped sidecars record (`command_for`), still works: its `main` forwards to that command.

Loss: binary cross-entropy on beat and downbeat targets (1 at a beat's nearest frame, 0.5 at
its two neighbours, as Boeck et al. widen them). Every `eval_every` epochs the model is decoded
with the HMM on the validation split (Viterbi offline, forward filtering online) and scored with
mir_eval's F-measure; the epoch with the best validation F is kept (the sidecar says so). The
test data (the real-music set) is never read here. Logs go to TensorBoard under
`runs/beat_tracker/<variant>/`.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from mw_lib import REPO_ROOT, RESULTS_DIR
from mw_lib.music.activation import ActivationModel, TCNConfig, build_torch_model
from mw_lib.music.envelope import FPS

CHECKPOINT_DIR = RESULTS_DIR / "checkpoints" / "beat_tracker"


@dataclasses.dataclass(frozen=True)
class BeatTrainConfig:
    """One training run of the beat TCN."""

    variant: str = "offline"
    """'offline' (centred convolutions) or 'online' (strictly causal)"""
    channels: int = 24
    """feature maps per layer"""
    n_blocks: int = 10
    """residual blocks (dilations 1 ... 2 ** (n_blocks - 1))"""
    kernel: int = 3
    """convolution kernel"""
    diff_input: bool = True
    """append the rectified frame difference (spectral flux) to the input (chosen on validation:
    results/tables/beat_model_selection.md, +0.015 F offline, +0.005 online)"""
    dropout: float = 0.1
    """dropout after each dilated convolution"""
    epochs: int = 30
    """passes over the training split"""
    batch_size: int = 8
    """sequences per gradient step"""
    seq_frames: int = 1500
    """random crop of each 20-s example (frames at 100 fps)"""
    lr: float = 2e-3
    """Adam learning rate (cosine decay to 5 % over the run)"""
    weight_decay: float = 1e-4
    """AdamW weight decay"""
    downbeat_weight: float = 0.5
    """weight of the downbeat loss beside the beat loss"""
    gain_jitter: float = 0.25
    """training-time random offset of the input features (about +-5 dB)"""
    n_train: int = 2280
    """training examples (manifest data/beat_training/train.json; 900 mixed, 300 solo melodies,
    360 compound-meter or swung melodies, 480 dance tunes, 240 dance tunes counted in two: recipe
    v6; 2040, the first four segments, is recipe v5's)"""
    n_validation: int = 220
    """validation examples (manifest data/beat_training/validation.json; 120 mixed, 40 solo,
    60 compound-meter or swung)"""
    n_dance_validation: int = 48
    """test-like validation tunes beside the split (O'Neill's dance tunes rendered as the test
    set is, data/beat_training/dance_validation.json; 0: the split alone, as before the fourth
    recipe); every choice weighs the two sets equally (`beatdata.set_balanced_mean`)"""
    eval_every: int = 5
    """epochs between validation decodes"""
    seed: int = 1
    """torch and numpy seed"""
    threads: int = 1
    """torch intra-op threads (1: the two variants train side by side, one core each)"""


def targets(beats: np.ndarray, n_frames: int) -> np.ndarray:
    """Widened beat targets on the frame grid: 1 at the nearest frame, 0.5 at its neighbours."""
    y = np.zeros(n_frames, np.float32)
    idx = np.round(np.asarray(beats) * FPS).astype(int)
    for off, val in ((-1, 0.5), (1, 0.5), (0, 1.0)):
        j = idx + off
        j = j[(j >= 0) & (j < n_frames)]
        y[j] = np.maximum(y[j], val)
    return y


def command_for(cfg: BeatTrainConfig, out_dir) -> str:
    """The shell command that retrains exactly this configuration (every field spelled out)."""
    flags = " ".join(f"--{k.replace('_', '-')} {str(v).lower() if isinstance(v, bool) else v}"
                     for k, v in dataclasses.asdict(cfg).items())
    return f"python -m mw_lib.music.train_beats {flags} --out {out_dir}"


def _git_commit() -> tuple[str, bool]:
    """(commit, clean) of the tree, from the project's one git helper (`mw_lib.training.low_level.git_commit`)."""
    from mw_lib.training.low_level import git_commit

    sha = git_commit()
    return sha.removesuffix("-dirty"), not sha.endswith("-dirty") and sha != "unknown"


def validation_scores(model: ActivationModel, examples, decoder) -> np.ndarray:
    """mir_eval F-measure of a model + decoder on each example (features and true beats)."""
    from mw_lib.music.evaluate import score_beats

    scores = []
    for ex in examples:
        act = model.activations(ex["mel"].astype(np.float32))[:, 0]
        scores.append(score_beats(ex["beats"], decoder(act))["f_measure"])
    return np.asarray(scores, float)


def validation_f(model: ActivationModel, examples, decoder) -> float:
    """The validation score of a model + decoder: the mean F-measure of each validation set,
    averaged over the sets (`beatdata.set_balanced_mean`; one set: its mean)."""
    from mw_lib.music.beatdata import set_balanced_mean

    return set_balanced_mean(validation_scores(model, examples, decoder), examples)


def train(cfg: BeatTrainConfig, out_dir, train_examples=None, val_examples=None,
          log_dir=None, progress: bool = True) -> ActivationModel:
    """Trains one model; writes weights, config and sidecar to out_dir; returns the best model."""
    import torch
    from torch.utils.tensorboard import SummaryWriter
    from tqdm.auto import tqdm

    from mw_lib.music import beatdata
    from mw_lib.music.neural import decoder_for

    tic = time.time()
    commit, clean = _git_commit()  # the code this run starts from
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    if train_examples is None:
        train_examples = beatdata.build_split("train", cfg.n_train, progress=progress)
    if val_examples is None:
        val_examples = beatdata.validation_examples(cfg.n_validation, cfg.n_dance_validation,
                                                    progress=progress)
    # Loading (or, on a machine without the feature cache, rendering) the examples can take longer
    # than the training: the time before the loop (that and the git state) is recorded apart as
    # data_seconds; the epochs' clock, train_seconds and frames_per_s start here.
    data_seconds = time.time() - tic
    train_tic = time.time()
    tcn = TCNConfig(channels=cfg.channels, kernel=cfg.kernel, n_blocks=cfg.n_blocks,
                    dropout=cfg.dropout, causal=cfg.variant == "online", diff_input=cfg.diff_input)
    net = build_torch_model(tcn)
    torch.manual_seed(cfg.seed)
    for p in net.parameters():  # re-draw the initial weights from this run's seed
        if p.dim() > 1:
            torch.nn.init.kaiming_uniform_(p, a=np.sqrt(5))
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = int(np.ceil(len(train_examples) / cfg.batch_size))
    total = cfg.epochs * steps_per_epoch
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: 0.05 + 0.95 * 0.5 * (1 + np.cos(np.pi * min(s / total, 1.0))))
    data = [(ex["mel"].astype(np.float32), targets(ex["beats"], ex["mel"].shape[0]),
             targets(ex["downbeats"], ex["mel"].shape[0])) for ex in train_examples]
    decoder = decoder_for(cfg.variant)
    writer = SummaryWriter(str(log_dir)) if log_dir else None
    best = (-1.0, None, -1)
    history = []
    frames_seen = 0
    step = 0
    bce = torch.nn.functional.binary_cross_entropy_with_logits
    bar = tqdm(total=total, desc=f"beat TCN ({cfg.variant})", disable=not progress)
    for epoch in range(1, cfg.epochs + 1):
        net.train()
        order = rng.permutation(len(data))
        losses = []
        for b in range(steps_per_epoch):
            idx = order[b * cfg.batch_size:(b + 1) * cfg.batch_size]
            xs, ys = [], []
            for i in idx:
                mel, yb, yd = data[i]
                n = mel.shape[0]
                L = min(cfg.seq_frames, n)
                s = int(rng.integers(0, n - L + 1))
                x = mel[s:s + L] + rng.uniform(-cfg.gain_jitter, cfg.gain_jitter)
                xs.append(x.T)
                ys.append(np.stack([yb[s:s + L], yd[s:s + L]]))
            L = min(x.shape[1] for x in xs)
            x = torch.from_numpy(np.stack([x[:, :L] for x in xs]))
            y = torch.from_numpy(np.stack([y[:, :L] for y in ys]))
            logits = net(x)
            loss = bce(logits[:, 0], y[:, 0]) + cfg.downbeat_weight * bce(logits[:, 1], y[:, 1])
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            step += 1
            frames_seen += int(x.shape[0] * x.shape[2])
            losses.append(float(loss.detach()))
            bar.update(1)
        row = {"epoch": epoch, "train_loss": float(np.mean(losses)), "frames_seen": frames_seen,
               "seconds": time.time() - train_tic}
        if writer:
            writer.add_scalar("train/loss", row["train_loss"], epoch)
        if epoch % cfg.eval_every == 0 or epoch == cfg.epochs:
            net.eval()
            model = ActivationModel.from_torch(tcn, net)
            fs = validation_scores(model, val_examples, decoder)
            f = beatdata.set_balanced_mean(fs, val_examples)
            row["validation_f"] = f
            row["validation_f_sets"] = beatdata.set_means(fs, val_examples)
            if writer:
                writer.add_scalar("validation/f_measure", f, epoch)
            if f > best[0]:
                best = (f, {k: v.copy() for k, v in model.w.items()}, epoch)
        history.append(row)
        bar.set_postfix(loss=f"{row['train_loss']:.4f}", val_f=row.get("validation_f", float("nan")))
    bar.close()
    if writer:
        writer.close()
    elapsed = time.time() - tic
    train_seconds = time.time() - train_tic
    sidecar = {
        "kind": "beat activation TCN", "variant": cfg.variant,
        "config": dataclasses.asdict(cfg), "tcn": dataclasses.asdict(tcn),
        "seed": cfg.seed, "git_commit": commit, "git_clean": clean,
        "train_manifest": "data/beat_training/train.json",
        "validation_manifest": "data/beat_training/validation.json",
        "dance_validation_manifest": ("data/beat_training/dance_validation.json"
                                      if cfg.n_dance_validation else None),
        "n_train": len(train_examples), "n_validation": len(val_examples),
        "frames_seen": frames_seen, "gradient_steps": step,
        "wall_clock_s": round(elapsed, 1), "data_seconds": round(data_seconds, 1),
        "train_seconds": round(train_seconds, 1), "frames_per_s": round(frames_seen / train_seconds, 1),
        "chosen_epoch": best[2], "validation_f": best[0],
        "chosen_by": "best validation F-measure (HMM-decoded; the mean of each validation set's "
                     f"mean F, beatdata.set_balanced_mean), every {cfg.eval_every} epochs",
        "history": history,
        "command": command_for(cfg, out_dir),
        "n_parameters": int(sum(p.numel() for p in net.parameters())),
    }
    model = ActivationModel(tcn, best[1], sidecar)
    model.save(out_dir)
    return model


# HMM parameters searched on the validation split (the rest stay at HMMConfig's defaults).
HMM_GRID = {"transition_lambda": (30.0, 100.0, 300.0), "obs_lambda": (8, 16, 32)}
ONLINE_RESET_GRID = (1e-6, 1e-5, 1e-4)


# Share of the validation examples the low-confidence warning flags.
LOW_CONFIDENCE_QUANTILE = 0.1


def choose_threshold(conf: np.ndarray, f: np.ndarray) -> tuple[float, str, dict]:
    """The low-confidence threshold: the LOW_CONFIDENCE_QUANTILE quantile of the validation
    confidences (the least confident tenth is flagged), with the F-measure of the flagged and
    the other examples as evidence that confidence tracks accuracy."""
    threshold = float(np.quantile(conf, LOW_CONFIDENCE_QUANTILE))
    flagged = conf < threshold
    stats = {"mean": float(conf.mean()), "n": int(conf.size), "n_flagged": int(flagged.sum()),
             "mean_f_flagged": float(f[flagged].mean()) if flagged.any() else None,
             "mean_f_rest": float(f[~flagged].mean()) if (~flagged).any() else None}
    rule = (f"the {LOW_CONFIDENCE_QUANTILE:.0%} quantile of the validation confidences (the least "
            "confident tenth of the validation examples is flagged)")
    return threshold, rule, stats


def update_threshold(folder, variant: str, val_examples) -> dict:
    """Re-chooses only the low-confidence threshold of a model folder (its HMM kept)."""
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import confidence_of, decoder_for, hmm_config

    model = ActivationModel.load(folder)
    dec = decoder_for(variant, hmm_config(variant, folder))
    conf, fs = [], []
    for ex in val_examples:
        act = model.activations(ex["mel"].astype(np.float32))[:, 0]
        b = dec(act)
        conf.append(confidence_of(act, b))
        fs.append(score_beats(ex["beats"], b)["f_measure"])
    threshold, rule, stats = choose_threshold(np.array(conf), np.array(fs))
    path = Path(folder) / "hmm.json"
    rec = json.loads(path.read_text())
    rec.update(low_confidence=threshold, low_confidence_rule=rule, validation_confidence=stats)
    path.write_text(json.dumps(rec, indent=1))
    return rec


def timing_error(truth, estimates, window_s: float = 0.07, skip_s: float = 5.0) -> float:
    """Median signed error (s, estimate - truth, rounded to 1 ms) of the estimated beats within
    window_s of their nearest true beat, over all examples, skipping the first skip_s seconds."""
    errors = []
    for ref, est in zip(truth, estimates):
        ref, est = np.asarray(ref, float), np.asarray(est, float)
        est = est[est >= skip_s]
        if ref.size == 0 or est.size == 0:
            continue
        near = ref[np.abs(est[:, None] - ref[None, :]).argmin(axis=1)]
        d = est - near
        errors.append(d[np.abs(d) <= window_s])
    errors = np.concatenate(errors) if errors else np.zeros(1)
    return round(float(np.median(errors)), 3) + 0.0


def select_decoder(model: ActivationModel, val_examples, variant: str, out_dir=None,
                   progress: bool = True) -> dict:
    """Chooses the HMM parameters and the low-confidence threshold on the validation split.

    Grid: transition_lambda x obs_lambda (then, online, the reset probability at the best pair);
    rule: the highest mean F-measure. Then the beat timing offset (`HMMConfig.beat_offset_s`:
    minus the median timing error of the chosen decoder, `timing_error`). Threshold:
    `choose_threshold` on the validation examples decoded with the chosen HMM and offset.
    Writes hmm.json (with the whole grid) into out_dir when given.
    """
    import itertools

    from tqdm.auto import tqdm

    from mw_lib.music.beat_hmm import HMMConfig
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import confidence_of, decoder_for

    acts = [model.activations(ex["mel"].astype(np.float32))[:, 0] for ex in val_examples]
    truth = [ex["beats"] for ex in val_examples]

    def score(cfg):
        dec = decoder_for(variant, cfg)
        beats = [dec(a) for a in acts]
        f = [score_beats(t, b)["f_measure"] for t, b in zip(truth, beats)]
        return set_balanced_mean(f, val_examples), f, beats

    grid = []
    configs = [HMMConfig(transition_lambda=tl, obs_lambda=ol)
               for tl, ol in itertools.product(HMM_GRID["transition_lambda"], HMM_GRID["obs_lambda"])]
    for cfg in tqdm(configs, desc=f"HMM grid ({variant})", disable=not progress):
        grid.append((score(cfg)[0], cfg))
    best_f, best = max(grid, key=lambda g: g[0])
    if variant == "online":
        for r in ONLINE_RESET_GRID:
            cfg = dataclasses.replace(best, reset=r)
            if cfg != best:
                grid.append((score(cfg)[0], cfg))
        best_f, best = max(grid, key=lambda g: g[0])
    # The timing offset: minus the median error of the beats within 70 ms of a true beat
    # (after the first 5 s, mir_eval's trim), rounded to 1 ms.
    _, _, beats = score(best)
    offset = -timing_error(truth, beats)
    best = dataclasses.replace(best, beat_offset_s=offset)
    mean_f, fs, beats = score(best)
    conf = np.array([confidence_of(a, b) for a, b in zip(acts, beats)])
    threshold, rule, stats = choose_threshold(conf, np.array(fs))
    sets = set_means(fs, val_examples)
    record = {"hmm": dataclasses.asdict(best), "validation_f": mean_f, "validation_f_sets": sets,
              "low_confidence": threshold, "low_confidence_rule": rule,
              "chosen_by": f"highest validation F-measure ({len(acts)} examples: "
                           + ", ".join(f"{s} {int(sum(ex.get('set', s) == s for ex in val_examples))}"
                                       for s in sets)
                           + "; each set's mean F, averaged over the sets)",
              "beat_offset_rule": "minus the median timing error (s, rounded to 1 ms) of the decoded "
                                  "beats within 70 ms of a true beat after 5 s, on the validation split",
              "median_timing_error_after_offset_s": timing_error(truth, beats),
              "grid": [{**dataclasses.asdict(c), "validation_f": f} for f, c in grid],
              "validation_confidence": stats}
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        (Path(out_dir) / "hmm.json").write_text(json.dumps(record, indent=1))
    return record


# Candidate fmin values. 2.0 Hz is not one: folding into [2, 4] Hz puts the fold's jump (2 Hz
# against 4 Hz) at exactly 120 BPM, the commonest tempo of dance music (and the paper's mJS4),
# where a tracked tempo 0.1 BPM low would make the robot step at 4 Hz, the edge of its trained
# range. (It was in the grid until the fourth tracker, whose first fold selection preferred it
# over 1.75 Hz by one validation example of 268; `dance` on mJS4 then stepped at 4 Hz.)
DANCE_FOLD_GRID_HZ = (1.0, 1.25, 1.5, 1.75)
DANCE_FOLD_TABLE = RESULTS_DIR / "tables" / "dance_fold_selection.md"


def select_dance_fold(val_examples, model: ActivationModel | None = None, grid=DANCE_FOLD_GRID_HZ,
                      table_path=DANCE_FOLD_TABLE, tol_s: float = 0.06) -> dict:
    """Chooses `tempo.DANCE_FMIN_HZ`, the lowest stepping frequency of a dance to tracked beats,
    on validation: the shipped offline tracker's beats of every example, folded with each
    candidate fmin, scored by `evaluate.ideal_footfall_dt_max` (5-18 s: the split's examples are
    20 s long); rule: the largest share of examples with dt_max <= tol_s (each validation set's
    share, averaged over the sets: `beatdata.set_balanced_mean`), ties to the lowest fmin (the
    smallest change). Writes the table (csv + md) when table_path is given."""
    import pandas as pd

    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.evaluate import ideal_footfall_dt_max, score_beats
    from mw_lib.music.neural import hmm_config, load_meter, load_model, offline_beats

    model = model or load_model("offline")
    # The shipped offline decoder, metrical-level chooser included (what `dance` steps to).
    cfg, chooser = hmm_config("offline"), load_meter("offline")
    beats = [offline_beats(model.activations(ex["mel"].astype(np.float32)), ex["mel"].astype(np.float32),
                           cfg, chooser) for ex in val_examples]
    truth = [ex["beats"] for ex in val_examples]
    f = set_balanced_mean([score_beats(t, b)["f_measure"] for t, b in zip(truth, beats)], val_examples)
    rows = []
    for fmin in grid:
        dt = np.array([ideal_footfall_dt_max(b, t, fmin) for b, t in zip(beats, truth)])
        ok = np.isfinite(dt) | np.isinf(dt)  # NaN: no true beat in the window
        scored = [ex for ex, k in zip(val_examples, ok) if k]
        within = (dt[ok] <= tol_s).astype(float)
        rows.append({"fmin_hz": fmin, "share_dt_max_le_0_06": set_balanced_mean(within, scored),
                     **{f"share_{name.replace(' ', '_')}": v
                        for name, v in set_means(within, scored).items()},
                     "dt_max_s_median": float(np.median(dt[ok])), "n_validation": int(ok.sum()),
                     "tracker_validation_f": f})
    best = max(rows, key=lambda r: (round(r["share_dt_max_le_0_06"], 9), -r["fmin_hz"]))
    for r in rows:
        r["chosen"] = r is best
    if table_path is not None:
        table = pd.DataFrame(rows)
        table_path = Path(table_path)
        table_path.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(table_path.with_suffix(".csv"), index=False)
        sets = ", ".join(f"{k} {v}" for k, v in
                         pd.Series([ex.get("set", "validation split") for ex in val_examples])
                         .value_counts(sort=False).items())
        head = ("Lowest stepping frequency of a dance to tracked beats (`tempo.DANCE_FMIN_HZ`), chosen on "
                f"validation ({len(val_examples)} examples: {sets}) with the shipped offline tracker: "
                "share of examples whose ideal footfalls (the tracked beats folded into [fmin, 4] Hz) "
                "are within 0.06 s of every true beat in 5-18 s, each set's share averaged over the "
                "sets; ties to the lowest fmin (`python -m mw_lib train-beats --select-dance-fold`).\n\n")
        table_path.write_text(head + table.to_markdown(index=False, floatfmt=".4f") + "\n")
    return {"chosen_fmin_hz": best["fmin_hz"], "rows": rows}


def choose_with_margin(scores: dict, incumbent: str | None = None, margin: float = 0.0) -> str:
    """The candidate to ship from {name: validation F}: the highest, except that with an
    incumbent (the folder shipped now) a challenger replaces it only when its F exceeds the
    incumbent's by at least `margin` (a bigger or costlier model has to earn its cost); ties go to
    the earlier name."""
    if not scores:
        raise ValueError("choose_with_margin: no candidates")
    if incumbent is not None and incumbent not in scores:
        raise ValueError(f"choose_with_margin: the incumbent {incumbent!r} is not a candidate "
                         f"({', '.join(scores)})")
    if margin < 0:
        raise ValueError(f"choose_with_margin: margin must be >= 0, got {margin}")
    best = max(scores, key=lambda n: (scores[n], -list(scores).index(n)))
    if incumbent is None or best == incumbent:
        return best
    return best if scores[best] >= scores[incumbent] + margin else incumbent


def ship_chosen(src: Path, variant: str, candidates: list, chosen: str, rule: str, table: str) -> Path:
    """Copies the chosen model folder to results/checkpoints/beat_tracker/<variant> (unless it is
    that folder) and records in its sidecar the command that retrains it there (from the full
    recorded config) and the selection (candidates, the chosen one, the rule, the table)."""
    import shutil

    dest = CHECKPOINT_DIR / variant
    if Path(src).resolve() != dest.resolve():
        if dest.exists():
            shutil.rmtree(dest)
        shutil.copytree(src, dest)
    side_path = dest / "sidecar.json"
    side = json.loads(side_path.read_text())
    if side.get("kind") == "beat_ensemble":
        members = {r["name"]: REPO_ROOT / r["folder"] for r in side["members"]}
        side["command"] = ensemble_command(variant, members, dest)
    else:
        side["command"] = command_for(BeatTrainConfig(**side["config"]), dest.relative_to(REPO_ROOT))
    side["selection"] = {"candidates": candidates, "chosen": chosen, "rule": rule, "table": table}
    side_path.write_text(json.dumps(side, indent=1))
    return dest


def ensemble_command(variant: str, members: dict, out_dir) -> str:
    """The shell command that rebuilds an ensemble folder (and chooses its decoder and level
    chooser on validation) from its member folders."""
    items = " ".join(f"{n}={_repo_relative(f)}" for n, f in members.items())
    out = _repo_relative(out_dir)
    return (f"python -m mw_lib train-beats --variant {variant} --ensemble {items} --out {out}"
            + (" --allow-results" if out.startswith("results") else ""))


def trained_networks(folder) -> dict:
    """{name: sidecar} of the trained networks in a model folder: {variant: its sidecar} for one
    network, {member name: the member's sidecar (members/<name>/sidecar.json)} for an ensemble."""
    from mw_lib.music.activation import ENSEMBLE_FILE, ENSEMBLE_MEMBERS_DIR

    folder = Path(folder)
    side = json.loads((folder / "sidecar.json").read_text())
    if not (folder / ENSEMBLE_FILE).is_file():
        return {side.get("variant", folder.name): side}
    names = json.loads((folder / ENSEMBLE_FILE).read_text())["members"]
    return {n: json.loads((folder / ENSEMBLE_MEMBERS_DIR / n / "sidecar.json").read_text()) for n in names}


def retrain_shipped(variant: str, log_dir=None, progress: bool = True) -> Path:
    """Retrains the shipped model of a variant from its sidecar (notebook 01 with TRAIN = True):
    one network from its full recorded config; an ensemble by retraining each member from its own
    sidecar's config into the member's source folder, then rebuilding the ensemble there
    (`build_ensemble`). The decoder, threshold and level chooser are then chosen on validation
    as after any training. Returns the shipped folder."""
    from mw_lib.music import beatdata

    dest = CHECKPOINT_DIR / variant
    side = json.loads((dest / "sidecar.json").read_text())
    if side.get("kind") == "beat_ensemble":
        members = {}
        for r in side["members"]:
            folder = REPO_ROOT / r["folder"]
            member_side = trained_networks(dest)[r["name"]]
            train(BeatTrainConfig(**member_side["config"]), folder, progress=progress,
                  log_dir=None if log_dir is None else Path(log_dir) / r["name"])
            for stale in ("hmm.json", "meter.json", "decoder.json"):  # chosen for the old weights
                (folder / stale).unlink(missing_ok=True)
            members[r["name"]] = folder
        model = build_ensemble(members, variant, dest)
    else:
        model = train(BeatTrainConfig(**side["config"]), dest, progress=progress, log_dir=log_dir)
    # The decoder is chosen on the validation sets the networks were chosen on, the level chooser
    # fit on the largest training split any of them read (an ensemble's sidecar n_train).
    cfgs = [BeatTrainConfig(**s["config"]) for s in trained_networks(dest).values()]
    val = beatdata.validation_examples(cfgs[0].n_validation, cfgs[0].n_dance_validation, progress=False)
    select_decoder(model, val, variant, dest, progress=progress)
    fit_meter(dest, variant, beatdata.build_split("train", max(c.n_train for c in cfgs), progress=False),
              val, METER_TABLE, progress=progress)
    return dest


def build_ensemble(members: dict, variant: str, out_dir) -> "EnsembleActivationModel":
    """Writes an ensemble of trained model folders (`activation.EnsembleActivationModel`: the mean
    of their probabilities) into out_dir: each member's weights, config and sidecar under
    members/<name>/, ensemble.json, and a sidecar that records every member's provenance (its
    folder, commit, training examples, chosen epoch, seed, validation F), the commit of this
    build and the command that repeats it. No training; the decoder is chosen afterwards
    (`select_decoder`, `fit_meter`). members: {name: folder}, each a single trained model of
    `variant`."""
    from mw_lib.errors import CheckpointError
    from mw_lib.music.activation import EnsembleActivationModel

    if len(members) < 2:
        raise CheckpointError(f"an ensemble needs at least two member folders, got {len(members)}")
    models, record = {}, []
    for name, folder in members.items():
        folder = Path(folder)
        m = ActivationModel.load(folder)
        if isinstance(m, EnsembleActivationModel):
            raise CheckpointError(f"ensemble member {name}={folder} is itself an ensemble")
        side = m.sidecar
        if side.get("variant") not in (None, variant):
            raise CheckpointError(f"ensemble member {name}={folder} holds an {side.get('variant')} "
                                  f"model, not {variant}")
        if m.cfg.causal != (variant == "online"):
            raise CheckpointError(f"ensemble member {name}={folder}: causal={m.cfg.causal} does not "
                                  f"fit the {variant} variant")
        models[name] = m
        record.append({"name": name, "folder": _repo_relative(folder),
                       **{k: side.get(k) for k in ("git_commit", "n_train", "chosen_epoch", "seed",
                                                     "validation_f", "wall_clock_s", "command")}})
    commit, clean = _git_commit()
    out_dir = Path(out_dir)
    sidecar = {"kind": "beat_ensemble", "variant": variant, "combine": EnsembleActivationModel.combine,
               "members": record,
               "n_train": max(int(r["n_train"] or 0) for r in record),
               "wall_clock_s": round(sum(float(r["wall_clock_s"] or 0) for r in record), 1),
               "git_commit": commit, "git_clean": clean,
               "command": ensemble_command(variant, members, out_dir),
               "chosen_by": "the members were trained and chosen on validation each (their sidecars); "
                            "the ensemble's decoder and level chooser are chosen on validation for "
                            "its mean activation (hmm.json, meter.json)"}
    ens = EnsembleActivationModel(models, sidecar)
    import shutil

    if (out_dir / "members").exists():
        shutil.rmtree(out_dir / "members")
    for stale in ("weights.npz", "config.json", "hmm.json", "meter.json", "decoder.json"):
        (out_dir / stale).unlink(missing_ok=True)
    ens.save(out_dir)
    return ens


def select_model(candidates: dict, variant: str, table_path=None, ship: bool = True) -> dict:
    """Chooses one trained candidate folder per variant by its validation F-measure (the HMM
    decoded with default parameters, as during training), writes the comparison table and,
    with `ship`, copies the winner to results/checkpoints/beat_tracker/<variant>.

    candidates: {name: folder}. Returns {'chosen', 'rows'}.
    """

    rows = []
    for name, folder in candidates.items():
        side = json.loads((Path(folder) / "sidecar.json").read_text())
        rows.append({"variant": variant, "candidate": name, "channels": side["tcn"]["channels"],
                     "diff_input": side["tcn"].get("diff_input", False),
                     "parameters": side["n_parameters"], "chosen_epoch": side["chosen_epoch"],
                     "validation_f": side["validation_f"], "wall_clock_s": side["wall_clock_s"],
                     "git_commit": side["git_commit"][:8], "folder": str(folder)})
    best = max(rows, key=lambda r: r["validation_f"])
    for r in rows:
        r["chosen"] = r is best
    if table_path is not None:
        import pandas as pd

        table_path = Path(table_path)
        table_path.parent.mkdir(parents=True, exist_ok=True)
        df = pd.DataFrame(rows)
        old = pd.read_csv(table_path.with_suffix(".csv")) if table_path.with_suffix(".csv").exists() else None
        if old is not None:
            df = pd.concat([old[old["variant"] != variant], df], ignore_index=True)
        df.to_csv(table_path.with_suffix(".csv"), index=False)
        table_path.with_suffix(".md").write_text(
            "Beat TCN candidates, chosen per variant by mean F-measure on the validation split "
            "(data/beat_training/validation.json; HMM at its defaults during this choice).\n\n"
            + df.drop(columns=["folder"]).to_markdown(index=False, floatfmt=".4f") + "\n")
    if ship:
        ship_chosen(Path(best["folder"]), variant, [r["candidate"] for r in rows], best["candidate"],
                    "highest validation F-measure", "results/tables/beat_model_selection.md")
    return {"chosen": best["candidate"], "rows": rows}


def compare_on_validation(folders: dict, variant: str, val_examples) -> list[dict]:
    """Mean validation F-measure of trained model folders, each decoded with its own chosen HMM
    (hmm.json), over all examples and over the mixed, the solo-melody and the meter-segment
    (compound or swung) ones."""
    from mw_lib.music import beatdata
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import decoder_for, hmm_config

    n_mixed = beatdata.N_MIXED["validation"]
    n_solo = n_mixed + beatdata.N_SOLO["validation"]
    sets = np.array([ex.get("set", beatdata.VALIDATION_SPLIT_SET) for ex in val_examples])
    in_split = sets == beatdata.VALIDATION_SPLIT_SET
    rows = []
    for name, folder in folders.items():
        model = ActivationModel.load(folder)
        dec = decoder_for(variant, hmm_config(variant, folder))
        f = np.array([score_beats(ex["beats"], dec(model.activations(ex["mel"].astype(np.float32))[:, 0]))
                      ["f_measure"] for ex in val_examples])
        side = json.loads((Path(folder) / "sidecar.json").read_text())
        fsplit = f[in_split]
        dance = f[sets == beatdata.DANCE_VALIDATION_SET]
        rows.append({"variant": variant, "candidate": name, "n_train": side["n_train"],
                     "epochs": side["config"]["epochs"],
                     "validation_f": beatdata.set_balanced_mean(f, val_examples),
                     "validation_f_split": float(fsplit.mean()),
                     "validation_f_dance": float(dance.mean()) if dance.size else None,
                     "validation_f_mixed": float(fsplit[:n_mixed].mean()),
                     "validation_f_solo": (float(fsplit[n_mixed:n_solo].mean())
                                           if fsplit.size > n_mixed else None),
                     "validation_f_meter": (float(fsplit[n_solo:].mean())
                                            if fsplit.size > n_solo else None),
                     "n_validation": int(f.size), "folder": str(folder)})
    return rows


def write_variant_rows(df, variant: str, table_path: Path):
    """Writes table_path's .csv with df as this variant's rows (the other variants' rows kept);
    returns the whole table."""
    import pandas as pd

    table_path.parent.mkdir(parents=True, exist_ok=True)
    csv = table_path.with_suffix(".csv")
    if csv.exists():
        old = pd.read_csv(csv)
        df = pd.concat([old[old["variant"] != variant], df], ignore_index=True)
    df.to_csv(csv, index=False)
    return df


def compare_and_ship(folders: dict, variant: str, table_path, ship: bool = True,
                     rechoose_decoders: bool = True, note: str = "") -> dict:
    """Chooses among trained recipes (model folders) on the validation split: each folder's HMM,
    timing offset and threshold are chosen on it first (`select_decoder`, unless
    `rechoose_decoders` is False), then the folder with the highest mean validation F-measure
    (`compare_on_validation`) wins. Writes the comparison (csv and md, rows of this variant
    replaced) and, with `ship`, copies the winner to results/checkpoints/beat_tracker/<variant>
    with a sidecar whose `selection` names the table and the rule. Returns {'chosen', 'rows'}."""

    import pandas as pd

    from mw_lib.music import beatdata

    val = beatdata.validation_examples(progress=False)
    if rechoose_decoders:
        for folder in folders.values():
            select_decoder(ActivationModel.load(folder), val, variant, folder, progress=False)
    rows = compare_on_validation(folders, variant, val)
    best = max(rows, key=lambda r: r["validation_f"])
    for r in rows:
        r["chosen"] = r is best
    table_path = Path(table_path)
    df = write_variant_rows(pd.DataFrame(rows).drop(columns=["folder"]), variant, table_path)
    table_path.with_suffix(".md").write_text(
        (note + "\n\n" if note else "") + "Beat tracker recipes compared on validation "
        f"({len(val)} examples: the split, data/beat_training/validation.json, and the test-like "
        "dance tunes, data/beat_training/dance_validation.json; `validation_f` is the mean of the "
        "two sets' means), each decoded with the HMM, offset and threshold chosen for it there "
        "(train_beats.compare_and_ship).\n\n"
        + df.to_markdown(index=False, floatfmt=".4f") + "\n")
    if ship:
        md = table_path.with_suffix(".md")
        ship_chosen(Path(best["folder"]), variant, [r["candidate"] for r in rows], best["candidate"],
                    "highest mean validation F-measure, each candidate with its own decoder chosen on "
                    "validation", str(md.relative_to(REPO_ROOT)) if md.is_relative_to(REPO_ROOT) else str(md))
    return {"chosen": best["candidate"], "rows": rows}


# -- the metrical-level chooser (meter.py) -------------------------------------------------------
METER_L2_GRID = (1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)
METER_TABLE = RESULTS_DIR / "tables" / "beat_meter_selection.md"
# Online: the ends (s) of the training windows in each example (every meter.WINDOW_S span of
# the causal activation that ends here is one candidate set).
METER_WINDOW_ENDS_S = (8, 11, 14, 17, 20, 23, 26, 29)


def _offline_candidate_sets(job) -> list:
    """Worker: [candidate set] of one example (the free decode's levels, each with its F); job
    (folder, mel, beats[, ratios]), ratios meter.RATIOS unless given."""
    from mw_lib.music import meter
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import hmm_config, load_model

    folder, mel, beats, *rest = job
    ratios = rest[0] if rest else meter.RATIOS
    model, hmm = load_model("offline", folder), hmm_config("offline", folder)
    act = model.activations(mel.astype(np.float32))
    cands = meter.candidates(act[:, 0], act[:, 1], mel.astype(np.float32), hmm, ratios=ratios)
    for c in cands:
        c["f"] = score_beats(beats, c.pop("beats_f") / FPS + hmm.beat_offset_s)["f_measure"]
    return [cands]


def _online_candidate_sets(job) -> list:
    """Worker: a candidate set per window of one example: the levels around the plain filter's
    tempo at the window's end, fitted on the causal activation of the window, each with its F
    over the window (its first 0.5 s left out); job as in `_offline_candidate_sets`."""
    from mw_lib.music import meter
    from mw_lib.music.neural import filter_track, hmm_config, load_model

    folder, mel, beats, *rest = job
    ratios = rest[0] if rest else meter.RATIOS
    model, hmm = load_model("online", folder), hmm_config("online", folder)
    act = model.activations(mel.astype(np.float32))
    interval = filter_track(act[:, 0], hmm)["interval"]
    flux = meter.onset_flux(mel.astype(np.float32))
    w = int(round(meter.WINDOW_S * FPS))
    out = []
    for end_s in METER_WINDOW_ENDS_S:
        te = int(end_s * FPS) - 1
        if te >= act.shape[0]:
            break
        lo = te - w + 1
        on = flux[lo:te + 1] / max(float(flux[lo:te + 1].mean()), 1e-9)
        cands = meter.grid_candidates(act[lo:te + 1, 0], act[lo:te + 1, 1], on,
                                      60.0 * FPS / interval[te], hmm, ratios=ratios)
        for c in cands:
            c["f"] = meter.window_f(beats, (c.pop("beats_f") + lo) / FPS + hmm.beat_offset_s,
                                    lo / FPS + 0.5, te / FPS)
        out.append(cands)
    return out


def _online_f(job) -> float:
    """Worker: the F-measure of the online decoder (forward filter with the level chooser)."""
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import filter_track, hmm_config, load_model

    folder, mel, beats, chooser = job
    model, hmm = load_model("online", folder), hmm_config("online", folder)
    act = model.activations(mel.astype(np.float32))
    est = filter_track(act[:, 0], hmm, chooser, act[:, 1], mel.astype(np.float32))["beats"]
    return score_beats(beats, est)["f_measure"]


def _pool_map(fn, jobs, workers: int, desc: str, progress: bool) -> list:
    from concurrent.futures import ProcessPoolExecutor

    from tqdm.auto import tqdm

    if workers <= 1:
        return [fn(j) for j in tqdm(jobs, desc=desc, disable=not progress)]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(tqdm(pool.map(fn, jobs, chunksize=4), total=len(jobs), desc=desc,
                         disable=not progress))


def _repo_relative(path) -> str:
    path = Path(path).resolve()
    return str(path.relative_to(REPO_ROOT)) if path.is_relative_to(REPO_ROOT) else str(path)


def fit_meter(folder, variant: str, train_examples, val_examples, table_path=METER_TABLE,
              workers: int = 2, progress: bool = True, grid=METER_L2_GRID,
              training_subset: str = "all") -> dict:
    """Fits the metrical-level chooser (`meter.py`) of the model in `folder` and decides on
    validation whether it is used.

    Candidate sets come from the training split (offline: each example's levels, decoded by the
    model's own HMM; online: every `meter.WINDOW_S` window ending at METER_WINDOW_ENDS_S); one
    chooser per L2 strength in `grid` is fit (`meter.fit`) on the examples of `training_subset`
    (`meter_ablation.TRAINING_SUBSETS`; 'all' unless named); each is scored on every validation set
    in val_examples by the decoder it would ship in (offline: the chosen level's beats; online: the
    forward filter with the level check, `neural.filter_track`), as is the decoder without a
    chooser. Rule: the highest mean of the sets' mean F-measures; when that is the decoder alone,
    no chooser is written and any old meter.json is removed. Writes the table (rows of this variant
    replaced) and folder/meter.json. Returns {'chosen', 'rows', 'meter_file' or None}."""
    import pandas as pd

    from mw_lib.music import meter
    from mw_lib.music.beatdata import set_balanced_mean, set_means

    from mw_lib.music import meter_ablation
    from mw_lib.music.beatdata import MIX_VALIDATION_SET

    folder = Path(folder)
    keep = meter_ablation.subset_keeps(training_subset)
    commit, clean = _git_commit()
    worker = _offline_candidate_sets if variant == "offline" else _online_candidate_sets
    t0 = time.perf_counter()
    if training_subset != "all":
        recipes = [ex["recipe"] for ex in train_examples]
        meters = meter_ablation.dance_meters(recipes)
        train_examples = [ex for i, ex in enumerate(train_examples)
                          if keep(meter_ablation.training_group(ex["recipe"], i, meters))]
    sets = _pool_map(worker, [(folder, ex["mel"], ex["beats"]) for ex in train_examples], workers,
                     f"meter candidates, training ({variant})", progress)
    xs, ys = meter.labelled([s for per_example in sets for s in per_example])
    set_names = list(set_means(np.zeros(len(val_examples)), val_examples))
    n_mix = sum(ex.get("set") == MIX_VALIDATION_SET for ex in val_examples)
    if variant == "offline":
        val_sets = _pool_map(worker, [(folder, ex["mel"], ex["beats"]) for ex in val_examples],
                             workers, f"meter candidates, validation ({variant})", progress)

        def val_scores(chooser):
            f = []
            for (cands,) in val_sets:
                if not cands:
                    f.append(0.0)
                    continue
                pick = chooser.choose(cands) if chooser is not None else \
                    next(c for c in cands if c["ratio"] == 1.0)
                f.append(pick["f"])
            return np.array(f)
    else:
        def val_scores(chooser):
            return np.array(_pool_map(_online_f, [(folder, ex["mel"], ex["beats"], chooser)
                                                  for ex in val_examples], workers,
                                      f"online decode, validation (l2 {chooser.l2 if chooser else '-'})",
                                      progress))
    rows, fitted = [], {}
    # Without a labelled candidate set (a tiny or untrained model) only the HMM alone is scored.
    for l2 in (None, *(grid if xs else ())):
        chooser = None if l2 is None else meter.fit(xs, ys, l2)
        f = val_scores(chooser)
        fitted[l2] = chooser
        rows.append({"variant": variant, "chooser": "none (HMM alone)" if l2 is None else f"l2 {l2:g}",
                     "training": training_subset,
                     "l2": l2, "validation_f": set_balanced_mean(f, val_examples),
                     **{f"validation_f_{k.replace(' ', '_')}": v
                        for k, v in set_means(f, val_examples).items()},
                     "n_train_sets": len(xs), "n_validation": len(val_examples)})
    best = max(rows, key=lambda r: r["validation_f"])
    for r in rows:
        r["chosen"] = r is best
    path = folder / "meter.json"
    chooser = fitted[best["l2"]]
    if chooser is None:
        path.unlink(missing_ok=True)
    else:
        chooser.record = {
            "variant": variant, "validation_f": best["validation_f"],
            "validation_f_without": rows[0]["validation_f"],
            "chosen_by": f"highest validation F (the mean of the {len(set_names)} validation sets' "
                         "means) over the L2 grid and the decoder without a chooser",
            "fit_on": f"training split: {len(xs)} labelled candidate sets of {len(train_examples)} "
                      f"examples (a set is labelled when a candidate reaches F {meter.MIN_LABEL_F})"
                      + ("" if training_subset == "all" else
                         f"; training subset {training_subset!r}: "
                         f"{meter_ablation.TRAINING_SUBSETS[training_subset][1]}"),
            "training_subset": training_subset,
            "chosen_on": f"{', '.join(set_names)} (beatdata.validation_examples)",
            "validation_sets": set_names,
            "grid": [{k: r[k] for k in ("l2", "validation_f")} for r in rows],
            "meter_constants": {"ratios": list(meter.RATIOS), "band": meter.BAND,
                                "min_label_f": meter.MIN_LABEL_F, "window_s": meter.WINDOW_S,
                                "check_s": meter.CHECK_S, "window_ends_s": list(METER_WINDOW_ENDS_S)},
            "n_train_examples": len(train_examples), "n_validation_examples": len(val_examples),
            "command": f"python -m mw_lib train-beats --variant {variant} --fit-meter --out "
                       f"{_repo_relative(folder)}"
                       + ("" if training_subset == "all" else f" --meter-training {training_subset}")
                       + (f" --mix-validation {n_mix}" if n_mix else "")
                       + (" --allow-results" if _repo_relative(folder).startswith("results") else ""),
            "git_commit": commit, "git_clean": clean,
            "wall_clock_s": round(time.perf_counter() - t0, 1)}
        chooser.save(folder)
    if table_path is not None:
        table_path = Path(table_path)
        df = write_variant_rows(pd.DataFrame(rows), variant, table_path)
        table_path.with_suffix(".md").write_text(
            "Metrical-level chooser (`mw_lib.music.meter`) of the shipped beat trackers: fit on the "
            "training split (or the subset `training` names, `meter_ablation.TRAINING_SUBSETS`) for "
            "each L2 strength, scored on validation (`validation_f` is the mean of the validation "
            "sets' means: the split and the test-like dance tunes, and where the columns name it the "
            "meter-mix tunes) by the decoder it ships in, beside the HMM alone (`python -m mw_lib "
            "train-beats --variant V --fit-meter [--meter-training NAME] [--mix-validation N] --out "
            "FOLDER`).\n\n" + df.to_markdown(index=False, floatfmt=".4f") + "\n")
    return {"chosen": best["chooser"], "rows": rows,
            "meter_file": str(path) if chooser is not None else None}


def main(argv=None) -> int:
    """`python -m mw_lib.music.train_beats ...` (the command the shipped sidecars record): runs
    `python -m mw_lib train-beats` with these flags, whose parser is the one. As this entry point
    always did, its --out defaults to the shipped folder results/checkpoints/beat_tracker/<variant>
    (with --allow-results), and it prints the command's result as one JSON object. Returns the
    exit status."""
    import sys

    from mw_lib import cli

    argv = sys.argv[1:] if argv is None else list(argv)
    shipped = CHECKPOINT_DIR.relative_to(REPO_ROOT) / "{variant}"
    return cli.main(["train-beats", "--allow-results", "--out", str(shipped), "--json", *argv])


if __name__ == "__main__":
    raise SystemExit(main())

"""Training the beat activation TCN on the generated MMA data (`mw_lib.music.beatdata`).

    python -m mw_lib.music.train_beats --variant offline --out results/checkpoints/beat_tracker/offline
    python -m mw_lib.music.train_beats --variant online  --out results/checkpoints/beat_tracker/online

Loss: binary cross-entropy on beat and downbeat targets (1 at a beat's nearest frame, 0.5 at
its two neighbours, as Boeck et al. widen them). Every `eval_every` epochs the model is decoded
with the HMM on the validation split (Viterbi offline, forward filtering online) and scored with
mir_eval's F-measure; the epoch with the best validation F is kept (the sidecar says so). The
test data (the real-music set) is never read here. Logs go to TensorBoard under
`runs/beat_tracker/<variant>/`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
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
    diff_input: bool = False
    """append the rectified frame difference (spectral flux) to the input"""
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
    n_train: int = 900
    """training examples (manifest data/beat_training/train.json)"""
    n_validation: int = 120
    """validation examples (manifest data/beat_training/validation.json)"""
    eval_every: int = 3
    """epochs between validation decodes"""
    seed: int = 1
    """torch and numpy seed"""
    threads: int = 2
    """torch intra-op threads (both cores)"""


def targets(beats: np.ndarray, n_frames: int) -> np.ndarray:
    """Widened beat targets on the frame grid: 1 at the nearest frame, 0.5 at its neighbours."""
    y = np.zeros(n_frames, np.float32)
    idx = np.round(np.asarray(beats) * FPS).astype(int)
    for off, val in ((-1, 0.5), (1, 0.5), (0, 1.0)):
        j = idx + off
        j = j[(j >= 0) & (j < n_frames)]
        y[j] = np.maximum(y[j], val)
    return y


def _git_commit() -> tuple[str, bool]:
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True,
                                text=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                    cwd=REPO_ROOT, capture_output=True, text=True).stdout.strip())
        return commit, not dirty
    except OSError:
        return "unknown", False


def validation_f(model: ActivationModel, examples, decoder) -> float:
    """Mean mir_eval F-measure of a model + decoder over examples (features and true beats)."""
    from mw_lib.music.evaluate import score_beats

    scores = []
    for ex in examples:
        act = model.activations(ex["mel"].astype(np.float32))[:, 0]
        scores.append(score_beats(ex["beats"], decoder(act))["f_measure"])
    return float(np.mean(scores))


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
        val_examples = beatdata.build_split("validation", cfg.n_validation, progress=progress)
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
            losses.append(float(loss))
            bar.update(1)
        row = {"epoch": epoch, "train_loss": float(np.mean(losses)), "frames_seen": frames_seen,
               "seconds": time.time() - tic}
        if writer:
            writer.add_scalar("train/loss", row["train_loss"], epoch)
        if epoch % cfg.eval_every == 0 or epoch == cfg.epochs:
            net.eval()
            model = ActivationModel.from_torch(tcn, net)
            f = validation_f(model, val_examples, decoder)
            row["validation_f"] = f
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
    sidecar = {
        "kind": "beat activation TCN", "variant": cfg.variant,
        "config": dataclasses.asdict(cfg), "tcn": dataclasses.asdict(tcn),
        "seed": cfg.seed, "git_commit": commit, "git_clean": clean,
        "train_manifest": "data/beat_training/train.json",
        "validation_manifest": "data/beat_training/validation.json",
        "n_train": len(train_examples), "n_validation": len(val_examples),
        "frames_seen": frames_seen, "gradient_steps": step,
        "wall_clock_s": round(elapsed, 1), "frames_per_s": round(frames_seen / elapsed, 1),
        "chosen_epoch": best[2], "validation_f": best[0],
        "chosen_by": "best mean F-measure on the validation split (HMM-decoded), every "
                     f"{cfg.eval_every} epochs",
        "history": history,
        "command": f"python -m mw_lib.music.train_beats --variant {cfg.variant} --out {out_dir}",
        "n_parameters": int(sum(p.numel() for p in net.parameters())),
    }
    model = ActivationModel(tcn, best[1], sidecar)
    model.save(out_dir)
    return model


# HMM parameters searched on the validation split (the rest stay at HMMConfig's defaults).
HMM_GRID = {"transition_lambda": (30.0, 100.0, 300.0), "obs_lambda": (8, 16, 32)}
ONLINE_RESET_GRID = (1e-6, 1e-5, 1e-4)


def select_decoder(model: ActivationModel, val_examples, variant: str, out_dir=None,
                   progress: bool = True) -> dict:
    """Chooses the HMM parameters and the low-confidence threshold on the validation split.

    Grid: transition_lambda x obs_lambda (then, online, the reset probability at the best pair);
    rule: the highest mean F-measure. Threshold: among the validation examples decoded with the
    chosen HMM, the confidence below which an example is flagged is the one that best separates
    F < 0.5 from F >= 0.5 (balanced accuracy); with no example under 0.5, the 5th percentile of
    the confidences. Writes hmm.json (with the whole grid) into out_dir when given.
    """
    import itertools

    from tqdm.auto import tqdm

    from mw_lib.music.beat_hmm import HMMConfig
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import confidence_of, decoder_for

    acts = [model.activations(ex["mel"].astype(np.float32))[:, 0] for ex in val_examples]
    truth = [ex["beats"] for ex in val_examples]

    def score(cfg):
        dec = decoder_for(variant, cfg)
        beats = [dec(a) for a in acts]
        f = [score_beats(t, b)["f_measure"] for t, b in zip(truth, beats)]
        return float(np.mean(f)), f, beats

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
    mean_f, fs, beats = score(best)
    conf = np.array([confidence_of(a, b) for a, b in zip(acts, beats)])
    fs = np.array(fs)
    bad = fs < 0.5
    if bad.any() and (~bad).any():
        cands = np.unique(conf)
        bal = [0.5 * (np.mean(conf[bad] < c) + np.mean(conf[~bad] >= c)) for c in cands]
        threshold = float(cands[int(np.argmax(bal))])
        rule = "best balanced accuracy of (confidence < threshold) for (validation F < 0.5)"
    else:
        threshold = float(np.percentile(conf, 5))
        rule = "5th percentile of validation confidences (no validation example under F 0.5)"
    record = {"hmm": dataclasses.asdict(best), "validation_f": mean_f,
              "low_confidence": threshold, "low_confidence_rule": rule,
              "chosen_by": f"highest mean F-measure on the validation split ({len(acts)} examples, "
                           "data/beat_training/validation.json)",
              "grid": [{**dataclasses.asdict(c), "validation_f": f} for f, c in grid],
              "validation_confidence": {"mean": float(conf.mean()), "n_flagged": int((conf < threshold).sum()),
                                        "mean_f_flagged": float(fs[conf < threshold].mean()) if (conf < threshold).any() else None}}
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        (Path(out_dir) / "hmm.json").write_text(json.dumps(record, indent=1))
    return record


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="train the beat activation TCN")
    defaults = BeatTrainConfig()
    parser.add_argument("--variant", choices=("offline", "online"), default=defaults.variant,
                        help="offline (centred) or online (causal) model (default offline)")
    parser.add_argument("--out", default=None,
                        help="output folder (default results/checkpoints/beat_tracker/<variant>)")
    for f in dataclasses.fields(BeatTrainConfig):
        if f.name == "variant":
            continue
        kind = type(f.default)
        if kind is bool:
            parser.add_argument(f"--{f.name.replace('_', '-')}", type=lambda v: v.lower() in ("1", "true", "yes"),
                                default=f.default, help=f"true/false (default {f.default})")
        else:
            parser.add_argument(f"--{f.name.replace('_', '-')}", type=kind, default=f.default,
                                help=f"(default {f.default})")
    parser.add_argument("--log-dir", default=None, help="TensorBoard folder (default runs/beat_tracker/<variant>)")
    parser.add_argument("--select-only", action="store_true",
                        help="skip training: choose the HMM and threshold for the model in --out")
    args = parser.parse_args(argv)
    kw = {f.name: getattr(args, f.name) for f in dataclasses.fields(BeatTrainConfig)}
    cfg = BeatTrainConfig(**kw)
    out = Path(args.out or CHECKPOINT_DIR / cfg.variant)
    log_dir = Path(args.log_dir or REPO_ROOT / "runs" / "beat_tracker" / cfg.variant)
    if args.select_only:
        from mw_lib.music import beatdata

        model = ActivationModel.load(out)
        rec = select_decoder(model, beatdata.build_split("validation", cfg.n_validation), cfg.variant, out)
        print(json.dumps({k: rec[k] for k in ("hmm", "validation_f", "low_confidence")}))
        return 0
    model = train(cfg, out, log_dir=log_dir)
    from mw_lib.music import beatdata

    rec = select_decoder(model, beatdata.build_split("validation", cfg.n_validation, progress=False),
                         cfg.variant, out)
    print(json.dumps({"hmm": rec["hmm"], "hmm_validation_f": rec["validation_f"]}))
    print(json.dumps({k: model.sidecar[k] for k in ("variant", "validation_f", "chosen_epoch",
                                                    "wall_clock_s", "frames_per_s")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

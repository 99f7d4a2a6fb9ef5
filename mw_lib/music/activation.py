"""The neural beat activation: log-mel frames at 100 fps into a temporal convolutional network
(TCN) that outputs, per frame, the probability of a beat and of a downbeat.

Design (chosen on the validation split, `results/tables/beat_model_selection.md`):

- Input: the 64 mel bands of `mw_lib.music.envelope` (64-ms Hann window, 30 Hz - 8 kHz) at
  100 frames/s, the same frames the online tracker computes causally, as power per sample
  squared (so the scale does not depend on the sample rate) in dB with a -100 dB floor, mapped
  by (dB + 60) / 20.
- A front convolution (kernel 3) to `channels`, then residual blocks of a dilated convolution
  (kernel 3, dilations 1, 2, 4, ... 512), ELU, dropout and a 1x1 convolution; a 1x1 head to two
  logits (beat, downbeat). Receptive field: 2 + 2 * 1023 frames = 20.5 s.
- Offline the convolutions are centred (a frame sees +-10 s); the online variant is strictly
  causal (left padding only: a frame sees the last 20.5 s and nothing later), and runs frame by
  frame in numpy (`StreamingTCN`, `StreamingStack`) with a ring buffer per layer, the same
  function as the torch model on whole sequences (to float32 rounding).

A TCN rather than a recurrent network because it trains in parallel over time on two CPU
cores (a GRU over 2000-frame sequences is sequential) and its causal form streams at a fixed,
small cost per frame.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from mw_lib.errors import CheckpointError
from mw_lib.music.envelope import FPS, N_MELS, EnvelopeExtractor

# Floor of the mel power per sample squared (-100 dB: below any audible music, well under the
# envelope's floor, which would hide quiet music), and the affine map of dB to the network's
# input: -80 dB -> 0, one unit per 20 dB (the floor reads -1, loud music bands about 1).
POWER_FLOOR = 1e-10
DB_OFFSET, DB_SCALE = 80.0, 20.0
OUTPUTS = ("beat", "downbeat")
# Version of the features: part of the training cache's key.
FEATURE_VERSION = 2
# An ensemble folder's record (its members' sub-folders and how their outputs are combined).
ENSEMBLE_FILE = "ensemble.json"
ENSEMBLE_MEMBERS_DIR = "members"


def frames_to_features(mel_power: np.ndarray, n_win: int) -> np.ndarray:
    """The extractor's mel power (per frame and band) to network input units."""
    db = 10.0 * np.log10(mel_power / float(n_win) ** 2 + POWER_FLOOR)
    return ((db + DB_OFFSET) / DB_SCALE).astype(np.float32)


def spectral_frames(audio: np.ndarray, sr: int) -> np.ndarray:
    """Network input of a whole signal, (n_frames, N_MELS) float32; frame k centred at k / FPS."""
    ex = EnvelopeExtractor(sr)
    return frames_to_features(ex.mel_powers(np.asarray(audio, np.float32)), ex.n_win)


@dataclasses.dataclass(frozen=True)
class TCNConfig:
    """Architecture of the beat TCN."""

    channels: int = 24
    """feature maps of every layer"""
    kernel: int = 3
    """kernel of the front and dilated convolutions"""
    n_blocks: int = 10
    """residual blocks; block i has dilation 2 ** i"""
    dropout: float = 0.1
    """dropout after each dilated convolution (training only)"""
    causal: bool = False
    """left padding only (online) instead of centred (offline)"""
    n_in: int = N_MELS
    """input features per frame"""
    diff_input: bool = False
    """append the half-wave rectified frame-to-frame difference of the input (the spectral flux
    that onset detectors use) to the input: 2 * n_in channels into the front convolution"""

    @property
    def dilations(self) -> list[int]:
        return [2 ** i for i in range(self.n_blocks)]

    @property
    def receptive_field(self) -> int:
        """Frames that influence one output."""
        return 1 + (self.kernel - 1) * (1 + sum(self.dilations))


def build_torch_model(cfg: TCNConfig):
    """The torch module (imported lazily: inference needs only numpy)."""
    import torch
    from torch import nn

    class Block(nn.Module):
        def __init__(self, dilation):
            super().__init__()
            self.pad = (cfg.kernel - 1) * dilation
            self.conv = nn.Conv1d(cfg.channels, cfg.channels, cfg.kernel, dilation=dilation)
            self.drop = nn.Dropout(cfg.dropout)
            self.mix = nn.Conv1d(cfg.channels, cfg.channels, 1)

        def forward(self, x):
            if cfg.causal:
                h = nn.functional.pad(x, (self.pad, 0))
            else:
                h = nn.functional.pad(x, (self.pad // 2, self.pad - self.pad // 2))
            return x + self.mix(self.drop(nn.functional.elu(self.conv(h))))

    class BeatTCN(nn.Module):
        def __init__(self):
            super().__init__()
            self.front = nn.Conv1d(cfg.n_in * (2 if cfg.diff_input else 1), cfg.channels, cfg.kernel)
            self.blocks = nn.ModuleList([Block(d) for d in cfg.dilations])
            self.head = nn.Conv1d(cfg.channels, len(OUTPUTS), 1)

        def forward(self, x):  # x: (batch, n_in, time) -> logits (batch, 2, time)
            if cfg.diff_input:
                d = torch.relu(x[:, :, 1:] - x[:, :, :-1])
                x = torch.cat([x, nn.functional.pad(d, (1, 0))], dim=1)
            pad = cfg.kernel - 1
            x = nn.functional.pad(x, (pad, 0) if cfg.causal else (pad // 2, pad - pad // 2))
            h = nn.functional.elu(self.front(x))
            for b in self.blocks:
                h = b(h)
            return self.head(h)

    torch.manual_seed(0)
    return BeatTCN()


def _sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


def time_stretched(features: np.ndarray, s: float) -> np.ndarray:
    """Frames (T, bands) played s times as fast: frame k of the result is the original at k x s
    frames (each band interpolated linearly between its two neighbouring frames), ceil(T / s)
    frames long; the music's tempo is then s times the original's."""
    x = np.asarray(features, np.float32)
    if s <= 0:
        raise ValueError(f"time_stretched needs a positive factor, got {s}")
    t = np.arange(int(np.ceil(x.shape[0] / s))) * s
    lo = np.minimum(np.floor(t).astype(int), x.shape[0] - 1)
    hi = np.minimum(lo + 1, x.shape[0] - 1)
    w = (t - lo)[:, None].astype(np.float32)
    return (1 - w) * x[lo] + w * x[hi]


# Stretch factors of the test-time tempo augmentation (v17, docs/beat_tracking.md).
TTA_FACTORS = (0.9, 1.0, 1 / 0.9)


def tta_activations(model, features: np.ndarray, factors=TTA_FACTORS) -> np.ndarray:
    """Beat and downbeat probabilities (T, 2) averaged over the model run on the frames stretched
    by each factor (`time_stretched`), each mapped back to the original frames: frame j of the
    original is frame j / s of the stretched (interpolated linearly)."""
    x = np.asarray(features, np.float32)
    n = x.shape[0]
    out = np.zeros((n, 2), np.float64)
    for s in factors:
        if abs(s - 1.0) < 1e-12:
            out += model.activations(x)
            continue
        a = model.activations(time_stretched(x, s))
        pos = np.arange(n) / s
        for c in range(2):
            out[:, c] += np.interp(pos, np.arange(a.shape[0]), a[:, c])
    return (out / len(factors)).astype(np.float32)


class ActivationModel:
    """A trained TCN's weights in numpy: whole-sequence inference (offline or causal) and a
    frame-by-frame streaming state (`stream()`), with its sidecar."""

    def __init__(self, cfg: TCNConfig, weights: dict, sidecar: dict | None = None):
        self.cfg = cfg
        self.w = {k: np.asarray(v, np.float32) for k, v in weights.items()}
        self.sidecar = sidecar or {}

    # -- persistence -------------------------------------------------------------------------
    @classmethod
    def from_torch(cls, cfg: TCNConfig, module, sidecar=None) -> "ActivationModel":
        return cls(cfg, {k: v.detach().cpu().numpy() for k, v in module.state_dict().items()}, sidecar)

    def save(self, folder) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(folder / "weights.npz", **self.w)
        (folder / "config.json").write_text(json.dumps(dataclasses.asdict(self.cfg), indent=1))
        if self.sidecar:
            (folder / "sidecar.json").write_text(json.dumps(self.sidecar, indent=1))
        return folder

    @classmethod
    def load(cls, folder) -> "ActivationModel | EnsembleActivationModel":
        """The model in `folder`: one TCN (weights.npz, config.json), or an ensemble when the
        folder holds ENSEMBLE_FILE (`EnsembleActivationModel`)."""
        folder = Path(folder)
        if (folder / ENSEMBLE_FILE).is_file():
            return EnsembleActivationModel.load(folder)
        if not (folder / "weights.npz").exists() or not (folder / "config.json").exists():
            raise CheckpointError(f"no beat activation model in {folder} (needs weights.npz and "
                                  "config.json; train one with mw_lib.music.train_beats)")
        cfg = TCNConfig(**json.loads((folder / "config.json").read_text()))
        with np.load(folder / "weights.npz") as z:
            weights = {k: z[k] for k in z.files}
        side = folder / "sidecar.json"
        return cls(cfg, weights, json.loads(side.read_text()) if side.exists() else None)

    # -- whole sequences ---------------------------------------------------------------------
    def _conv(self, x, name, dilation, causal):
        """Conv1d of (C_in, T) with weights (C_out, C_in, k), padded to keep T."""
        w, b = self.w[f"{name}.weight"], self.w[f"{name}.bias"]
        k = w.shape[2]
        pad = (k - 1) * dilation
        left = pad if causal else pad // 2
        xp = np.pad(x, ((0, 0), (left, pad - left)))
        t = x.shape[1]
        out = np.repeat(b[:, None], t, axis=1).astype(np.float32)
        for j in range(k):
            out += w[:, :, j] @ xp[:, j * dilation: j * dilation + t]
        return out

    def logits(self, features: np.ndarray) -> np.ndarray:
        """Logits (T, 2) of features (T, n_in), offline or causal as configured."""
        return self._conv(self.hidden(features).T, "head", 1, self.cfg.causal).T

    def hidden(self, features: np.ndarray) -> np.ndarray:
        """The last residual stream (T, channels) of features (T, n_in): what the 1 x 1 output
        convolution reads (the logits are one linear map of it per frame)."""
        c = self.cfg
        x = np.asarray(features, np.float32).T
        if c.diff_input:
            d = np.maximum(x[:, 1:] - x[:, :-1], 0.0)
            x = np.concatenate([x, np.pad(d, ((0, 0), (1, 0)))], axis=0)
        h = np.asarray(self._elu(self._conv(x, "front", 1, c.causal)), np.float32)
        for i, d in enumerate(c.dilations):
            g = self._elu(self._conv(h, f"blocks.{i}.conv", d, c.causal))
            h = h + self._conv(g, f"blocks.{i}.mix", 1, c.causal)
        return np.asarray(h, np.float32).T

    def activations(self, features: np.ndarray) -> np.ndarray:
        """Beat and downbeat probabilities (T, 2)."""
        return _sigmoid(self.logits(features))

    def of_audio(self, audio, sr) -> np.ndarray:
        """Beat and downbeat probabilities (T, 2) of a whole signal at FPS frames/s."""
        return self.activations(spectral_frames(audio, sr))

    @staticmethod
    def _elu(x):
        return np.where(x > 0, x, np.expm1(np.minimum(x, 0))).astype(np.float32)

    def stream(self) -> "StreamingTCN":
        if not self.cfg.causal:
            raise CheckpointError("frame-by-frame inference needs the causal model (config causal=True)")
        return StreamingTCN(self)


class StreamingStack:
    """One or more causal TCNs of the same architecture, one frame at a time, computed together:
    each layer keeps the inputs its kernel still needs in a ring buffer, stacked over the models.

    Why stacked: at one frame per call the cost is Python and numpy call overhead, not
    arithmetic (a 24-channel layer is a few thousand multiply-adds), so each layer is one batched
    matmul over every model and every kernel tap (weights reshaped to (models, out, taps * in))
    instead of one small matmul per tap and per model. The same function as
    `ActivationModel.activations` on the whole sequence, to float32 rounding.
    """

    def __init__(self, models):
        models = list(models)
        if not models:
            raise CheckpointError("a streaming stack needs at least one model")
        c = models[0].cfg
        for m in models[1:]:
            if _architecture(m.cfg) != _architecture(c):
                raise CheckpointError(f"models stacked for streaming must share one architecture; "
                                      f"{_architecture(m.cfg)} differs from {_architecture(c)}")
        self.cfg = c
        self.n_models = len(models)
        dil = [1] + list(c.dilations)
        names = ["front"] + [f"blocks.{i}.conv" for i in range(c.n_blocks)]
        self._layers = []
        for name, d in zip(names, dil):
            w = np.stack([m.w[f"{name}.weight"] for m in models])      # (M, out, in, k)
            weight = np.ascontiguousarray(w.transpose(0, 1, 3, 2).reshape(w.shape[0], w.shape[1], -1))
            bias = np.stack([m.w[f"{name}.bias"] for m in models])     # (M, out)
            n = (c.kernel - 1) * d + 1
            # History of the layer's input (M, n, in), zeros = padding; tap j (j = 0 .. k - 1)
            # reads the input (k - 1 - j) * d frames ago.
            hist = np.zeros((self.n_models, n, w.shape[2]), np.float32)
            taps = np.array([(c.kernel - 1 - j) * d for j in range(c.kernel)])
            # Row p: the history rows the taps read when the newest input sits at row p.
            reads = (np.arange(n)[:, None] - taps[None, :]) % n
            self._layers.append({"w": weight, "b": bias, "hist": hist, "n": n, "reads": reads})
        self._pos = [0] * len(self._layers)
        self._mix_w = [np.stack([m.w[f"blocks.{i}.mix.weight"][:, :, 0] for m in models])
                       for i in range(c.n_blocks)]
        self._mix_b = [np.stack([m.w[f"blocks.{i}.mix.bias"] for m in models])
                       for i in range(c.n_blocks)]
        self._head_w = np.stack([m.w["head.weight"][:, :, 0] for m in models])
        self._head_b = np.stack([m.w["head.bias"] for m in models])
        self._prev = None  # the previous frame's input (diff_input); none before the first

    def _dilated(self, i, x):
        """Layer i's pre-activation (M, out) for its newest input x (M, in)."""
        layer = self._layers[i]
        p = self._pos[i]
        layer["hist"][:, p] = x
        self._pos[i] = (p + 1) % layer["n"]
        gathered = layer["hist"][:, layer["reads"][p]]                    # (M, k, in)
        out = np.matmul(layer["w"], gathered.reshape(self.n_models, -1, 1))[:, :, 0]
        out += layer["b"]
        return out

    def step_all(self, features: np.ndarray) -> np.ndarray:
        """Each model's beat and downbeat probabilities (M, 2) of the next frame's features
        (n_in,)."""
        elu = _elu_inplace
        x = np.asarray(features, np.float32)
        if self.cfg.diff_input:
            d = np.zeros_like(x) if self._prev is None else np.maximum(x - self._prev, 0.0)
            self._prev = x
            x = np.concatenate([x, d])
        h = elu(self._dilated(0, x))
        for i in range(self.cfg.n_blocks):
            g = elu(self._dilated(i + 1, h))
            h = h + np.matmul(self._mix_w[i], g[:, :, None])[:, :, 0] + self._mix_b[i]
        out = np.matmul(self._head_w, h[:, :, None])[:, :, 0] + self._head_b
        return _sigmoid(out)


def _elu_inplace(x: np.ndarray) -> np.ndarray:
    """ELU of a float32 array, overwriting it (the streaming path's small arrays: fewer
    temporaries than `ActivationModel._elu`, the same values)."""
    neg = np.minimum(x, 0.0)
    np.expm1(neg, out=neg)
    np.maximum(x, 0.0, out=x)
    x += neg
    return x


def _architecture(cfg: TCNConfig) -> tuple:
    """What must match for TCNs to stream as one stack."""
    return (cfg.channels, cfg.kernel, cfg.n_blocks, cfg.n_in, cfg.diff_input, cfg.causal)


class StreamingTCN(StreamingStack):
    """The causal TCN one frame at a time (a stack of one model)."""

    def __init__(self, model: ActivationModel):
        super().__init__([model])
        self.m = model

    def step(self, features: np.ndarray) -> np.ndarray:
        """Beat and downbeat probabilities (2,) of the next frame's features (n_in,)."""
        return self.step_all(features)[0]


class EnsembleActivationModel:
    """Several trained TCNs of one variant run on the same frames; the beat and downbeat
    probabilities are the mean of theirs (as madmom's beat processors average their networks).

    Why: networks trained on different recipes err on different music (v5 and v6 of this
    project's recipe disagree on which validation set is harder), and the mean of their
    probabilities is a better-calibrated activation than either; the decoder and the level
    chooser are then chosen for the mean as for one network. Same interface as ActivationModel
    (`activations`, `logits`, `of_audio`, `stream`, `cfg`, `sidecar`); every member must have the
    same input (n_in, diff_input) and be causal or not alike.

    Folder: ENSEMBLE_FILE ({"members": [name, ...], "combine": "mean"}), each member's weights.npz,
    config.json and sidecar.json under members/<name>/, and the ensemble's own sidecar.json.
    """

    combine = "mean"

    def __init__(self, members: dict, sidecar: dict | None = None):
        if not members:
            raise CheckpointError("an ensemble needs at least one member model")
        models = list(members.values())
        first = models[0].cfg
        for name, m in members.items():
            if isinstance(m, EnsembleActivationModel):
                raise CheckpointError(f"ensemble member {name!r} is itself an ensemble")
            c = m.cfg
            if (c.causal, c.n_in, c.diff_input) != (first.causal, first.n_in, first.diff_input):
                raise CheckpointError(
                    f"ensemble member {name!r} has causal={c.causal}, n_in={c.n_in}, "
                    f"diff_input={c.diff_input}; the first member has causal={first.causal}, "
                    f"n_in={first.n_in}, diff_input={first.diff_input}")
        self.members = dict(members)
        self.sidecar = sidecar or {}

    @property
    def cfg(self) -> TCNConfig:
        """The first member's config: causality and input are the same for every member."""
        return next(iter(self.members.values())).cfg

    # -- persistence -------------------------------------------------------------------------
    def save(self, folder) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        for name, m in self.members.items():
            m.save(folder / ENSEMBLE_MEMBERS_DIR / name)
        (folder / ENSEMBLE_FILE).write_text(json.dumps(
            {"members": list(self.members), "combine": self.combine}, indent=1))
        if self.sidecar:
            (folder / "sidecar.json").write_text(json.dumps(self.sidecar, indent=1))
        return folder

    @classmethod
    def load(cls, folder) -> "EnsembleActivationModel":
        folder = Path(folder)
        try:
            rec = json.loads((folder / ENSEMBLE_FILE).read_text())
            names = rec["members"]
        except (json.JSONDecodeError, KeyError, TypeError) as e:
            raise CheckpointError(f"{folder / ENSEMBLE_FILE} is not an ensemble record "
                                  f"({{'members': [...], 'combine': 'mean'}}): {e}") from None
        if rec.get("combine", cls.combine) != cls.combine:
            raise CheckpointError(f"{folder / ENSEMBLE_FILE}: unknown combine rule "
                                  f"{rec.get('combine')!r} (only {cls.combine!r})")
        members = {n: ActivationModel.load(folder / ENSEMBLE_MEMBERS_DIR / n) for n in names}
        side = folder / "sidecar.json"
        return cls(members, json.loads(side.read_text()) if side.exists() else None)

    # -- whole sequences ---------------------------------------------------------------------
    def activations(self, features: np.ndarray) -> np.ndarray:
        """The members' mean beat and downbeat probabilities (T, 2)."""
        acts = [m.activations(features) for m in self.members.values()]
        return (np.sum(acts, axis=0) / len(acts)).astype(np.float32)

    def hidden(self, features: np.ndarray) -> np.ndarray:
        """The members' last residual streams side by side (T, sum of their channels), in the
        members' order."""
        return np.concatenate([m.hidden(features) for m in self.members.values()], axis=1)

    def logits(self, features: np.ndarray) -> np.ndarray:
        """Logits (T, 2) of the mean probabilities."""
        p = np.clip(self.activations(features), 1e-7, 1 - 1e-7)
        return np.log(p / (1 - p))

    def of_audio(self, audio, sr) -> np.ndarray:
        return self.activations(spectral_frames(audio, sr))

    def stream(self) -> "StreamingEnsemble":
        if not self.cfg.causal:
            raise CheckpointError("frame-by-frame inference needs causal models (config causal=True)")
        return StreamingEnsemble(self)


class StreamingEnsemble:
    """An ensemble's members one frame at a time: the mean of their probabilities. Members of
    one architecture stream as one `StreamingStack` (one batched call per layer for all)."""

    def __init__(self, model: EnsembleActivationModel):
        self.m = model
        groups: dict = {}
        for member in model.members.values():
            groups.setdefault(_architecture(member.cfg), []).append(member)
        self._stacks = [StreamingStack(g) for g in groups.values()]
        self._n = len(model.members)

    def step(self, features: np.ndarray) -> np.ndarray:
        """Beat and downbeat probabilities (2,) of the next frame's features (n_in,)."""
        total = sum(s.step_all(features).sum(axis=0) for s in self._stacks)
        return (total / self._n).astype(np.float32)

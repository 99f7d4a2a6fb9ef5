"""The metrical level: which of the tempi related to the HMM's (x1/3 ... x3) is the beat.

Why this exists (found on the test-like validation set with beat tracker v5): held within 4 % of
the true tempo, the offline HMM places the beats of almost every dance tune right, but left free
it took 19 of 48 at a wrong level: jigs at 3:2, hornpipes at 2x. The network fires on the
sub-beats of an unaccompanied tune (a hornpipe's half-beat draws almost the activation of its
beat), and the HMM, which gains from every beat-region frame whose activation exceeds
1 / obs_lambda, then prefers the faster level. Which level a score calls the beat is a notational
convention (a reel in 2/2 counts half notes), so it is learned from the labelled training split,
not hand-set.

How: each candidate level r x tempo (RATIOS, inside the HMM's tempo range) is decoded by the same
HMM with its tempo held within BAND of r x tempo (online: a constant-tempo grid on the last
WINDOW_S, `grid_candidates`); a linear score over the candidate's features (`FEATURES`: how much
more activation and onset strength its beats carry than their 1/2, 1/3 and 1/4 subdivisions, its
downbeat activation, its tempo, its log-likelihood against the free decode's, the ratio) picks
one. The weights are fit by conditional (softmax over the candidates) logistic regression on the
training split (label: the candidate with the highest F-measure, when one reaches MIN_LABEL_F);
the L2 strength, and whether the chooser is used at all, are chosen on both validation sets
(`train_beats.fit_meter`, `python -m mw_lib train-beats --variant V --fit-meter --out FOLDER`;
table: results/tables/beat_meter_selection.md). Shipped as `meter.json` beside a model's weights;
`neural.offline_beats` and `neural.LevelCorrector` (online) apply it.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from mw_lib.errors import CheckpointError
from mw_lib.music.beat_hmm import BeatStateSpace, HMMConfig, viterbi
from mw_lib.music.envelope import FPS
from mw_lib.music.meter_bar import BAR_FEATURES, bar_features

# Candidate levels: multiples of the free decode's tempo.
RATIOS = (1 / 3, 1 / 2, 2 / 3, 1.0, 3 / 2, 2.0, 3.0)
# A candidate's decode holds the tempo within this fraction of r x tempo.
BAND = 0.04
# Half-width (frames) of the window an activation or onset value is read in around a position.
RADIUS = 2
# A training example is labelled only when one candidate reaches this F-measure.
MIN_LABEL_F = 0.8
EPS = 1e-3
FEATURES = (
    "log_act_beat",        # log mean activation at the beats
    "act_vs_half",         # log(beat activation / activation at the half-beat)
    "act_vs_thirds",       # ... at the 1/3 and 2/3 positions
    "act_vs_quarters",     # ... at the 1/4, 2/4, 3/4 positions
    "onset_vs_half",       # the same for the onset strength (spectral flux of the mel bands)
    "onset_vs_thirds",
    "onset_vs_quarters",
    "log_onset_beat",      # log onset strength at the beats (over its mean)
    "downbeat_at_beats",   # mean downbeat activation at the beats
    "log2_bpm",            # log2(bpm / 120)
    "log2_bpm_sq",
    "loglik_rate",         # (candidate log-likelihood - free decode's) per second
    "log2_ratio",          # log2(r)
    "abs_log2_ratio",
)
# The offline chooser may also read how the candidate's beats group into bars (`meter_bar`,
# recipe v9's study); the online check reads FEATURES only.
EXTENDED_FEATURES = FEATURES + BAR_FEATURES
FEATURE_SETS = {"shipped": FEATURES, "bar": EXTENDED_FEATURES}


def onset_flux(mel: np.ndarray) -> np.ndarray:
    """Spectral flux of mel features (T, bands): the summed positive band increments per frame;
    causal (frame t uses frames t - 1 and t only)."""
    m = np.asarray(mel, np.float32)
    return np.maximum(np.diff(m, axis=0, prepend=m[:1]), 0.0).sum(axis=1)


def onset_strength(mel: np.ndarray) -> np.ndarray:
    """`onset_flux` over its mean (1 = an average frame)."""
    flux = onset_flux(mel)
    return flux / max(float(flux.mean()), 1e-9)


def _peak_at(x_max: np.ndarray, frames: np.ndarray) -> float:
    """Mean over positions (frames, may be fractional) of x_max (`_local_max` of a signal: its
    maximum within +-RADIUS of each frame)."""
    idx = np.round(np.asarray(frames, float)).astype(int)
    idx = idx[(idx >= 0) & (idx < x_max.size)]
    return float(x_max[idx].mean()) if idx.size else 0.0


def _local_max(x: np.ndarray) -> np.ndarray:
    """The maximum of x within +-RADIUS frames of each frame (the window clipped at the ends)."""
    from scipy.ndimage import maximum_filter1d

    return maximum_filter1d(np.asarray(x, float), 2 * RADIUS + 1, mode="nearest")


def _sub_positions(beats: np.ndarray, period: float, k: int) -> np.ndarray:
    return np.concatenate([beats + j * period / k for j in range(1, k)])


def candidate_features(beats_f: np.ndarray, loglik: float, free_loglik: float, ratio: float,
                       act: np.ndarray, downbeat: np.ndarray, onset: np.ndarray,
                       names: tuple = FEATURES) -> np.ndarray:
    """The features `names` (FEATURES, or EXTENDED_FEATURES with the bar features) of one
    candidate decode (beat frames, its log-likelihood) as an array."""
    n = act.size
    if beats_f.size < 2:
        return np.full(len(names), np.nan)
    act, downbeat, onset = _local_max(act), _local_max(downbeat), _local_max(onset)
    period = float(np.median(np.diff(beats_f)))
    inner = beats_f[beats_f + period < n]
    a_b, o_b = _peak_at(act, beats_f), _peak_at(onset, beats_f)
    vals = {"log_act_beat": np.log(a_b + EPS), "log_onset_beat": np.log(o_b + EPS),
            "downbeat_at_beats": _peak_at(downbeat, beats_f)}
    for name, k in (("half", 2), ("thirds", 3), ("quarters", 4)):
        pos = _sub_positions(inner, period, k)
        vals[f"act_vs_{name}"] = np.log(a_b + EPS) - np.log(_peak_at(act, pos) + EPS)
        vals[f"onset_vs_{name}"] = np.log(o_b + EPS) - np.log(_peak_at(onset, pos) + EPS)
    bpm = 60.0 * FPS / period
    vals["log2_bpm"] = np.log2(bpm / 120.0)
    vals["log2_bpm_sq"] = vals["log2_bpm"] ** 2
    vals["loglik_rate"] = (loglik - free_loglik) / n * FPS
    vals["log2_ratio"] = np.log2(ratio)
    vals["abs_log2_ratio"] = abs(np.log2(ratio))
    if any(f in BAR_FEATURES for f in names):
        vals.update(zip(BAR_FEATURES, bar_features(beats_f, act, downbeat, onset)))
    return np.array([vals[f] for f in names], float)


def candidates(act: np.ndarray, downbeat: np.ndarray, mel: np.ndarray, hmm: HMMConfig,
               free: tuple | None = None, ratios=RATIOS, names: tuple = FEATURES) -> list[dict]:
    """Every candidate level of one activation: [{'ratio', 'bpm', 'beats_f' (frames, before the
    HMM's beat offset), 'features'}], the levels in `ratios` order. `free`: the free Viterbi
    result (beat frames, log-likelihood) when already computed; `ratios`: the levels tried (the
    shipped choosers were fit on RATIOS; others are for `meter_ablation`); `names`: the features
    computed (a chooser's `features`)."""
    from mw_lib.music.neural import state_space, tempo_of_beats

    act = np.asarray(act, float)
    frames, loglik = free if free is not None else viterbi(act, state_space(hmm))
    onset = onset_strength(mel)
    out = []
    if frames.size < 2:
        return out
    bpm0 = tempo_of_beats(frames / FPS)
    for r in ratios:
        bpm = r * bpm0
        if r != 1.0 and not hmm.min_bpm <= bpm <= hmm.max_bpm:
            continue
        if r == 1.0:
            f, ll = frames, loglik
        else:
            band = dataclasses.replace(hmm, min_bpm=bpm * (1 - BAND), max_bpm=bpm * (1 + BAND),
                                       tempo_prior_sigma_oct=0.0)
            f, ll = viterbi(act, BeatStateSpace(band))
        feats = candidate_features(f, ll, loglik, r, act, downbeat, onset, names)
        if np.all(np.isfinite(feats)):
            out.append({"ratio": r, "bpm": bpm, "beats_f": f, "features": feats})
    return out


@dataclasses.dataclass
class MeterChooser:
    """A score over standardized candidate features, linear (z @ weights) or, with `hidden`, a
    one-hidden-layer network (tanh(z @ W1 + b1) @ w2 + z @ weights); the highest-scoring level
    wins."""

    weights: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    l2: float
    record: dict = dataclasses.field(default_factory=dict)
    check: "OnlineCheck | None" = None
    """how the online decoder acts on the picks (None: `OnlineCheck()`; offline: unused)"""
    features: tuple = FEATURES
    """the features it reads, in order (FEATURES or EXTENDED_FEATURES)"""
    hidden: dict | None = None
    """the hidden layer {'W1' (F, H), 'b1' (H,), 'w2' (H,)}; None for the linear score"""
    context: bool = False
    """the score also reads each feature's difference from its mean over the candidate set
    (`with_context`; mean, std and W1 then have 2 F rows), so that the hidden layer can weigh a
    level against the others; a linear score gains nothing from it (a set-wide shift cancels in
    the choice)"""

    @property
    def online_check(self) -> "OnlineCheck":
        return self.check if self.check is not None else OnlineCheck()

    def probabilities(self, cands: list[dict]) -> np.ndarray:
        """Softmax of the scores over the candidates (the fitted model's probabilities)."""
        s = self.scores(cands)
        p = np.exp(s - s.max())
        return p / p.sum()

    def scores(self, cands: list[dict]) -> np.ndarray:
        x = np.stack([c["features"] for c in cands])
        if x.shape[1] != len(self.features):
            raise ValueError(f"candidates carry {x.shape[1]} features, the chooser reads "
                             f"{len(self.features)} ({self.features[-1]} last)")
        if self.context:
            x = with_context(x)
        z = (x - self.mean) / self.std
        s = z @ self.weights
        if self.hidden is not None:
            h = self.hidden
            s = s + np.tanh(z @ np.asarray(h["W1"]) + np.asarray(h["b1"])) @ np.asarray(h["w2"])
        return s

    def choose(self, cands: list[dict]) -> dict:
        return cands[int(np.argmax(self.scores(cands)))]

    def save(self, folder) -> Path:
        path = Path(folder) / "meter.json"
        path.write_text(json.dumps({"features": list(self.features), "ratios": list(RATIOS),
                                    "band": BAND, "l2": self.l2,
                                    "weights": self.weights.tolist(), "mean": self.mean.tolist(),
                                    "std": self.std.tolist(),
                                    **({"hidden": {k: np.asarray(v).tolist()
                                                   for k, v in self.hidden.items()}}
                                       if self.hidden is not None else {}),
                                    **({"online_check": dataclasses.asdict(self.check)}
                                       if self.check is not None else {}),
                                    **({"context": True} if self.context else {}),
                                    **self.record}, indent=1))
        return path

    @classmethod
    def load(cls, folder) -> "MeterChooser | None":
        """The chooser shipped in a model folder, or None when the folder has none."""
        path = Path(folder) / "meter.json"
        if not path.exists():
            return None
        d = json.loads(path.read_text())
        names = next((f for f in FEATURE_SETS.values() if d.get("features") == list(f)), None)
        if names is None:
            raise CheckpointError(f"{path} was fit on features {d.get('features')}, this code "
                                  f"computes {list(FEATURES)} (or with {list(BAR_FEATURES)} "
                                  "after them): refit it (train-beats --fit-meter)")
        hidden = d.get("hidden")
        context = bool(d.get("context", False))
        n_in = len(names) * (2 if context else 1)
        if len(d["mean"]) != n_in or len(d["std"]) != n_in or len(d["weights"]) != n_in:
            raise CheckpointError(f"{path}: its mean, std and weights must have {n_in} entries "
                                  f"({len(names)} features{', with context' if context else ''})")
        if hidden is not None and (set(hidden) != {"W1", "b1", "w2"}
                                   or np.shape(hidden["W1"]) != (n_in, len(hidden["b1"]))
                                   or len(hidden["w2"]) != len(hidden["b1"])):
            raise CheckpointError(f"{path}: its hidden layer is not W1 ({n_in}, H), b1 (H,), w2 (H,)")
        record = {k: v for k, v in d.items() if k not in
                  ("features", "ratios", "band", "l2", "weights", "mean", "std", "online_check",
                   "hidden", "context")}
        try:
            check = OnlineCheck(**d["online_check"]) if "online_check" in d else None
        except (TypeError, ValueError) as err:
            raise CheckpointError(f"{path}: its online_check {d['online_check']} is not a valid "
                                  f"meter.OnlineCheck ({err})") from err
        return cls(np.asarray(d["weights"]), np.asarray(d["mean"]), np.asarray(d["std"]),
                   float(d["l2"]), record, check, names,
                   None if hidden is None else {k: np.asarray(v, float) for k, v in hidden.items()},
                   context)


def with_context(x: np.ndarray) -> np.ndarray:
    """One candidate set's features (n, F) and each one's difference from the set's mean (n, 2 F)."""
    x = np.asarray(x, float)
    return np.concatenate([x, x - x.mean(axis=0)], axis=1)


def fit(groups: list[np.ndarray], labels: list[int], l2: float,
        features: tuple = FEATURES) -> MeterChooser:
    """Conditional logistic regression: groups[i] (n_i, F) candidate features of example i,
    labels[i] the index of its right candidate; minimizes the mean cross-entropy of the softmax
    over each example's candidates plus l2 |w|^2 / 2 (features standardized on all candidates)."""
    from scipy.optimize import minimize

    if not groups:
        raise ValueError("no labelled examples to fit the meter chooser on")
    allx = np.concatenate(groups)
    mean, std = allx.mean(axis=0), allx.std(axis=0) + 1e-9
    xs = [(g - mean) / std for g in groups]
    n = len(xs)

    def loss(w):
        total, grad = 0.5 * l2 * w @ w, l2 * w
        for x, y in zip(xs, labels):
            s = x @ w
            s = s - s.max()
            p = np.exp(s)
            p /= p.sum()
            total += (-s[y] + np.log(np.exp(s).sum())) / n
            grad = grad + (p @ x - x[y]) / n
        return total, grad

    res = minimize(loss, np.zeros(allx.shape[1]), jac=True, method="L-BFGS-B")
    return MeterChooser(res.x, mean, std, l2, features=tuple(features))


def fit_mlp(groups: list[np.ndarray], labels: list[int], l2: float, features: tuple = FEATURES,
            hidden: int = 16, seed: int = 0, context: bool = False) -> MeterChooser:
    """The conditional logit of `fit` with a one-hidden-layer score (tanh, `hidden` units):
    full-batch L-BFGS on the mean cross-entropy plus l2 |W|^2 / 2 over both weight matrices
    (features standardized on all candidates; torch seeded with `seed`). context: the score also
    reads each feature's difference from its set's mean (`MeterChooser.context`)."""
    import torch

    if not groups:
        raise ValueError("no labelled examples to fit the meter chooser on")
    if context:
        groups = [with_context(g) for g in groups]
    allx = np.concatenate(groups)
    mean, std = allx.mean(axis=0), allx.std(axis=0) + 1e-9
    width = max(len(g) for g in groups)
    x = np.zeros((len(groups), width, allx.shape[1]), np.float32)
    mask = np.zeros((len(groups), width), bool)
    for i, g in enumerate(groups):
        x[i, :len(g)], mask[i, :len(g)] = (g - mean) / std, True
    x, mask, y = torch.tensor(x), torch.tensor(mask), torch.tensor(labels)
    gen = torch.Generator().manual_seed(seed)
    w1 = (torch.randn(allx.shape[1], hidden, generator=gen) / np.sqrt(allx.shape[1])).requires_grad_()
    b1 = torch.zeros(hidden, requires_grad=True)
    w2 = (torch.randn(hidden, generator=gen) / np.sqrt(hidden)).requires_grad_()
    opt = torch.optim.LBFGS([w1, b1, w2], max_iter=500, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        s = (torch.tanh(x @ w1 + b1) @ w2).masked_fill(~mask, -1e9)
        loss = torch.nn.functional.cross_entropy(s, y) + 0.5 * l2 * ((w1 ** 2).sum() + (w2 ** 2).sum())
        loss.backward()
        return loss

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a tiny problem: threads only contend
    try:
        opt.step(closure)
    finally:
        torch.set_num_threads(threads)
    layer = {"W1": w1.detach().double().numpy(), "b1": b1.detach().double().numpy(),
             "w2": w2.detach().double().numpy()}
    return MeterChooser(np.zeros(allx.shape[1]), mean, std, l2, features=tuple(features), hidden=layer,
                        context=context)


def ensemble(members: list[MeterChooser]) -> MeterChooser:
    """One chooser whose score is the mean of the members' scores: MLP choosers fit on the same
    data (same features, standardization and weight decay; `fit_mlp` with different seeds) merge
    exactly into one hidden layer holding every member's units, each output weight divided by the
    number of members (and the mean of their linear weights)."""
    if not members or any(m.hidden is None for m in members):
        raise ValueError("an ensemble needs one or more MLP choosers (with a hidden layer)")
    first = members[0]
    for m in members[1:]:
        if (m.features != first.features or not np.array_equal(m.mean, first.mean)
                or not np.array_equal(m.std, first.std) or m.l2 != first.l2
                or m.context != first.context):
            raise ValueError("ensemble members must read the same features, standardized alike, "
                             "at the same weight decay")
    k = len(members)
    layer = {"W1": np.concatenate([np.asarray(m.hidden["W1"]) for m in members], axis=1),
             "b1": np.concatenate([np.asarray(m.hidden["b1"]) for m in members]),
             "w2": np.concatenate([np.asarray(m.hidden["w2"]) for m in members]) / k}
    return MeterChooser(np.mean([m.weights for m in members], axis=0), first.mean, first.std,
                        first.l2, features=first.features, hidden=layer, context=first.context)


# -- online: candidates on a window of the past, from a constant-tempo grid ----------------------
# The online check looks at the last WINDOW_S of activation every CHECK_S and fits each level a
# constant-tempo grid instead of running the HMM (about 5 ms, inside a 20-ms block's budget).
# WINDOW_S is also the span of the training windows the online chooser was fit on.
WINDOW_S = 8.0
CHECK_S = 1.0
# Grid periods tried per level over an 8-s window (1 % apart inside +-BAND); a longer window gets
# proportionally more, so that the grid's drift over the window stays within about 0.1 beat.
GRID_PERIODS = 9


def grid_periods(window_s: float) -> int:
    """Odd number of grid periods for a window of window_s (GRID_PERIODS at WINDOW_S)."""
    n = int(np.ceil(GRID_PERIODS * max(window_s, WINDOW_S) / WINDOW_S))
    return n if n % 2 else n + 1


@dataclasses.dataclass(frozen=True)
class OnlineCheck:
    """How the online level check (`neural.LevelCorrector`) turns the chooser's per-check picks
    into moves. Shipped in meter.json beside the online chooser (absent: these defaults, the
    rule of the choosers fit before 2026-12-20)."""

    window_s: float = WINDOW_S
    """span (s) of past activation each check fits its grids on"""
    check_s: float = CHECK_S
    """time (s) between checks"""
    memory_s: float = 0.0
    """0: move when the chooser picks the same other level at two checks in a row; > 0: each
    level's evidence is the leaky sum (time constant memory_s, s) of the chooser's log-softmax
    probability over the checks since the last move, and the filter moves when another level's
    evidence leads the current level's by margin_nats"""
    margin_nats: float = 0.0
    """lead (nats of summed log-probability) another level's evidence needs for a move
    (memory_s > 0 only)"""

    def __post_init__(self):
        if not (self.window_s >= 2.0 and self.check_s > 0 and self.memory_s >= 0
                and self.margin_nats >= 0):
            raise ValueError(f"OnlineCheck needs window_s >= 2, check_s > 0, memory_s >= 0 and "
                             f"margin_nats >= 0, got {self}")


def _grid_gain(act: np.ndarray, hmm: HMMConfig) -> np.ndarray:
    """Per frame, what the HMM's log-likelihood gains when the frame is a beat-region frame."""
    a = np.clip(np.asarray(act, float), 1e-6, 1 - 1e-6)
    return np.log(a) - np.log((1 - a) / (hmm.obs_lambda - 1))


def _region_sum(gain: np.ndarray, half: int) -> np.ndarray:
    """gain summed over +-half frames of each frame (zero beyond the ends)."""
    n = gain.size
    padded = np.pad(np.asarray(gain, float), half)
    return sum(padded[half + d: half + d + n] for d in range(-half, half + 1))


def best_grid(gain: np.ndarray, period: float, half: int = 1, summed: bool = False) -> tuple[float, float]:
    """(score per beat, phase) of the best grid phase + k period (frames) through gain, each
    grid point credited with the gain summed over its beat region (+-half frames), as the HMM's
    path through that grid would be (`summed`: gain is that sum already)."""
    g = gain if summed else _region_sum(gain, half)
    n = g.size
    phases = np.arange(int(np.ceil(period)))
    k = np.arange(int(np.ceil(n / period)) + 1)
    pos = np.round(phases[:, None] + k[None, :] * period).astype(int)
    valid = pos < n
    vals = np.where(valid, g[np.minimum(pos, n - 1)], 0.0)
    # Each phase's score per beat (phases late in the period fit one beat fewer).
    score = vals.sum(axis=1) / np.maximum(valid.sum(axis=1), 1)
    i = int(np.argmax(score))
    return float(score[i]), float(phases[i])


def _best_of_periods(g: np.ndarray, periods: np.ndarray) -> tuple[float, float, float]:
    """(score per beat, phase, period) of the best grid over several periods at once (region-
    summed gain g; the first period wins a tie, as `best_grid` over each in turn would give)."""
    n = g.size
    phases = np.arange(int(np.ceil(periods.max())))
    k = np.arange(int(np.ceil(n / periods.min())) + 1)
    pos = np.round(phases[None, :, None] + k[None, None, :] * periods[:, None, None]).astype(int)
    valid = pos < n
    vals = np.where(valid, g[np.minimum(pos, n - 1)], 0.0)
    score = vals.sum(axis=2) / np.maximum(valid.sum(axis=2), 1)
    score[phases[None, :] >= np.ceil(periods)[:, None]] = -np.inf  # phase beyond its period
    i, j = np.unravel_index(int(np.argmax(score)), score.shape)
    return float(score[i, j]), float(phases[j]), float(periods[i])


def grid_candidates(act: np.ndarray, downbeat: np.ndarray, onset: np.ndarray, bpm0: float,
                    hmm: HMMConfig, ratios=RATIOS, n_periods: int | None = None) -> list[dict]:
    """Candidates of a window (act, downbeat, onset over the same frames) around the tracker's
    current tempo bpm0: each level's best constant-tempo grid (period within BAND of r x the
    period of bpm0, n_periods of them: `grid_periods` of the window's length unless given), as
    `candidates` returns them ('beats_f': grid frames in the window); `ratios` as in
    `candidates`."""
    gain = _region_sum(_grid_gain(act, hmm), hmm.region_half_frames)
    n = act.size
    n_periods = n_periods or grid_periods(n / FPS)
    out, fits = [], []
    for r in ratios:
        bpm = r * bpm0
        if r != 1.0 and not hmm.min_bpm <= bpm <= hmm.max_bpm:
            continue
        s, ph, p = _best_of_periods(gain, 60.0 * FPS / bpm * (1 + np.linspace(-BAND, BAND, n_periods)))
        beats_f = np.round(ph + np.arange(int((n - 1 - ph) // p) + 1) * p)
        # The grid's log-likelihood up to a constant: the gain summed over its beats.
        fits.append((r, bpm, beats_f, s * beats_f.size))
    if not fits:
        return out
    free = next((f[3] for f in fits if f[0] == 1.0), fits[0][3])
    for r, bpm, beats_f, ll in fits:
        feats = candidate_features(beats_f, ll, free, r, act, downbeat, onset)
        if np.all(np.isfinite(feats)):
            out.append({"ratio": r, "bpm": 60.0 * FPS / float(np.median(np.diff(beats_f))),
                        "beats_f": beats_f, "features": feats})
    return out


def window_f(truth, est, lo_s: float, hi_s: float, tol_s: float = 0.07) -> float:
    """F-measure of estimated against true beats inside [lo_s, hi_s] (s), each beat matched
    within tol_s (mir_eval's window; no trimming: the window is the evaluation span)."""
    t = np.asarray(truth, float)
    e = np.asarray(est, float)
    t, e = t[(t >= lo_s) & (t <= hi_s)], e[(e >= lo_s) & (e <= hi_s)]
    if t.size == 0 or e.size == 0:
        return 0.0
    d = np.abs(e[:, None] - t[None, :])
    p, r = float(np.mean(d.min(axis=1) <= tol_s)), float(np.mean(d.min(axis=0) <= tol_s))
    return 0.0 if p + r == 0 else 2 * p * r / (p + r)


def labelled(groups_f: list[list[dict]]) -> tuple[list[np.ndarray], list[int]]:
    """(features, label) of every candidate set whose best candidate reaches MIN_LABEL_F."""
    xs, ys = [], []
    for cands in groups_f:
        if not cands:
            continue
        f = np.array([c["f"] for c in cands])
        if f.max() >= MIN_LABEL_F:
            xs.append(np.stack([c["features"] for c in cands]))
            ys.append(int(np.argmax(f)))
    return xs, ys

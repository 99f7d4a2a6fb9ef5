"""The neural beat trackers: the TCN activation (`activation.py`) decoded by the tempo-and-phase
HMM (`beat_hmm.py`), offline (centred TCN + Viterbi) and online (causal TCN + forward filter).

Shipped models: `results/checkpoints/beat_tracker/{offline,online}/` (weights.npz, config.json,
sidecar.json with hmm.json beside them: the HMM parameters chosen on the validation split).

Both report a confidence in [0, 1] (the mean beat activation at the beats they placed: how
beat-like the network found the frames the decoder chose) and the tempo candidates the HMM
weighed (the tempo posterior of the forward filter, averaged over the file offline, current
online). Below `LOW_CONFIDENCE` the result is flagged (`low_confidence`); the commands warn.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from pathlib import Path

import numpy as np

from mw_lib import RESULTS_DIR
from mw_lib.errors import CheckpointError, TempoError
from mw_lib.music.activation import ActivationModel, frames_to_features
from mw_lib.music.beat_hmm import BeatStateSpace, ForwardFilter, HMMConfig, tempo_candidates, viterbi
from mw_lib.music.envelope import FPS
from mw_lib.music.online import Estimate, OnlineBeatTracker

CHECKPOINT_DIR = RESULTS_DIR / "checkpoints" / "beat_tracker"
VARIANTS = ("offline", "online")
# Confidence below which a result is flagged when the model folder has no chosen threshold
# (hmm.json's `low_confidence`, chosen on the validation split by train_beats.select_decoder).
LOW_CONFIDENCE = 0.2
# Online: seconds between two estimates (each from the filter's most likely state).
ONLINE_UPDATE_S = 0.1
# Online: a beat is announced when the most likely position wraps, at least this fraction of a
# period after the last announced beat.
MIN_SPACING = 0.6


def hmm_config(variant: str, folder=None) -> HMMConfig:
    """The HMM parameters shipped beside a model (defaults when none were chosen yet)."""
    path = Path(folder or CHECKPOINT_DIR / variant) / "hmm.json"
    if path.exists():
        return HMMConfig(**json.loads(path.read_text())["hmm"])
    return HMMConfig()


def low_confidence(variant: str, folder=None) -> float:
    """The low-confidence threshold chosen on the validation split for a shipped model."""
    path = Path(folder or CHECKPOINT_DIR / variant) / "hmm.json"
    if path.exists():
        return float(json.loads(path.read_text()).get("low_confidence", LOW_CONFIDENCE))
    return LOW_CONFIDENCE


@functools.lru_cache(maxsize=4)
def load_model(variant: str = "offline", folder=None) -> ActivationModel:
    """The shipped activation model of a variant ('offline' or 'online')."""
    if variant not in VARIANTS:
        raise CheckpointError(f"unknown beat model variant {variant!r}; one of {VARIANTS}")
    return ActivationModel.load(folder or CHECKPOINT_DIR / variant)


@functools.lru_cache(maxsize=8)
def state_space(cfg: HMMConfig) -> BeatStateSpace:
    return BeatStateSpace(cfg)


def viterbi_beats(act: np.ndarray, cfg: HMMConfig = HMMConfig()) -> np.ndarray:
    """Beat times (s) of an activation by Viterbi decoding."""
    frames, _ = viterbi(act, state_space(cfg))
    return frames / FPS + cfg.beat_offset_s


def online_beats(act: np.ndarray, cfg: HMMConfig = HMMConfig()) -> np.ndarray:
    """Beat times (s) the forward filter announces frame by frame (causal)."""
    return filter_track(act, cfg)["beats"]


class LevelCorrector:
    """The online metrical-level check (`meter.py`): every `check_s`, once `window_s` of frames
    has been heard, the chooser weighs the levels related to the filter's current tempo on a
    constant-tempo grid over the last `window_s` (causal: nothing later is read); both, and the
    rule that turns picks into moves, come from the chooser's `meter.OnlineCheck`. The rule:
    with memory_s 0, another level picked at two checks in a row; with memory_s > 0, another
    level whose evidence (the leaky sum of the chooser's log-probabilities over the checks since
    the last move) leads the current level's by margin_nats. A move sets the filter's belief onto
    that level's grid: the intervals within a frame of its period, at the position its last grid
    beat implies, with a 1 % floor of the initial distribution. From the first move on, the
    level is held: every frame, tempi more than MASK_OCT octaves from the chosen level lose
    MASK_NATS of log-probability (more than a sub-beat level gains per frame, so the filter cannot
    drift back), and every check re-centres the level on the tempo it then picks (a tempo change
    is followed within the band at once, beyond it from check to check)."""

    FLOOR = 0.01
    MASK_OCT = 0.25
    MASK_NATS = 1.0
    # Evidence is about levels relative to the filter's tempo: it is dropped when that tempo has
    # moved more than this (octaves) since the evidence began (the levels would mean others).
    RESET_OCT = 0.2

    def __init__(self, chooser, space: BeatStateSpace, check=None):
        from mw_lib.music import meter

        if tuple(chooser.features) != meter.FEATURES:
            raise CheckpointError("the online level check computes meter.FEATURES only; this "
                                  f"chooser reads {len(chooser.features)} features (an offline one)")
        self.chooser, self.space, self._meter = chooser, space, meter
        self.check = check if check is not None else chooser.online_check
        self.window = int(round(self.check.window_s * FPS))
        self.every = int(round(self.check.check_s * FPS))
        self._n_periods = meter.grid_periods(self.check.window_s)
        self._decay = float(np.exp(-self.check.check_s / self.check.memory_s)) \
            if self.check.memory_s > 0 else 0.0
        self._act, self._db, self._flux = [], [], []
        self._prev_mel = None
        self._pending = None
        self._evidence, self._evidence_bpm = {}, None
        self._mask = None
        self.moves = []  # (frame, ratio) of every move made

    def _hold(self, bpm: float) -> None:
        sp = self.space
        off = np.abs(np.log2(sp.bpm_of(sp.first) / bpm)) > self.MASK_OCT
        self._mask = np.repeat(np.where(off, np.exp(-self.MASK_NATS), 1.0), sp.intervals)

    def _pick(self, cands: list[dict], bpm0: float) -> tuple[dict | None, dict | None]:
        """(the candidate to move to at this check or None, the current level's candidate to
        re-centre a held level on or None)."""
        same = next((c for c in cands if c["ratio"] == 1.0), None)
        if self.check.memory_s <= 0:
            best = self.chooser.choose(cands)
            if best["ratio"] == 1.0:
                self._pending = None
                return None, best
            if self._pending is None or abs(self._pending / best["ratio"] - 1) > 1e-6:
                self._pending = best["ratio"]
                return None, None
            self._pending = None
            return best, None
        if self._evidence_bpm is None or abs(np.log2(bpm0 / self._evidence_bpm)) > self.RESET_OCT:
            self._evidence, self._evidence_bpm = {}, bpm0
        logp = np.log(np.maximum(self.chooser.probabilities(cands), 1e-12))
        now = {round(c["ratio"], 6): float(lp) for c, lp in zip(cands, logp)}
        floor = float(logp.min())  # a level without a grid this time counts as the least likely
        ev = {r: self._decay * self._evidence.get(r, 0.0) + now.get(r, floor)
              for r in set(self._evidence) | set(now)}
        self._evidence = ev
        lead = max(ev, key=ev.get)
        if lead == 1.0 or lead not in now or ev[lead] - ev.get(1.0, floor) < self.check.margin_nats:
            return None, same
        self._evidence, self._evidence_bpm = {}, None
        return next(c for c in cands if round(c["ratio"], 6) == lead), None

    def move_onto_grid(self, filt: ForwardFilter, period: float, since: float) -> bool:
        """Sets the filter's belief onto a beat grid: the intervals within a frame of `period`
        (frames), at the position `since` frames after a grid beat, with a FLOOR share of the
        initial distribution. False (nothing changed) when no interval is that close."""
        sp = self.space
        alpha = np.zeros(sp.n_states)
        for i, iv in enumerate(sp.intervals):
            if abs(iv - period) <= 1.0:
                alpha[sp.first[i] + int(round(since)) % iv] = 1.0
        if alpha.sum() == 0:
            return False
        filt.alpha = (1 - self.FLOOR) * alpha / alpha.sum() + self.FLOOR * sp.init
        return True

    def step(self, filt: ForwardFilter, act: float, downbeat: float, features: np.ndarray) -> bool:
        """Records one frame (after the filter's step); True when the filter was moved."""
        f = np.asarray(features, np.float32)
        prev = self._prev_mel if self._prev_mel is not None else f
        self._flux.append(float(np.maximum(f - prev, 0.0).sum()))
        self._prev_mel = f
        self._act.append(act)
        self._db.append(downbeat)
        if self._mask is not None:
            alpha = filt.alpha * self._mask
            filt.alpha = alpha / alpha.sum()
        t = len(self._act)
        if t < self.window or (t - self.window) % self.every:
            return False
        lo = t - self.window
        flux = np.asarray(self._flux[lo:])
        tau = self.space.state_interval[filt.map_state()]
        cands = self._meter.grid_candidates(np.asarray(self._act[lo:]), np.asarray(self._db[lo:]),
                                            flux / max(flux.mean(), 1e-9), 60.0 * FPS / tau,
                                            self.space.cfg, n_periods=self._n_periods)
        if not cands:
            return False
        best, same = self._pick(cands, 60.0 * FPS / tau)
        if best is None:
            if self._mask is not None and same is not None:
                self._hold(same["bpm"])
            return False
        period = float(np.median(np.diff(best["beats_f"])))
        since = (self.window - 1) - best["beats_f"][-1]  # frames since its last grid beat
        if not self.move_onto_grid(filt, period, since):
            return False
        self._hold(best["bpm"])
        self.moves.append((t - 1, best["ratio"]))
        return True


def filter_track(act: np.ndarray, cfg: HMMConfig = HMMConfig(), chooser=None,
                 downbeat: np.ndarray | None = None, features: np.ndarray | None = None,
                 decisions: list | None = None, band: float | None = None,
                 phase_share: float | None = None) -> dict:
    """Runs the forward filter over an activation: announced beats (s), the most likely interval
    and position at every frame, and the tempo posterior averaged over frames. With a metrical-
    level chooser (`LevelCorrector`; needs the downbeat activation and the network's input
    features), the filter is moved onto the level the chooser picks, as the streaming tracker
    does. With `decisions` (v19, `heard_level.offline_decisions`; needs the chooser) each is
    applied at its frame (`heard_level.apply_decision`, tolerance `band`, v20's `phase_share`), and
    'moves' lists the moves they made [(frame, ratio)]."""
    from mw_lib.music import heard_level

    sp = state_space(cfg)
    filt = ForwardFilter(sp)
    if decisions is not None and chooser is None:
        raise ValueError("the heard level (v19) holds and re-centres the level with the online "
                         "level chooser; none was given")
    level = None if chooser is None else (LevelCorrector(chooser, sp) if decisions is None
                                          else heard_level.RecentreOnly(chooser, sp))
    if level is not None and (downbeat is None or features is None):
        raise ValueError("the level chooser needs the downbeat activation and the input features")
    todo = sorted(decisions or [], key=lambda d: d["apply_frame"])
    band = heard_level.HeardLevelConfig.band if band is None else band
    beats, last_pos, last_beat, moves = [], None, -np.inf, []
    tau = np.empty(act.size, int)
    pos = np.empty(act.size, int)
    mean_post = np.zeros(sp.intervals.size)
    for t, a in enumerate(act):
        filt.step(a)
        moved = level is not None and level.step(filt, a, downbeat[t], features[t])
        while todo and todo[0]["apply_frame"] <= t:
            r = heard_level.apply_decision(filt, level, todo.pop(0), t, band, phase_share)
            if r is not None:
                moved = True
                moves.append((t, r))
        if moved:
            last_pos = sp.state_position[filt.map_state()]  # a move is not a wrap: no beat is announced for it
        s = filt.map_state()
        tau[t], pos[t] = sp.state_interval[s], sp.state_position[s]
        if t % 10 == 0:
            mean_post += filt.tempo_posterior()
        wrapped = last_pos is not None and (pos[t] < last_pos or pos[t] == 0) and last_pos != 0
        if wrapped and t - pos[t] - last_beat >= MIN_SPACING * tau[t]:
            last_beat = t - pos[t]
            beats.append(last_beat)
        last_pos = pos[t]
    return {"beats": np.asarray(beats, float) / FPS + cfg.beat_offset_s, "interval": tau, "position": pos,
            "tempo_posterior": mean_post / max(mean_post.sum(), 1e-12), "moves": moves}


def decoder_for(variant: str, cfg: HMMConfig | None = None):
    """act -> beat times (s): Viterbi for 'offline', the forward filter for 'online'."""
    cfg = cfg or HMMConfig()
    return (lambda act: viterbi_beats(act, cfg)) if variant == "offline" else \
        (lambda act: online_beats(act, cfg))


def periodicity_of(act: np.ndarray, beats_s: np.ndarray) -> float:
    """How periodic the activation is at the decoded beat period: the mean normalized
    autocorrelation at 1-4 periods (music with a beat: 0.2-0.9; noise: under 0.1)."""
    from mw_lib.music.tempo import autocorrelation, comb_score

    if len(beats_s) < 2:
        return 0.0
    period = float(np.median(np.diff(beats_s))) * FPS
    acf = autocorrelation(np.asarray(act, float), min(int(4 * period) + 5, len(act) - 1))
    return float(comb_score(acf, [period])[0])


def confidence_of(act: np.ndarray, beats_s: np.ndarray, radius: int = 2) -> float:
    """Mean over placed beats of the largest activation within +-radius frames (0 if none)."""
    if len(beats_s) == 0:
        return 0.0
    idx = np.round(np.asarray(beats_s) * FPS).astype(int)
    vals = [act[max(i - radius, 0): i + radius + 1].max() for i in idx if 0 <= i < act.size]
    return float(np.mean(vals)) if vals else 0.0


@dataclasses.dataclass
class BeatResult:
    """What a tracker found in one file."""

    tempo_bpm: float
    beat_times: np.ndarray
    confidence: float
    tempo_candidates: list
    activation: np.ndarray
    threshold: float = LOW_CONFIDENCE
    periodicity: float = 1.0
    levels: list = dataclasses.field(default_factory=list)
    """the metrical levels the chooser weighed (`offline_decode`); empty without a chooser"""
    segments_s: list = dataclasses.field(default_factory=list)
    """[(start, end)] (s) of the segments a long file was cut into at its tempo changes
    (`sections`, v14b), each decoded (and danced) on its own; empty when decoded whole"""

    @property
    def low_confidence(self) -> bool:
        return self.confidence < self.threshold


@functools.lru_cache(maxsize=4)
def load_meter(variant: str = "offline", folder=None):
    """The metrical-level chooser shipped beside a model (`meter.MeterChooser`), or None."""
    from mw_lib.music.meter import MeterChooser

    return MeterChooser.load(folder or CHECKPOINT_DIR / variant)


def offline_decode(act2: np.ndarray, features: np.ndarray, cfg: HMMConfig = HMMConfig(),
                   chooser=None, dance_delta: float = math.inf,
                   section_s: float | None = None, at_changes: bool = False) -> tuple[np.ndarray, list]:
    """The offline decoder: Viterbi over the beat activation (act2[:, 0]), then, when a
    metrical-level chooser is given (`meter.py`), the level it picks among the related tempi
    (each decoded by the same HMM, its tempo held near that level). With a finite dance_delta the
    level is the dance's instead (`dance_level.dance_pick`: the chooser's pick unless another
    level's folded steps cover the likely levels by more than dance_delta). With section_s (and a
    chooser), a file longer than `sections.MIN_FILE_FACTOR` x section_s is decoded window by
    window, each window's level chosen on its own (`sections`). With at_changes (and a chooser;
    v14b) the file is instead cut where the free decode's tempo changes
    (`sections.change_segments`) and each segment decoded as a file of its own. Returns (beat
    times in s, the levels weighed: [{'ratio', 'bpm', 'score', 'chosen'}, plus 'section_s':
    [start, end] of the window or segment when cut], empty without a chooser)."""
    from mw_lib.music import sections

    n = act2.shape[0]
    if chooser is None or (section_s is None and not at_changes):
        return _decode_whole(act2, features, cfg, chooser, dance_delta)
    free = None
    if at_changes:
        if n <= sections.MIN_CUT_FILE_S * FPS:  # never cut: no free decode to look at first
            return _decode_whole(act2, features, cfg, chooser, dance_delta)
        free = viterbi(act2[:, 0], state_space(cfg))
        spans = [(lo, hi, lo, hi) for lo, hi in sections.change_segments(free[0] / FPS, n)]
    else:
        spans = sections.windows(n, int(round(section_s * FPS)))
    if len(spans) == 1:  # the file's free decode, when made above, is the whole decode's
        return _decode_whole(act2, features, cfg, chooser, dance_delta, free=free)
    pieces, levels = [], []
    for start, end, lo, hi in spans:
        beats, lv = _decode_whole(act2[start:end], features[start:end], cfg, chooser, dance_delta)
        beats = beats + start / FPS
        pieces.append(beats[(beats >= lo / FPS) & (beats < hi / FPS)])
        levels += [{**x, "section_s": [round(start / FPS, 2), round(end / FPS, 2)]} for x in lv]
    return sections.stitch(pieces), levels


def _decode_whole(act2: np.ndarray, features: np.ndarray, cfg: HMMConfig, chooser,
                  dance_delta: float, free: tuple | None = None) -> tuple[np.ndarray, list]:
    """`offline_decode` of one stretch as a whole (the decode of every file before v14); free: its
    free Viterbi result (beat frames, log-likelihood) when already computed."""
    from mw_lib.music import dance_level
    from mw_lib.music.meter import candidates
    from mw_lib.music.tempo import DANCE_FMIN_HZ

    act = act2[:, 0]
    frames, loglik = free if free is not None else viterbi(act, state_space(cfg))
    levels = []
    if chooser is not None and frames.size >= 2:
        cands = candidates(act, act2[:, 1], features, cfg, free=(frames, loglik),
                           names=chooser.features)
        if cands:
            scores = chooser.scores(cands)
            best = int(np.argmax(scores))
            if math.isfinite(dance_delta):
                best = dance_level.dance_pick(
                    [c["beats_f"] / FPS + cfg.beat_offset_s for c in cands],
                    chooser.probabilities(cands), dance_delta, DANCE_FMIN_HZ,
                    dance_level.coverage_window(act.size / FPS))
            frames = cands[best]["beats_f"]
            levels = [{"ratio": round(c["ratio"], 4), "bpm": round(float(c["bpm"]), 2),
                       "score": round(float(sc), 3), "chosen": i == best}
                      for i, (c, sc) in enumerate(zip(cands, scores))]
    return frames / FPS + cfg.beat_offset_s, levels


def offline_beats(act2: np.ndarray, features: np.ndarray, cfg: HMMConfig = HMMConfig(),
                  chooser=None) -> np.ndarray:
    """Beat times (s) of `offline_decode`."""
    return offline_decode(act2, features, cfg, chooser)[0]


def track_offline(audio, sr, model: ActivationModel | None = None,
                  cfg: HMMConfig | None = None, chooser="shipped", for_dance: bool = False,
                  section_s="shipped") -> BeatResult:
    """Offline neural tracking of a whole signal (chooser: a `meter.MeterChooser`, None for the
    plain Viterbi decode, or 'shipped' for the one beside the shipped offline model). for_dance:
    the level the dance steps to (`dance_level`, the delta shipped beside the offline model)
    instead of the chooser's pick. section_s: the window (s) in which long files choose their
    level (`sections`; None: the whole file; 'shipped': the record beside the offline model, which
    also says whether files are cut at their tempo changes instead)."""
    from mw_lib.music import dance_level, sections
    from mw_lib.music.activation import spectral_frames

    model = model or load_model("offline")
    cfg = cfg or hmm_config("offline")
    chooser = load_meter("offline") if isinstance(chooser, str) else chooser
    delta = dance_level.load_delta(CHECKPOINT_DIR / "offline") if for_dance else math.inf
    at_changes = False
    if isinstance(section_s, str):
        section_s = sections.load_section_s(CHECKPOINT_DIR / "offline")
        at_changes = sections.load_at_changes(CHECKPOINT_DIR / "offline")
    features = spectral_frames(audio, sr)
    act2 = model.activations(features)
    act = act2[:, 0]
    beats, levels = offline_decode(act2, features, cfg, chooser, dance_delta=delta, section_s=section_s,
                                   at_changes=at_changes)
    if beats.size < 2:
        raise TempoError("no beats found in the audio (the neural tracker placed fewer than 2)")
    # The tempo candidates the HMM weighed: the filter's tempo posterior over the file.
    post = filter_track(act, cfg)["tempo_posterior"]
    cands = tempo_candidates(post, state_space(cfg))
    segments = (sorted({tuple(x["section_s"]) for x in levels if "section_s" in x})
                if at_changes and section_s is None else [])
    return BeatResult(tempo_of_beats(beats), beats, confidence_of(act, beats), cands, act,
                      low_confidence("offline"), periodicity_of(act, beats), levels,
                      [(float(a), float(b)) for a, b in segments])


def tempo_of_beats(beats: np.ndarray) -> float:
    """Tempo (BPM) of decoded beats: the mean of the inter-beat intervals within 5 % of their
    median (frame-quantized intervals average out; a tempo change or a skipped beat does not
    pull it)."""
    ibi = np.diff(np.asarray(beats, float))
    med = float(np.median(ibi))
    near = ibi[np.abs(ibi / med - 1) < 0.05]
    return 60.0 / float(near.mean() if near.size else med)




class OnlineNeuralTracker(OnlineBeatTracker):
    """The causal neural tracker with the interface of `OnlineBeatTracker` (push blocks in time
    order; `estimates`, `announced_beats`, `phase_at`, `tempo_at`, `block_costs_s`): each frame's
    mel bands go through the streaming TCN and one forward-filter step as soon as the frame's
    window has been heard; every `update_every_s` the most likely (interval, position) becomes an
    Estimate (tempo median-filtered over the last `median_of` estimates, beat reference = the
    position's last beat)."""

    _heard = None  # v19's `heard_level.HeardLevelStream` when given (subclasses never set one)

    def __init__(self, sr: int, model: ActivationModel | None = None, hmm: HMMConfig | None = None,
                 update_every_s: float = ONLINE_UPDATE_S, median_of: int = 1, chooser="shipped",
                 heard=None, **kwargs):
        super().__init__(sr, update_every_s=update_every_s, median_of=median_of, **kwargs)
        self.model = model or load_model("online")
        self.hmm = hmm or hmm_config("online")
        self._stream = self.model.stream()
        self._space = state_space(self.hmm)
        self._filter = ForwardFilter(self._space)
        # The metrical-level check (None: the filter alone; 'shipped': the chooser beside the
        # shipped online model, if it has one).
        chooser = load_meter("online") if isinstance(chooser, str) else chooser
        # v19 (`heard_level`, a `HeardLevelConfig` or a `HeardLevelStream`): the level from the
        # offline tracker on the audio heard so far; the level check then only re-centres.
        self._heard = None
        if heard is not None:
            from mw_lib.music import heard_level

            if chooser is None:
                raise ValueError("the heard level (v19) holds and re-centres the level with the online "
                                 "level chooser; this tracker has none")
            self._heard = heard if isinstance(heard, heard_level.HeardLevelStream) \
                else heard_level.HeardLevelStream(heard)
            self._level = heard_level.RecentreOnly(chooser, self._space)
        else:
            self._level = LevelCorrector(chooser, self._space) if chooser is not None else None
        self.block_waits_s: list[float] = []  # per block, with the heard level (`push`)
        self._acts = []          # beat activation of every frame so far
        self._last_pos = None
        self._frame_beats = []   # beats (frame index) where the MAP position wrapped
        self._n_announced = 0
        self._state = None
        # The confidence under which a result is flagged (chosen on validation for the model).
        self.low_confidence_threshold = low_confidence("online")

    def push(self, block, t_start: float) -> list[float]:
        """`OnlineBeatTracker.push`; with the heard level, `block_waits_s` also records each
        block's wait for a late offline decode (within its `block_costs_s`)."""
        if self._heard is None:
            return super().push(block, t_start)
        w0 = self._heard.wait_s
        try:
            return super().push(block, t_start)
        finally:
            self.block_waits_s.append(self._heard.wait_s - w0)

    @property
    def decode_waits(self) -> dict | None:
        """With the heard level: {'blocks' (how many blocks waited for a late offline decode),
        'max_ms' (the longest wait)}; None without it."""
        if self._heard is None:
            return None
        waits = np.asarray(self.block_waits_s, float)
        return {"blocks": int((waits > 0).sum()), "max_ms": 1e3 * float(waits.max(initial=0.0))}

    def _on_mel_power(self, mel_power: np.ndarray) -> None:
        feats = frames_to_features(mel_power, self._ex.n_win)
        sp = self._space
        for f in feats:
            out = self._stream.step(f)
            act = float(out[0])
            self._acts.append(act)
            self._filter.step(act)
            moved = self._level is not None and self._level.step(self._filter, act, float(out[1]), f)
            if self._heard is not None:
                moved = self._heard.push(f, self._filter, self._level) or moved
            if moved:
                # A move onto another level is not a wrap: no beat is announced for it.
                self._last_pos = sp.state_position[self._filter.map_state()]
            s = self._filter.map_state()
            self._state = s
            t = len(self._acts) - 1
            pos, tau = sp.state_position[s], sp.state_interval[s]
            last_pos = self._last_pos
            if last_pos is not None and last_pos != 0 and (pos < last_pos or pos == 0):
                b = t - pos
                if not self._frame_beats or b - self._frame_beats[-1] >= MIN_SPACING * tau:
                    self._frame_beats.append(b)
            self._last_pos = pos

    def _update(self):
        # The first estimate after warmup_s of heard audio (as the classic tracker's).
        if self._state is None or self.heard_s - self._origin < self.warmup_s - 1e-9:
            return
        sp = self._space
        tau = sp.state_interval[self._state]
        pos = sp.state_position[self._state]
        self._tempos.append(60.0 * FPS / tau)
        tempo = float(np.median(self._tempos))
        t_end = self._origin + (len(self._acts) - 1) / FPS
        self.estimates.append(Estimate(self.heard_s, tempo, t_end - pos / FPS + self.hmm.beat_offset_s))

    def _announce(self) -> list[float]:
        """The beats the forward filter placed since the last call (where its most likely
        position wrapped: the rule `filter_track` applies and the validation scored), in
        absolute seconds, once an estimate exists."""
        out = [self._origin + b / FPS + self.hmm.beat_offset_s
               for b in self._frame_beats[self._n_announced:]]
        self._n_announced = len(self._frame_beats)
        self.announced_beats.extend(out)
        return out

    @property
    def activation(self) -> np.ndarray:
        return np.asarray(self._acts)

    @property
    def confidence(self) -> float:
        """Mean activation at the last 8 announced beats (0 before any)."""
        beats = np.asarray(self.announced_beats[-8:])
        return confidence_of(self.activation, beats - (self._origin or 0.0))

    def tempo_candidates(self) -> list:
        return tempo_candidates(self._filter.tempo_posterior(), self._space)

    @property
    def level_moves(self) -> list:
        """[{'t_s', 'ratio'}]: when the metrical-level check moved the filter, and by what ratio
        of its tempo (empty without a chooser)."""
        if self._level is None:
            return []
        moves = sorted(self._level.moves + (self._heard.moves if self._heard is not None else []))
        return [{"t_s": round((self._origin or 0.0) + f / FPS, 3), "ratio": round(r, 4)}
                for f, r in moves]


def track_online_neural(audio, sr, block_s: float = 0.02, causal: bool = False,
                        lookback: bool = False, **kwargs) -> OnlineNeuralTracker:
    """Feeds a whole signal in blocks to a new online tracker and returns it: the shipped one
    (`online_tracker`), or with causal=True the causal-TCN tracker (`OnlineNeuralTracker`), or
    with lookback=True the look-back decoder of its record (`lookback_tracker`)."""
    if causal and lookback:
        raise ValueError("choose causal=True or lookback=True, not both")
    n = max(1, int(round(block_s * sr)))
    if causal:
        tracker = OnlineNeuralTracker(sr, **kwargs)
    elif lookback:
        tracker = lookback_tracker(sr, **kwargs)
    else:
        tracker = online_tracker(sr, **kwargs)
    for start in range(0, len(audio), n):
        tracker.push(audio[start:start + n], start / sr)
    return tracker


_LOOKBACK_KEYS = ("model", "hmm_of", "chooser_of", "lookback", "beat_offset_s", "low_confidence")


def online_decoder(folder=None) -> dict | None:
    """The record of the shipped online decoder (`lookback.DECODER_FILE` beside the online
    model), or None when there is none. 'decoder' is 'lookback' (the look-back decoder, its
    parameters in the record), 'causal' (the causal-TCN tracker, `OnlineNeuralTracker`; a
    look-back decoder the regression gates of tools/online_decoder_gates.py rejected is kept
    under 'rejected_lookback') or 'heard' (the causal-TCN tracker with the offline tracker's level
    on the audio heard so far, v19; its `HeardLevelConfig` under 'heard_level')."""
    from mw_lib.music.lookback import DECODER_FILE

    path = Path(folder or CHECKPOINT_DIR / "online") / DECODER_FILE
    if not path.exists():
        return None
    try:
        rec = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{path} is not valid JSON: {e}") from None
    if not isinstance(rec, dict) or rec.get("decoder") not in ("lookback", "causal", "heard"):
        raise CheckpointError(f"{path}: unknown online decoder "
                              f"{rec.get('decoder') if isinstance(rec, dict) else rec!r} "
                              "(expected 'lookback', 'causal' or 'heard')")
    if rec["decoder"] == "heard":
        from mw_lib.music.heard_level import HeardLevelConfig

        if not isinstance(rec.get("heard_level"), dict):
            raise CheckpointError(f"{path}: the heard level's record lacks its heard_level "
                                  "configuration (a HeardLevelConfig's fields)")
        try:
            HeardLevelConfig(**rec["heard_level"])
        except (TypeError, ValueError) as e:
            raise CheckpointError(f"{path}: bad heard_level record: {e}") from None
    sub = rec if rec["decoder"] == "lookback" else rec.get("rejected_lookback")
    if sub is not None:
        missing = [k for k in _LOOKBACK_KEYS if k not in sub]
        if missing:
            where = "" if sub is rec else " (its rejected_lookback)"
            raise CheckpointError(f"{path}{where} lacks {', '.join(missing)}")
    return rec


def lookback_record(folder=None) -> dict:
    """The look-back decoder's parameters: the shipped record when it names the look-back
    decoder, else the one it rejected (`online_decoder`)."""
    rec = online_decoder(folder)
    if rec is not None and rec["decoder"] == "lookback":
        return rec
    if rec is not None and rec.get("rejected_lookback") is not None:
        return rec["rejected_lookback"]
    where = Path(folder or CHECKPOINT_DIR / "online")
    raise CheckpointError(f"{where} records no look-back decoder (run tools/ship_online_decoder.py)")


def lookback_tracker(sr: int, folder=None, **kwargs) -> "OnlineLookbackTracker":
    """The look-back decoder of `lookback_record` (its model, HMM, offset, level check, timing
    and low-confidence threshold) behind the streaming interface; kwargs go to the tracker."""
    from mw_lib.music.lookback import LookbackConfig

    rec = lookback_record(folder)
    root = Path(folder).parent if folder is not None else CHECKPOINT_DIR
    hmm = dataclasses.replace(hmm_config(rec["hmm_of"], root / rec["hmm_of"]),
                              beat_offset_s=float(rec["beat_offset_s"]))
    tr = OnlineLookbackTracker(sr, model=load_model(rec["model"], root / rec["model"]), hmm=hmm,
                               lookback=LookbackConfig(**rec["lookback"]),
                               chooser=load_meter(rec["chooser_of"], root / rec["chooser_of"]),
                               **kwargs)
    tr.low_confidence_threshold = float(rec["low_confidence"])
    return tr


def online_tracker(sr: int, folder=None, **kwargs) -> OnlineNeuralTracker:
    """The shipped online tracker: what `online_decoder` names (the look-back decoder,
    `lookback_tracker`, the causal-TCN tracker, or that tracker with v19's heard level, as
    shipped); the causal-TCN tracker when there is no record. kwargs go to the tracker (update_every_s, median_of, warmup_s ...)."""
    rec = online_decoder(folder)
    if rec is None or rec["decoder"] == "causal":
        return OnlineNeuralTracker(sr, **kwargs)
    if rec["decoder"] == "heard":  # v19: the causal tracker with the offline tracker's level
        from mw_lib.music.heard_level import HeardLevelConfig

        return OnlineNeuralTracker(sr, heard=HeardLevelConfig(**rec["heard_level"]), **kwargs)
    return lookback_tracker(sr, folder, **kwargs)


class OnlineLookbackTracker(OnlineNeuralTracker):
    """The look-back decoder (`mw_lib.music.lookback`) behind the same streaming interface: the
    centred model runs over the heard past every `lookback.every_frames`, the forward filter
    `lookback.delay_frames` behind the audio, and each beat it predicts is announced when its time
    has been heard (`push` returns it then). Estimates carry the filter's state at the last fed
    frame; `phase_at` extrapolates it, as for the causal tracker."""

    def __init__(self, sr: int, model: ActivationModel | None = None, hmm: HMMConfig | None = None,
                 lookback=None, chooser=None, update_every_s: float = ONLINE_UPDATE_S,
                 median_of: int = 1, **kwargs):
        from mw_lib.music.lookback import LookbackConfig, LookbackDecoder

        OnlineBeatTracker.__init__(self, sr, update_every_s=update_every_s, median_of=median_of,
                                   **kwargs)
        self.model = model or load_model("offline")
        if self.model.cfg.causal:
            raise CheckpointError("the look-back tracker runs the centred (offline) model; this "
                                  "one is causal")
        self.hmm = hmm or hmm_config("offline")
        self.lookback = lookback or LookbackConfig()
        self._dec = LookbackDecoder(self.model, self.hmm, self.lookback, chooser)
        self._space, self._filter, self._level = self._dec.space, self._dec.filter, self._dec.level
        self._acts = self._dec.fed_act       # activation of every fed frame (the decoder appends)
        self._frame_beats = self._dec.beats  # committed beats (frames)
        self._n_announced = 0
        self._state = None
        self.low_confidence_threshold = low_confidence("offline")

    def _on_mel_power(self, mel_power: np.ndarray) -> None:
        for f in frames_to_features(mel_power, self._ex.n_win):
            self._dec.push(f)
        self._state = self._dec.state

    def _announce(self) -> list[float]:
        """The committed beats whose time has been heard, in absolute seconds."""
        heard = self.heard_s
        out = []
        while self._n_announced < len(self._frame_beats):
            t = self._origin + self._frame_beats[self._n_announced] / FPS + self.hmm.beat_offset_s
            if t > heard:
                break
            out.append(t)
            self._n_announced += 1
        self.announced_beats.extend(out)
        return out

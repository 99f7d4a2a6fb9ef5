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


def filter_track(act: np.ndarray, cfg: HMMConfig = HMMConfig()) -> dict:
    """Runs the forward filter over an activation: announced beats (s), the most likely interval
    and position at every frame, and the tempo posterior averaged over frames."""
    sp = state_space(cfg)
    filt = ForwardFilter(sp)
    beats, last_pos, last_beat = [], None, -np.inf
    tau = np.empty(act.size, int)
    pos = np.empty(act.size, int)
    mean_post = np.zeros(sp.intervals.size)
    for t, a in enumerate(act):
        filt.step(a)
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
            "tempo_posterior": mean_post / max(mean_post.sum(), 1e-12)}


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

    @property
    def low_confidence(self) -> bool:
        return self.confidence < self.threshold


def track_offline(audio, sr, model: ActivationModel | None = None,
                  cfg: HMMConfig | None = None) -> BeatResult:
    """Offline neural tracking of a whole signal."""
    model = model or load_model("offline")
    cfg = cfg or hmm_config("offline")
    act = model.of_audio(audio, sr)[:, 0]
    beats = viterbi_beats(act, cfg)
    if beats.size < 2:
        raise TempoError("no beats found in the audio (the neural tracker placed fewer than 2)")
    # The tempo candidates the HMM weighed: the filter's tempo posterior over the file.
    post = filter_track(act, cfg)["tempo_posterior"]
    cands = tempo_candidates(post, state_space(cfg))
    return BeatResult(tempo_of_beats(beats), beats, confidence_of(act, beats), cands, act,
                      low_confidence("offline"), periodicity_of(act, beats))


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

    def __init__(self, sr: int, model: ActivationModel | None = None, hmm: HMMConfig | None = None,
                 update_every_s: float = ONLINE_UPDATE_S, median_of: int = 1, **kwargs):
        super().__init__(sr, update_every_s=update_every_s, median_of=median_of, **kwargs)
        self.model = model or load_model("online")
        self.hmm = hmm or hmm_config("online")
        self._stream = self.model.stream()
        self._space = state_space(self.hmm)
        self._filter = ForwardFilter(self._space)
        self._acts = []          # beat activation of every frame so far
        self._last_pos = None
        self._frame_beats = []   # beats (frame index) where the MAP position wrapped
        self._n_announced = 0
        self._state = None

    def _on_mel_power(self, mel_power: np.ndarray) -> None:
        feats = frames_to_features(mel_power, self._ex.n_win)
        sp = self._space
        for f in feats:
            act = float(self._stream.step(f)[0])
            self._acts.append(act)
            self._filter.step(act)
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


def track_online_neural(audio, sr, block_s: float = 0.02, **kwargs) -> OnlineNeuralTracker:
    """Feeds a whole signal to a new online neural tracker in blocks; returns the tracker."""
    from mw_lib.music.online import track_online

    return track_online(audio, sr, block_s=block_s, tracker_class=OnlineNeuralTracker, **kwargs)

"""The look-back online decoder: the centred (offline) TCN run over the heard past, its
activation fed to the forward filter a fixed delay behind the audio, beats predicted ahead.

Why (measured on validation data, `results/tables/beat_online_diagnosis.md`): on the test-like
dance tunes, the forward filter held at the true tempo reaches F 0.75 with the causal TCN's
activation and 0.87 with the centred TCN's. A frame's beat is clearer once a few hundred ms after
it have been heard (an unaccompanied tune's notes all look alike at their onsets; what follows
tells a beat from a passing note), and the controller needs the beat phase, not the activation of
the frame just heard: the filter's state can be extrapolated over the delay at the tempo it
holds. So every `every_frames` the centred TCN runs over the last `buffer_frames` heard; the
frames that now have `delay_frames` of heard future go to the filter (each frame once, with the
activation of the first pass that had that much future); the beats the filter's most likely state
predicts before the next pass are committed. Everything at a time t comes from audio heard up to
t (causal), and each committed beat was predicted before its time came.

Cost: one TCN pass over `buffer_frames` per `every_frames` (about 8 ms per 10 s of buffer on one
core) plus one filter step per frame; `python -m mw_lib bench` and notebook 08 measure the block
cost of the streaming tracker (`neural.OnlineLookbackTracker`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mw_lib.music.beat_hmm import ForwardFilter, HMMConfig
from mw_lib.music.envelope import FPS
from mw_lib.music.online import MIN_SPACING


@dataclasses.dataclass(frozen=True)
class LookbackConfig:
    """Timing of the look-back decoder (frames at 100 fps)."""

    delay_frames: int = 30
    """frames the filter runs behind the audio heard (the heard future each fed frame's
    activation saw)"""
    every_frames: int = 10
    """frames between two TCN passes (and the horizon of the beats each pass commits)"""
    buffer_frames: int = 1000
    """frames of heard past each pass runs the TCN over (its receptive field is +-10 s)"""

    def __post_init__(self):
        if not (self.every_frames >= 1 and self.delay_frames >= 0
                and self.buffer_frames > self.delay_frames + self.every_frames):
            raise ValueError("LookbackConfig needs every_frames >= 1, delay_frames >= 0 and "
                             f"buffer_frames > delay_frames + every_frames, got {self}")


class LookbackDecoder:
    """Frame-by-frame look-back decoding: `push` one frame of network input features (N_MELS,)
    at a time; it returns the beat frames committed by that push (frame indices from the first
    frame pushed). `activations(features (T, N_MELS)) -> (T, 2)` is the centred model's (beat,
    downbeat); `chooser` (a `meter.MeterChooser`) adds the online level check on the fed
    frames."""

    def __init__(self, activations, hmm: HMMConfig, cfg: LookbackConfig = LookbackConfig(),
                 chooser=None):
        from mw_lib.music.neural import LevelCorrector, state_space

        self.cfg, self.hmm = cfg, hmm
        if hasattr(activations, "activations"):  # a model: run it on the buffer
            model = activations

            def activations(lo, hi):
                return model.activations(np.stack(self._feats[lo:hi]))
        self._activations = activations
        self.space = state_space(hmm)
        self.filter = ForwardFilter(self.space)
        self.level = LevelCorrector(chooser, self.space) if chooser is not None else None
        self._feats: list[np.ndarray] = []
        self.fed_act: list[float] = []     # beat activation of every fed frame
        self.beats: list[int] = []         # committed beat frames
        self.state = None                  # the filter's most likely state after the last fed frame

    @property
    def heard(self) -> int:
        return len(self._feats)

    @property
    def fed(self) -> int:
        """Frames fed to the filter (the state refers to frame fed - 1)."""
        return len(self.fed_act)

    def push(self, features: np.ndarray) -> list[int]:
        self._feats.append(np.asarray(features, np.float32))
        n, cfg = self.heard, self.cfg
        if n % cfg.every_frames:
            return []
        lo = max(0, n - cfg.buffer_frames)
        act2 = self._activations(lo, n)
        sp = self.space
        for k in range(self.fed, max(0, n - cfg.delay_frames)):
            a = float(act2[k - lo, 0])
            self.filter.step(a)
            if self.level is not None:
                self.level.step(self.filter, a, float(act2[k - lo, 1]), self._feats[k])
            self.fed_act.append(a)
        if self.fed == 0:
            return []
        s = self.filter.map_state()
        self.state = s
        pos, tau = int(sp.state_position[s]), int(sp.state_interval[s])
        base = self.fed - 1 - pos  # the last beat of the state's grid (frame)
        b = base + max(0, int(np.ceil((n - base) / tau))) * tau
        out = []
        while b < n + cfg.every_frames:
            if not self.beats or b - self.beats[-1] >= MIN_SPACING * tau:
                self.beats.append(b)
                out.append(b)
            b += tau
        return out


def lookback_track(features: np.ndarray, activations, hmm: HMMConfig,
                   cfg: LookbackConfig = LookbackConfig(), chooser=None) -> dict:
    """Runs the look-back decoder over a whole input (T, N_MELS) as the streaming tracker would:
    {'beats': committed beat times (s, with the HMM's beat offset), 'moves': the level check's
    moves}. `activations`: the centred `ActivationModel`, or (lo, hi) -> activations of frames
    lo..hi-1 computed on features[lo:hi] (a cache shared by several configs)."""
    dec = LookbackDecoder(activations, hmm, cfg, chooser)
    for f in np.asarray(features, np.float32):
        dec.push(f)
    return {"beats": np.asarray(dec.beats, float) / FPS + hmm.beat_offset_s,
            "moves": list(dec.level.moves) if dec.level is not None else [],
            "activation": np.asarray(dec.fed_act)}


class PassCache:
    """(lo, hi) -> the model's activations of features[lo:hi], memoized: the TCN passes of one
    input do not depend on the delay or the chooser, so configs that share `every_frames` and
    `buffer_frames` share them."""

    def __init__(self, model, features: np.ndarray):
        self.model, self.features = model, np.asarray(features, np.float32)
        self._memo = {}

    def __call__(self, lo: int, hi: int) -> np.ndarray:
        key = (lo, hi)
        if key not in self._memo:
            self._memo[key] = self.model.activations(self.features[lo:hi])
        return self._memo[key]


# -- the validation comparison (tools/online_lookback.py) -----------------------------------------
DELAYS = (0, 10, 30, 60)
# The delay the level-check rows and the true-tempo row use.
CHOOSER_DELAY = 30
TEMPO_BAND = 0.04


def _held_at(hmm: HMMConfig, bpm: float) -> HMMConfig:
    """The HMM with its tempo held within TEMPO_BAND of bpm (a diagnosis: the true tempo)."""
    return dataclasses.replace(hmm, min_bpm=bpm * (1 - TEMPO_BAND), max_bpm=bpm * (1 + TEMPO_BAND),
                               tempo_prior_sigma_oct=0.0)


def example_rows(job) -> dict:
    """Worker: {row name: F-measure} of one validation example (features, true beats) for every
    online decoder compared in `results/tables/beat_online_diagnosis.md`; job (features, beats,
    online folder, offline folder)."""
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.meter import FEATURES, MeterChooser
    from mw_lib.music.neural import filter_track, hmm_config, load_model

    mel, beats, on_dir, off_dir = job
    mel = np.asarray(mel, np.float32)
    on, h_on, ch_on = load_model("online", on_dir), hmm_config("online", on_dir), MeterChooser.load(on_dir)
    off, h_off, ch_off = load_model("offline", off_dir), hmm_config("offline", off_dir), MeterChooser.load(off_dir)
    bpm = 60.0 / float(np.median(np.diff(beats)))
    act = on.activations(mel)
    f = {}

    def score(est):
        return float(score_beats(beats, est)["f_measure"])

    f["causal TCN, filter + level check (shipped)"] = score(
        filter_track(act[:, 0], h_on, ch_on, act[:, 1], mel)["beats"])
    f["causal TCN, filter"] = score(filter_track(act[:, 0], h_on)["beats"])
    cache = PassCache(off, mel)
    for d in DELAYS:
        f[f"look-back {d * 10} ms, filter"] = score(
            lookback_track(mel, cache, h_off, LookbackConfig(delay_frames=d))["beats"])
    cfg = LookbackConfig(delay_frames=CHOOSER_DELAY)
    for name, ch in (("online", ch_on), ("offline", ch_off)):
        # The level check computes the shipped features only (an offline chooser with bar
        # features, recipe v9, has no online row).
        if ch is not None and tuple(ch.features) == FEATURES:
            f[f"look-back {CHOOSER_DELAY * 10} ms, filter + level check ({name} chooser)"] = score(
                lookback_track(mel, cache, h_off, cfg, ch)["beats"])
    # Diagnosis rows (not decoders: the tempo is held near the true one).
    f["[true tempo] causal TCN, filter"] = score(filter_track(act[:, 0], _held_at(h_on, bpm))["beats"])
    f[f"[true tempo] look-back {CHOOSER_DELAY * 10} ms, filter"] = score(
        lookback_track(mel, cache, _held_at(h_off, bpm), cfg)["beats"])
    f["[true tempo] centred TCN on the whole excerpt, filter"] = score(
        filter_track(off.activations(mel)[:, 0], _held_at(h_off, bpm))["beats"])
    return f


# -- the shipped online decoder (tools/ship_online_decoder.py, online_decoder_gates.py --ship,
# ship_heard_level.py) ----------------------------------------------------------------------------
# Beside the online model: which decoder the shipped online tracker runs (absent: the causal TCN
# with its forward filter, `neural.OnlineNeuralTracker`; shipped: that tracker with v19's heard
# level, `neural.online_decoder`).
DECODER_FILE = "decoder.json"
# The diagnosis row the shipped decoder is (chosen there: the highest validation F).
SHIPPED_ROW = f"look-back {CHOOSER_DELAY * 10} ms, filter + level check (online chooser)"


def shipped_row_job(job) -> dict:
    """Worker: the shipped look-back decoder (centred model, its HMM, the online chooser, delay
    CHOOSER_DELAY) on one validation example; job (features, online folder, offline folder).
    Returns {'beats' (s, with the offline HMM's offset), 'activation' (fed frames)}."""
    from mw_lib.music.meter import MeterChooser
    from mw_lib.music.neural import hmm_config, load_model

    mel, on_dir, off_dir = job
    mel = np.asarray(mel, np.float32)
    out = lookback_track(mel, load_model("offline", off_dir), hmm_config("offline", off_dir),
                         LookbackConfig(delay_frames=CHOOSER_DELAY), MeterChooser.load(on_dir))
    return {"beats": out["beats"], "activation": out["activation"]}


def decoder_record(per: list[dict], val_examples, hmm: HMMConfig, diagnosis: dict | None = None) -> dict:
    """The shipped decoder's record from its runs on validation (`shipped_row_job` per example):
    the beat offset re-chosen for this decoder (as `train_beats.select_decoder` chooses the HMMs'),
    its validation F with that offset, and the low-confidence threshold of its confidences."""
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import confidence_of
    from mw_lib.music.train_beats import choose_threshold, timing_error

    truth = [ex["beats"] for ex in val_examples]
    # The committed beats carry the offline HMM's offset; this decoder's own bias is measured on
    # top of it, and the offset replaced.
    shift = -timing_error(truth, [p["beats"] for p in per])
    offset = round(hmm.beat_offset_s + shift, 3) + 0.0
    beats = [p["beats"] + shift for p in per]
    fs = np.array([score_beats(t, b)["f_measure"] for t, b in zip(truth, beats)])
    conf = np.array([confidence_of(p["activation"], b) for p, b in zip(per, beats)])
    threshold, rule, stats = choose_threshold(conf, fs)
    sets = set_means(fs, val_examples)
    return {
        "decoder": "lookback",
        "model": "offline", "hmm_of": "offline", "chooser_of": "online",
        "lookback": dataclasses.asdict(LookbackConfig(delay_frames=CHOOSER_DELAY)),
        "beat_offset_s": offset,
        "validation_f": set_balanced_mean(fs, val_examples), "validation_f_sets": sets,
        "low_confidence": threshold, "low_confidence_rule": rule, "validation_confidence": stats,
        "beat_offset_rule": "the offline HMM's offset minus the median timing error (s, rounded to "
                            "1 ms) of this decoder's beats within 70 ms of a true beat after 5 s, "
                            "on validation",
        "median_timing_error_after_offset_s": timing_error(truth, beats),
        "chosen_by": (f"highest validation F among the online decoders of "
                      f"results/tables/beat_online_diagnosis.md (row '{SHIPPED_ROW}'; "
                      f"{len(val_examples)} examples: "
                      + ", ".join(f"{s} {int(sum(ex.get('set') == s for ex in val_examples))}"
                                  for s in sets) + "; each set's mean F, averaged over the sets)"),
        "diagnosis": diagnosis or {},
    }

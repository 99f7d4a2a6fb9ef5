"""`python -m mw_lib beats AUDIO [--online] [--tracker NAME] --json`: tempo and beat times of an
audio file, with the tracker's confidence and the tempo candidates it weighed."""

from __future__ import annotations

import sys

NAME = "beats"
HELP = "tempo (BPM) and beat times (s) of an audio file, offline or with the causal online tracker"
# Tracker names: ours (neural, default; online, what the shipped record names), ours online with
# the causal TCN alone or with the look-back decoder (whatever the shipped record names), the earlier envelope tracker,
# librosa, madmom (optional).
TRACKERS = ("ours", "ours-causal", "ours-lookback", "classic", "librosa", "madmom")
ONLINE_ONLY = ("ours-causal", "ours-lookback")


def add_arguments(parser):
    parser.add_argument("audio", metavar="AUDIO", help="audio file (wav, flac, ogg, mp3 ...)")
    parser.add_argument("--online", action="store_true",
                        help="feed the file in blocks to the shipped online tracker and report the beats it "
                             "announced (default: offline, the whole file at once)")
    parser.add_argument("--tracker", choices=TRACKERS, default="ours",
                        help="ours: the neural TCN + HMM (default; online, the decoder that "
                             "results/checkpoints/beat_tracker/online/decoder.json names: the causal "
                             "TCN + forward filter, its metrical level from the offline tracker on the "
                             "audio heard so far); ours-causal: online only, the causal TCN + "
                             "forward filter with the online level check alone; ours-lookback: online "
                             "only, the look-back decoder "
                             "(not shipped: it failed the regression gates); "
                             "classic: the earlier envelope "
                             "tracker; librosa: librosa.beat.beat_track (offline only); madmom: "
                             "RNN + DBN, when MW_MADMOM_PYTHON names a Python that has it")
    parser.add_argument("--block-s", type=float, default=0.02,
                        help="block length in seconds for --online (default 0.02)")


def warn(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


def run(args) -> dict:
    import numpy as np

    from mw_lib.errors import MwError, TempoError
    from mw_lib.music.tempo import DANCE_FMIN_HZ, tempo_to_step_freq
    from mw_lib.music.audio import get_audio
    from mw_lib.music.neural import low_confidence

    if args.block_s <= 0:
        raise MwError(f"--block-s must be positive, got {args.block_s}")
    if args.tracker in ONLINE_ONLY and not args.online:
        raise MwError(f"--tracker {args.tracker} is an online tracker: add --online (offline, 'ours' "
                      "runs the centred TCN)")
    audio, sr = get_audio(args.audio)
    extra, confidence, candidates, threshold = {}, None, None, low_confidence("offline")
    if args.tracker in ("ours",) + ONLINE_ONLY:
        if args.online:
            from mw_lib.music.neural import track_online_neural

            tr = track_online_neural(audio, sr, block_s=args.block_s,
                                     causal=args.tracker == "ours-causal",
                                     lookback=args.tracker == "ours-lookback")
            if tr.tempo_bpm is None or not tr.announced_beats:
                raise TempoError(f"the online tracker found no beats in {args.audio}")
            tempo, beats = tr.tempo_bpm, list(tr.announced_beats)
            confidence, candidates = tr.confidence, tr.tempo_candidates()
            threshold = tr.low_confidence_threshold
            extra["decoder"] = type(tr).__name__
            extra["heard_level"] = tr._heard is not None  # v19's level decisions
            if extra["heard_level"]:  # fed faster than real time, a block may wait for a decode
                extra["decode_waits"] = tr.decode_waits
            extra["cost_per_block_ms"] = 1e3 * float(np.mean(tr.block_costs_s))
            extra["max_block_ms"] = 1e3 * float(np.max(tr.block_costs_s))
            extra["level_moves"] = tr.level_moves
        else:
            from mw_lib.music import analyze

            feats = analyze(audio, sr)
            tempo, beats = feats.tempo_bpm, feats.beat_times.tolist()
            confidence, candidates = feats.meta["confidence"], feats.meta["tempo_candidates"]
            extra["metrical_levels"] = feats.meta.get("metrical_levels", [])
            extra["steady"] = feats.steady
    elif args.tracker == "classic":
        if args.online:
            from mw_lib.music.online import track_online

            tr = track_online(audio, sr, block_s=args.block_s)
            if tr.tempo_bpm is None or not tr.announced_beats:
                raise TempoError(f"the online tracker found no beats in {args.audio}")
            tempo, beats = tr.tempo_bpm, list(tr.announced_beats)
            extra["cost_per_block_ms"] = 1e3 * float(np.mean(tr.block_costs_s))
        else:
            from mw_lib.music import analyze

            feats = analyze(audio, sr, tracker="classic")
            tempo, beats = feats.tempo_bpm, feats.beat_times.tolist()
            extra["steady"] = feats.steady
    else:
        from mw_lib.music import evaluate as ev

        if args.tracker == "librosa" and args.online:
            raise MwError("librosa has no online tracker: drop --online or pick another --tracker")
        if args.tracker == "madmom" and ev.madmom_available():
            raise MwError(f"--tracker madmom: {ev.madmom_available()}")
        name = {"librosa": ev.LIBROSA, "madmom": ev.MADMOM_ONLINE if args.online else ev.MADMOM_OFFLINE}
        tempo, beats = ev.run_tracker(name[args.tracker], audio, sr)
        beats = list(beats)
        if len(beats) < 2:
            raise TempoError(f"{args.tracker} found fewer than two beats in {args.audio}")
    warnings = []
    if confidence is not None and confidence < threshold:
        warnings.append(f"low beat confidence {confidence:.2f} (< {threshold:.2f}): the beats may "
                        f"be wrong; tempo candidates: "
                        + ", ".join(f"{c['bpm']:.1f} BPM ({c['weight']:.2f})" for c in candidates or []))
        for w in warnings:
            warn(w)
    # The fold the robot would step at: `dance`'s (double time under DANCE_FMIN_HZ) offline, the
    # real-time controller's ([1, 4] Hz) online.
    freq_hz, fold = tempo_to_step_freq(tempo, fmin=1.0 if args.online else DANCE_FMIN_HZ)
    return {"tempo_bpm": float(tempo), "beats": [round(float(b), 4) for b in beats],
            "online": bool(args.online), "tracker": args.tracker, "n_beats": len(beats),
            "freq_hz": freq_hz, "fold": fold, "confidence": confidence,
            "tempo_candidates": candidates, "warnings": warnings, "block_s": args.block_s,
            "audio": str(args.audio), **extra}

"""`python -m mw_lib beats AUDIO [--online] --json`: tempo and beat times of an audio file."""

from __future__ import annotations

NAME = "beats"
HELP = "tempo (BPM) and beat times (s) of an audio file, offline or with the causal online tracker"


def add_arguments(parser):
    parser.add_argument("audio", metavar="AUDIO", help="audio file (wav, flac, ogg, mp3 ...)")
    parser.add_argument("--online", action="store_true",
                        help="feed the file in blocks to the causal tracker and report the beats it announced")
    parser.add_argument("--block-s", type=float, default=0.02,
                        help="block length in seconds for --online (default 0.02)")


def run(args) -> dict:
    from mw_lib.errors import TempoError
    from mw_lib.music import analyze, tempo_to_step_freq
    from mw_lib.music.audio import get_audio
    from mw_lib.music.online import track_online

    if args.online:
        audio, sr = get_audio(args.audio)
        tracker = track_online(audio, sr, block_s=args.block_s)
        if tracker.tempo_bpm is None or not tracker.announced_beats:
            raise TempoError(f"the online tracker found no beats in {args.audio}")
        tempo, beats = tracker.tempo_bpm, list(tracker.announced_beats)
        extra = {"block_s": args.block_s,
                 "cost_per_block_ms": 1e3 * float(sum(tracker.block_costs_s) / len(tracker.block_costs_s))}
    else:
        feats = analyze(args.audio)
        tempo, beats = feats.tempo_bpm, feats.beat_times.tolist()
        extra = {"steady": feats.steady}
    freq_hz, fold = tempo_to_step_freq(tempo)
    return {"tempo_bpm": float(tempo), "beats": [round(float(b), 4) for b in beats],
            "online": bool(args.online), "n_beats": len(beats), "freq_hz": freq_hz, "fold": fold,
            "audio": str(args.audio), **extra}

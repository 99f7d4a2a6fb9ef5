"""`python -m mw_lib dance AUDIO`: the hierarchical controller walks the Go1 to any audio file."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np

from mw_lib.errors import MwError

NAME = "dance"
HELP = ("analyse an audio file, fold its tempo, walk the robot to it with the shipped modulator "
        "and report the beat alignment")
# Video: frame rate, size, and how long (s) the beat light stays on after each beat.
VIDEO_FPS = 30
VIDEO_SIZE = (640, 360)
BEAT_LIGHT_S = 0.1


def add_arguments(parser):
    parser.add_argument("audio", help="audio file (wav, flac, ogg, mp3)")
    parser.add_argument("--seconds", type=float, default=20.0,
                        help="seconds of music to walk to (at most the file's length)")
    parser.add_argument("--reward", choices=("rhythm", "reward1", "reward2"), default="rhythm",
                        help="which shipped modulator: trained with r_Rhythm, Reward1 or Reward2")
    parser.add_argument("--warmup", type=float, default=None,
                        help="seconds excluded from the metrics "
                             "(default mw_lib.evaluation.rhythm.WARMUP_S)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--checkpoint", default=None, help="modulator folder (default: the shipped one)")
    parser.add_argument("--video", default=None, metavar="OUT.mp4",
                        help="render the walk (MuJoCo offscreen) with the music as its sound track")
    parser.add_argument("--tracker", choices=("ours", "ours-causal", "ours-lookback", "classic"),
                        default="ours",
                        help="beat tracker: ours (neural TCN + HMM, default; with --realtime the "
                             "shipped online tracker: the causal TCN with its level from the offline "
                             "tracker on the audio heard so far), ours-causal / ours-lookback (with "
                             "--realtime: the causal-TCN tracker with the online level check alone / "
                             "the look-back decoder, which failed the regression gates) or classic "
                             "(envelope)")
    parser.add_argument("--truth", default=None, metavar="BEATS",
                        help="file of the music's true beat times (s; whitespace, comma or JSON "
                             "list): the footfalls are also scored against them (`against_truth`)")
    parser.add_argument("--realtime", action="store_true",
                        help="run against the wall clock with the audio streamed in 20-ms blocks "
                             "(mw_lib.realtime); adds `timing`")


def run(args) -> dict:
    from mw_lib.evaluation.dance import dance
    from mw_lib.evaluation.rhythm import WARMUP_S
    from mw_lib.policies.high_level import HighLevelPolicy

    if args.seconds <= 0:
        raise MwError(f"--seconds must be positive, got {args.seconds}")
    if args.video is not None:
        video = Path(args.video)
        if video.suffix.lower() != ".mp4":
            raise MwError(f"--video must name an .mp4 file, got {video}")
        if shutil.which("ffmpeg") is None:
            raise MwError("--video needs ffmpeg on the PATH (apt-get install ffmpeg)")
    truth = read_beats_file(args.truth) if args.truth is not None else None
    high = None
    if args.checkpoint is not None:
        high = HighLevelPolicy.load(args.checkpoint)
    warmup = WARMUP_S if args.warmup is None else args.warmup
    if args.realtime:
        if args.video is not None:
            raise MwError("--video is not available with --realtime (render the offline run instead)")
        from mw_lib.realtime import run_realtime

        return run_realtime(args.audio, seconds=args.seconds, reward=args.reward, clock="wall",
                            high_policy=high, warmup_s=warmup, seed=args.seed,
                            tracker=args.tracker, reference_beats=truth)
    result = dance(args.audio, seconds=args.seconds, reward=args.reward, high_policy=high,
                   warmup_s=warmup, seed=args.seed, record_qpos=args.video is not None,
                   tracker=args.tracker, truth_beats=truth)
    out = result.as_dict()
    if result.low_confidence:
        from mw_lib.commands.beats import warn

        cands = ", ".join(f"{c['bpm']:.1f} BPM ({c['weight']:.2f})" for c in result.tempo_candidates or [])
        msg = (f"low beat confidence {result.confidence:.2f}: the robot may be stepping on the "
               f"wrong beats; tempo candidates: {cands}")
        warn(msg)
        out["warnings"] = [msg]
    if args.video is not None:
        out["video"] = str(render_video(result, args.audio, Path(args.video)))
    return out


def read_beats_file(path) -> list[float]:
    """Beat times (s) from a text file: numbers separated by whitespace or commas, or a JSON list
    (or a JSON object with a 'beats' list, as `beats --json` writes)."""
    import json

    p = Path(path)
    if not p.exists():
        raise MwError(f"beat file not found: {p}")
    text = p.read_text().strip()
    try:
        data = json.loads(text)
        values = data["beats"] if isinstance(data, dict) else data
    except (json.JSONDecodeError, KeyError, TypeError):
        values = text.replace(",", " ").split()
    try:
        beats = [float(v) for v in values]
    except (TypeError, ValueError) as err:
        raise MwError(f"beat file {p} holds something that is not a number: {err}") from err
    if len(beats) < 2 or not np.all(np.diff(beats) > 0) or not np.all(np.isfinite(beats)):
        raise MwError(f"beat file {p} needs at least two finite, strictly increasing times (s)")
    return beats


def render_video(result, audio_path, out_path: Path, fps: int = VIDEO_FPS, size=VIDEO_SIZE) -> Path:
    """Renders the recorded walk with the tracking camera, the RF leg lit (orange, from the model),
    a green light in the corner on every music beat and an orange one on every kinematic beat,
    and muxes the audio under it with ffmpeg. Returns the path written."""
    import mujoco

    from mw_lib.go1 import constants as c
    from mw_lib.go1.model import build_model

    qpos = result.traces["qpos"][0]  # (T, nq) at 100 Hz
    model = mujoco.MjModel.from_xml_string(build_model(feet_only=True).to_xml_string())
    data = mujoco.MjData(model)
    width, height = size
    renderer = mujoco.Renderer(model, height, width)
    n_frames = int(result.seconds * fps)
    music = np.asarray(result.step_beats)
    kin = np.asarray(result.metrics["kinematic_beats"])
    out_path.parent.mkdir(parents=True, exist_ok=True)
    cmd = ["ffmpeg", "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
           "-s", f"{width}x{height}", "-r", str(fps), "-i", "-", "-i", str(audio_path),
           "-t", f"{result.seconds:.3f}", "-map", "0:v", "-map", "1:a", "-c:v", "libx264",
           "-pix_fmt", "yuv420p", "-c:a", "aac", "-shortest", str(out_path)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        for i in range(n_frames):
            t = i / fps
            k = min(int(round(t / c.CONTROL_TIMESTEP)), len(qpos) - 1)
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=c.TRACKING_CAMERA)
            frame = renderer.render().copy()
            _light(frame, t, music, (40, 200, 60), x0=12)
            _light(frame, t, kin, (255, 150, 0), x0=52)
            proc.stdin.write(frame.tobytes())
        proc.stdin.close()
        err = proc.stderr.read().decode()
        if proc.wait() != 0:
            raise MwError(f"ffmpeg failed writing {out_path}: {err.strip()[:300]}")
    finally:
        renderer.close()
        if proc.poll() is None:
            proc.kill()
    return out_path


def _light(frame, t, events, rgb, x0, size=28, y0=12):
    """Paints a filled square in the frame's top-left while an event happened under BEAT_LIGHT_S ago."""
    recent = events[(events <= t) & (events > t - BEAT_LIGHT_S)]
    box = frame[y0:y0 + size, x0:x0 + size]
    if recent.size:
        box[:] = rgb
    else:
        box[:] = (box * 0.5 + 40).astype(frame.dtype)

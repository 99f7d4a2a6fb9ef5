"""The real-time hierarchical controller (paper section IV-C) and the real-robot bridge interface.

  clock       `WallClock` (monotonic, sleeping) and `SimClock` (deterministic, exact rates)
  audio       timestamped audio blocks: a file played by the clock or by a producer thread,
              a microphone (sounddevice, optional); the latency model; dropouts (underruns)
  music       `MusicFollower`: the online tracker (median over the last 5 tempos), latency
              compensation, the tempo fold, the underrun/silence watchdog (walk on, then stand)
  deploy      TorchScript forms of the low-level policy and the GRF estimator
  timing      per-component compute-time statistics against their budgets
  controller  `RealtimeController` (1000/100/20 Hz loop) and `run_realtime` (the `dance
              --realtime` entry point)
  bridge      what a real robot exchanges with the controller at each rate, in which units

    from mw_lib.realtime import run_realtime
    result = run_realtime("song.wav", seconds=20, latency_s=0.05, compensate=True, clock="wall")
"""

from mw_lib.realtime.clock import SimClock, WallClock, make_clock
from mw_lib.realtime.controller import RealtimeConfig, RealtimeController, run_realtime, score
from mw_lib.realtime.music import MusicEvent, MusicFollower, MusicQuery

__all__ = ["SimClock", "WallClock", "make_clock", "RealtimeConfig", "RealtimeController",
           "run_realtime", "score", "MusicEvent", "MusicFollower", "MusicQuery"]

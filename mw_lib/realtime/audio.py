"""Audio streams of the real-time controller: timestamped blocks, as a microphone delivers them.

A stream is started on the controller's clock and polled once per 10-ms tick; `poll(now)` returns
the blocks that have arrived by `now`, in order. Every block carries the timestamp its receiver
gave it (seconds on the controller's clock of its first sample), which is what the beat tracker
works in.

The latency model (paper section IV-C): the music plays from time 0; the block holding music
time [s, s + B) is complete at s + B and reaches the controller `latency_s` later (capture
buffering, transport), at s + B + latency_s; its receiver stamps it s + latency_s. So the
tracker hears the music `latency_s` late, on a time axis shifted by `latency_s`, and the
controller adds the known latency back when it asks for the phase (`MusicFollower`).

- `FileStream`: an array or file played by the clock (works on the simulated clock: deterministic).
- `ThreadedFileStream`: the same blocks from a producer thread that sleeps on the wall clock to
  each block's arrival and queues it (what a capture callback does).
- `MicrophoneStream`: the default input device through `sounddevice` (optional dependency).

Faults for tests and experiments: `dropouts=[(start_s, end_s), ...]` in music time; the blocks
that start inside a window never arrive (an underrun: the stream stalls, the tracker hears a gap).
`add_noise_bursts` mixes loud white-noise spikes into a signal (what the median filter is for).
"""

from __future__ import annotations

import dataclasses
import queue
import threading

import numpy as np

from mw_lib.errors import AudioError, MwError
from mw_lib.music.audio import as_mono

# Default block length (s): 20 ms, within the 10-50 ms a capture callback delivers.
BLOCK_S = 0.02
# Tolerance (s) of the arrival comparisons (float sums of block lengths).
_EPS = 1e-9


@dataclasses.dataclass(frozen=True)
class AudioBlock:
    """One block of mono audio with the timestamp its receiver gave it."""

    samples: np.ndarray
    """mono float32 samples"""
    t_start_s: float
    """timestamp (s, controller clock) of the first sample, as stamped on arrival"""
    sr: int
    """sample rate (Hz)"""
    arrival_s: float
    """controller-clock time (s) at which the block became available"""

    @property
    def duration_s(self) -> float:
        return self.samples.size / self.sr

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.samples, dtype=np.float64)))) if self.samples.size else 0.0


def _check_windows(dropouts) -> tuple:
    out = []
    for window in dropouts or ():
        start, end = (float(x) for x in window)
        if not (np.isfinite(start) and end > start):
            raise MwError(f"a dropout window is (start_s, end_s) with end > start, got {window}")
        out.append((start, end))
    return tuple(out)


class FileStream:
    """An audio array played in real time in blocks, delivered by the controller's clock."""

    def __init__(self, audio, sr: int, block_s: float = BLOCK_S, latency_s: float = 0.0,
                 dropouts=()):
        if not sr or sr <= 0:
            raise AudioError(f"sample rate must be positive, got {sr}")
        if not 0.0 < block_s <= 0.1:
            raise MwError(f"block_s must be in (0, 0.1] s, got {block_s}")
        if not np.isfinite(latency_s) or latency_s < 0:
            raise MwError(f"latency_s must be >= 0, got {latency_s}")
        self.audio = as_mono(audio, sr)
        self.sr = int(sr)
        self.block = max(1, int(round(block_s * sr)))
        self.block_s = self.block / self.sr
        self.latency_s = float(latency_s)
        self.dropouts = _check_windows(dropouts)
        self.n_blocks = int(np.ceil(self.audio.size / self.block))
        self._next = 0
        self.dropped = 0
        self.clock = None

    def start(self, clock) -> None:
        """Starts playback at the clock's time 0 (the caller has started the clock)."""
        self.clock = clock
        self._next = 0
        self.dropped = 0

    # Block j: music time [j B, (j + 1) B), arrives at (j + 1) B + latency, stamped j B + latency.
    def _music_start(self, j: int) -> float:
        return j * self.block / self.sr

    def _arrival(self, j: int) -> float:
        return min((j + 1) * self.block, self.audio.size) / self.sr + self.latency_s

    def _dropped(self, j: int) -> bool:
        s = self._music_start(j)
        return any(a - _EPS <= s < b - _EPS for a, b in self.dropouts)

    def _block(self, j: int) -> AudioBlock:
        samples = self.audio[j * self.block:(j + 1) * self.block]
        return AudioBlock(samples, self._music_start(j) + self.latency_s, self.sr, self._arrival(j))

    def poll(self, now: float) -> list[AudioBlock]:
        """Returns the blocks that have arrived by `now` (not yet returned), in order."""
        out = []
        while self._next < self.n_blocks and self._arrival(self._next) <= now + _EPS:
            if self._dropped(self._next):
                self.dropped += 1
            else:
                out.append(self._block(self._next))
            self._next += 1
        return out

    @property
    def finished(self) -> bool:
        """True once every block has been delivered (or dropped)."""
        return self._next >= self.n_blocks

    def close(self) -> None:
        pass


class ThreadedFileStream(FileStream):
    """`FileStream` whose blocks come from a producer thread on the wall clock (a capture thread).

    The producer sleeps until each block's arrival time, then queues it; `poll` drains the queue.
    Timestamps come from the sample count, as a sound card's do, so thread wake-up jitter delays
    a block's delivery but not its stamp.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._queue: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._thread = None
        self._ended = False

    def start(self, clock) -> None:
        if getattr(clock, "simulated", False):
            raise MwError("a threaded stream needs the wall clock; use the clock-driven FileStream "
                          "(stream='clock') with the simulated clock")
        super().start(clock)
        self._ended = False
        self._stop.clear()
        self._thread = threading.Thread(target=self._produce, name="audio-producer", daemon=True)
        self._thread.start()

    def _produce(self) -> None:
        for j in range(self.n_blocks):
            # Sleep in short slices so that close() stops the thread promptly.
            while not self._stop.is_set():
                remaining = self._arrival(j) - self.clock.now()
                if remaining <= 0:
                    break
                self._stop.wait(min(remaining, 0.05))
            if self._stop.is_set():
                return
            if self._dropped(j):
                self.dropped += 1
                continue
            block = self._block(j)
            self._queue.put(dataclasses.replace(block, arrival_s=self.clock.now()))
        self._queue.put(None)  # end of stream

    def poll(self, now: float) -> list[AudioBlock]:
        out = []
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return out
            if item is None:
                self._ended = True
            else:
                out.append(item)

    @property
    def finished(self) -> bool:
        return self._ended

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None


class MicrophoneStream:
    """The default (or a given) input device through `sounddevice`, mono, in blocks.

    Blocks are stamped from the sample count, anchored at the first callback (its clock time less
    the block's length): the device's input latency is not in the stamps, so pass it (or a
    measured value) as the controller's `latency_s` for the compensation to add it back.
    """

    def __init__(self, sr: int = 22050, block_s: float = BLOCK_S, device=None):
        try:
            import sounddevice  # noqa: F401  (optional: pip install sounddevice)
        except ImportError as err:
            raise MwError("microphone input needs the optional package sounddevice "
                          "(pip install sounddevice) and PortAudio") from err
        self.sr = int(sr)
        self.block = max(1, int(round(block_s * sr)))
        self.block_s = self.block / self.sr
        self.device = device
        self.latency_s = 0.0
        self.dropouts = ()
        self.dropped = 0
        self.finished = False
        self._queue: queue.Queue = queue.Queue()
        self._n = 0
        self._t_first = None
        self._stream = None
        self.clock = None

    def start(self, clock) -> None:
        import sounddevice as sd

        if getattr(clock, "simulated", False):
            raise MwError("a microphone needs the wall clock (clock='wall')")
        self.clock = clock

        def callback(indata, frames, time_info, status):
            now = clock.now()
            if self._t_first is None:
                self._t_first = now - frames / self.sr
            stamp = self._t_first + self._n / self.sr
            self._n += frames
            self._queue.put(AudioBlock(indata[:, 0].astype(np.float32).copy(), stamp, self.sr, now))

        self._stream = sd.InputStream(samplerate=self.sr, blocksize=self.block, channels=1,
                                      dtype="float32", device=self.device, callback=callback)
        self.latency_s = float(self._stream.latency)
        self._stream.start()

    def poll(self, now: float) -> list[AudioBlock]:
        out = []
        while True:
            try:
                out.append(self._queue.get_nowait())
            except queue.Empty:
                return out

    def close(self) -> None:
        if self._stream is not None:
            self._stream.stop()
            self._stream.close()
            self._stream = None


def add_noise_bursts(audio, sr: int, times_s, duration_s: float = 0.1, amplitude: float = 1.0,
                     seed: int = 0) -> np.ndarray:
    """Returns a copy of mono `audio` with white-noise bursts (std `amplitude`, full scale 1) of
    `duration_s` starting at each of `times_s`."""
    out = as_mono(audio, sr).copy()
    rng = np.random.default_rng(seed)
    n = max(1, int(round(duration_s * sr)))
    for t in times_s:
        i = int(round(float(t) * sr))
        seg = out[i:i + n]
        seg += (amplitude * rng.standard_normal(seg.size)).astype(np.float32)
    return out


STREAMS = ("clock", "thread", "mic")


def make_stream(kind: str, audio, sr, block_s: float, latency_s: float, dropouts, simulated: bool):
    """Returns a stream: 'clock' (FileStream), 'thread' (ThreadedFileStream), 'mic', or 'auto'
    ('clock' on the simulated clock, 'thread' on the wall clock)."""
    if kind == "auto":
        kind = "clock" if simulated else "thread"
    if kind not in STREAMS:
        raise MwError(f"stream must be 'auto' or one of {STREAMS}, got {kind!r}")
    if kind == "mic":
        if simulated:
            raise MwError("a microphone needs the wall clock (clock='wall')")
        return MicrophoneStream(sr or 22050, block_s)
    cls = FileStream if kind == "clock" else ThreadedFileStream
    return cls(audio, sr, block_s=block_s, latency_s=latency_s, dropouts=dropouts)

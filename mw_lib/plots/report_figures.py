"""Simulation counterparts of the paper's hardware figures (Fig. 1, 3, 9) and the gallery animation.

- `dance_rollout(aist_ids, seconds)`: walks one robot per stand-in track with the hierarchical
  controller (the shipped rhythm modulator), or, when no modulator is shipped, with the low level
  alone at the track's folded step frequency (delta_omega = 0); records everything the figures need.
- `FrameRenderer`: renders a recorded instant (qpos at 100 Hz) with the RF leg lit (the model's
  orange) and, optionally, a beat lamp composited into the scene beside the RF leg.
- `fig1_two_gaits`, `fig9_beat_lamp`, `fig3_hierarchy`, `beat_gif`: the figures themselves.
- `lamp_alignment(...)`: how often the lamp (lit within +-`LAMP_WINDOW_S` of a beat) and the RF
  leg's kinematic beat coincide: the number behind Fig. 9.

Fig. 3 is drawn from the state of a real rollout at one instant (`hierarchy_snapshot`): the music
phase theta and the four oscillator phases phi_i on their rings, and the numbers each block of the
hierarchy (high level 20 Hz -> oscillators 1 kHz -> low level 100 Hz -> robot) had at that moment.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mw_lib.errors import CheckpointError
from mw_lib.evaluation import metrics as analysis
from mw_lib.evaluation.rhythm import walk_to_music
from mw_lib.go1 import constants as c
from mw_lib.policies.high_level import ZeroModulator, load_high_level, modulation_config_for
from mw_lib.policies.registry import low_level_for
from mw_lib.tasks import phase_modulation as pm

# The two tracks of the paper's Fig. 1 (89.6 and 181.8 BPM: two distinct gaits).
FIG1_TRACKS = ("mLO1", "mJB1")
# The lamp is lit while a music beat is within this many seconds of the frame's time (Fig. 9).
LAMP_WINDOW_S = 0.05
# Lamp: radius (m), offset from the RF thigh in the trunk frame (m: ahead, to the right, up) and
# its colours lit / unlit (RGBA), emission when lit.
LAMP_RADIUS_M = 0.03
LAMP_OFFSET_M = (0.16, -0.08, 0.05)
LAMP_RGBA_ON = (0.15, 1.0, 0.25, 1.0)
LAMP_RGBA_OFF = (0.12, 0.16, 0.12, 1.0)
LAMP_EMISSION = 0.9
# Colours of the figures: music green, RF orange (the lit leg), other legs grey.
MUSIC_COLOR = "tab:green"
RF_COLOR = (1.0, 0.45, 0.05)
LEG_COLORS = (RF_COLOR, "0.35", "0.55", "0.75")
# Controller labels used in captions (which controller made the frames).
HIERARCHICAL = "hierarchical controller (shipped rhythm modulator + low level)"
LOW_LEVEL_ONLY = "low level alone at the folded step frequency (no modulator shipped: delta_omega = 0)"


@dataclasses.dataclass
class DanceRollout:
    """A recorded walk to one or more stand-in tracks (one robot per track)."""

    tracks: tuple
    """AIST ids of the stand-ins"""
    tempo_bpm: np.ndarray
    """tempo of each track from its ground-truth beats (BPM)"""
    freq_hz: np.ndarray
    """folded step frequency of each track (Hz, median over the track)"""
    folds: np.ndarray
    """tempo fold of each track"""
    controller: str
    """which controller walked (HIERARCHICAL or LOW_LEVEL_ONLY)"""
    traces: dict
    """`mw_lib.evaluation.rhythm.walk_to_music` traces (with 'qpos' at 100 Hz)"""
    bank: pm.MusicBank
    """the music bank the robots walked to"""
    modulation_config: pm.ModulationConfig
    """the task config of the modulator (footfall calibration)"""

    @property
    def dt(self) -> float:
        return float(self.traces["dt"])

    @property
    def seconds(self) -> float:
        return float(self.traces["seconds"])

    def index(self, track: str) -> int:
        return self.tracks.index(track)

    def beats(self, track: str) -> np.ndarray:
        """Step beats (s from the walk's start) of a track: the beats the RF foot is meant to hit."""
        return np.asarray(self.traces["step_beats"][self.index(track)])

    def kinematic_beats(self, track: str) -> np.ndarray:
        """The RF leg's kinematic beats (s): the peak of G_RF in each gait cycle."""
        return analysis.kinematic_beats(self.traces["grf"][self.index(track), :, pm.RF], self.dt)

    def qpos_at(self, track: str, t: float) -> np.ndarray:
        """The recorded qpos nearest to time t (s): sample k is the state after 10-ms step k."""
        qpos = self.traces["qpos"][self.index(track)]
        k = int(np.clip(round(t / c.CONTROL_TIMESTEP) - 1, 0, len(qpos) - 1))
        return qpos[k]


def load_modulator():
    """Returns (high_policy, controller label): the shipped rhythm modulator, or delta_omega = 0."""
    try:
        return load_high_level("rhythm"), HIERARCHICAL
    except CheckpointError:
        return ZeroModulator(), LOW_LEVEL_ONLY


def dance_rollout(aist_ids=FIG1_TRACKS, seconds: float = 10.0, high_policy=None, low_policy=None,
                  controller: str | None = None, seed: int = 0) -> DanceRollout:
    """Walks one robot to each stand-in track (ground-truth beats, no randomization) and records it.

    Without `high_policy` the shipped rhythm modulator is used, or delta_omega = 0 (the low level
    at the track's folded step frequency) when none is shipped; `controller` names it in captions.
    """
    from mw_lib.music import standin_track

    if high_policy is None:
        high_policy, label = load_modulator()
        controller = controller or label
    controller = controller or (LOW_LEVEL_ONLY if isinstance(high_policy, ZeroModulator)
                                else HIERARCHICAL)
    low_policy = low_policy if low_policy is not None else low_level_for(high_policy)
    tracks, tempos = [], []
    for aist_id in aist_ids:
        audio, sr, beats = standin_track(aist_id)
        tracks.append((aist_id, beats, audio.size / sr))
        tempos.append(60.0 / float(np.median(np.diff(beats))))
    bank = pm.MusicBank.from_tracks(tracks)
    traces = walk_to_music(high_policy, low_policy, bank, seconds, seed=seed, record_qpos=True)
    freqs = [float(np.median(bank.step_freq_hz[s:s + n]))
             for s, n in zip(bank.track_starts, bank.track_frames)]
    return DanceRollout(tracks=tuple(aist_ids), tempo_bpm=np.asarray(tempos), freq_hz=np.asarray(freqs),
                        folds=np.asarray(bank.folds), controller=controller, traces=traces, bank=bank,
                        modulation_config=modulation_config_for(high_policy))


# ---------------------------------------------------------------------------------------------
# Rendering.
# ---------------------------------------------------------------------------------------------

class FrameRenderer:
    """Renders recorded qpos of the Go1 (RF leg lit) with an optional beat lamp beside the RF leg."""

    def __init__(self, height: int = 240, width: int = 320, camera: str = c.TRACKING_CAMERA):
        from mw_lib.plots.render import StateRenderer

        self._state_renderer = StateRenderer(height=height, width=width, camera=camera)
        self.model, self.data = self._state_renderer.model, self._state_renderer.data
        self.renderer, self.camera = self._state_renderer.renderer, camera

    def render(self, qpos: np.ndarray, lamp: bool | None = None) -> np.ndarray:
        """Returns an (H, W, 3) uint8 image; lamp None: no lamp, True/False: a lit/unlit lamp."""
        import mujoco

        self.data.qpos[:] = qpos
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, camera=self.camera)
        if lamp is not None:
            self._add_lamp(bool(lamp))
        return self.renderer.render().copy()

    def _add_lamp(self, lit: bool) -> None:
        import mujoco

        scene = self.renderer.scene
        if scene.ngeom >= scene.maxgeom:
            return
        rotation = self.data.body("trunk").xmat.reshape(3, 3)
        pos = self.data.body(f"{c.LEG_NAMES[pm.RF]}_thigh").xpos + rotation @ np.asarray(LAMP_OFFSET_M)
        geom = scene.geoms[scene.ngeom]
        rgba = np.asarray(LAMP_RGBA_ON if lit else LAMP_RGBA_OFF, dtype=np.float32)
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([LAMP_RADIUS_M, 0.0, 0.0]),
                            pos, np.eye(3).ravel(), rgba)
        geom.emission = LAMP_EMISSION if lit else 0.0
        scene.ngeom += 1

    def close(self) -> None:
        self._state_renderer.close()


def lamp_lit(t: float, beats: np.ndarray, window_s: float = LAMP_WINDOW_S) -> bool:
    """True when a music beat is within +-window_s of time t."""
    beats = np.asarray(beats)
    return bool(beats.size and np.min(np.abs(beats - t)) <= window_s)


def lamp_alignment(rollout: DanceRollout, track: str, start_s: float,
                   window_s: float = LAMP_WINDOW_S) -> dict:
    """Beats after `start_s` (that leave half a period before the end) whose lamp flash meets an RF
    kinematic beat within +-window_s; and the signed mean and max |time| from beat to footfall."""
    beats = rollout.beats(track)
    period = float(np.median(np.diff(beats)))
    beats = beats[(beats >= start_s) & (beats <= rollout.seconds - 0.5 * period)]
    kin = rollout.kinematic_beats(track)
    if beats.size == 0 or kin.size == 0:
        return {"beats": int(beats.size), "share_within_window": 0.0, "dt_signed_mean_s": float("nan"),
                "dt_max_s": float("nan"), "window_s": window_s}
    dt = np.array([kin[np.argmin(np.abs(kin - b))] - b for b in beats])
    return {"beats": int(beats.size), "share_within_window": float(np.mean(np.abs(dt) <= window_s)),
            "dt_signed_mean_s": float(dt.mean()), "dt_max_s": float(np.abs(dt).max()),
            "window_s": window_s}


# ---------------------------------------------------------------------------------------------
# Fig. 1: two gaits.
# ---------------------------------------------------------------------------------------------

def fig1_times(rollout: DanceRollout, track: str, start_s: float, n_frames: int) -> np.ndarray:
    """Frame times of one row of Fig. 1: one step cycle from the first beat after start_s."""
    beats = rollout.beats(track)
    first = beats[beats >= start_s][0]
    period = 1.0 / rollout.freq_hz[rollout.index(track)]
    return first + np.arange(n_frames) * period / n_frames


def fig1_two_gaits(rollout: DanceRollout, renderer: FrameRenderer, start_s: float, n_frames: int = 4,
                   tracks=FIG1_TRACKS):
    """Fig. 1 (simulation): a row of frames per track over one step cycle, RF leg lit, with the
    track's tempo, fold and step frequency; returns the figure."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(tracks), n_frames, figsize=(2.6 * n_frames, 2.3 * len(tracks)),
                             squeeze=False)
    for row, track in enumerate(tracks):
        i = rollout.index(track)
        times = fig1_times(rollout, track, start_s, n_frames)
        beats = rollout.beats(track)
        for col, t in enumerate(times):
            ax = axes[row, col]
            ax.imshow(renderer.render(rollout.qpos_at(track, t), lamp=lamp_lit(t, beats)))
            ax.set_xticks([]), ax.set_yticks([])
            ax.set_title(f"t = {t:.2f} s", fontsize=8)
        axes[row, 0].set_ylabel(f"{track} stand-in\n{rollout.tempo_bpm[i]:.1f} BPM, fold {rollout.folds[i]:g}\n"
                                f"{rollout.freq_hz[i]:.2f} Hz steps", fontsize=8)
    fig.suptitle("Fig. 1 (simulation): two gaits to two tempos, one step cycle each, RF leg lit; "
                 f"lamp lit within ±{1e3 * LAMP_WINDOW_S:.0f} ms of a beat\nframes from the {rollout.controller}",
                 fontsize=9)
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------------------------
# Fig. 9: key frames with the beat lamp.
# ---------------------------------------------------------------------------------------------

def fig9_times(rollout: DanceRollout, track: str, start_s: float, n_beats: int = 2,
               frames_per_beat: int = 3) -> np.ndarray:
    """Key-frame times of Fig. 9: `frames_per_beat` evenly spaced frames per beat interval, from the
    first beat after start_s, and the beat that closes the last interval."""
    beats = rollout.beats(track)
    beats = beats[beats >= start_s][:n_beats + 1]
    times = [b0 + k * (b1 - b0) / frames_per_beat for b0, b1 in zip(beats[:-1], beats[1:])
             for k in range(frames_per_beat)]
    return np.asarray(times + [beats[-1]])


def fig9_beat_lamp(rollout: DanceRollout, renderer: FrameRenderer, track: str, start_s: float,
                   n_beats: int = 2, frames_per_beat: int = 3):
    """Fig. 9 (simulation): key frames with a lamp beside the lit RF leg that is on while a music
    beat is within ±LAMP_WINDOW_S of the frame; below them G_RF with the music beats, the RF
    kinematic beats and the frame times. Returns the figure."""
    import matplotlib.pyplot as plt

    times = fig9_times(rollout, track, start_s, n_beats, frames_per_beat)
    beats, kin = rollout.beats(track), rollout.kinematic_beats(track)
    i = rollout.index(track)
    fig = plt.figure(figsize=(2.1 * len(times), 4.4))
    grid = fig.add_gridspec(2, len(times), height_ratios=(1.6, 1.0))
    for col, t in enumerate(times):
        ax = fig.add_subplot(grid[0, col])
        lit = lamp_lit(t, beats)
        ax.imshow(renderer.render(rollout.qpos_at(track, t), lamp=lit))
        ax.set_xticks([]), ax.set_yticks([])
        ax.set_title(f"t = {t:.2f} s" + ("  BEAT" if lit else ""), fontsize=8,
                     color=MUSIC_COLOR if lit else "k")
    ax = fig.add_subplot(grid[1, :])
    lo, hi = times[0] - 0.25, times[-1] + 0.25
    t_grid = np.arange(rollout.traces["grf"].shape[1]) * rollout.dt
    sel = (t_grid >= lo) & (t_grid <= hi)
    ax.plot(t_grid[sel], rollout.traces["grf"][i, sel, pm.RF], color=RF_COLOR, lw=1.2, label="$G_{RF}$")
    for k, b in enumerate(beats[(beats >= lo) & (beats <= hi)]):
        ax.axvspan(b - LAMP_WINDOW_S, b + LAMP_WINDOW_S, color=MUSIC_COLOR, alpha=0.25,
                   label=f"lamp on (beat ±{1e3 * LAMP_WINDOW_S:.0f} ms)" if k == 0 else None)
    for k, b in enumerate(kin[(kin >= lo) & (kin <= hi)]):
        ax.axvline(b, color="tab:blue", ls=":", lw=1.6, label="RF kinematic beat" if k == 0 else None)
    for t in times:
        ax.axvline(t, color="k", lw=0.6, alpha=0.5)
    ax.set_xlim(lo, hi), ax.set_ylim(0, 1.05)
    ax.set_xlabel("time (s); thin lines: the key frames"), ax.set_ylabel("$G_{RF}$ (body weights)")
    ax.legend(fontsize=7, loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=3, borderaxespad=0.2)
    fig.suptitle(f"Fig. 9 (simulation): {track} stand-in ({rollout.tempo_bpm[i]:.1f} BPM), the lamp beside the "
                 f"lit RF leg flashes on the music beats; {rollout.controller}", fontsize=9)
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------------------------
# Fig. 3: the hierarchy, from one instant of the rollout.
# ---------------------------------------------------------------------------------------------

def hierarchy_snapshot(rollout: DanceRollout, track: str, t: float) -> dict:
    """The controller's state at the high-level step nearest to t (s): what each block of Fig. 3
    held then (music phase, oscillator phases, GRFs, frequencies, observations, the robot)."""
    i = rollout.index(track)
    tr = rollout.traces
    k = int(np.clip(round(t / pm.HIGH_LEVEL_DT), 1, tr["omega_tilde"].shape[1] - 1))
    t = k * pm.HIGH_LEVEL_DT  # the start of high-level step k
    sample = int(round(t / rollout.dt)) - 1  # the last physics sample before it
    frame = int(rollout.bank.track_starts[i]) + int(round(t * pm.MUSIC_FPS))
    f_m = float(rollout.bank.step_freq_hz[frame])
    theta = float(rollout.bank.theta[frame])
    shift = float(pm.phase_shift(rollout.modulation_config, np.array([f_m]))[0])
    phi = np.mod(tr["phi"][i, sample], 2 * np.pi)
    obs = pm.modulator_observation(np.array([f_m]), np.array([theta + shift]), phi[None, :])[0]
    omega_tilde = float(tr["omega_tilde"][i, k])
    omega_m = float(tr["omega_m"][i, k])
    qpos = rollout.qpos_at(track, t)
    speed = np.diff(tr["qpos"][i, max(sample // 5 - 10, 0):sample // 5 + 1, 0])
    return {"track": track, "t_s": float(t), "high_step": k, "theta": theta, "theta_shift": shift,
            "phi": phi, "grf": tr["grf"][i, sample].copy(), "f_m_hz": f_m, "omega_m": omega_m,
            "delta_omega": omega_tilde - omega_m, "omega_tilde": omega_tilde, "high_obs": obs,
            "qpos": qpos, "base_height_m": float(tr["base_height"][i, sample]),
            "speed_x_mps": float(speed.mean() / c.CONTROL_TIMESTEP) if speed.size else float("nan"),
            "controller": rollout.controller}


def _ring(ax, center, radius, title):
    import matplotlib.patches as patches

    ax.add_patch(patches.Circle(center, radius, fill=False, lw=2, color="0.3"))
    ax.add_patch(patches.Wedge(center, radius, 180, 360, width=0.02, color="0.6", alpha=0.6))
    for ang, lab in ((0, "$0$"), (np.pi / 2, r"$\pi/2$"), (np.pi, r"$\pi$"), (1.5 * np.pi, r"$3\pi/2$")):
        x, y = center[0] + 1.22 * radius * np.cos(ang), center[1] + 1.22 * radius * np.sin(ang)
        ax.text(x, y, lab, ha="center", va="center", fontsize=7, color="0.3")
    ax.text(center[0], center[1] + 1.55 * radius, title, ha="center", va="center", fontsize=9, weight="bold")


def _dot(ax, center, radius, angle, color, label=None, size=90, label_r=1.0):
    ax.scatter([center[0] + radius * np.cos(angle)], [center[1] + radius * np.sin(angle)], s=size,
               color=color, zorder=5, edgecolor="k", lw=0.6)
    if label:
        ax.text(center[0] + label_r * radius * np.cos(angle), center[1] + label_r * radius * np.sin(angle),
                label, ha="center", va="center", fontsize=7, zorder=6)


def ring_label_radii(angles, near_rad: float = 0.5, radii=(0.72, 0.48)) -> np.ndarray:
    """Radii (in ring radii, inside the ring) for the labels of dots at `angles` (rad): a dot within
    `near_rad` of the previous one round the ring gets the other radius, so close labels never
    share a spot. The labels sit inside the ring, clear of its tick labels outside."""
    angles = np.mod(np.asarray(angles, dtype=float), 2 * np.pi)
    order = np.argsort(angles)
    out = np.full(angles.size, radii[0])
    level = 0
    for k in range(1, order.size):
        gap = angles[order[k]] - angles[order[k - 1]]
        level = 1 - level if gap < near_rad else 0
        out[order[k]] = radii[level]
    if order.size > 1 and out[order[0]] == out[order[-1]] and \
            2 * np.pi - angles[order[-1]] + angles[order[0]] < near_rad:  # neighbours across 0
        out[order[0]] = radii[1] if out[order[-1]] == radii[0] else radii[0]
    return out


def _block(ax, xy, w, h, title, lines, color):
    import matplotlib.patches as patches

    ax.add_patch(patches.FancyBboxPatch(xy, w, h, boxstyle="round,pad=0.01", fc=color, ec="0.2", lw=1.2))
    ax.text(xy[0] + w / 2, xy[1] + h - 0.035, title, ha="center", va="top", fontsize=8.5, weight="bold")
    ax.text(xy[0] + 0.012, xy[1] + h - 0.085, "\n".join(lines), ha="left", va="top", fontsize=6.6,
            family="monospace", linespacing=1.25)


def _arrow(ax, start, end, text=None, color="0.2", rad=0.0):
    ax.annotate("", xy=end, xytext=start, arrowprops=dict(arrowstyle="-|>", color=color, lw=1.3,
                                                          connectionstyle=f"arc3,rad={rad}"))
    if text:
        ax.text((start[0] + end[0]) / 2, (start[1] + end[1]) / 2 + 0.015, text, ha="center",
                va="bottom", fontsize=6.5, color=color)


def _arc_point(start, end, rad: float, u: float = 0.5):
    """The point at parameter u of matplotlib's arc3 connection from start to end (data units of an
    axes with equal aspect): a quadratic Bezier through the control point mid + rad * (dy, -dx)."""
    (x1, y1), (x2, y2) = start, end
    cx, cy = (x1 + x2) / 2 + rad * (y2 - y1), (y1 + y2) / 2 - rad * (x2 - x1)
    return ((1 - u) ** 2 * x1 + 2 * u * (1 - u) * cx + u ** 2 * x2,
            (1 - u) ** 2 * y1 + 2 * u * (1 - u) * cy + u ** 2 * y2)


def fig3_hierarchy(snapshot: dict, robot_image: np.ndarray | None = None):
    """Fig. 3 (from a rollout): the music phase ring, the oscillator phase ring and the blocks
    high level 20 Hz -> oscillators 1 kHz -> low level 100 Hz -> robot, with the numbers each held
    at the snapshot's instant. Returns the figure."""
    import matplotlib.pyplot as plt

    s = snapshot
    fig = plt.figure(figsize=(11, 6.4))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 1.72), ax.set_ylim(0, 1)
    ax.set_aspect("equal"), ax.axis("off")
    label_box = dict(fc="white", ec="none", pad=1.0)
    # The two rings (top left: music; top right: oscillators).
    music_c, osc_c, r = (0.2, 0.74), (1.5, 0.74), 0.12
    _ring(ax, music_c, r, r"music phase ring $\theta$")
    _dot(ax, music_c, r, 1.5 * np.pi, "white", "beat", size=50, label_r=0.72)
    if abs(s["theta_shift"]) > 1e-6:
        _dot(ax, music_c, r, s["theta"] + s["theta_shift"], "honeydew", size=60)
    _dot(ax, music_c, r, s["theta"], MUSIC_COLOR, size=120)
    ax.text(music_c[0], music_c[1] + 0.01, f"$\\theta$ = {s['theta']:.2f} rad\n"
            f"$\\pi_h$ sees $\\theta${s['theta_shift']:+.2f}", ha="center", va="center", fontsize=7)
    _ring(ax, osc_c, r, r"oscillator phase ring $\phi$")
    radii = ring_label_radii(s["phi"])
    for leg in range(len(s["phi"])):  # labels inside the ring, close neighbours at two radii
        _dot(ax, osc_c, r, s["phi"][leg], LEG_COLORS[leg], c.LEG_NAMES[leg], size=130 if leg == 0 else 80,
             label_r=radii[leg])
    ax.text(osc_c[0], osc_c[1] - 1.5 * r, r"grey arc: stance, $\phi \in [\pi, 2\pi)$", ha="center",
            va="top", fontsize=6.5, color="0.3")
    # The blocks.
    y, h, w = 0.13, 0.36, 0.36
    xs = (0.02, 0.45, 0.88, 1.31)
    o = s["high_obs"]
    _block(ax, (xs[0], y), w, h, r"high level $\pi_h$  (20 Hz)", [
        "obs (11):",
        f" f_m obs  {o[0]:+.2f}  (f_m {s['f_m_hz']:.2f} Hz)",
        f" cos,sin(θ{s['theta_shift']:+.2f}) {o[1]:+.2f} {o[2]:+.2f}",
        f" cos,sin φ_RF  {o[3]:+.2f} {o[4]:+.2f}",
        f" cos,sin φ_LF  {o[5]:+.2f} {o[6]:+.2f}",
        f" cos,sin φ_RH  {o[7]:+.2f} {o[8]:+.2f}",
        f" cos,sin φ_LH  {o[9]:+.2f} {o[10]:+.2f}",
        f"out: $\\delta\\omega$ = {s['delta_omega']:+.3f} rad/s"], (0.85, 0.95, 0.85))
    _block(ax, (xs[1], y), w, h, "oscillators  (1 kHz)", [
        f"$\\omega_m = 2\\pi f_m$ = {s['omega_m']:.3f} rad/s",
        f"$\\tilde\\omega = \\omega_m + \\delta\\omega$ = {s['omega_tilde']:.3f} rad/s",
        r"$\dot\phi_i = \tilde\omega - \sigma G_i \cos\phi_i$",
        r"$\sigma = 2\pi$, $\xi = 0$ (walking)",
        r"$G_i = \min(N_i / (g M), 1)$:",
        *[f" G_{n} = {g:.2f}  φ_{n} = {p:.2f}" for n, g, p in zip(c.LEG_NAMES, s["grf"], s["phi"])]],
        (0.95, 0.92, 0.82))
    _block(ax, (xs[2], y), w, h, r"low level $\pi_l$  (100 Hz)", [
        "obs (53): ang. vel (3), gravity (3),",
        " command (3), joint pos (12),",
        " joint vel (12), cos,sin φ_i (8),",
        " previous action (12)",
        "command: v_x = 0.8 m/s",
        "out: 12 joint targets -> PD",
        "RF joints now (rad):",
        " " + " ".join(f"{q:+.2f}" for q in s["qpos"][7:10])], (0.85, 0.9, 0.98))
    _block(ax, (xs[3], y), w, h, "robot  (MuJoCo, 500 Hz)", [
        f"base height {s['base_height_m']:.3f} m",
        f"speed x {s['speed_x_mps']:.2f} m/s"], (0.95, 0.95, 0.95))
    if robot_image is not None:
        inset = fig.add_axes((xs[3] / 1.72 + 0.012, y + 0.015, w / 1.72 - 0.024, 0.2))
        inset.imshow(robot_image), inset.set_xticks([]), inset.set_yticks([])
    mid = y + h / 2
    _arrow(ax, (xs[0] + w, mid), (xs[1], mid), r"$\delta\omega$")
    _arrow(ax, (xs[1] + w, mid), (xs[2], mid), r"$\phi_i$")
    _arrow(ax, (xs[2] + w, mid), (xs[3], mid), "joint\ntargets")
    # Ground-force feedback: robot -> oscillators, under the blocks, labelled below the arc.
    fb_start, fb_end, fb_rad = (xs[3] + w / 2, y), (xs[1] + w / 2, y), -0.18
    _arrow(ax, fb_start, fb_end, rad=fb_rad, color="tab:red")
    fb_x, fb_y = _arc_point(fb_start, fb_end, fb_rad)
    ax.text(fb_x, fb_y - 0.012, r"$G_i$: ground-force feedback (sim, predicted or constant)",
            ha="center", va="top", fontsize=7, color="tab:red")
    _arrow(ax, (music_c[0], music_c[1] - 1.6 * r), (xs[0] + w / 2, y + h), color=MUSIC_COLOR)
    ax.text(music_c[0] + 0.012, (music_c[1] - 1.6 * r + y + h) / 2, r"$f_m$, $\theta$", ha="left",
            va="center", fontsize=7, color=MUSIC_COLOR)
    # Oscillator phases: to their ring, and from it to the high level (labelled at its apex).
    up_start, up_end, up_rad = (xs[1] + w / 2, y + h), (osc_c[0] - 1.25 * r, osc_c[1] - 0.5 * r), -0.2
    _arrow(ax, up_start, up_end, color="0.4", rad=up_rad)
    back_start, back_end, back_rad = (osc_c[0] - 1.25 * r, osc_c[1] + 0.6 * r), (xs[0] + w * 0.8, y + h), 0.35
    _arrow(ax, back_start, back_end, color="0.4", rad=back_rad)
    bx, by = _arc_point(back_start, back_end, back_rad)
    ax.text(bx, by + 0.012, r"$\phi_i$ observed by $\pi_h$", ha="center", va="bottom", fontsize=7,
            color="0.4", bbox=label_box)
    ax.text(0.86, 0.985, f"Fig. 3 from a rollout: {s['track']} stand-in at t = {s['t_s']:.2f} s "
            f"(high-level step {s['high_step']})", ha="center", va="top", fontsize=10, weight="bold")
    ax.text(0.86, 0.945, s["controller"], ha="center", va="top", fontsize=8)
    return fig


# ---------------------------------------------------------------------------------------------
# Gallery animation.
# ---------------------------------------------------------------------------------------------

def beat_gif(rollout: DanceRollout, renderer: FrameRenderer, track: str, path, start_s: float,
             seconds: float = 4.0, fps: float = 12.5) -> dict:
    """Writes an animated GIF of the robot walking to `track` with the beat lamp beside the RF leg
    and a beat marker bar along the bottom; returns {'path', 'frames', 'bytes'}."""
    from pathlib import Path

    from PIL import Image

    beats = rollout.beats(track)
    times = start_s + np.arange(int(round(seconds * fps))) / fps
    frames = []
    for t in times:
        lit = lamp_lit(t, beats, window_s=max(LAMP_WINDOW_S, 0.5 / fps))
        img = renderer.render(rollout.qpos_at(track, t), lamp=lit)
        if lit:
            img[-8:, :] = (40, 220, 70)
        frames.append(Image.fromarray(img).quantize(colors=64, method=Image.Quantize.MEDIANCUT))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(round(1000 / fps)),
                   loop=0, optimize=True)
    return {"path": path, "frames": len(frames), "bytes": path.stat().st_size}

"""Cheap checks that the figures show what they claim (issue 16): phase traces break at their wraps,
legends lie off the data, coincident beats stay visible, math is rendered, text does not collide."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mw_lib.plots import common as common_plots  # noqa: E402
from mw_lib.plots import oscillator as oscillator_plots  # noqa: E402
from mw_lib.plots import report_figures  # noqa: E402
from mw_lib.plots import rhythm as rhythm_plots  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _extent(artist, fig):
    fig.canvas.draw()
    return artist.get_window_extent(fig.canvas.get_renderer())


def _legend_outside(ax):
    """True when the legend of `ax` shares no area with the axes' data area."""
    legend = ax.get_legend()
    assert legend is not None, "no legend"
    fig = ax.figure
    box, data = _extent(legend, fig), _extent(ax.patch, fig)
    return box.x0 >= data.x1 or box.x1 <= data.x0 or box.y0 >= data.y1 or box.y1 <= data.y0


# ------------------------------------------------------------------------------ wrapped phases

def test_break_wraps_inserts_a_break_at_each_wrap():
    t = [0.0, 1.0, 2.0, 3.0]
    y = [3.0, -3.0, -2.9, 3.1]  # steps -6.0, +0.1, +6.0: wraps after samples 0 and 2
    tb, yb = common_plots.break_wraps(t, y)
    np.testing.assert_array_equal(tb, [0.0, 0.5, 1.0, 2.0, 2.5, 3.0])
    np.testing.assert_array_equal(yb, [3.0, np.nan, -3.0, -2.9, np.nan, 3.1])


def test_break_wraps_leaves_a_smooth_trace_alone():
    t = np.linspace(0, 1, 50)
    y = np.sin(t)
    tb, yb = common_plots.break_wraps(t, y)
    np.testing.assert_array_equal(tb, t)
    np.testing.assert_array_equal(yb, y)


def test_phase_error_draws_no_line_across_the_axes():
    t = np.arange(0, 4, 0.01)
    phi = 2 * np.pi * 1.5 * t  # 0.5 Hz slip: the error wraps through +-pi twice in 4 s
    theta = 2 * np.pi * 1.0 * t
    ax = rhythm_plots.phase_error(t, phi, theta)
    x, y = ax.get_lines()[0].get_data()
    assert np.isnan(y).sum() == 2
    finite = np.isfinite(y[:-1]) & np.isfinite(y[1:])
    assert np.all(np.abs(np.diff(y))[finite] <= np.pi)
    assert np.all(np.diff(x) > 0)
    assert "(rad)" in ax.get_ylabel()


# ------------------------------------------------------------------------------ Fig. 8

def _grf_trace(dt=0.002, seconds=6.0, freq=1.5):
    t = np.arange(int(seconds / dt)) * dt
    phase = np.mod(t * freq, 1.0)
    return np.where(phase < 0.5, 0.8 * np.clip(np.sin(np.pi * phase / 0.5), 0, 1) ** 0.3, 0.0), t


def test_fig8_music_and_kinematic_beats_each_have_their_own_row():
    dt = 0.002
    grf, _ = _grf_trace(dt)
    from mw_lib.evaluation import metrics as analysis

    kin = analysis.kinematic_beats(grf, dt)
    ax = rhythm_plots.beat_alignment(grf, dt, kin.copy(), 1.0, 4.0)  # every beat coincident
    rows = {}
    for line in ax.get_lines():
        if line.get_label() in ("music beat", r"kinematic beat (peak of $G_{RF}$)"):
            rows[line.get_label()] = np.unique(line.get_ydata())
    assert len(rows) == 2
    (ym,), (yk,) = rows["music beat"], rows[r"kinematic beat (peak of $G_{RF}$)"]
    assert ym != yk and min(ym, yk) > grf.max()
    assert ax.get_ylim()[1] > max(ym, yk)
    assert _legend_outside(ax)
    assert "body weights" in ax.get_ylabel()


# ------------------------------------------------------------------------------ learning curves

def _progress(n=400, total=800_000):
    import pandas as pd

    x = np.linspace(0, total, n)
    return pd.DataFrame({"time/total_timesteps": x, "reward/rhythm": np.tanh(x / 1e5),
                         "reward/reward1": 0.1 * np.tanh(x / 1e5), "rollout/ep_len_mean": 200 - 0 * x})


def _tick_labels_overlap(ax):
    fig = ax.figure
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(r) for t in ax.get_xticklabels() if t.get_text() and t.get_visible()]
    lo, hi = ax.get_xlim()
    boxes = [b for b, tick in zip(boxes, ax.get_xticks()) if lo <= tick <= hi]
    return any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


def test_high_level_learning_curves_ticks_apart_legend_outside_axes_labelled():
    axes = rhythm_plots.learning_curves({"rhythm": _progress(), "reward1": _progress()})
    for ax in axes:
        assert not _tick_labels_overlap(ax)
        assert ax.get_ylabel() and "millions" in ax.get_xlabel()
    assert _legend_outside(axes[-1])


def test_low_level_learning_curves_ticks_apart_and_labelled():
    from mw_lib.plots import low_level as low_level_plots

    p = _progress(total=4_000_000)
    p["rollout/ep_rew_mean"] = p["reward/rhythm"]
    p["reward/tracking_lin_vel"] = p["reward/rhythm"]
    p["reward/stance_grf"] = p["reward/swing_grf"] = p["reward/rhythm"]
    axes = low_level_plots.learning_curves(p)
    for ax in axes:
        assert not _tick_labels_overlap(ax)
        assert ax.get_ylabel()


# ------------------------------------------------------------------------------ Fig. 4 and Fig. 2

def test_fig4_math_is_mathtext():
    fig = oscillator_plots.oscillator_loop_figure()
    ax_a, ax_b, ax_c = fig.axes[:3]
    assert "$" in ax_c.get_xlabel() and r"\phi" in ax_c.get_xlabel()
    assert r"$\dot\phi" in ax_c.get_ylabel()
    assert all("$" in t.get_text() for t in ax_c.get_xticklabels())
    assert all("$G$" in t.get_text() for t in ax_c.get_legend().get_texts())
    colorbar_label = fig.axes[3].get_ylabel()
    assert r"\sigma" in colorbar_label and "$" in colorbar_label
    assert "$G$" in ax_b.get_title()
    for ax in (ax_a, ax_b):  # the ring labels: no plain "pi"
        for text in ax.texts:
            assert "pi" not in text.get_text().replace(r"\pi", "")
    assert _legend_outside(ax_c)


def test_fig2_legend_off_the_peaks():
    from mw_lib.music.features import MusicFeatures

    beats = np.arange(0.5, 8.0, 0.5)
    env = np.zeros(800, np.float32)
    env[(beats * 100).astype(int)] = 1.0
    feats = MusicFeatures.from_beats(env, beats)
    ax = feats.plot(start_s=1.0, seconds=3.0)
    assert _legend_outside(ax)


# ------------------------------------------------------------------------------ other figures

def test_grf_and_realtime_legends_outside():
    from mw_lib.plots import grf as grf_plots
    from mw_lib.realtime import plots as rt_plots

    t = np.arange(0, 2, 0.01)
    g = np.clip(np.sin(2 * np.pi * 2 * t[:, None] + np.arange(4)), 0, 1)
    axes = grf_plots.prediction_trace({"t": t, "g_sim": g, "g_pred": 0.9 * g})
    assert _legend_outside(axes[0])
    assert all("$G_{" in ax.get_ylabel() for ax in axes)
    rows = [{"freq_hz_cmd": f, "deviation_mean_hz": 0.01, "deviation_var": 1e-4, "fell": False}
            for f in (1.5, 2.0)]
    assert _legend_outside(grf_plots.deviation_by_source({"sim": rows, "constant": rows}))
    timing = {name: {"median_s": 1e-3, "p99_s": 2e-3, "budget_s": 1e-2}
              for name, _ in rt_plots.TIMING_COMPONENTS}
    assert _legend_outside(rt_plots.plot_timing(timing))


def test_oscillator_trot_legends_outside():
    t = np.arange(0, 2, 0.01)
    phi = np.mod(2 * np.pi * 2 * t[:, None] + np.array([0, np.pi, np.pi, 0]), 2 * np.pi)
    g = np.clip(np.sin(phi), 0, 1)
    fig = oscillator_plots.trot_figure([("a", t, phi, g), ("b", t, phi, g)], cycles_shown=2)
    for ax in fig.axes:
        if ax.get_legend() is not None:
            assert _legend_outside(ax)


# ------------------------------------------------------------------------------ Fig. 3

def test_ring_label_radii_separate_close_neighbours():
    phi = [1.98, 4.80, 5.02, 2.19]  # RF and LH 0.21 rad apart, LF and RH 0.22 rad apart
    np.testing.assert_allclose(report_figures.ring_label_radii(phi), [0.72, 0.72, 0.48, 0.48])
    np.testing.assert_allclose(report_figures.ring_label_radii([6.2, 0.1]), [0.72, 0.48])  # across 0
    np.testing.assert_allclose(report_figures.ring_label_radii([0.0, 3.0]), [0.72, 0.72])


def _fig3_snapshot():
    from mw_lib.tasks import phase_modulation as pm

    phi = np.array([1.98, 4.80, 5.02, 2.19])
    s = {"track": "mJS4", "t_s": 6.35, "high_step": 127, "theta": 3.15, "theta_shift": -1.16, "phi": phi,
         "grf": np.array([0.0, 0.70, 0.65, 0.0]), "f_m_hz": 1.99, "omega_m": 12.531, "delta_omega": -0.007,
         "omega_tilde": 12.524, "qpos": np.zeros(19), "base_height_m": 0.287, "speed_x_mps": 0.79,
         "controller": report_figures.HIERARCHICAL}
    s["high_obs"] = pm.modulator_observation(np.array([s["f_m_hz"]]), np.array([s["theta"] + s["theta_shift"]]),
                                             phi[None])[0]
    return s


def test_fig3_no_two_texts_collide():
    fig = report_figures.fig3_hierarchy(_fig3_snapshot(), np.zeros((24, 32, 3)))
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    texts = [t for t in fig.axes[0].texts if t.get_text().strip()]
    boxes = [t.get_window_extent(r) for t in texts]
    clashes = [(texts[i].get_text(), texts[j].get_text()) for i in range(len(boxes))
               for j in range(i + 1, len(boxes)) if boxes[i].overlaps(boxes[j])]
    assert not clashes

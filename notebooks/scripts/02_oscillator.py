# %% [markdown]
# # 02 · The GRF-feedback phase oscillators
#
# The four decentralized oscillators of the paper (eq. 5-7, DESIGN.md section 2) on their own, without a robot:
#
#     dphi_i/dt = omega_tilde - sigma * G_i * (cos phi_i + xi)
#
# This notebook draws the paper's Fig. 4 (the phase ring: swing and stance halves, and where the feedback term speeds
# the phase up at landing and slows it down at lift-off), then phase portraits: free-running oscillators at several
# stepping frequencies, the stand mode converging to 3 pi / 2, and the walk mode driven by a toy contact model
# (`mw_lib.oscillator.toy_contact_grf`) from the M-based initial phases and from a start without initial-phase
# intervention. All logic is in `mw_lib/oscillator.py` (plots in `mw_lib/oscillator_plots.py`); the checks with
# hand-computed numbers are in `tests/test_oscillator.py`.
#
# Produces `results/figures/fig4_oscillator_loop.png`, `oscillator_free_running.png`, `oscillator_stand.png`,
# `oscillator_trot.png` and the metrics `results/metrics/02_oscillator.json`.

# %% tags=["parameters"]
SMOKE = False
# Stepping frequencies of the free-running portraits (Hz).
FREQS_HZ = [1.0, 2.0, 3.0, 4.0]
# Simulated seconds of the free-running portraits, the stand mode and the walk mode.
FREE_SECONDS = 2.0
STAND_SECONDS = 20.0
TROT_SECONDS = 20.0
# Commanded stepping frequency of the walk-mode runs (Hz) and the physics step at which G is sampled (s).
TROT_FREQ_HZ = 2.0
PHYSICS_DT = 0.002
SEED = 0

# %%
import json
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import display

from mw_lib import oscillator as osc
from mw_lib import oscillator_plots as plots
from mw_lib.runner import output_dir, record_metrics

if SMOKE:
    FREQS_HZ, FREE_SECONDS, STAND_SECONDS, TROT_SECONDS = FREQS_HZ[:2], 1.0, 8.0, 4.0
OUT = output_dir(SMOKE)
FIG_DIR = OUT / "figures"
FIG_DIR.mkdir(parents=True, exist_ok=True)
rng = np.random.default_rng(SEED)
metrics = {"smoke": SMOKE}

def save(fig, name):
    fig.savefig(FIG_DIR / name, dpi=120, bbox_inches="tight")
    display(fig)
    plt.close(fig)
print("figures ->", FIG_DIR)

# %% [markdown]
# ## The oscillator loop (paper Fig. 4)
#
# Swing is phi in [0, pi), stance [pi, 2 pi); the RF leg's peak ground force belongs at 3 pi / 2. In walk mode
# (sigma = 2 pi, xi = 0) a loaded leg feels -sigma G cos phi: on the left half of the ring (pi/2 .. 3pi/2, cos < 0)
# the phase is pushed forward, so a leg that touches down early is carried quickly into stance; on the right half
# (3pi/2 .. pi/2) it is held back, so a leg still carrying load at the end of stance delays its lift-off until
# another leg takes the weight. Panel (c) shows that a leg without load (G = 0) turns at exactly omega, and that
# with G >= omega / sigma = f (in Hz, G being at most 1, so only for f <= 1 Hz) the phase can stop in late stance.

# %%
save(plots.oscillator_loop_figure(freq_hz=2.0), "fig4_oscillator_loop.png")

# %% [markdown]
# ## Free-running oscillators
#
# With G = 0 every oscillator is a clock, phi = omega t. With the feedback-free constant G = 0.25 (the deployment
# mode without force sensing) the rate is modulated over the ring but the period only changes a little; it is the
# integral of dphi / (omega - sigma G cos phi), which `tests/test_oscillator.py` checks against `scipy.integrate.quad`.

# %%
save(plots.free_running_figure(FREQS_HZ, FREE_SECONDS, physics_dt=PHYSICS_DT), "oscillator_free_running.png")
from scipy.integrate import quad
for f in FREQS_HZ:
    w = 2 * np.pi * f
    period = quad(lambda p: 1 / (w - osc.WALK_SIGMA * osc.CONSTANT_G * np.cos(p)), 0, 2 * np.pi)[0]
    print(f"f = {f:g} Hz: period with G = 0.25 is {period:.4f} s (1/f = {1 / f:.4f} s), "
          f"effective frequency {1 / period:.3f} Hz")
    metrics[f"constant_g_freq_hz_at_{f:g}"] = 1 / period

# %% [markdown]
# ## Stand mode converges to 3 pi / 2
#
# For |v_x| <= 0.5 m/s the parameters are omega_tilde = 1, sigma = 4, xi = 1. A robot standing on four feet puts a
# quarter of its weight on each, G = 0.25, and then dphi/dt = 1 - (cos phi + 1) = -cos phi: a stable zero at exactly
# 3 pi / 2 (mid stance), whatever the start. With unequal loads a leg settles elsewhere on the stance half (right panel,
# `osc.stable_phase`); with less than 1/8 of the weight it keeps turning slowly.

# %%
n_runs = 8
omega, sigma, xi = osc.mode_parameters(np.zeros(n_runs), 0.0)
phi0 = np.tile(np.linspace(0.1, 2 * np.pi - 0.1, n_runs)[:, None], (1, 4))
t, phi, _ = osc.rollout(phi0, omega, sigma, xi, STAND_SECONDS, grf=0.25, physics_dt=PHYSICS_DT)
save(plots.stand_figure(t, phi[:, :, 0]), "oscillator_stand.png")
err = np.abs(np.angle(np.exp(1j * (phi[-1] - 1.5 * np.pi))))
metrics["stand_final_error_rad"] = float(err.max())
print(f"after {STAND_SECONDS:g} s the largest distance from 3 pi / 2 is {err.max():.2e} rad")

# %% [markdown]
# ## Walk mode: GRF feedback and the M-based start
#
# The toy contact model loads a leg during its stance (s_i = max(0, -sin phi_i)); a leg balances the body best with
# its diagonal partner, so its share is w_i = s_i (s_diagonal + 0.3), and the body weight is spread over the stance
# legs, G_i = w_i / max(sum w, 0.5). It is not physics, only enough load sharing for the feedback to act on.
#
# Two starts at f = TROT_FREQ_HZ: the paper's M-based initial phases (the diagonal pair with less load at pi / 2, the
# other at 3 pi / 2, here with load on LF + RH heavier, so M = {RF, LH}), which is a trot from the first step; and all
# four legs at 3 pi / 2 with a little noise, as after standing without an initial-phase intervention, where the legs
# start in phase (pronk-like) and the feedback has to separate the pairs.

# %%
vx = np.full(2, 0.8)
forces = np.array([[10.0, 30.0, 30.0, 10.0]] * 2)
phi0 = osc.initial_phases(vx, forces)
phi0[1] = 1.5 * np.pi + rng.normal(0.0, 0.05, 4)
print("M-based initial phases / pi:", np.round(phi0[0] / np.pi, 3))
omega, sigma, xi = osc.mode_parameters(vx, 2 * np.pi * TROT_FREQ_HZ)
t, phi, g = osc.rollout(phi0, omega, sigma, xi, TROT_SECONDS, physics_dt=PHYSICS_DT)
runs = [("M-based initial phases", t, phi[:, 0], g[:, 0]),
        ("all legs at 3 pi / 2 (no initial-phase intervention)", t, phi[:, 1], g[:, 1])]
save(plots.trot_figure(runs, freq_hz=TROT_FREQ_HZ), "oscillator_trot.png")


# %% [markdown]
# How close each run is to a trot: the diagonal error is the largest distance of LH from RF and of RH from LF
# (0 when diagonal pairs move together), the pair offset the phase of LF relative to RF (pi in a trot).

# %%
def trot_error(phi):
    rel = osc.relative_phases(phi)
    d = lambda x: np.abs(np.angle(np.exp(1j * x)))
    return np.maximum(d(rel[..., 3]), d(rel[..., 2] - rel[..., 1])), rel[..., 1]

for k, name in enumerate(["m_based", "no_intervention"]):
    diag, pair = trot_error(phi[:, k])
    separated = np.flatnonzero(np.abs(np.angle(np.exp(1j * (pair - np.pi)))) < 0.25 * np.pi)
    t_sep = float(t[separated[0]]) if separated.size else float("nan")
    metrics[f"trot_{name}_final_diagonal_error_rad"] = float(diag[-1])
    metrics[f"trot_{name}_final_pair_offset_rad"] = float(pair[-1])
    metrics[f"trot_{name}_time_pairs_within_quarter_pi_of_antiphase_s"] = t_sep
    print(f"{name:16s} diagonal error {diag[-1]:.3f} rad, pair offset {pair[-1] / np.pi:.3f} pi, "
          f"pairs within pi/4 of anti-phase after {t_sep:.2f} s")

# %% [markdown]
# The M-based start is a trot at once and the feedback holds it (the pair offset drifts only slowly away from pi
# in this toy model, more at low f); the in-phase start needs the feedback to split the legs into diagonal pairs and
# then to push the pairs apart, which takes several cycles. This is the paper's argument for the initial phases:
# without them the gait begins as a bound or pronk and converges only after seconds.
#
# The metrics below are recorded for the smoke test to read back.

# %%
path = record_metrics("02_oscillator", metrics, SMOKE)
print(path)
print(json.dumps(metrics, indent=1))

# %% [markdown]
# ## What this shows
#
# Printed from the metrics computed above: the oscillator equations integrated on their own, with
# a constant G, the stand-mode load and the toy contact model (no robot, no physics).

# %%
effective = {f: metrics[f"constant_g_freq_hz_at_{f:g}"] for f in FREQS_HZ}
worst_f = max(effective, key=lambda f: abs(effective[f] - f))
print(f"- Free running with the constant G = {osc.CONSTANT_G:g}: over f = {', '.join(f'{f:g}' for f in FREQS_HZ)} Hz "
      f"the effective frequency (1 / integrated period) is at most {abs(effective[worst_f] - worst_f):.3f} Hz "
      f"from the command (at {worst_f:g} Hz: {effective[worst_f]:.3f} Hz).")
print(f"- Stand mode, {n_runs} starts spread over the ring, G = 0.25 on every leg: after {STAND_SECONDS:g} s the "
      f"largest distance from 3 pi / 2 is {metrics['stand_final_error_rad']:.1e} rad.")
for name, label in (("m_based", "M-based initial phases"), ("no_intervention", "all legs near 3 pi / 2")):
    t_sep = metrics[f"trot_{name}_time_pairs_within_quarter_pi_of_antiphase_s"]
    when = f"first within pi/4 of anti-phase at {t_sep:.2f} s" if np.isfinite(t_sep) else \
        f"never within pi/4 of anti-phase in {TROT_SECONDS:g} s"
    print(f"- Walk mode (toy contact model, f = {TROT_FREQ_HZ:g} Hz), {label}: after {TROT_SECONDS:g} s the diagonal "
          f"error is {metrics[f'trot_{name}_final_diagonal_error_rad']:.3f} rad and the pair offset "
          f"{metrics[f'trot_{name}_final_pair_offset_rad'] / np.pi:.3f} pi; the pairs were {when}.")

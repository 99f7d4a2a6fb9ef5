"""The paper's numbers, typed in once, each with where the paper states it. Everything else in
the repository that needs one of them imports it from here (the report's verdicts, the test
protocols, the stand-ins' tempos, notebook 07's Table I)."""

# Section IV-A, Fig. 6(b): "average frequency deviations less than 0.05 and variance under 0.01
# for all tested frequencies" (v = 0.8 m/s, f = 1.5 ... 4.0 Hz).
FREQ_DEV_MEAN_HZ = 0.05
FREQ_DEV_VAR = 0.01
TEST_FREQS_HZ = (1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
# Sections IV-A and IV-B: every experiment walks at V_cmd = 0.8 m/s.
TEST_VX_MPS = 0.8
# Table I: (dt_max s, sigma(omega_tilde) rad/s) per track and reward.
TABLE1 = {
    ("mLO1", "rhythm"): (0.06, 0.045), ("mLO1", "reward1"): (0.45, 1.925),
    ("mLO1", "reward2"): (0.23, 0.707),
    ("mJS4", "rhythm"): (0.01, 0.040), ("mJS4", "reward1"): (0.04, 3.832),
    ("mJS4", "reward2"): (0.08, 0.782),
    ("mJB1", "rhythm"): (0.03, 0.043), ("mJB1", "reward1"): (0.05, 2.911),
    ("mJB1", "reward2"): (0.06, 1.172),
}
# Table I's tracks and their tempos (BPM, AIST++ mLO1, mJS4, mJB1).
TABLE1_BPM = {"mLO1": 89.6, "mJS4": 120.0, "mJB1": 181.8}
# The paper's three tracks (Table I, Fig. 8), in its order: their stand-ins are held out of the
# modulator's training (`mw_lib.music.training_music`).
TABLE1_IDS = ("mLO1", "mJS4", "mJB1")
# Section IV-C: oscillators 1000 Hz, low level and GRF estimator 100 Hz, high level 20 Hz.
RATES_HZ = {"oscillator": 1000, "low_level": 100, "high_level": 20}

# The same numbers as one dict (the report's view).
PAPER = {"freq_dev_mean_hz": FREQ_DEV_MEAN_HZ, "freq_dev_var": FREQ_DEV_VAR,
         "freqs_hz": TEST_FREQS_HZ, "vx_mps": TEST_VX_MPS, "table1": TABLE1,
         "table1_bpm": TABLE1_BPM, "rates_hz": RATES_HZ}

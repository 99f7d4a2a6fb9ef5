"""The thresholds that turn a comparison of ours with the paper into a verdict, each with its reason
(the paper's own numbers are in mw_lib.paper)."""

# Fig. 6 "close": the paper's bounds missed at one frequency at most, or every |mean| under twice
# the paper's bound.
FREQ_CLOSE_FACTOR = 2.0
# Fig. 7: the base-height range must fall with f: Spearman correlation of range against f at most
# this (reproduced); any negative correlation is "close".
BASE_HEIGHT_RHO = -0.9
# Fig. 5 / Fig. 1: two gaits are "distinct" when their strides (Fig. 5) or step frequencies
# (Fig. 1) differ by at least this factor.
DISTINCT_GAIT_RATIO = 1.5
# Table I, dt_max: ours within this of the paper's value is reproduced (two frames of the paper's
# 100-fps music grid, on which its own dt are quantized).
DT_MAX_TOL_S = 0.02
# ... within this absolute bound is close (the paper: "all three rewards achieved strong beat
# synchronization with low time difference"; a tenth of a second is a sixteenth note at 150 BPM).
DT_MAX_CLOSE_S = 0.1
# Table I, sigma(omega_tilde): ours within this of the paper's (rad/s) is reproduced ...
OMEGA_STD_TOL = 0.02
# ... under this is close (still 7x below the smallest sigma of the paper's ablation rewards).
OMEGA_STD_CLOSE = 0.1
# Table I ranking: the rhythm reward's dt_max may exceed another reward's by this much and still
# count as "best" (one frame of the 100-fps grid).
RANK_DT_TOL_S = 0.01
# Table I, the ablation rewards' sigma(omega_tilde) (0.707-3.832 rad/s in the paper): ours inside that
# span widened by this share is reproduced (the paper's own values spread over a factor 5) ...
ABLATION_OMEGA_REL_TOL = 0.1
# ... at least this many times the rhythm reward's on the same track is close (the qualitative
# claim, "greater frequency adjustments"; the paper's ratios are 16-96).
ABLATION_OMEGA_FACTOR = 2.0
# Fig. 8: beat F-measure (mir_eval, 70 ms) of the rhythm controller on mLO1 and mJS4.
FIG8_F_REPRODUCED = 0.9
FIG8_F_CLOSE = 0.7
# Fig. 9: share of beats whose lamp flash (+-50 ms) meets an RF kinematic beat.
FIG9_SHARE_REPRODUCED = 0.9
FIG9_SHARE_CLOSE = 0.5
# Real time: the loop keeps up when the real-time factor is at least this and at most this share
# of ticks miss their deadline.
REAL_TIME_FACTOR_MIN = 0.99
DEADLINE_MISS_SHARE_MAX = 0.01
# Fig. 2: beat tracking on the stand-ins (known beats): mir_eval F-measure of our offline tracker.
BEAT_F_REPRODUCED = 0.95
BEAT_F_CLOSE = 0.8
# Fig. 4: the stand-mode oscillators converge to 3 pi / 2 within this (rad); the feedback-free
# oscillator (G = 0.25) runs at sqrt(f^2 - (sigma G / 2 pi)^2) within this (Hz).
STAND_ERROR_RAD = 1e-3
CONSTANT_G_FREQ_TOL_HZ = 0.01

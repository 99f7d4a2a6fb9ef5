"""The real-time controller (mw_lib/realtime, paper section IV-C): clocks and rates, the audio
stream's latency model, latency compensation, underrun and silence, TorchScript, the bridge."""

import logging
import time

import numpy as np
import pytest

from mw_lib import rhythm
from mw_lib.errors import MwError, ObservationError
from mw_lib.policies.registry import low_level_dir
from mw_lib.realtime import RealtimeConfig, RealtimeController, SimClock, WallClock, run_realtime
from mw_lib.realtime import bridge
from mw_lib.realtime.audio import FileStream, ThreadedFileStream
from mw_lib.realtime.music import follow

LOW_LEVEL = low_level_dir("sim") / "policy.zip"
needs_low_level = pytest.mark.skipif(
    not LOW_LEVEL.exists(), reason=f"no shipped low-level policy ({LOW_LEVEL} missing; notebook 03)")
HIGH_LEVEL = rhythm.HIGH_LEVEL_DIRS["rhythm"] / "policy.zip"
needs_high_level = pytest.mark.skipif(
    not HIGH_LEVEL.exists(), reason=f"the rhythm modulator is not shipped yet ({HIGH_LEVEL} missing; "
                                    "notebook 06)")
RESULT_KEYS = ("tempo_bpm", "freq_hz", "fold", "dt_max_s", "dt_mean_s", "beat_f_measure",
               "omega_std", "fell", "music_beats", "kinematic_beats", "timing", "audio")


@pytest.fixture(scope="module")
def low_policy():
    if not LOW_LEVEL.exists():
        pytest.skip(f"no shipped low-level policy ({LOW_LEVEL} missing)")
    from mw_lib.policies.registry import load_low_level

    return load_low_level("sim")


@pytest.fixture(scope="module")
def track():
    """A clean 120-BPM synthesized track (15 s) and its true beats."""
    from mw_lib.music import synthesize_track

    audio, sr, beats = synthesize_track(120.0, 15.0, seed=3, style="house")
    return audio, sr, beats


def _run(track, low_policy, seconds, **kwargs):
    audio, sr, beats = track
    return run_realtime(audio, sr, seconds=seconds, clock="sim", high_policy=rhythm.ZeroModulator(),
                        low_policy=low_policy, reference_beats=beats, **kwargs)


# --- clocks and rates ---------------------------------------------------------------------------

def test_sim_clock_never_sleeps_and_never_goes_back():
    clock = SimClock()
    clock.start()
    tic = time.perf_counter()
    clock.sleep_until(100.0)
    assert clock.now() == 100.0 and time.perf_counter() - tic < 0.01
    clock.sleep_until(50.0)  # in the past: returns at once, time stays
    assert clock.now() == 100.0
    with pytest.raises(ValueError):
        clock.advance(-1.0)
    wall = WallClock()
    wall.start()
    wall.sleep_until(0.02)
    assert 0.02 <= wall.now() < 0.2


@needs_low_level
def test_rates_hold_exactly_on_the_simulated_clock(track, low_policy):
    out = _run(track, low_policy, seconds=5.0, return_traces=True)
    t = out["timing"]
    assert t["ticks"] == 500 and t["high_level_ticks"] == 100
    assert t["physics_steps"] == 2500 and t["oscillator_substeps"] == 5000  # 1 kHz
    assert t["low_level"]["count"] == 500 and t["env_step"]["count"] == 500  # 100 Hz
    assert t["high_level"]["count"] == 100  # 20 Hz
    assert t["deadline_misses"] == 0 and t["lag_max_s"] == 0.0
    # The high level infers every 50 ms once the tracker has a tempo (after 3 s of audio). The
    # block that completes 3 s arrives at 3.00 s; its second 10-ms piece reaches the tracker in
    # the next tick (spread_blocks), so the robot walks from 3.01 s.
    assert out["walk_start_s"] == pytest.approx(3.01)
    assert np.allclose(np.diff(out["traces"]["query_now"]), 0.05)
    assert t["high_level_inferences"] == 39  # the 20-Hz ticks from 3.05 s to 4.95 s
    assert t["audio_blocks"] == 249  # 20-ms blocks; the 250th arrives at 5.00 s, after the last tick
    assert t["audio"]["count"] == 498  # the 249 blocks' 10-ms pieces, one pushed per tick
    for key in RESULT_KEYS:
        assert key in out, key


@needs_low_level
def test_whole_blocks_reach_the_tracker_in_the_tick_they_arrive(track, low_policy):
    out = _run(track, low_policy, seconds=3.5, spread_blocks=False)
    t = out["timing"]
    assert out["walk_start_s"] == pytest.approx(3.0)
    assert t["audio"]["count"] == t["audio_blocks"] == 174  # one push per block, no tick idle
    assert t["audio"]["rate_hz"] == pytest.approx(50.0)


@needs_low_level
def test_a_simulated_run_is_deterministic(track, low_policy):
    a = _run(track, low_policy, seconds=3.5, return_traces=True)
    b = _run(track, low_policy, seconds=3.5, return_traces=True)
    assert np.array_equal(a["traces"]["grf_rf"], b["traces"]["grf_rf"])
    assert np.array_equal(a["traces"]["theta"], b["traces"]["theta"])


# --- the audio stream and latency compensation --------------------------------------------------

def test_file_stream_stamps_blocks_late_by_the_latency(track):
    audio, sr, _ = track
    stream = FileStream(audio, sr, block_s=0.02, latency_s=0.05, dropouts=[(1.0, 1.1)])
    stream.start(SimClock())
    assert stream.poll(0.069) == []  # block 0 (music 0-20 ms) arrives at 20 + 50 ms
    first = stream.poll(0.07)
    assert len(first) == 1 and first[0].t_start_s == pytest.approx(0.05)
    blocks = stream.poll(2.0)
    starts = np.array([b.t_start_s for b in blocks]) - 0.05
    assert not np.any((starts >= 1.0 - 1e-9) & (starts < 1.1 - 1e-9))  # the dropout
    assert stream.dropped == 5
    with pytest.raises(MwError, match="wall clock"):
        ThreadedFileStream(audio, sr).start(SimClock())


def test_threaded_stream_delivers_the_same_blocks_on_the_wall_clock(track):
    audio, sr, _ = track
    clock = WallClock()
    stream = ThreadedFileStream(audio[: sr // 4], sr, block_s=0.02, latency_s=0.03)
    clock.start()
    stream.start(clock)
    try:
        clock.sleep_until(0.4)
        blocks = stream.poll(clock.now())
    finally:
        stream.close()
    reference = FileStream(audio[: sr // 4], sr, block_s=0.02, latency_s=0.03)
    reference.start(SimClock())
    expected = reference.poll(10.0)
    assert [b.t_start_s for b in blocks] == [b.t_start_s for b in expected]
    assert all(b.arrival_s >= e.arrival_s - 1e-6 for b, e in zip(blocks, expected))
    assert stream.finished


def _follow(track, latency_s, compensate, seconds=8.0):
    """The follower alone on the track (simulated clock): (follower, [(now, query) at 20 Hz])."""
    audio, sr, _ = track
    return follow(audio, sr, seconds, latency_s=latency_s, compensate=compensate)


@pytest.mark.parametrize("latency_s, tol, tempo_tol", [(0.05, 1e-9, 1e-9), (0.1, 1e-3, 0.05)])
def test_compensation_is_exact_for_a_known_latency(track, latency_s, tol, tempo_tol):
    """With the latency added back, the phase used equals the undelayed stream's phase (from the
    same estimate: the one made with the music heard up to now - latency), for every inference.

    0.05 s is exact to float rounding; at 0.1 s the tracker's update schedule (times relative to
    its first block's stamp) rounds one estimate a block later on the shifted time axis, which
    moves the tempo by < 0.05 BPM and the phase by < 1e-3 rad (< 0.1 ms)."""
    undelayed, _ = _follow(track, 0.0, True)
    _, queries = _follow(track, latency_s, True)
    assert len(queries) > 80
    for now, q in queries:
        ref = undelayed.query_estimate(undelayed._estimate_index(now - latency_s), now)
        assert abs(np.angle(np.exp(1j * (q.theta - ref.theta)))) < tol
        assert q.tempo_bpm == pytest.approx(ref.tempo_bpm, abs=tempo_tol)


def test_without_compensation_the_phase_lags_by_the_latency(track):
    from mw_lib.music.features import beat_phase

    _, _, beats = track
    lags = {}
    for compensate in (True, False):
        _, queries = _follow(track, 0.1, compensate)
        now = np.array([n for n, _ in queries if n >= 4.0])
        theta = np.array([q.theta for n, q in queries if n >= 4.0])
        err = np.angle(np.exp(1j * (theta - beat_phase(beats, now))))
        lags[compensate] = -np.mean(err) / (2 * np.pi * 2.0)  # 120 BPM: 2 Hz
    # Uncompensated, the phase lags by the latency more than compensated; compensated, what is
    # left is the tracker's own bias on this synthetic track (the neural tracker's beats land
    # 10-15 ms early on the synthesizer's kicks; -2.5 ms on the validation music).
    assert lags[False] - lags[True] == pytest.approx(0.1, abs=0.005)
    assert abs(lags[True]) < 0.02


@needs_low_level
def test_controller_reports_the_phase_error_with_and_without_compensation(track, low_policy):
    on = _run(track, low_policy, seconds=7.0, latency_s=0.08, compensate=True, warmup_s=1.0)
    off = _run(track, low_policy, seconds=7.0, latency_s=0.08, compensate=False, warmup_s=1.0)
    # Compensated: the tracker's own bias on this track only (< 20 ms); uncompensated: 80 ms more.
    assert abs(on["music_phase_error_signed_s"]) < 0.02
    assert on["music_phase_error_signed_s"] - off["music_phase_error_signed_s"] == pytest.approx(0.08, abs=0.008)
    assert on["latency_s"] == 0.08 and on["compensate"] and not off["compensate"]


class RecordingModulator:
    """delta_omega = 0, keeping the observations it was given; trained with a footfall table."""

    sidecar = {"modulation_config": {"kinematic_phase_hz": [1.0, 4.0], "kinematic_phase_rad": [3.5, 3.5],
                                     "delta_omega_max": 1.5}}

    def __init__(self):
        self.observations = []

    def __call__(self, obs):
        self.observations.append(np.array(obs, copy=True))
        return np.zeros((len(obs), 1))


@needs_low_level
def test_modulator_observes_the_calibrated_phase_as_in_training(track, low_policy):
    from mw_lib.tasks import phase_modulation as pm

    high = RecordingModulator()
    audio, sr, beats = track
    out = run_realtime(audio, sr, seconds=4.0, clock="sim", high_policy=high, low_policy=low_policy,
                       reference_beats=beats, return_traces=True)
    obs = np.concatenate(high.observations)
    theta_obs = np.arctan2(obs[:, pm.observation_index("music_phase")][:, 1],
                           obs[:, pm.observation_index("music_phase")][:, 0])
    expected = out["traces"]["theta"] + (3.5 - 1.5 * np.pi)
    # Walking from 3.01 s (the spread block), the 20-Hz inferences at 3.05 .. 3.95 s.
    assert obs.shape == (19, 11) and np.allclose(np.angle(np.exp(1j * (theta_obs - expected))), 0, atol=1e-9)
    f = out["traces"]["step_freq_hz"]
    assert np.allclose(obs[:, 0], pm.scale_step_frequency(f))


class ConstantModulator:
    """Always commands the bound; trained (its sidecar says) with the 0.25-s delta_omega filter."""

    sidecar = {"modulation_config": {"delta_omega_max": 2.0, "delta_omega_filter_s": 0.25}}

    def __call__(self, obs):
        return np.ones((len(obs), 1))


@needs_low_level
def test_controller_low_passes_delta_omega_as_in_training(track, low_policy):
    from mw_lib.tasks import phase_modulation as pm

    audio, sr, beats = track
    out = run_realtime(audio, sr, seconds=2.0, clock="sim", high_policy=ConstantModulator(),
                       low_policy=low_policy, reference_beats=beats, return_traces=True)
    delta = np.asarray(out["traces"]["delta_omega"])
    alpha = 1 - np.exp(-pm.HIGH_LEVEL_DT / 0.25)
    k = np.arange(1, len(delta) + 1)
    np.testing.assert_allclose(delta, 2.0 * (1 - (1 - alpha) ** k), rtol=1e-9)


# --- underrun and silence -----------------------------------------------------------------------

@needs_low_level
def test_underrun_walks_on_at_the_last_tempo_then_stands(track, low_policy, caplog):
    with caplog.at_level(logging.WARNING, logger="mw_lib.realtime"):
        out = _run(track, low_policy, seconds=10.0, dropouts=[(6.0, 100.0)], return_traces=True)
    kinds = [(e["kind"], e["state"]) for e in out["audio"]["events"]]
    assert kinds == [("walk", "ok"), ("underrun", "hold"), ("stand", "lost")]
    t_under = out["audio"]["events"][1]["t_s"]
    t_stand = out["audio"]["events"][2]["t_s"]
    assert 6.0 + 0.2 <= t_under <= 6.0 + 0.2 + 0.03  # no block for underrun_s
    assert t_stand == pytest.approx(t_under + 2.0, abs=0.011)  # hold_s of walking on
    assert out["audio"]["state"] == "lost"
    assert any("underrun" in m and "last tempo" in m for m in out["audio"]["messages"])
    assert any("underrun" in r.getMessage() for r in caplog.records)
    assert any("stands" in r.getMessage() for r in caplog.records)
    tr = out["traces"]
    vx = tr["vx_cmd"]
    t100 = np.arange(len(vx)) * 0.01
    assert np.all(vx[(t100 > 3.1) & (t100 < t_stand - 0.01)] > 0.5)  # walking through the hold
    assert np.all(vx[t100 > t_stand + 0.01] == 0.0)  # stand mode
    hold = (tr["query_now"] > t_under) & (tr["query_now"] < t_stand)
    assert hold.sum() >= 38 and np.ptp(tr["tempo_bpm"][hold]) == 0.0  # the last tempo, held


@needs_low_level
def test_silence_after_music_and_a_silent_stream(track, low_policy):
    audio, sr, beats = track
    quiet = audio.copy()
    quiet[int(6.0 * sr):] = 0.0
    out = run_realtime(quiet, sr, seconds=10.0, clock="sim", high_policy=rhythm.ZeroModulator(),
                       low_policy=low_policy, reference_beats=beats)
    kinds = [e["kind"] for e in out["audio"]["events"]]
    assert kinds == ["walk", "silence", "stand"]
    assert out["audio"]["events"][1]["t_s"] == pytest.approx(7.0, abs=0.05)  # silence_s = 1 s
    silent = run_realtime(np.zeros(8 * sr, np.float32), sr, seconds=8.0, clock="sim",
                          high_policy=rhythm.ZeroModulator(), low_policy=low_policy)
    assert [e["kind"] for e in silent["audio"]["events"]] == ["silence"]
    assert "silent" in silent["audio"]["messages"][0] and "stands" in silent["audio"]["messages"][0]
    assert silent["walk_start_s"] is None and silent["tempo_bpm"] is None
    assert silent["dt_max_s"] is None and "never walked" in silent["metrics_skipped"]
    assert silent["timing"]["high_level_inferences"] == 0 and not silent["fell"]


# --- TorchScript, wall clock, config ------------------------------------------------------------

@needs_low_level
def test_torchscript_networks_match_their_references(low_policy):
    from mw_lib.policies.grf_estimator import GrfEstimator
    from mw_lib.realtime.deploy import grf_estimator_torchscript, low_level_torchscript

    act = low_level_torchscript(low_policy)
    obs = np.random.default_rng(1).normal(size=(3, 53))
    assert np.allclose(act(obs), low_policy(obs), atol=1e-5)
    est = GrfEstimator()  # untrained weights: the export, not the estimate, is under test
    ts = grf_estimator_torchscript(est)
    x = np.random.default_rng(2).normal(size=(5, est.input_size))
    assert np.allclose(ts(x), est(x), atol=1e-5)
    assert ts.new_history(2).frames.shape == (2, est.history_steps, 28)


@needs_low_level
def test_wall_clock_run_reports_timing(track, low_policy):
    audio, sr, beats = track
    out = run_realtime(audio, sr, seconds=1.0, clock="wall", high_policy=rhythm.ZeroModulator(),
                       low_policy=low_policy, reference_beats=beats)
    t = out["timing"]
    assert out["clock"] == "wall" and out["stream"] == "ThreadedFileStream"
    # Never faster than real time; slower only with deadline misses (a loaded machine).
    assert 0.0 < t["real_time_factor"] <= 1.0 + 1e-3 and t["wall_seconds"] >= 1.0
    if t["real_time_factor"] < 0.99:
        assert t["deadline_misses"] > 0
    for name in ("oscillator", "low_level", "high_level", "env_step", "tick", "audio"):
        assert t[name]["p99_s"] is not None and t[name]["median_s"] <= t[name]["p99_s"], name
    assert t["tick"]["budget_s"] == 0.01 and t["high_level"]["budget_s"] == 0.05
    assert t["oscillator"]["budget_s"] == 0.001
    assert isinstance(t["deadline_misses"], int) and "load_average_1_5_15" in t["machine"]


def test_microphone_needs_sounddevice_and_the_wall_clock():
    with pytest.raises(MwError, match="wall clock"):
        run_realtime(None, 22050, clock="sim", stream="mic", high_policy=rhythm.ZeroModulator(),
                     low_policy=object())
    try:
        import sounddevice  # noqa: F401
    except ImportError:
        with pytest.raises(MwError, match="sounddevice"):
            run_realtime(None, 22050, clock="wall", stream="mic", high_policy=rhythm.ZeroModulator(),
                         low_policy=object())


def test_config_rejects_bad_values():
    with pytest.raises(MwError, match="latency_s"):
        RealtimeConfig(latency_s=-0.1)
    with pytest.raises(MwError, match="grf"):
        RealtimeConfig(grf="constant")
    with pytest.raises(MwError, match="sample rate"):
        run_realtime(np.zeros(100), None, clock="sim", high_policy=rhythm.ZeroModulator())
    with pytest.raises(MwError, match="'ours-lookback' or 'classic', got 'madmom'"):
        RealtimeConfig(tracker="madmom")


def test_music_follower_builds_the_tracker_it_is_named():
    from mw_lib.errors import TempoError
    from mw_lib.music.neural import OnlineLookbackTracker, OnlineNeuralTracker, online_tracker
    from mw_lib.realtime.music import MusicFollower

    shipped = type(online_tracker(22050))
    assert type(MusicFollower(22050).tracker) is shipped
    assert type(MusicFollower(22050, tracker="ours-causal").tracker) is OnlineNeuralTracker
    assert type(MusicFollower(22050, tracker="ours-lookback").tracker) is OnlineLookbackTracker
    with pytest.raises(TempoError, match="unknown online tracker 'oracle'"):
        MusicFollower(22050, tracker="oracle")


def test_music_follower_spreads_a_block_over_the_ticks_it_spans():
    from mw_lib.errors import TempoError
    from mw_lib.realtime.audio import AudioBlock
    from mw_lib.realtime.music import MusicFollower

    sr = 8000
    block = lambda j: AudioBlock(np.full(160, 0.1, np.float32), 0.02 * j, sr, 0.02 * (j + 1))  # noqa: E731
    f = MusicFollower(sr, tracker="classic", piece_s=0.01)
    f.ingest([block(0)], 0.02)  # arrives: its first 10-ms piece is pushed, the second waits
    assert f.tracker.heard_s == pytest.approx(0.01) and f.pending_s == pytest.approx(0.01)
    f.ingest([], 0.03)  # the next tick pushes the waiting piece
    assert f.tracker.heard_s == pytest.approx(0.02) and f.pending_s == 0
    f.ingest([block(1), block(2)], 0.06)  # a late tick: the backlog goes, one piece stays
    assert f.tracker.heard_s == pytest.approx(0.05) and f.pending_s == pytest.approx(0.01)
    assert len(f.block_costs_s) == 5  # one cost per push
    whole = MusicFollower(sr, tracker="classic")
    whole.ingest([block(0)], 0.02)
    assert whole.tracker.heard_s == pytest.approx(0.02) and whole.pending_s == 0
    with pytest.raises(TempoError, match="piece_s must be a positive"):
        MusicFollower(sr, tracker="classic", piece_s=0.0)


@needs_high_level
@needs_low_level
def test_shipped_modulator_runs_in_real_time_loop():
    from mw_lib.music import standin_track

    audio, sr, beats = standin_track("mJS4")
    out = run_realtime(audio, sr, seconds=10.0, clock="sim", reference_beats=beats, warmup_s=2.0)
    for key in RESULT_KEYS:
        assert key in out, key
    assert out["fold"] == 1.0 and out["timing"]["high_level_inferences"] > 100


# --- the bridge ---------------------------------------------------------------------------------

@needs_low_level
def test_bridge_reproduces_the_task_observation_and_servo_targets(low_policy):
    import dataclasses

    from mw_lib.tasks.phase_tracking import NO_RANDOMIZATION, BatchedPhaseTracking

    cfg = dataclasses.replace(low_policy.task_config, randomization=NO_RANDOMIZATION)
    env = BatchedPhaseTracking(1, cfg, seed=0)
    env.reset()
    env.set_commands(0.8, 2.0)
    for _ in range(7):
        env.step(low_policy(env.observe(noise=False)))
    core = env.core
    state = bridge.low_state_from_sim(env, t_s=0.07)
    obs = bridge.policy_observation(state, core.vx_cmd[0], core.phi[0], core.last_action[0])
    assert obs.shape == (53,) and np.allclose(obs, env.observe(noise=False)[0])
    action = np.random.default_rng(0).uniform(-1, 1, 12)
    cmd = bridge.joint_command(0.07, action, core.phi[0], core.vx_cmd[0], core.freq_hz[0], cfg)
    assert np.allclose(cmd.q_des, core.targets(action[None])[0])
    assert cmd.kp.shape == cmd.kd.shape == cmd.tau_ff.shape == (12,) and np.all(cmd.dq_des == 0)
    assert bridge.grf_estimator_frame(state).shape == (28,)


def test_bridge_dataclasses_check_shapes():
    z = np.zeros
    state = bridge.LowState(0.0, z(3), [1, 0, 0, 0], z(12), z(12), z(4))
    assert np.allclose(state.gravity_in_base(), [0, 0, -1])
    with pytest.raises(ObservationError, match="joint_pos"):
        bridge.LowState(0.0, z(3), [1, 0, 0, 0], z(11), z(12), z(4))
    with pytest.raises(ObservationError, match="non-finite"):
        bridge.LowCommand(0.0, np.full(12, np.nan), z(12), z(12))
    osc_state = bridge.OscillatorState(0.0, z(4), z(4), 2 * np.pi * 2, False)
    assert osc_state.phi.shape == (4,)
    step = bridge.ModulatorStep(0.0, 120.0, 1.0, 1.5 * np.pi, z(4), 0.1, 12.6)
    assert step.phi.shape == (4,)
    with pytest.raises(ObservationError):
        bridge.ModulatorStep(0.0, 120.0, 1.0, 0.0, z(3), 0.0, 0.0)


@needs_low_level
@pytest.mark.parametrize("grf", ["sim", "predicted"])
def test_grf_estimator_runs_at_100_hz(track, low_policy, grf):
    """An attached estimator (untrained weights: the plumbing is under test) runs once per tick,
    beside the oscillators with grf='sim', feeding them with grf='predicted'."""
    import json

    from mw_lib import cli
    from mw_lib.policies.grf_estimator import GrfEstimator

    low_policy.grf_estimator, saved = GrfEstimator(), low_policy.grf_estimator
    try:
        out = _run(track, low_policy, seconds=1.0, grf=grf)
    finally:
        low_policy.grf_estimator = saved
    g = out["timing"]["grf_estimator"]
    assert g["count"] == 100 and g["p99_s"] is not None
    assert ("feeds" in g["note"]) == (grf == "predicted")
    assert ("mse_rf_vs_sim" in g) == (grf == "sim")
    json.dumps(cli._to_jsonable(out))  # the dance command prints it


def test_controller_needs_an_estimator_for_predicted_grf(low_policy):
    cfg = RealtimeConfig(seconds=1.0, grf="predicted")
    low_policy.grf_estimator, saved = None, low_policy.grf_estimator
    try:
        with pytest.raises(MwError, match="GRF estimator"):
            RealtimeController(rhythm.ZeroModulator(), low_policy, cfg, "sim", 22050)
    finally:
        low_policy.grf_estimator = saved


# --- notebook 08 ----------------------------------------------------------------------------------

@pytest.mark.notebook
@pytest.mark.slow
def test_notebook_08_smoke_metrics(smoke_notebook):
    from mw_lib.runner import load_metrics

    m = load_metrics("08_realtime", smoke_notebook("08_realtime.ipynb"))
    assert 0.0 < m["real_time_factor"] <= 1.0 + 1e-3
    assert m["real_time_factor"] > 0.99 or m["deadline_misses"] > 0
    assert m["unthrottled_real_time_factor"] > 0  # (> 1 on a quiet machine: headroom)
    for name in ("oscillator", "low_level", "high_level", "env_step", "tick"):
        assert m["median_s"][name] < m["budget_s"][name], name
    # The phase the high level sees: compensated ~0, uncompensated ~ -latency.
    # Compensated: the tracker's own bias only; uncompensated: the latency more.
    assert abs(m["phase_error_signed_s_compensated"]) < 0.02
    assert (m["phase_error_signed_s_compensated"] - m["phase_error_signed_s_uncompensated"]
            == pytest.approx(m["max_latency_ms"] / 1e3, abs=0.01))
    assert m["burst_estimates_off_median5"] <= m["burst_estimates_off_no_median"]
    assert m["underrun_events"][:3] == ["walk", "underrun", "stand"]


@pytest.mark.slow
def test_dance_realtime_command_reports_timing(tmp_path):
    """`dance AUDIO --realtime --json`: the wall-clock controller behind the CLI, every key present."""
    import json
    import subprocess
    import sys

    import soundfile as sf

    from mw_lib.music import standin_track

    audio, sr, _ = standin_track("mJS4")
    path = tmp_path / "mJS4.wav"
    sf.write(path, audio[: int(12 * sr)], sr)
    out = subprocess.run([sys.executable, "-m", "mw_lib", "dance", str(path), "--seconds", "10",
                          "--realtime", "--json"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    for key in ("tempo_bpm", "freq_hz", "fold", "dt_max_s", "dt_mean_s", "beat_f_measure",
                "omega_std", "fell", "music_beats", "kinematic_beats", "timing"):
        assert key in result, key
    assert result["timing"]["real_time_factor"] > 0.9

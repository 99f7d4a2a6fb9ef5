"""The `dance` command and the rhythm evaluation (mw_lib/evaluation/dance.py and
mw_lib/evaluation/rhythm.py, DESIGN.md sections 5 and 7)."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from mw_lib import REPO_ROOT, cli
from mw_lib.errors import AudioError, MwError
from mw_lib.evaluation.dance import dance
from mw_lib.evaluation.rhythm import TRUTH_WARMUP_S, score_against_truth
from mw_lib.paper import TABLE1_IDS
from mw_lib.policies.high_level import HIGH_LEVEL_DIRS, ZeroModulator
from mw_lib.tasks.phase_tracking import TaskConfig

DANCE_KEYS = ("tempo_bpm", "freq_hz", "fold", "dt_max_s", "dt_mean_s", "beat_f_measure", "omega_std",
              "fell", "music_beats", "kinematic_beats")
SHIPPED = HIGH_LEVEL_DIRS["rhythm"] / "policy.zip"
needs_shipped = pytest.mark.skipif(
    not SHIPPED.exists(), reason=f"the rhythm modulator is not shipped yet ({SHIPPED} missing; "
                                 "train it with notebook 06)")


class ZeroLowLevel:
    task_config = TaskConfig()

    def __call__(self, obs):
        return np.zeros((len(obs), 12))


@pytest.fixture(scope="module")
def clean_120(tmp_path_factory):
    """A clean 120-BPM stand-in (no drift, swing or noise) as a wav file, and its beats."""
    import soundfile as sf

    from mw_lib.music import synthesize_track

    audio, sr, beats = synthesize_track(120.0, 16.0, seed=5, style="house")
    path = tmp_path_factory.mktemp("dance") / "clean_120.wav"
    sf.write(path, audio, sr)
    return path, beats


def test_dance_pipeline_reports_every_key(clean_120):
    path, beats = clean_120
    result = dance(path, seconds=7.0, high_policy=ZeroModulator(),
                   low_policy=ZeroLowLevel(), warmup_s=3.0)
    out = cli._to_jsonable(result.as_dict())
    for key in DANCE_KEYS:
        assert key in out, key
    assert out["tempo_bpm"] == pytest.approx(120.0, abs=1.0)
    assert out["freq_hz"] == pytest.approx(2.0, abs=0.02) and out["fold"] == 1.0
    assert out["omega_std"] == pytest.approx(0.0, abs=0.05)  # no modulation: omega_m only
    assert len(out["music_beats"]) == pytest.approx(14, abs=1)
    json.dumps(out)


def test_dance_rejects_bad_input(tmp_path, clean_120):
    with pytest.raises(AudioError, match="not found"):
        dance(tmp_path / "missing.wav")
    with pytest.raises(MwError, match="warm-up"):
        dance(clean_120[0], seconds=3.0)
    code = cli.main(["dance", str(tmp_path / "missing.wav"), "--json"])
    assert code == 3  # bad input (MwError); 2 is a usage error


@needs_shipped
def test_dance_command_prints_every_key():
    from mw_lib.music.standins import STANDIN_DIR, standin_track

    standin_track("mJS4")
    wav = STANDIN_DIR / "mJS4_30s.wav"
    proc = subprocess.run([sys.executable, "-m", "mw_lib", "dance", str(wav), "--seconds", "8",
                           "--json"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    for key in DANCE_KEYS:
        assert key in out, key
    assert out["fold"] == 1.0 and not out["fell"]


@needs_shipped
def test_shipped_rhythm_modulator_keeps_dt_max_under_a_tenth_of_a_second(clean_120):
    result = dance(clean_120[0], seconds=16.0, reward="rhythm")
    assert not result.traces["fell"][0]
    assert result.metrics["dt_max_s"] < 0.1, result.metrics


@needs_shipped
@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed")
def test_dance_video(tmp_path, clean_120):
    out = tmp_path / "walk.mp4"
    code = cli.main(["dance", str(clean_120[0]), "--seconds", "3.5", "--warmup", "1", "--video",
                     str(out), "--json"])
    assert code == 0 and out.stat().st_size > 10_000
    probe = subprocess.run(["ffprobe", "-v", "error", "-show_entries", "stream=codec_type", "-of",
                            "csv=p=0", str(out)], capture_output=True, text=True)
    assert set(probe.stdout.split()) == {"video", "audio"}


@pytest.mark.notebook
@pytest.mark.slow
def test_06_smoke_trains_the_three_modulators(smoke_notebook):
    from mw_lib.runner import load_metrics

    m = load_metrics("06_train_high_level", smoke_notebook("06_train_high_level.ipynb"))
    assert set(m) == {"rhythm", "reward1", "reward2"}
    for reward, row in m.items():
        assert row["env_steps"] >= 1024 and row["env_steps_per_s"] > 0, reward
        assert {r["track"] for r in row["final_metrics"]} == set(TABLE1_IDS)


@pytest.mark.notebook
@pytest.mark.slow
def test_07_smoke_records_table1(smoke_notebook):
    from mw_lib.runner import load_metrics

    m = load_metrics("07_rhythm_sync", smoke_notebook("07_rhythm_sync.ipynb"))
    assert {k.split("/")[0] for k in m["table1"]} == set(TABLE1_IDS)
    assert {k.split("/")[1] for k in m["table1"]} == {"rhythm", "reward1", "reward2", "none"}
    if SHIPPED.exists():
        for track in TABLE1_IDS:
            row = m["table1"][f"{track}/rhythm"]
            assert not row["fell"] and row["beat_f_measure"] >= 0.5, (track, row)
            assert row["dt_max_s"] < 0.1, (track, row)
    # Table I from every start phase (two in a smoke run): one row per track and reward.
    starts = {(r["track"], r["reward"]): r for r in m["start_phases"]}
    assert set(starts) == {(t, r) for t in TABLE1_IDS for r in ("rhythm", "reward1", "reward2")}
    assert all(r["starts"] == 2 for r in starts.values())
    if SHIPPED.exists():
        for track in TABLE1_IDS:  # the shipped rhythm modulator pulls in from either start
            row = starts[(track, "rhythm")]
            assert row["falls"] == 0 and row["dt_max_worst"] < 0.1, (track, row)


def _grf_with_peaks(peaks_s, seconds, dt=0.002):
    """A G_RF trace with one 0.15-s stance (a triangle peaking at each time in peaks_s)."""
    t = np.arange(int(seconds / dt)) * dt
    g = np.zeros_like(t)
    for p in peaks_s:
        g = np.maximum(g, np.clip(1 - np.abs(t - p) / 0.075, 0, None))
    return g


def test_scoring_against_the_true_beats_hand_computed():
    dt = 0.002
    truth = np.arange(0.25, 20.0, 0.5)  # 120 BPM
    # Footfalls 30 ms late on every beat: dt_max 0.03 s against the truth.
    g = _grf_with_peaks(truth + 0.03, 20.0, dt)
    m = score_against_truth(g, dt, truth, np.zeros(400), 20.0)
    assert m["dt_max_s"] == pytest.approx(0.03, abs=dt)
    assert m["fold"] == 1.0 and m["window_s"][0] == TRUTH_WARMUP_S
    # Footfalls on the off-beat (the right tempo, the wrong beat): a quarter period off.
    off = score_against_truth(_grf_with_peaks(truth + 0.25, 20.0, dt), dt, truth,
                              np.zeros(400), 20.0)
    assert off["dt_max_s"] == pytest.approx(0.25, abs=dt)
    # A 3:2 tempo error (footfalls at 180 BPM on 120-BPM music) is far off on some beats.
    fast = score_against_truth(_grf_with_peaks(np.arange(0.25, 20, 1 / 3), 20.0, dt), dt,
                               truth, np.zeros(400), 20.0)
    assert fast["dt_max_s"] > 0.15


def test_read_beats_file_formats_and_errors(tmp_path):
    from mw_lib.commands.dance import read_beats_file

    (tmp_path / "a.txt").write_text("0.5 1.0\n1.5, 2.0")
    (tmp_path / "b.json").write_text(json.dumps({"beats": [0.5, 1.0, 1.5]}))
    assert read_beats_file(tmp_path / "a.txt") == [0.5, 1.0, 1.5, 2.0]
    assert read_beats_file(tmp_path / "b.json") == [0.5, 1.0, 1.5]
    (tmp_path / "c.txt").write_text("1.0 0.5")
    with pytest.raises(MwError, match="strictly increasing"):
        read_beats_file(tmp_path / "c.txt")
    (tmp_path / "d.txt").write_text("1.0 x")
    with pytest.raises(MwError, match="not a number"):
        read_beats_file(tmp_path / "d.txt")
    with pytest.raises(MwError, match="not found"):
        read_beats_file(tmp_path / "nope.txt")

"""The package layout of issue 16: every old module path still imports, as the very module object
of its new home (mw_lib._aliases); the shipped checkpoints, which pickle old paths, load through
the normal loaders; and no module file is left at an old path."""

from __future__ import annotations

import importlib
import pickle
import sys

import numpy as np
import pytest

import mw_lib
from mw_lib import REPO_ROOT, RESULTS_DIR
from mw_lib._aliases import ALIASES

MW_LIB = REPO_ROOT / "mw_lib"
CHECKPOINTS = RESULTS_DIR / "checkpoints"
LOW_LEVEL_FOLDERS = sorted(p for p in CHECKPOINTS.glob("low_level_*") if (p / "policy.zip").exists())
# mw_lib/rhythm.py is a facade (issue 16): the home of every name it re-exports.
RHYTHM_HOMES = {
    "mw_lib.music.training_music": (
        "N_SYNTHETIC", "SYNTHETIC_SECONDS", "SYNTHETIC_BPM", "SYNTHETIC_DRIFT", "SYNTHETIC_TEMPO_STEP",
        "VALIDATION_BPM", "VALIDATION_SECONDS", "synthetic_beats", "training_tracks",
        "start_phase_tracks", "validation_bank", "training_bank"),
    "mw_lib.paper": ("TABLE1_IDS",),
    "mw_lib.policies.high_level": (
        "HIGH_LEVEL_DIRS", "PAPER_SEED_DIR", "SEED_DIR", "HighLevelPolicy", "ZeroModulator",
        "load_high_level", "modulation_config_for", "seed_dir"),
    "mw_lib.policies.registry": ("low_level_for",),
    "mw_lib.evaluation.rhythm": (
        "METRIC_KEYS", "N_PER_CONTROL", "TRUTH_WARMUP_S", "WARMUP_S", "calibrate_kinematic_phase",
        "evaluate_bank", "evaluate_policies", "rhythm_metrics", "score_against_truth",
        "seed_policies", "split_start_column", "start_phase_summary", "summarize_over_seeds",
        "walk_to_music"),
    "mw_lib.evaluation.dance": ("DanceResult", "dance", "dance_against_truth"),
}
# Names the old mw_lib/rhythm.py imported for its own code; the facade keeps them.
RHYTHM_INCIDENTAL = ("MwError", "TempoError", "DANCE_FMIN_HZ", "tempo_to_step_freq", "analysis", "pm")
# The old module mw_lib/evaluation.py became the package mw_lib.evaluation; these were its names.
OLD_EVALUATION_NAMES = ("PAPER_FREQS_HZ", "PAPER_VX_MPS", "rollout_low_level",
                        "frequency_tracking_metrics", "evaluate_frequency_tracking", "film_strip_frames")


@pytest.mark.parametrize("old", sorted(ALIASES))
def test_old_path_is_the_new_module(old):
    new = ALIASES[old]
    module = importlib.import_module(old)
    assert module is importlib.import_module(new)
    assert sys.modules[old] is sys.modules[new]
    assert module.__name__ == new and module.__spec__.name == new  # the module keeps its own spec
    parent, _, child = old.rpartition(".")
    assert getattr(sys.modules[parent], child) is module  # `mw_lib.train` as an attribute too


def test_old_names_import_from_old_paths():
    import mw_lib.train
    from mw_lib import checkpoints
    from mw_lib.train import git_commit

    assert mw_lib.train is mw_lib.training.low_level
    assert git_commit is mw_lib.training.low_level.git_commit
    assert checkpoints.load_low_level is mw_lib.policies.registry.load_low_level


def test_old_evaluation_names_import_from_the_package():
    from mw_lib import evaluation
    from mw_lib.evaluation import frequency_tracking

    for name in OLD_EVALUATION_NAMES:
        assert getattr(evaluation, name) is getattr(frequency_tracking, name), name
    from mw_lib.evaluation import evaluate_frequency_tracking  # noqa: F401
    with pytest.raises(AttributeError):
        evaluation.no_such_name  # noqa: B018


@pytest.mark.parametrize("home", sorted(RHYTHM_HOMES))
def test_rhythm_facade_reexports_each_name_from_its_home(home):
    from mw_lib import rhythm

    module = importlib.import_module(home)
    for name in RHYTHM_HOMES[home]:
        assert getattr(rhythm, name) is getattr(module, name), f"mw_lib.rhythm.{name} is not {home}.{name}"
        value = getattr(module, name)
        if callable(value) and hasattr(value, "__module__"):  # defined there, not re-exported
            assert value.__module__ == home, (name, value.__module__)


def test_rhythm_facade_defines_nothing_of_its_own():
    from mw_lib import rhythm
    from mw_lib.errors import MwError
    from mw_lib.evaluation import metrics
    from mw_lib.music import training_music
    from mw_lib.tasks import phase_modulation

    assert set(rhythm.__all__) == {n for names in RHYTHM_HOMES.values() for n in names} | set(RHYTHM_INCIDENTAL)
    assert rhythm.MwError is MwError and rhythm.analysis is metrics and rhythm.pm is phase_modulation
    assert rhythm._VALIDATION_SEED is training_music._VALIDATION_SEED
    assert not [name for name, value in vars(rhythm).items()
                if callable(value) and getattr(value, "__module__", None) == "mw_lib.rhythm"]


def test_pickles_naming_an_old_path_resolve(monkeypatch):
    from mw_lib.policies.modulator_network import RelativePhaseFeatures

    monkeypatch.delitem(sys.modules, "mw_lib.modulator_network", raising=False)
    monkeypatch.delattr(mw_lib, "modulator_network", raising=False)
    old_reference = b"\x80\x02cmw_lib.modulator_network\nRelativePhaseFeatures\nq\x00."
    assert pickle.loads(old_reference) is RelativePhaseFeatures
    # What pickles now write names the new module.
    assert b"mw_lib.policies.modulator_network" in pickle.dumps(RelativePhaseFeatures)


def test_python_dash_m_old_path_runs_the_new_file():
    # runpy (python -m mw_lib.train_high_level, in a fresh interpreter) gets the old name's spec
    # from the alias finder and executes the code its loader returns.
    finder = next(f for f in sys.meta_path if getattr(f, "is_mw_lib_alias_finder", False))
    spec = finder.find_spec("mw_lib.train_high_level")
    code = spec.loader.get_code("mw_lib.train_high_level")
    assert code.co_filename.endswith("mw_lib/training/high_level.py")
    assert spec.origin.endswith("mw_lib/training/high_level.py")


@pytest.mark.parametrize("old", sorted(ALIASES) + ["mw_lib.evaluation"])
def test_no_module_file_at_an_old_path(old):
    stem = MW_LIB.joinpath(*old.split(".")[1:])
    assert not stem.with_suffix(".py").exists(), f"{stem.with_suffix('.py')} is back: edit {ALIASES.get(old)}"
    if old in ALIASES:
        assert not stem.exists()


def test_every_alias_target_is_a_file():
    for old, new in ALIASES.items():
        assert MW_LIB.joinpath(*new.split(".")[1:]).with_suffix(".py").is_file(), (old, new)


def test_shipped_low_level_checkpoints_exist():
    assert {p.name for p in LOW_LEVEL_FOLDERS} >= {"low_level_sim", "low_level_plain",
                                                   "low_level_predicted", "low_level_constant"}


@pytest.mark.parametrize("folder", LOW_LEVEL_FOLDERS, ids=lambda p: p.name)
def test_shipped_low_level_checkpoint_loads(folder):
    from mw_lib import checkpoints, policy  # the old paths

    by_source = {path: grf for grf, path in checkpoints.LOW_LEVEL_DIRS.items()}
    if folder in by_source:
        loaded = checkpoints.load_low_level(by_source[folder])
    else:
        loaded = policy.LowLevelPolicy.load(folder)
    assert isinstance(loaded, mw_lib.policies.low_level.LowLevelPolicy)
    assert loaded(np.zeros((2, policy.OBSERVATION_SIZE))).shape == (2, policy.ACTION_SIZE)
    if (folder / "policy_torchscript.pt").exists():  # names mw_lib.export._DeployedPolicy inside
        from mw_lib.export import load_torchscript

        act = load_torchscript(folder / "policy_torchscript.pt")
        obs = np.random.default_rng(0).normal(size=(3, policy.OBSERVATION_SIZE))
        np.testing.assert_allclose(act(obs), loaded(obs), atol=1e-5)


def test_shipped_high_level_checkpoint_loads(monkeypatch):
    # Its policy.zip pickles mw_lib.modulator_network.RelativePhaseFeatures: load it with that old
    # name not yet imported, so that the alias finder resolves it.
    monkeypatch.delitem(sys.modules, "mw_lib.modulator_network", raising=False)
    monkeypatch.delattr(mw_lib, "modulator_network", raising=False)
    from mw_lib.policies.modulator_network import RelativePhaseFeatures
    from mw_lib.policies.high_level import HighLevelPolicy
    from mw_lib.tasks import phase_modulation as pm

    modulator = HighLevelPolicy.load(CHECKPOINTS / "high_level_rhythm")
    assert type(modulator.sb3_policy.features_extractor) is RelativePhaseFeatures
    assert modulator(np.zeros((2, pm.OBSERVATION_SIZE))).shape == (2, pm.ACTION_SIZE)


def test_provenance_table_reads_every_sidecar(tmp_path):
    import json

    from mw_lib.policies.registry import provenance_table

    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "policy.json").write_text(json.dumps(
        {"kind": "low_level_phase_tracker", "seed": 1, "env_steps": 1000, "wall_time_s": 120.0,
         "env_steps_per_s": 8.33, "git_commit": "abcdef0123-dirty"}))
    (tmp_path / "b" / "offline").mkdir(parents=True)
    (tmp_path / "b" / "offline" / "sidecar.json").write_text(json.dumps(
        {"kind": "beat_tcn", "seed": 1, "frames_seen": 50, "wall_clock_s": 60.0, "frames_per_s": 0.8,
         "git_commit": "0123456789", "git_clean": True}))
    t = provenance_table(tmp_path).set_index("folder")
    assert t.loc["a", "wall_min"] == 2.0 and not t.loc["a", "clean_tree"] and t.loc["a", "commit"] == "abcdef01"
    assert t.loc["b/offline", "steps"] == 50 and t.loc["b/offline", "clean_tree"]


def test_report_package_reexports_its_modules_names():
    # mw_lib/report.py became the package mw_lib/report/ (one module per stage of the report);
    # `from mw_lib.report import X` still works for every public name of its modules.
    import pkgutil

    import mw_lib.report as report

    assert not (MW_LIB / "report.py").exists()
    for info in pkgutil.iter_modules(report.__path__):
        module = importlib.import_module(f"mw_lib.report.{info.name}")
        for name, value in vars(module).items():
            if name.startswith("_") or getattr(value, "__module__", module.__name__) != module.__name__:
                continue
            if isinstance(value, type(report)) or name == "annotations":
                continue
            assert getattr(report, name, None) is value, f"mw_lib.report.{name} (from {module.__name__})"
            assert name in report.__all__, name


def test_every_shipped_checkpoint_was_trained_from_a_clean_commit():
    """Provenance (issue 17): no shipped sidecar names an uncommitted tree, so its command run at
    the commit it names reproduces the checkpoint."""
    from mw_lib.policies.registry import provenance_table

    table = provenance_table()
    assert len(table) >= 20
    dirty = table.loc[~table["clean_tree"], "folder"].tolist()
    assert dirty == [], f"trained from an uncommitted tree: {dirty}"

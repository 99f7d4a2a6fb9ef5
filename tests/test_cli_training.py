"""The one command line: train-low, train-grf, train-high, train-beats, notebooks and report beside
the library's commands. Every flag's help shows its default; the trainers' flags are their config
dataclasses' fields; tiny runs write a checkpoint and its sidecar into --out and nothing under
results/; usage errors exit with 2 and bad input (MwError) with 3, the message on stderr. The old
entry points (`python -m mw_lib.training.low_level`, ..., `mw_lib.music.train_beats`) forward to
these commands, whose old flag spellings read the commands the shipped sidecars record."""

import argparse
import dataclasses
import json
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

from mw_lib import RESULTS_DIR, cli
from mw_lib.commands._common import config_from_args, field_docs

NEW_COMMANDS = ("train-low", "train-grf", "train-high", "train-beats", "notebooks", "report")
# Tiny PPO runs: one rollout of a few robots, no evaluation; seconds each.
TINY_PPO = ("--timesteps", "64", "--n-envs", "4", "--n-steps", "16", "--batch-size", "64",
            "--n-epochs", "1", "--n-threads", "1", "--torch-threads", "1", "--no-final-eval")
TINY_HIGH = ("--timesteps", "32", "--n-envs", "4", "--n-steps", "8", "--batch-size", "32",
             "--n-epochs", "1", "--n-threads", "1", "--n-synthetic", "2", "--n-standins", "0",
             "--segment-seconds", "2", "--no-final-eval", "--no-calibrate-footfall")


def run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "mw_lib", *args], capture_output=True, text=True,
                          timeout=timeout)


def subparsers(parser=None) -> dict:
    parser = parser or cli.build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def snapshot(root: Path) -> dict:
    """{relative path: (size, mtime)} of every file under root."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in root.rglob("*") if p.is_file()}


# Names of the files the commands write (trainers, report). The check looks at these only: the
# working tree is shared, and a notebook run beside the tests may rewrite results/executed/ and
# results/figures/ meanwhile.
WRITTEN_NAMES = ("policy.zip", "vecnormalize.pkl", "policy.json", "grf_estimator.pt",
                 "grf_estimator.json", "progress.csv", "REPORT.md", "events.out.tfevents")


@pytest.fixture
def results_untouched():
    """Asserts that the test wrote none of the commands' files under results/ (new, changed or
    removed)."""
    before = snapshot(RESULTS_DIR)
    yield
    after = snapshot(RESULTS_DIR)
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k)
                     and Path(k).name.startswith(WRITTEN_NAMES))
    assert not changed, f"files under results/ changed: {changed[:10]}"


# ---------------------------------------------------------------------------- help and flags

def test_top_level_help_lists_every_command_and_the_exit_statuses():
    out = run("--help")
    assert out.returncode == 0, out.stderr
    for name in (*NEW_COMMANDS, "model", "bench", "beats", "track-frequency", "dance"):
        assert name in out.stdout, name
    assert "exit status" in out.stdout
    assert "2  usage error" in out.stdout and "3  bad input" in out.stdout
    assert "2  usage error" in cli.__doc__ and "3  bad input" in cli.__doc__


def test_every_flag_of_every_command_shows_its_default():
    formatter = cli.HelpFormatter("prog")
    for name, sub in subparsers().items():
        for action in sub._actions:
            if not action.option_strings or isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"{name} {action.option_strings[0]} has no help"
            text = formatter._get_help_string(action)
            assert action.required or "default" in text, f"{name} {action.option_strings[0]}"


@pytest.mark.parametrize("command", NEW_COMMANDS)
def test_help_of_a_new_command_lists_its_flags_with_defaults(command):
    out = run(command, "--help")
    assert out.returncode == 0, out.stderr
    text = " ".join(out.stdout.split())
    assert "exit status" in text
    for action in subparsers()[command]._actions:
        for flag in action.option_strings:
            assert flag in text, (command, flag)
    assert text.count("(default: ") >= sum(1 for a in subparsers()[command]._actions
                                           if a.option_strings and a.help) - 1


def _config_cases():
    from mw_lib.policies.grf_estimator import EstimatorConfig
    from mw_lib.tasks.phase_modulation import ModulationConfig
    from mw_lib.tasks.phase_tracking import TaskConfig
    from mw_lib.training.grf import FINE_TUNE_PPO
    from mw_lib.training.high_level import HighLevelConfig
    from mw_lib.training.low_level import PPOConfig

    return [("train-low", "ppo", PPOConfig()), ("train-low", "task", TaskConfig()),
            ("train-grf", "ppo", FINE_TUNE_PPO), ("train-grf", "estimator", EstimatorConfig()),
            ("train-high", "ppo", HighLevelConfig()), ("train-high", "task", ModulationConfig())]


@pytest.mark.parametrize("command,dest,default", _config_cases(),
                         ids=lambda x: x if isinstance(x, str) else type(x).__name__)
def test_trainer_flags_are_the_config_fields_and_default_to_the_config(command, dest, default):
    args = cli.build_parser([command]).parse_args([command])
    assert config_from_args(args, default, dest=dest) == default
    # Every documented field has its flag, whose help is the field's docstring.
    help_text = " ".join(subparsers(cli.build_parser([command]))[command].format_help().split())
    for field in dataclasses.fields(default):
        if dataclasses.is_dataclass(getattr(default, field.name)):
            continue
        flag = "--" + ("estimator-" if dest == "estimator" else "") + field.name.replace("_", "-")
        assert flag in help_text, flag
        doc = field_docs(type(default)).get(field.name)
        assert doc is None or doc[:30] in help_text, field.name


def test_flags_build_the_configs_the_trainers_get():
    from mw_lib.tasks.phase_tracking import TaskConfig
    from mw_lib.training.low_level import PPOConfig

    argv = ["train-low", "--timesteps", "5000", "--seed", "7", "--net-arch", "8", "8",
            "--target-kl", "none", "--no-trajectory-prior", "--action-scale", "0.2", "0.5", "0.5",
            "--reward-swing-contact", "-1.5", "--no-randomization-enabled", "--grf-source", "constant"]
    args = cli.build_parser(argv).parse_args(argv)
    assert config_from_args(args, PPOConfig(), dest="ppo") == dataclasses.replace(
        PPOConfig(), total_steps=5000, seed=7, net_arch=(8, 8), target_kl=None)
    task = config_from_args(args, TaskConfig(), dest="task")
    base = TaskConfig()
    assert task == dataclasses.replace(
        base, trajectory_prior=False, action_scale=(0.2, 0.5, 0.5), grf_source="constant",
        reward=dataclasses.replace(base.reward, swing_contact=-1.5),
        randomization=dataclasses.replace(base.randomization, enabled=False))
    for alias in ("--steps", "--total-steps"):
        args = cli.build_parser(["train-low"]).parse_args(["train-low", alias, "9"])
        assert getattr(args, "ppo.total_steps") == 9


# ---------------------------------------------------------------------------- tiny training runs

def _check_run(out, result, tmp_path, steps):
    assert Path(result["out"]) == out.resolve()
    for key in ("checkpoint", "vecnormalize", "sidecar"):
        path = Path(result[key])
        assert path.is_file() and tmp_path in path.parents, key
    sidecar = json.loads(Path(result["sidecar"]).read_text())
    assert result["steps"] == sidecar["env_steps"] >= steps
    assert result["steps_per_s"] > 0 and result["wall_time_s"] > 0
    assert result["command_wall_s"] >= result["wall_time_s"]
    return sidecar


@pytest.mark.slow
def test_train_low_tiny_run_writes_into_out_and_not_results(tmp_path, results_untouched):
    out = tmp_path / "low"
    # SB3's log table and progress bar are on: they go to stderr, stdout is the one JSON object.
    proc = run("train-low", *TINY_PPO, "--seed", "3", "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    sidecar = _check_run(out, result, tmp_path, 64)
    assert sidecar["seed"] == result["seed"] == 3 and sidecar["ppo_config"]["n_envs"] == 4
    import numpy as np

    from mw_lib.policies.low_level import LowLevelPolicy

    policy = LowLevelPolicy.load(out)  # the checkpoint and sidecar load back as a policy
    assert policy(np.zeros((2, 53))).shape == (2, 12)


@pytest.mark.slow
def test_train_grf_tiny_run_writes_the_policy_and_its_estimator(tmp_path, results_untouched):
    out = tmp_path / "grf"
    proc = run("train-grf", "--source", "predicted", *TINY_PPO, "--quiet", "--no-progress-bar",
               "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    sidecar = _check_run(out, result, tmp_path, 64)
    assert sidecar["grf_source"] == "predicted" and Path(result["estimator"]).is_file()
    assert sidecar["fine_tuned_from"]["folder"].endswith("low_level_sim")


@pytest.mark.slow
def test_train_high_tiny_run_writes_into_out_and_not_results(tmp_path, results_untouched):
    out = tmp_path / "high"
    proc = run("train-high", "--reward", "reward2", *TINY_HIGH, "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    sidecar = _check_run(out, result, tmp_path, 32)
    assert sidecar["reward"] == result["reward"] == "reward2"
    assert sidecar["low_level"]["shipped"]


def test_training_into_results_needs_the_explicit_flag(results_untouched):
    target = RESULTS_DIR / "checkpoints" / f"cli_test_{uuid.uuid4().hex[:8]}"
    for command in ("train-low", "train-grf", "train-high"):
        proc = run(command, "--out", str(target), "--json")
        assert proc.returncode == 3, (command, proc.stderr)
        assert "--allow-results" in proc.stderr and proc.stdout == ""
        assert not target.exists()


# ---------------------------------------------------------------------------- notebooks and report

def test_report_writes_to_out_and_leaves_the_committed_one_alone(tmp_path, results_untouched):
    out = tmp_path / "rep" / "REPORT.md"
    proc = run("report", "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert Path(result["path"]) == out and out.is_file() and not result["committed"]
    assert "## Summary" in out.read_text() and result["verdicts"]


@pytest.mark.slow
@pytest.mark.notebook
def test_notebooks_runs_a_smoke_notebook_into_out(tmp_path, results_untouched):
    proc = run("notebooks", "--only", "00", "--smoke", "--out", str(tmp_path), "--json",
               timeout=600)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert [r["notebook"] for r in result["notebooks"]] == ["00_overview.ipynb"]
    assert (tmp_path / "00_overview.ipynb").is_file() and result["smoke"]


# ---------------------------------------------------------------------------- exit statuses

@pytest.mark.parametrize("argv", [
    ["nope"],
    [],
    ["train-low", "--timesteps", "abc"],
    ["train-low", "--no-such-flag"],
    ["train-low", "--action-scale", "0.2"],  # a tuple of floats keeps its length
    ["train-high", "--reward", "bogus"],
    ["train-grf", "--source", "sim"],
    ["report", "--committed", "--out", "x.md"],
    ["beats"],
])
def test_usage_errors_exit_with_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == cli.EXIT_USAGE == 2
    assert "usage:" in capsys.readouterr().err


def test_a_usage_error_exits_with_2_from_the_shell():
    proc = run("train-low", "--timesteps", "abc")
    assert proc.returncode == 2 and "invalid int value" in proc.stderr and proc.stdout == ""


def test_bad_input_exits_with_3_and_names_the_problem_on_stderr(tmp_path):
    proc = run("beats", str(tmp_path / "missing.wav"), "--json")
    assert proc.returncode == cli.EXIT_BAD_INPUT == 3
    assert "error:" in proc.stderr and "missing.wav" in proc.stderr and proc.stdout == ""


@pytest.mark.parametrize("argv,message", [
    (["train-high", "--phase-jump-prob", "2"], "phase_jump_prob"),
    (["train-high", "--gamma", "0.99", "--phase-potential-scale", "1", "--out", "{tmp}/h"],
     "discount"),  # rejected by train_high_level itself
    (["train-grf", "--init", "{tmp}"], "lacks policy.zip"),
    (["train-grf", "--randomization-from", "{tmp}"], "has no policy.json"),
    (["train-grf", "--estimator-from", "{tmp}"], "has no grf_estimator.pt"),
    (["train-grf", "--source", "constant", "--estimator-from", "{tmp}"], "needs --source predicted"),
    (["train-grf", "--estimator-from", "{tmp}", "--rho-iterations", "5"], "leave --rho-iterations out"),
    (["train-grf", "--freeze-estimator"], "needs --estimator-from"),
    (["train-grf", "--fall-penalty", "5"], "--fall-penalty is a penalty"),
    (["train-grf", "--prior-swing-height", "0.3", "0.07"], "--prior-swing-height must be in"),
    (["train-grf", "--swing-contact", "1"], "--swing-contact is a cost scale"),
    (["train-grf", "--rough-height-range", "0.05", "0.02"], "--rough-height-range must satisfy"),
    (["train-high", "--low-level", "{tmp}"], "no policy.zip"),
    (["train-low", "--init", "{tmp}"], "lacks policy.zip"),
    (["notebooks", "--only", "99", "--smoke", "--out", "{tmp}"], "no notebook 99"),
    (["notebooks", "--only", "x1"], "NN prefixes"),
    (["report", "--out", str(RESULTS_DIR / "REPORT.md")], "--committed"),
    (["report", "--inputs", "{tmp}/none", "--out", "{tmp}/r.md"], "not a folder"),
])
def test_bad_input_of_the_new_commands_exits_with_3(argv, message, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert cli.main(argv) == 3
    captured = capsys.readouterr()
    assert captured.out == "" and message in captured.err and captured.err.startswith("error: ")


def test_console_script_is_the_same_entry_point():
    script = Path(sys.executable).parent / "mw_lib"
    if not script.exists():
        pytest.skip("the mw_lib console script is not installed in this environment")
    proc = subprocess.run([str(script), "report", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "--committed" in proc.stdout


# ---------------------------------------------------------------------------- train-beats

def test_train_beats_help_lists_every_flag_with_its_default():
    proc = run("train-beats", "--help")
    assert proc.returncode == 0, proc.stderr
    text = " ".join(proc.stdout.split())
    sub = subparsers(cli.build_parser(["train-beats"]))["train-beats"]
    formatter = cli.HelpFormatter("prog")
    for action in sub._actions:
        if not action.option_strings or isinstance(action, argparse._HelpAction):
            continue
        for flag in action.option_strings:
            assert flag in text, flag
        assert "default" in formatter._get_help_string(action), action.option_strings[0]
    for flag in ("--variant", "--select-only", "--choose", "--compare", "--table",
                 "--select-dance-fold", "--log-dir", "--out", "--allow-results"):
        assert flag in text, flag


def test_train_beats_flags_are_the_config_fields_and_read_the_recorded_commands():
    from mw_lib.music.train_beats import BeatTrainConfig

    default = BeatTrainConfig()
    args = cli.build_parser(["train-beats"]).parse_args(["train-beats"])
    assert config_from_args(args, default, dest="cfg") == default
    help_text = " ".join(subparsers(cli.build_parser(["train-beats"]))["train-beats"].format_help().split())
    for field in dataclasses.fields(default):
        assert "--" + field.name.replace("_", "-") in help_text, field.name
        assert field_docs(BeatTrainConfig)[field.name][:30] in help_text, field.name
    # The command each shipped network's sidecar records (true/false flags with a value), read as it
    # was meant; an ensemble's networks are its members.
    from mw_lib.music.train_beats import trained_networks

    for variant in ("offline", "online"):
        folder = RESULTS_DIR / "checkpoints" / "beat_tracker" / variant
        for recorded in trained_networks(folder).values():
            argv = recorded["command"].split()[3:]
            assert argv[0] == "--variant"
            args = cli.build_parser(["train-beats"]).parse_args(["train-beats", *argv])
            assert config_from_args(args, default, dest="cfg") == BeatTrainConfig(**recorded["config"])
        side = json.loads((folder / "sidecar.json").read_text())
        if side.get("kind") == "beat_ensemble":  # the ensemble's own command parses too
            argv = side["command"].split()[3:]
            assert argv[0] == "train-beats" and "--ensemble" in argv
            args = cli.build_parser(["train-beats"]).parse_args(argv)
            assert [name for name, _ in args.ensemble] == [m["name"] for m in side["members"]]
    for flags, expected in ((["--diff-input", "false"], False), (["--no-diff-input"], False),
                            (["--diff-input"], True), (["--diff-input", "TRUE"], True)):
        args = cli.build_parser(["train-beats"]).parse_args(["train-beats", *flags])
        assert getattr(args, "cfg.diff_input") is expected, flags


@pytest.mark.parametrize("argv", [
    ["train-beats", "--variant", "sideways"],
    ["train-beats", "--epochs", "many"],
    ["train-beats", "--diff-input", "maybe"],
    ["train-beats", "--compare", "no-equals-sign"],
    ["train-beats", "--select-only", "--select-dance-fold"],  # one mode at most
    ["train-beats", "--no-such-flag"],
    ["train-beats", "--fit-meter", "--meter-training", "everything"],
    ["train-beats", "--fit-meter", "--mix-validation", "all"],
])
def test_train_beats_usage_errors_exit_with_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    assert "usage:" in capsys.readouterr().err


def test_train_beats_bad_input_exits_with_3_from_the_shell(tmp_path):
    missing = tmp_path / "nonexistent"
    proc = run("train-beats", "--compare", f"x={missing}", "--json")
    assert proc.returncode == 3, proc.stderr
    assert proc.stderr.startswith("error: ") and str(missing) in proc.stderr and proc.stdout == ""


@pytest.mark.parametrize("argv,message", [
    (["train-beats", "--compare", "a={tmp}"], "holds no trained beat model"),
    (["train-beats", "--compare", "a={shipped}/offline", "a={shipped}/offline"], "twice"),
    (["train-beats", "--variant", "offline", "--choose", "{shipped}/online"], "online model"),
    (["train-beats", "--select-only", "--out", "{tmp}"], "lacks weights.npz"),
    (["train-beats", "--out", "{shipped}/offline"], "--allow-results"),
    (["train-beats", "--epochs", "0", "--out", "{tmp}/b"], "--epochs 0"),
    (["train-beats", "--dropout", "1.5", "--out", "{tmp}/b"], "--dropout"),
    (["train-beats", "--keep-decoders"], "--compare only"),
    (["train-beats", "--meter-training", "solo"], "--fit-meter only"),
    (["train-beats", "--mix-validation", "60"], "--fit-meter only"),
    (["train-beats", "--fit-meter", "--mix-validation", "-1"], "at least 0"),
    (["train-beats", "--variant", "offline", "--ensemble", "a={shipped}/offline", "--out", "{tmp}/e"],
     "at least two"),
    (["train-beats", "--variant", "offline", "--ensemble", "a={shipped}/offline", "a={shipped}/offline",
      "--out", "{tmp}/e"], "twice"),
    (["train-beats", "--variant", "offline", "--ensemble", "a={shipped}/offline", "b={shipped}/online",
      "--out", "{tmp}/e"], "online model"),
    (["train-beats", "--variant", "offline", "--ensemble", "a={shipped}/offline", "b={tmp}",
      "--out", "{tmp}/e"], "holds no trained beat model"),
])
def test_train_beats_bad_input_exits_with_3(argv, message, tmp_path, capsys, results_untouched):
    shipped = RESULTS_DIR / "checkpoints" / "beat_tracker"
    argv = [a.replace("{tmp}", str(tmp_path)).replace("{shipped}", str(shipped)) for a in argv]
    assert cli.main(argv) == 3
    captured = capsys.readouterr()
    assert captured.out == "" and message in captured.err and captured.err.startswith("error: ")


def test_train_beats_keep_decoders_refuses_a_decoder_chosen_on_other_data(tmp_path, capsys, results_untouched):
    import json
    import shutil

    shipped = RESULTS_DIR / "checkpoints" / "beat_tracker" / "offline"
    cand = tmp_path / "cand"
    shutil.copytree(shipped, cand)
    hmm = json.loads((cand / "hmm.json").read_text())
    hmm["validation_f_sets"] = {"validation split": hmm["validation_f"]}  # the old, split-only protocol
    (cand / "hmm.json").write_text(json.dumps(hmm))
    assert cli.main(["train-beats", "--variant", "offline", "--compare", f"a={shipped}", f"b={cand}",
                     "--keep-decoders", "--table", str(tmp_path / "t.md")]) == 3
    err = capsys.readouterr().err
    assert "--keep-decoders" in err and "b's" in err and "dance validation" in err


# ---------------------------------------------------------------------------- the old entry points

OLD_MAINS = [("mw_lib.training.low_level", "train-low"), ("mw_lib.training.grf", "train-grf"),
             ("mw_lib.training.high_level", "train-high"), ("mw_lib.music.train_beats", "train-beats")]


@pytest.mark.parametrize("module,command", OLD_MAINS)
def test_an_old_main_forwards_to_its_command(module, command, monkeypatch, capsys):
    import importlib

    main = importlib.import_module(module).main
    # --help: the command's own parser (its usage line names it), exit status 0.
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    assert f"python -m mw_lib {command}" in capsys.readouterr().out
    # A usage error exits with 2 from that parser, a bad input with 3.
    with pytest.raises(SystemExit) as exc:
        main(["--seed", "abc"])
    assert exc.value.code == 2
    assert f"python -m mw_lib {command}: error: argument --seed" in capsys.readouterr().err
    seen = []
    real = cli.main
    monkeypatch.setattr(cli, "main", lambda argv: seen.append(argv) or real(argv))
    bad = {"train-low": ["--init", "/nonexistent/policy"], "train-grf": ["--init", "/nonexistent/policy"],
           "train-high": ["--low-level", "/nonexistent/policy"],
           "train-beats": ["--compare", "x=/nonexistent/policy"]}[command]
    assert main(bad) == 3
    assert seen[0][0] == command and seen[0][-len(bad):] == bad
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "/nonexistent/policy" in err


def test_old_mains_run_from_the_shell_under_their_old_names():
    for module in ("mw_lib.train_high_level", "mw_lib.music.train_beats"):
        proc = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0, (module, proc.stderr)
        assert "python -m mw_lib train-" in proc.stdout
    proc = subprocess.run([sys.executable, "-m", "mw_lib.train", "--total-steps", "abc"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "invalid int value" in proc.stderr


def _parsed(command, argv):
    return cli.build_parser([command]).parse_args([command, *argv])


def test_old_spellings_build_the_configs_the_old_mains_built():
    from mw_lib.tasks.phase_tracking import TaskConfig
    from mw_lib.training.grf import FINE_TUNE_PPO
    from mw_lib.training.high_level import HighLevelConfig
    from mw_lib.training.low_level import PPOConfig

    # train-low: --plain, --swing-contact, --lr (capping the final rate), --no-progress.
    args = _parsed("train-low", ["--plain", "--swing-contact", "-0.5", "--lr", "1e-5", "--no-progress"])
    ppo = config_from_args(args, PPOConfig(), dest="ppo")
    task = config_from_args(args, TaskConfig(), dest="task")
    assert (ppo.learning_rate, ppo.learning_rate_final, ppo.progress_bar) == (1e-5, 1e-5, False)
    assert not task.trajectory_prior and task.action_scale == (0.2, 0.5, 0.5)
    assert task.reward.swing_contact == -0.5
    ppo = config_from_args(_parsed("train-low", ["--lr", "1e-3"]), PPOConfig(), dest="ppo")
    assert (ppo.learning_rate, ppo.learning_rate_final) == (1e-3, PPOConfig().learning_rate_final)
    # A flag after the old spelling wins.
    task = config_from_args(_parsed("train-low", ["--plain", "--action-scale", "0.1", "0.1", "0.1"]),
                            TaskConfig(), dest="task")
    assert task.action_scale == (0.1, 0.1, 0.1) and not task.trajectory_prior
    # train-grf: --threads sets both thread counts; --no-final-eval is spelt as before.
    args = _parsed("train-grf", ["--threads", "1", "--no-progress", "--no-final-eval"])
    ppo = config_from_args(args, FINE_TUNE_PPO, dest="ppo")
    assert (ppo.n_threads, ppo.torch_threads, ppo.progress_bar, args.final_eval) == (1, 1, False, False)
    # train-high: --no-eval, --no-relative-phases; --ship is a flag of its own.
    args = _parsed("train-high", ["--no-eval", "--no-relative-phases", "--ship"])
    cfg = config_from_args(args, HighLevelConfig(), dest="ppo")
    assert not cfg.final_eval and not cfg.relative_phase_features and args.ship


def test_the_commands_recorded_in_the_shipped_sidecars_parse():
    """Every `python -m mw_lib.train...` (old entry point) and `python -m mw_lib train-...` command
    of a shipped policy.json is read by its command."""
    commands = {"mw_lib.train": "train-low", "mw_lib.training.low_level": "train-low",
                "mw_lib.train_grf": "train-grf", "mw_lib.training.grf": "train-grf",
                "mw_lib.train_high_level": "train-high", "mw_lib.training.high_level": "train-high"}
    seen = set()
    for sidecar in sorted((RESULTS_DIR / "checkpoints").glob("*/policy.json")):
        words = json.loads(sidecar.read_text()).get("command", "").split("#")[0].split()
        if words[:2] != ["python", "-m"]:
            continue
        if words[2] == "mw_lib" and len(words) > 3 and words[3] in set(commands.values()):
            command, argv = words[3], words[4:]
        elif words[2] in commands:
            command, argv = commands[words[2]], words[3:]
        else:
            continue
        args = _parsed(command, argv)
        assert args.out is not None, sidecar
        seen.add(command)
    assert seen == {"train-low", "train-grf", "train-high"}

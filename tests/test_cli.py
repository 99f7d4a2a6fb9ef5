"""The command-line entry points: `model` writes loadable MJCF; errors are named, stdout stays clean."""

import json
import subprocess
import sys

import mujoco
import pytest


def run(*args):
    return subprocess.run([sys.executable, "-m", "mw_lib", *args], capture_output=True, text=True)


def test_model_writes_a_standalone_mjcf_that_mujoco_loads(tmp_path):
    out = run("model", "--xml", str(tmp_path / "go1.xml"), "--json")
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "go1.xml"))
    assert model.nu == 12 and model.nkey == 1
    assert info["total_mass_kg"] == pytest.approx(12.74, rel=0.01)


def test_model_into_a_missing_folder_is_a_clear_error(tmp_path):
    out = run("model", "--xml", str(tmp_path / "nope" / "go1.xml"), "--json")
    assert out.returncode == 3  # bad input (MwError); 2 is a usage error
    assert "output folder does not exist" in out.stderr and out.stdout == ""

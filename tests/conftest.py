"""Shared test setup: headless rendering, and one smoke run per notebook shared by all tests."""

import os

# Before anything imports mujoco or dm_control: render offscreen with EGL (no display needed).
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def smoke_notebook(tmp_path_factory):
    """Returns run(name) -> folder of that notebook's smoke outputs (its `output_dir(SMOKE)`).

    Each notebook is executed once per test session with SMOKE=True into a temporary folder
    (never results/executed/); tests that want a notebook's recorded metrics call
    `mw_lib.runner.load_metrics(name, smoke_notebook("03_train_low_level.ipynb"))`.
    """
    from mw_lib import NOTEBOOKS_DIR
    from mw_lib.runner import run_notebooks

    root = tmp_path_factory.mktemp("smoke_notebooks")
    done = {}

    def run(name):
        if name not in done:
            out = root / name.removesuffix(".ipynb")
            run_notebooks(smoke=True, out_dir=out, notebooks=[NOTEBOOKS_DIR / name],
                          verbose=False)
            done[name] = out / "artifacts"
        return done[name]

    return run

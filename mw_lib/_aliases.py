"""The module paths mw_lib had before its modules moved into packages (issue 16), kept working.

`ALIASES` maps each old dotted name to the module that now holds its code; it is the one source:
the old files are gone. A meta-path finder (installed by `mw_lib/__init__.py`) answers an import
of an old name with the new module object itself, so that

    import mw_lib.train
    assert mw_lib.train is mw_lib.training.low_level
    from mw_lib import checkpoints                 # mw_lib.policies.registry
    from mw_lib.train import git_commit            # the same function object

and pickles that name an old path (SB3's policy.zip stores `policy_kwargs` with cloudpickle, e.g.
`mw_lib.modulator_network.RelativePhaseFeatures` in every shipped high-level checkpoint) load:
pickle imports the old name and finds the class on the new module. `python -m mw_lib.train ...`
(the command recorded in older policy.json sidecars) runs the new module's code as `__main__`.

The old module `mw_lib.evaluation` became the package of the same name; it cannot be an alias, and
`mw_lib/evaluation/__init__.py` re-exports the old module's public names instead.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys

# Old dotted name -> new dotted name.
ALIASES: dict[str, str] = {
    # Training: PPO of the low level, the GRF-estimator curriculum, the high level, seed selection.
    "mw_lib.train": "mw_lib.training.low_level",
    "mw_lib.train_grf": "mw_lib.training.grf",
    "mw_lib.train_high_level": "mw_lib.training.high_level",
    "mw_lib.modulator_selection": "mw_lib.training.modulator_selection",
    # Policies: the trained networks, their export and where the shipped ones live.
    "mw_lib.policy": "mw_lib.policies.low_level",
    "mw_lib.export": "mw_lib.policies.export",
    "mw_lib.checkpoints": "mw_lib.policies.registry",
    "mw_lib.modulator_network": "mw_lib.policies.modulator_network",
    "mw_lib.grf_estimator": "mw_lib.policies.grf_estimator",
    # Evaluation (mw_lib.evaluation itself is now the package: see evaluation/__init__.py).
    "mw_lib.analysis": "mw_lib.evaluation.metrics",
    "mw_lib.gait_settling": "mw_lib.evaluation.settling",
    # Plots and rendering.
    "mw_lib.oscillator_plots": "mw_lib.plots.oscillator",
    "mw_lib.grf_plots": "mw_lib.plots.grf",
    "mw_lib.low_level_plots": "mw_lib.plots.low_level",
    "mw_lib.rhythm_plots": "mw_lib.plots.rhythm",
    "mw_lib.common_plots": "mw_lib.plots.common",
    "mw_lib.report_figures": "mw_lib.plots.report_figures",
    "mw_lib.render": "mw_lib.plots.render",
    # The task's reward terms and the Go1's foot-trajectory prior.
    "mw_lib.rewards": "mw_lib.tasks.rewards",
    "mw_lib.gait_prior": "mw_lib.go1.gait_prior",
}


class _AliasLoader(importlib.abc.Loader):
    """Loads an old name as the new module object (imported, or taken from sys.modules)."""

    def __init__(self, target: str):
        self.target = target
        self._target_spec = None

    def create_module(self, spec):
        module = importlib.import_module(self.target)
        self._target_spec = module.__spec__
        return module

    def exec_module(self, module):
        # The import system set `__spec__` to the alias's spec while creating the module: give the
        # module its own back (everything else it keeps: its __name__, __file__, __loader__).
        if self._target_spec is not None:
            module.__spec__ = self._target_spec

    # runpy (`python -m OLD_NAME`) asks the loader for the code and runs it as __main__.
    def get_code(self, fullname):
        spec = importlib.util.find_spec(self.target)
        return spec.loader.get_code(self.target)

    def is_package(self, fullname):
        return False


class AliasFinder(importlib.abc.MetaPathFinder):
    """Finds the old names of `ALIASES` (and nothing else)."""

    is_mw_lib_alias_finder = True

    def __init__(self, aliases: dict[str, str]):
        self.aliases = aliases

    def find_spec(self, fullname, path=None, target=None):
        new = self.aliases.get(fullname)
        if new is None:
            return None
        origin = None
        try:  # the new file, so that runpy's __main__ gets the right __file__
            origin = importlib.util.find_spec(new).origin
        except (ImportError, AttributeError, ValueError):
            pass
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(new), origin=origin)


def install() -> AliasFinder:
    """Puts the finder first on sys.meta_path (once) and returns it."""
    for finder in sys.meta_path:
        if getattr(finder, "is_mw_lib_alias_finder", False):  # also across a reload of this module
            return finder
    finder = AliasFinder(ALIASES)
    sys.meta_path.insert(0, finder)
    return finder

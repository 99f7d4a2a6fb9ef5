"""The report's inputs: Inputs reads the files the notebooks wrote (and remembers each one), and the
setup labels (models, seeds) read from the shipped sidecars."""

from __future__ import annotations

import json
from pathlib import Path

from mw_lib.report.verdicts import MissingInputError


class Inputs:
    """Reads the report's input files, raising MissingInputError with the path when one is missing,
    and remembers every file it read."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.used: list[Path] = []

    def path(self, rel: str, required: bool = True) -> Path | None:
        p = self.root / rel
        if not p.is_file():
            if required:
                raise MissingInputError(f"{p} missing")
            return None
        if p not in self.used:
            self.used.append(p)
        return p

    def csv(self, name: str, required: bool = True):
        import pandas as pd

        p = self.path(f"tables/{name}", required)
        return None if p is None else pd.read_csv(p)

    def metrics(self, name: str) -> dict:
        return json.loads(self.path(f"metrics/{name}.json").read_text())

    def figure(self, name: str) -> Path:
        return self.path(f"figures/{name}")

    def sidecar(self, checkpoint: str, required: bool = True) -> dict | None:
        """The sidecar (policy.json) of a shipped checkpoint under checkpoints/."""
        p = self.path(f"checkpoints/{checkpoint}/policy.json", required)
        return None if p is None else json.loads(p.read_text())


# ---------------------------------------------------------------------------------------------
# Setups: what decided each verdict, read from the sidecars and tables.
# ---------------------------------------------------------------------------------------------

TABLE1_DATA = "Table I stand-ins mLO1, mJS4, mJB1 (test)"
ARMS_FILE = "table1_arms.csv"


def seeds_text(seeds) -> str:
    """'seed 2', 'seeds 1-3', 'seeds 1, 3'."""
    seeds = sorted({int(x) for x in seeds})
    if not seeds:
        return ""
    if len(seeds) == 1:
        return f"seed {seeds[0]}"
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds))


def _sidecar_seed(sc: dict):
    return sc.get("seed", (sc.get("ppo_config") or {}).get("seed"))


def modulator_arm(sc: dict) -> str:
    """The arm of a high-level sidecar: recorded since the arms exist; before, every modulator
    carried this project's additions (relative phases, footfall calibration): ours."""
    arm = sc.get("arm") or (sc.get("ppo_config") or {}).get("arm")
    if arm:
        return str(arm)
    cfg, mod = sc.get("ppo_config") or {}, sc.get("modulation_config") or {}
    added = (cfg.get("relative_phase_features") or cfg.get("calibrate_footfall")
             or mod.get("delta_omega_rate_cost") or mod.get("kinematic_phase_hz"))
    return "ours" if added else "paper"


def low_level_label(inp: Inputs, source: str) -> tuple[str, str]:
    """('low level <source>-G `low_level_<source>`', 'training seed N') from the shipped sidecar."""
    name = f"low_level_{source}"
    sc = inp.sidecar(name)
    grf = sc.get("grf_source") or (sc.get("task_config") or {}).get("grf_source", source)
    init = (sc.get("fine_tuned_from") or {}).get("folder") or sc.get("init_from")
    made = f" (fine-tuned from `{Path(str(init)).name}`)" if init else ""
    return f"low level {grf}-G `{name}`{made}", f"training {seeds_text([_sidecar_seed(sc)])}"


def modulator_label(inp: Inputs, rewards=("rhythm",)) -> tuple[str, str]:
    """('arm ours, shipped rhythm modulator `high_level_rhythm` + low level `low_level_sim`',
    'training seed 2') from the shipped sidecars."""
    scs = {r: inp.sidecar(f"high_level_{r}") for r in rewards}
    arms = sorted({modulator_arm(sc) for sc in scs.values()})
    lows = sorted({Path(str((sc.get("low_level") or {}).get("folder", "?"))).name for sc in scs.values()})
    names = ", ".join(f"`high_level_{r}`" for r in rewards)
    plural = "s" if len(rewards) > 1 else ""
    model = (f"arm {'/'.join(arms)}, shipped {'/'.join(rewards)} modulator{plural} {names} + low level "
             f"{', '.join(f'`{x}`' for x in lows)}")
    seeds = {r: _sidecar_seed(sc) for r, sc in scs.items()}
    if len(set(seeds.values())) == 1:
        seed = f"training {seeds_text(seeds.values())}" + (" of each" if len(rewards) > 1 else "")
    else:
        seed = "training " + ", ".join(f"{r} {seeds_text([s])}" for r, s in seeds.items())
    return model, seed


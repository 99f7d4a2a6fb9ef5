"""Numbers of README.md that come from files of the repository, written from those files.

In README.md such a number stands between two HTML comments (invisible when rendered):

    <!--from:SOURCE-->VALUE<!--/from-->

SOURCE is one of

- `sidecar:FOLDER:QUANTITY`: the sidecar of `results/checkpoints/FOLDER` (policy.json, or
  sidecar.json for the beat tracker, whose FOLDER is e.g. `beat_tracker/offline`); QUANTITY one of
  `README_QUANTITIES` (`wall_min`: wall-clock time of the training that made it, min; `steps_per_s`:
  environment steps per second end to end; `collect_steps_per_s`: while collecting rollouts;
  `env_steps_M`: environment steps, millions);
- `notebook:NN`: the run time (min) of the executed notebook NN in `results/executed/`
  (papermill's record of its last full run).

`fill_readme(text)` rewrites every VALUE from its source; `stale_readme_numbers(text)` lists
the ones that differ.
`python tools/sync_readme_numbers.py --write` updates README.md and tests/test_readme_numbers.py
fails when it is stale, so a retrained checkpoint or a re-run notebook cannot leave a typed number
behind.
"""

from __future__ import annotations

import json
import re

from mw_lib import REPO_ROOT

SIDECAR_ROOT = REPO_ROOT / "results" / "checkpoints"
EXECUTED_ROOT = REPO_ROOT / "results" / "executed"
README_MARKER = re.compile(r"<!--from:(?P<source>[^>]+?)-->(?P<value>.*?)<!--/from-->", re.S)


def _sidecar(folder: str) -> dict:
    for name in ("policy.json", "sidecar.json"):
        path = SIDECAR_ROOT / folder / name
        if path.is_file():
            return json.loads(path.read_text())
    raise ValueError(f"README number names results/checkpoints/{folder}, which has no sidecar")


def _wall_s(side: dict) -> float:
    for key in ("wall_time_s", "wall_clock_s"):
        if side.get(key) is not None:
            return float(side[key])
    raise ValueError("the sidecar records no wall time")


# QUANTITY -> (value from a sidecar, format)
README_QUANTITIES = {
    "wall_min": (lambda s: _wall_s(s) / 60.0, "{:.1f}"),
    "steps_per_s": (lambda s: float(s["env_steps_per_s"]), "{:,.0f}"),
    "collect_steps_per_s": (lambda s: float(s["collect_env_steps_per_s"]), "{:,.0f}"),
    "env_steps_M": (lambda s: float(s["env_steps"]) / 1e6, "{:.1f}"),
}


def notebook_minutes(number: str) -> float:
    """Run time (min) of the executed notebook `number` (e.g. '01'), from papermill's metadata."""
    matches = sorted(EXECUTED_ROOT.glob(f"{number}_*.ipynb"))
    if not matches:
        raise ValueError(f"README number names notebook {number}, which has no executed copy in {EXECUTED_ROOT}")
    meta = json.loads(matches[0].read_text()).get("metadata", {}).get("papermill", {})
    if meta.get("duration") is None:
        raise ValueError(f"{matches[0].name} records no papermill duration")
    return float(meta["duration"]) / 60.0


def readme_value_of(source: str) -> str:
    """The text a marker's SOURCE stands for (raises ValueError naming a bad source)."""
    kind, _, rest = source.partition(":")
    if kind == "sidecar":
        folder, _, quantity = rest.rpartition(":")
        if quantity not in README_QUANTITIES or not folder:
            raise ValueError(f"bad README source {source!r}: want sidecar:FOLDER:QUANTITY, QUANTITY "
                             f"one of {sorted(README_QUANTITIES)}")
        get, fmt = README_QUANTITIES[quantity]
        try:
            return fmt.format(get(_sidecar(folder)))
        except (KeyError, TypeError) as err:
            raise ValueError(f"README source {source!r}: the sidecar lacks {err}") from None
    if kind == "notebook":
        return f"{notebook_minutes(rest):.1f}"
    raise ValueError(f"bad README source {source!r}: want sidecar:... or notebook:NN")


def fill_readme(text: str) -> str:
    """`text` with every marked number rewritten from its source."""
    return README_MARKER.sub(lambda m: f"<!--from:{m['source']}-->{readme_value_of(m['source'])}<!--/from-->", text)


def stale_readme_numbers(text: str) -> list[tuple[str, str, str]]:
    """[(source, written, current)] of the marked numbers that differ from their sources."""
    return [(m["source"], m["value"], readme_value_of(m["source"])) for m in README_MARKER.finditer(text)
            if m["value"] != readme_value_of(m["source"])]

"""tools/online_error_kinds.py: the kinds of the online tracker's errors, counted by hand."""

import importlib.util

import pandas as pd
import pytest

from mw_lib import REPO_ROOT


def _tool(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO_ROOT / "tools" / f"{name}.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    return tool


def test_online_error_kinds_by_hand():
    """tools/online_error_kinds.error_kinds: right by F, phase by tempo within 4 %, level else;
    the reference's right excerpts counted per kind."""
    rows = [("a", "ours online", 1.0, 0.9), ("a", "ours offline", 0.5, 0.2),   # right
            ("b", "ours online", 2.0, 0.3), ("b", "ours offline", 0.1, 0.95),  # phase; offline right
            ("c", "ours online", 50.0, 0.4), ("c", "ours offline", 0.1, 0.5),  # level
            ("d", "ours online", -33.0, 0.1), ("d", "ours offline", 0.0, 1.0)]  # level; offline right
    per_track = pd.DataFrame([{"set": "s", "track": t, "tracker": k, "tempo_error_pct": e, "f_measure": f}
                              for t, k, e, f in rows])
    table = _tool("online_error_kinds").error_kinds(per_track, "ours online")
    got = {(r.set, r.kind): (r.excerpts, r.reference_right) for r in table.itertuples()}
    assert got == {("s", "level"): (2, 1), ("s", "phase"): (1, 1), ("s", "right"): (1, 0),
                   ("all three", "level"): (2, 1), ("all three", "phase"): (1, 1),
                   ("all three", "right"): (1, 0)}
    with pytest.raises(SystemExit, match="no rows of tracker 'nobody'"):
        _tool("online_error_kinds").error_kinds(per_track, "nobody")

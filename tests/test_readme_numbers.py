"""README.md's numbers from sidecars and executed notebooks are written from them (not typed)."""

import json

import pytest

from mw_lib import REPO_ROOT
from mw_lib.report import readme_numbers as rn


def test_readme_numbers_match_their_sources():
    text = (REPO_ROOT / "README.md").read_text()
    assert len(list(rn.README_MARKER.finditer(text))) >= 10
    assert rn.stale_readme_numbers(text) == [], "run: python tools/sync_readme_numbers.py --write"


def test_fill_reads_a_sidecar_and_formats_by_quantity(tmp_path, monkeypatch):
    folder = tmp_path / "low_level_x"
    folder.mkdir()
    (folder / "policy.json").write_text(json.dumps({"wall_time_s": 4191.1, "env_steps_per_s": 717.34,
                                                    "env_steps": 3_006_464}))
    monkeypatch.setattr(rn, "SIDECAR_ROOT", tmp_path)
    text = ("took <!--from:sidecar:low_level_x:wall_min-->1<!--/from--> min, "
            "<!--from:sidecar:low_level_x:steps_per_s-->2<!--/from--> steps/s, "
            "<!--from:sidecar:low_level_x:env_steps_M-->3<!--/from--> M")
    assert rn.fill_readme(text) == ("took <!--from:sidecar:low_level_x:wall_min-->69.9<!--/from--> min, "
                             "<!--from:sidecar:low_level_x:steps_per_s-->717<!--/from--> steps/s, "
                             "<!--from:sidecar:low_level_x:env_steps_M-->3.0<!--/from--> M")
    assert [s for s, _, _ in rn.stale_readme_numbers(text)] == ["sidecar:low_level_x:wall_min", "sidecar:low_level_x:steps_per_s",
                                                "sidecar:low_level_x:env_steps_M"]


def test_bad_sources_are_named():
    with pytest.raises(ValueError, match="QUANTITY"):
        rn.readme_value_of("sidecar:low_level_sim:speed")
    with pytest.raises(ValueError, match="no sidecar"):
        rn.readme_value_of("sidecar:no_such_folder:wall_min")
    with pytest.raises(ValueError, match="notebook 99"):
        rn.readme_value_of("notebook:99")
    with pytest.raises(ValueError, match="bad README source"):
        rn.readme_value_of("typed:42")

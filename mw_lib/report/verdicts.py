"""The verdicts of the report: the levels (VERDICTS, their severity and marks), the deciding Setup,
Verdict, worst() of a section's verdicts, Section, and MissingInputError."""

from __future__ import annotations

import dataclasses

from mw_lib.errors import MwError

VERDICTS = ("reproduced", "close", "not tested", "not reproduced", "illustration")
# Severity order of worst(); illustrations stand outside it.
SEVERITY = ("reproduced", "close", "not tested", "not reproduced")
MARKS = {"reproduced": "✅", "close": "🟡", "not tested": "⚪", "not reproduced": "❌", "illustration": "🖼️"}


class MissingInputError(MwError, FileNotFoundError):
    """An input file of the report that does not exist (the message names it)."""


# Words that name no data: a setup whose data is one of these is refused.
NO_DATA = ("", "-", "none", "n/a", "na", "?", "unknown", "tbd")


@dataclasses.dataclass(frozen=True)
class Setup:
    """The setup that decided a verdict: which model (arm, checkpoint), which data, which seeds."""

    data: str
    """the data the numbers come from (tracks, frequencies, split): required"""
    model: str = ""
    """the arm or model (checkpoint) that produced them"""
    seeds: str = ""
    """the training seeds (and how they are combined)"""

    def __post_init__(self):
        for name in ("data", "model", "seeds"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"setup {name} must be a string, got {getattr(self, name)!r}")
        if self.data.strip().lower() in NO_DATA:
            raise ValueError(f"a verdict's setup must name its data, got data={self.data!r}")

    @classmethod
    def of(cls, setup) -> "Setup":
        """A Setup from a Setup or a dict with keys data and arm or model, seeds."""
        if isinstance(setup, Setup):
            return setup
        if isinstance(setup, dict):
            unknown = set(setup) - {"arm", "model", "data", "seeds"}
            if unknown:
                raise ValueError(f"setup keys must be arm/model, data, seeds; got {sorted(unknown)}")
            if "data" not in setup:
                raise ValueError(f"a verdict's setup must name its data, got {setup!r}")
            model = "; ".join(str(setup[k]) for k in ("arm", "model") if setup.get(k))
            return cls(data=str(setup["data"]), model=model, seeds=str(setup.get("seeds") or ""))
        raise ValueError(f"a verdict's setup must be a Setup or a dict naming its data, got {setup!r}")

    def text(self) -> str:
        return "; ".join(x for x in (self.model, self.data, self.seeds) if x)


@dataclasses.dataclass
class Verdict:
    level: str
    """one of VERDICTS"""
    reason: str
    """one line: the numbers and the criterion that decided it (for an illustration: what it shows)"""
    setup: Setup
    """the deciding setup (a Setup, or a dict with keys arm/model, data, seeds): required, with data"""

    def __post_init__(self):
        if self.level not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.level!r}")
        self.setup = Setup.of(self.setup)

    def markdown(self) -> str:
        return f"{MARKS[self.level]} **{self.level}**: {self.reason} · *setup:* {self.setup.text()}"


def worst(verdicts) -> str:
    """The worst level among verdicts (reproduced < close < not tested < not reproduced).
    Illustrations count only when there is nothing else: a section of illustrations only is an
    illustration, and an illustration never masks a failure."""
    levels = [v.level for v in verdicts]
    if not levels:
        raise ValueError("worst() of no verdicts")
    tested = [lvl for lvl in levels if lvl != "illustration"]
    return max(tested, key=SEVERITY.index) if tested else "illustration"


@dataclasses.dataclass
class Section:
    key: str
    """short id (used in the summary)"""
    title: str
    paper: str
    """what the paper claims (Markdown)"""
    body: list
    """Markdown lines of ours: tables, notes"""
    figures: list
    """[(caption, Path)] figures to link"""
    verdicts: list
    """[Verdict]; empty for the sections beyond the paper"""

    @property
    def level(self) -> str | None:
        return worst(self.verdicts) if self.verdicts else None


"""Formatting for the page: numbers (fmt), Markdown tables (md_table), booleans read from tables."""

from __future__ import annotations

import numpy as np


def fmt(x, nd: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not np.isfinite(x):
        return "-"
    return f"{x:.{nd}f}"


def _cell(v) -> str:
    return str(v).replace("|", "\\|").replace("\n", " ")


def md_table(headers, rows) -> list[str]:
    """Markdown table lines; '|' inside a cell is escaped."""
    lines = ["| " + " | ".join(_cell(h) for h in headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in rows]
    return lines


def _bool(v) -> bool:
    if isinstance(v, str):
        return v.strip().lower() in ("true", "1", "yes")
    return bool(v)


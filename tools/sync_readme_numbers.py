"""Rewrites the numbers of README.md that come from sidecars and executed notebooks
(`mw_lib.report.readme_numbers`).

    python tools/sync_readme_numbers.py            # list the stale numbers
    python tools/sync_readme_numbers.py --write    # rewrite them in README.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mw_lib import REPO_ROOT  # noqa: E402
from mw_lib.report import readme_numbers  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="rewrite README.md")
    args = parser.parse_args(argv)
    readme = REPO_ROOT / "README.md"
    text = readme.read_text()
    rows = readme_numbers.stale_readme_numbers(text)
    for source, written, current in rows:
        print(f"{source}: {written!r} -> {current!r}")
    if args.write and rows:
        readme.write_text(readme_numbers.fill_readme(text))
        print(f"rewrote {len(rows)} numbers in {readme}")
    return 0 if args.write or not rows else 1


if __name__ == "__main__":
    raise SystemExit(main())

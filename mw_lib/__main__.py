"""Entry point: `python -m mw_lib <command> ...` (see mw_lib/cli.py)."""

from mw_lib.cli import main

if __name__ == "__main__":
    raise SystemExit(main())

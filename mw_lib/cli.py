"""Command-line interface: `python -m mw_lib <command> [options] [--json]`.

Every command lives in its own module under `mw_lib/commands/`, exposing

    NAME: str                      # the sub-command's name
    HELP: str                      # one line for `--help`
    def add_arguments(parser)      # its options
    def run(args) -> dict          # does the work, returns the result as a JSON-able dict

With `--json` the result is printed as exactly one JSON object on standard output; otherwise
as `key: value` lines. A `MwError` (bad input) is printed to standard error with exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys

import numpy as np

from mw_lib.errors import MwError

# Modules under mw_lib.commands, in the order `--help` lists them. A module that is missing
# (a feature not built yet) is skipped so that the other commands keep working.
COMMAND_MODULES = ("model", "bench", "beats", "track_frequency", "dance")


def _to_jsonable(value):
    """Converts numpy scalars and arrays (recursively) into plain Python for `json.dumps`."""
    if isinstance(value, dict):
        return {str(k): _to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _to_jsonable(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m mw_lib", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for module_name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"mw_lib.commands.{module_name}")
        except ModuleNotFoundError as err:
            if err.name == f"mw_lib.commands.{module_name}":
                continue
            raise
        cmd = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(cmd)
        cmd.add_argument("--json", action="store_true", help="print one JSON object on stdout")
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args._run(args)
    except MwError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    result = _to_jsonable(result)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
    return 0

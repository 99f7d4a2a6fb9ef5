"""Command-line interface: `python -m mw_lib <command> [options] [--json]` (or the `mw_lib` script).

Commands: model, bench, beats, track-frequency, dance (the library's tools); train-low, train-grf,
train-high (the three trainers), train-beats (the beat tracker's); notebooks (the headless notebook
runner); report (REPORT.md). The old entry points (`python -m mw_lib.training.low_level`,
`mw_lib.training.grf`, `mw_lib.training.high_level`, `mw_lib.music.train_beats`, and the module
paths of before issue 16 that `mw_lib._aliases` maps onto them) forward to these commands.
`python -m mw_lib <command> --help` lists a command's flags, each with its default.

Every command lives in its own module under `mw_lib/commands/`, exposing

    NAME: str                      # the sub-command's name
    HELP: str                      # one line for `--help`
    def add_arguments(parser)      # its options
    def run(args) -> dict          # does the work, returns the result as a JSON-able dict

With `--json` the result is printed as exactly one JSON object on standard output; otherwise
as `key: value` lines. What the work itself prints (training logs, progress) goes to standard error.

Exit status:
    0  success
    1  the command ran and failed (e.g. a notebook raised; the message names it), or a bug
    2  usage error: an unknown command or flag, a missing or malformed argument (argparse)
    3  bad input: a `MwError` (a missing audio file or checkpoint, a value out of range),
       printed as `error: <message>` on standard error
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
import sys

import numpy as np

from mw_lib.commands._common import CommandFailed
from mw_lib.errors import MwError

# Modules under mw_lib.commands, in the order `--help` lists them. A module that is missing
# (a feature not built yet) is skipped so that the other commands keep working.
COMMAND_MODULES = ("model", "bench", "beats", "track_frequency", "robustness", "dance",
                   "train_low", "train_grf", "train_high", "train_beats", "select_low", "notebooks", "report")

# Exit statuses (see the module docstring).
EXIT_OK = 0
EXIT_FAILED = CommandFailed.exit_status  # 1, as Python's own for an uncaught exception
EXIT_USAGE = 2  # argparse's own
EXIT_BAD_INPUT = 3
# Commands with more flags than this show `[options]` in their usage line instead of every flag.
LONG_USAGE_FLAGS = 20

EPILOG = """exit status:
  0  success
  1  the command ran and failed (e.g. a notebook raised), or a bug
  2  usage error (unknown command or flag, missing or malformed argument)
  3  bad input (MwError: e.g. a missing audio file or checkpoint), message on stderr

`python -m mw_lib COMMAND --help` lists the command's flags with their defaults."""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows every optional flag's default (unless its help already states one: `(default...`)
    and keeps the line breaks of descriptions and epilogs."""

    def _get_help_string(self, action):
        help_text = action.help or ""
        if action.required or "%(default)" in help_text or re.search(r"\(default\b", help_text):
            return help_text
        return super()._get_help_string(action)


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


def _selected_command(argv):
    """The command named in argv (its first token that is not an option), or None."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The parser of every command. With `argv`, only the command it names gets its flags (the
    others are listed by name and help), so that a command does not import the others' modules
    (the trainers' take seconds); without, every command gets its flags."""
    selected = None if argv is None else _selected_command(argv)
    parser = argparse.ArgumentParser(prog="python -m mw_lib", description=__doc__.splitlines()[0],
                                     epilog=EPILOG, formatter_class=HelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"mw_lib.commands.{module_name}")
        except ModuleNotFoundError as err:
            if err.name == f"mw_lib.commands.{module_name}":
                continue
            raise
        cmd = sub.add_parser(module.NAME, help=module.HELP, description=module.__doc__ or module.HELP,
                             epilog=EPILOG, formatter_class=HelpFormatter)
        if argv is not None and module.NAME != selected:
            continue
        module.add_arguments(cmd)
        cmd.add_argument("--json", action="store_true", help="print one JSON object on stdout")
        for action in cmd._actions:  # a flag without help still shows its default
            if action.option_strings and action.help is None:
                action.help = "(default: %(default)s)"
        if len(cmd._actions) > LONG_USAGE_FLAGS:  # the trainers: --help lists them, grouped
            cmd.usage = "%(prog)s [options]  (--help lists them with their defaults)"
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)  # usage errors: exit status 2
    try:
        result = args._run(args)
    except MwError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except CommandFailed as err:
        print(f"failed: {err}", file=sys.stderr)
        return err.exit_status
    result = _to_jsonable(result)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
    return EXIT_OK

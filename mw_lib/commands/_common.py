"""Shared pieces of the commands: flags derived from config dataclasses, output-folder checks.

The training commands take their flags from the trainers' own config dataclasses (one owner per
setting): `add_config_arguments(parser, PPOConfig(), dest="ppo")` adds one flag per field, with the
field's docstring as help and the instance's value as default, and `config_from_args(args,
PPOConfig(), dest="ppo")` builds the config back from the parsed flags. A field holding a nested
dataclass (TaskConfig.reward) becomes a group of flags named after it (`--reward-swing-contact`).

The old entry points (`python -m mw_lib.training.low_level ...`, `python -m mw_lib.music.train_beats
...`, recorded in the shipped sidecars) forward to these commands; their flags that the commands
spell otherwise are kept as aliases (`add_config_arguments(aliases=...)`, `add_old_spellings`).
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import dataclasses
import inspect
import sys
import textwrap
import types
import typing
from pathlib import Path

from mw_lib.errors import MwError


class CommandFailed(Exception):
    """The command ran and failed (e.g. a notebook raised): the CLI prints it and exits with 1.

    Not a `MwError`: the input was fine, the work it asked for failed.
    """

    exit_status = 1


# ---------------------------------------------------------------------------- dataclass flags

def field_docs(cls) -> dict:
    """Returns {field name: docstring} of a dataclass whose fields are documented the CleanRL way
    (a string literal right under each field), whitespace collapsed to one line."""
    docs = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body
        for node, after in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def optional_type(parse):
    """A flag type that reads 'none' as None and anything else with `parse`."""

    def read(text: str):
        return None if text.strip().lower() == "none" else parse(text)

    read.__name__ = getattr(parse, "__name__", "value")
    return read


def _strip_optional(hint):
    """Returns (inner type, whether None is allowed) of a hint like `float | None`."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(args) < len(typing.get_args(hint)):
            return args[0], True
    return hint, False


_METAVARS = {int: "N", float: "X", str: "NAME"}


def read_bool(text: str) -> bool:
    """A flag value 'true'/'false' (also yes/no, on/off, 1/0; any case)."""
    word = text.strip().lower()
    if word in ("true", "yes", "on", "1"):
        return True
    if word in ("false", "no", "off", "0"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


read_bool.__name__ = "bool"


class BoolValueAction(argparse.Action):
    """A true/false flag that also takes its value: `--x`, `--x true`, `--x false`, `--no-x`
    (`--no-x V` sets the opposite of V), as the commands recorded by older sidecars spell it
    (`--diff-input true`)."""

    def __init__(self, option_strings, dest, default=None, help=None, **kwargs):
        names = list(option_strings)
        names += ["--no-" + name[2:] for name in option_strings if name.startswith("--")]
        super().__init__(names, dest, nargs="?", const=True, default=default, type=read_bool,
                         metavar="BOOL", help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        value = bool(values)
        setattr(namespace, self.dest, not value if option_string.startswith("--no-") else value)


def _flag_kwargs(hint, value, doc: str, choices=None, bool_values: bool = False) -> dict:
    """argparse keyword arguments of one field (type, nargs, metavar, help)."""
    inner, nullable = _strip_optional(hint)
    help_text = doc.replace("%", "%%")
    if inner is bool and not nullable:
        if bool_values:
            return {"action": BoolValueAction,
                    "help": help_text + "; the flag alone is true, with a value true or false, "
                                        "its --no- form false"}
        # BooleanOptionalAction adds --no-<flag> and appends the default to the help itself.
        return {"action": argparse.BooleanOptionalAction, "help": help_text}
    origin = typing.get_origin(inner) or inner
    if origin is tuple:
        elems = {type(v) for v in value or ()}
        elem = int if elems == {int} else str if elems == {str} else float
        # A tuple of floats (a range, per-joint scales) keeps its length; one of ints (layer
        # widths) may change it; an empty one (a table) takes any number.
        nargs = "*" if not value else len(value) if elem is float else "+"
        kwargs = {"type": elem, "nargs": nargs, "metavar": _METAVARS[elem]}
    elif inner in (int, float, str):
        parse = optional_type(inner) if nullable else inner
        kwargs = {"type": parse, "metavar": _METAVARS[inner]}
    else:
        raise TypeError(f"no flag type for a field of type {hint!r}")
    if choices is not None:
        kwargs["choices"] = tuple(choices)
        kwargs.pop("metavar", None)
    if nullable:
        help_text += "; 'none' for None"
    kwargs["help"] = help_text  # the CLI's formatter appends the default
    return kwargs


def flag_name(prefix: str, field: str) -> str:
    return "--" + prefix + field.replace("_", "-")


def add_config_arguments(parser, default, *, dest: str, prefix: str = "", title: str | None = None,
                         aliases: dict | None = None, choices: dict | None = None,
                         skip=(), bool_values: bool = False) -> None:
    """Adds one flag per field of the dataclass instance `default` (its values are the defaults).

    dest: namespace of the parsed values (`args.<dest>.<field>` via getattr); prefix: put before
    each flag name; aliases: {field: [extra flag names]} (for a nested dataclass field: {field:
    {its field: [...]}}); choices: {field: allowed values}; skip: fields to leave out (the command
    sets them itself); bool_values: true/false fields take an optional value (`BoolValueAction`)
    instead of being plain `--x/--no-x` switches. A nested dataclass field becomes its own group,
    its flags prefixed with the field's name.
    """
    cls = type(default)
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    summary = (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else ""
    group = parser.add_argument_group(
        title or f"{cls.__name__} ({cls.__module__}.{cls.__qualname__})", summary or None)
    nested = []
    for field in dataclasses.fields(cls):
        if field.name in skip:
            continue
        value = getattr(default, field.name)
        if dataclasses.is_dataclass(value):
            nested.append(field)
            continue
        names = [flag_name(prefix, field.name), *(aliases or {}).get(field.name, ())]
        kwargs = _flag_kwargs(hints[field.name], value, docs.get(field.name, field.name.replace("_", " ")),
                              (choices or {}).get(field.name), bool_values)
        group.add_argument(*names, dest=f"{dest}.{field.name}", default=value, **kwargs)
    for field in nested:
        sub = getattr(default, field.name)
        doc = docs.get(field.name, field.name)
        add_config_arguments(parser, sub, dest=f"{dest}.{field.name}",
                             prefix=f"{prefix}{field.name.replace('_', '-')}-",
                             title=f"{cls.__name__}.{field.name} "
                                   f"({type(sub).__module__}.{type(sub).__qualname__}): {doc}",
                             choices=(choices or {}).get(field.name), skip=(),
                             aliases=(aliases or {}).get(field.name), bool_values=bool_values)


class OldSpelling(argparse.Action):
    """A flag of an old entry point that stands for values of this command's flags.

    sets: {dest of a flag: its value} for a switch (`--plain`), or {dest: function(value,
    current value) -> new value} for a flag that takes a value (`--threads N`, `--lr X`). The
    flag's own dest records that it was given (False / None otherwise). Flags are applied in
    command-line order, so one given after it wins.
    """

    def __init__(self, option_strings, dest, sets, type=None, metavar=None, help=None, **kwargs):
        self.sets = dict(sets)
        takes_value = any(callable(v) for v in self.sets.values())
        super().__init__(option_strings, dest, nargs=None if takes_value else 0,
                         type=type if takes_value else None, default=None if takes_value else False,
                         metavar=metavar if takes_value else None, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, True if self.nargs == 0 else values)
        for key, value in self.sets.items():
            if callable(value):
                value = value(values, getattr(namespace, key, None))
            setattr(namespace, key, value)


def the_value(value, current):
    """`OldSpelling` target that takes the flag's value as it is."""
    return value


def add_old_spellings(parser, entry_point: str, spellings: dict) -> None:
    """Adds the flags of an old entry point that this command spells otherwise, in their own group.

    spellings: {flag: (sets, help)} or {flag: (sets, help, type, metavar)} (see `OldSpelling`).
    """
    group = parser.add_argument_group(
        f"old spellings (of {entry_point}, which forwards here; recorded in older sidecars)")
    for flag, spec in spellings.items():
        sets, help_text, *typed = spec
        kwargs = dict(zip(("type", "metavar"), typed))
        group.add_argument(flag, action=OldSpelling, sets=sets, help=help_text,
                           dest="old_spelling." + flag.lstrip("-").replace("-", "_"), **kwargs)


def config_from_args(args, default, *, dest: str):
    """Returns `default` with every field replaced by its parsed flag (nested ones too).

    A value the config's own checks reject (its __post_init__) is bad input: MwError.
    """
    changes = {}
    for field in dataclasses.fields(default):
        value = getattr(default, field.name)
        key = f"{dest}.{field.name}"
        if dataclasses.is_dataclass(value):
            changes[field.name] = config_from_args(args, value, dest=key)
        elif hasattr(args, key):
            parsed = getattr(args, key)
            changes[field.name] = tuple(parsed) if isinstance(value, tuple) and parsed is not None else parsed
    try:
        return dataclasses.replace(default, **changes)
    except (ValueError, TypeError) as err:
        raise MwError(f"invalid {type(default).__name__}: {err}") from None


def config_flags(config, default, *, prefix: str = "") -> list[str]:
    """The flags (`add_config_arguments`' names) that turn `default` into `config`: one per field
    whose value differs, nested dataclasses with their prefix; parsing them back with the same
    parser gives `config` again (tested). This is how the trainers record the command that
    reproduces a run, whatever its configs were."""
    out = []
    for field in dataclasses.fields(default):
        value, base = getattr(config, field.name), getattr(default, field.name)
        if dataclasses.is_dataclass(base):
            out += config_flags(value, base, prefix=f"{prefix}{field.name.replace('_', '-')}-")
            continue
        if value == base or (isinstance(value, (tuple, list)) and isinstance(base, (tuple, list))
                             and tuple(value) == tuple(base)):
            continue
        name = flag_name(prefix, field.name)
        if isinstance(value, bool):
            out.append(name if value else "--" + prefix + "no-" + field.name.replace("_", "-"))
        elif value is None:
            out.append(f"{name} none")
        elif isinstance(value, (tuple, list)):
            out.append(" ".join([name, *(repr(v) if isinstance(v, float) else str(v) for v in value)]))
        else:
            out.append(f"{name} {value!r}" if isinstance(value, float) else f"{name} {value}")
    return out


def command_path(path) -> str:
    """A path as a recorded command should give it: relative to the repository when inside it."""
    return str(repo_relative(Path(path)))


def param_default(func, name: str):
    """The default of parameter `name` of `func` (so a flag shows the function's own default)."""
    return inspect.signature(func).parameters[name].default


# ---------------------------------------------------------------------------- paths

class RepoPath(type(Path())):
    """A default path given relative to the repository root: `--help` (and docs/cli.md) show it
    as written, `repo_path` resolves it there. A path the user types is taken as typed."""


def repo_relative(path) -> Path:
    """Returns a path of the repository as a RepoPath default (relative to the root)."""
    from mw_lib import REPO_ROOT

    path = Path(path)
    if not is_under(path, REPO_ROOT):
        return path
    # resolve() both, as is_under does: a relative path typed at the root is under it too.
    return RepoPath(path.resolve().relative_to(Path(REPO_ROOT).resolve()))


def repo_path(path) -> Path:
    """Returns a RepoPath default under the repository root, any other path as it is."""
    from mw_lib import REPO_ROOT

    return REPO_ROOT / path if isinstance(path, RepoPath) else Path(path)


def is_under(path: Path, root: Path) -> bool:
    path, root = Path(path).resolve(), Path(root).resolve()
    return path == root or root in path.parents


def add_out_arguments(parser, default: RepoPath, what: str = "the run's files") -> None:
    """--out DIR (default a scratch folder of the repository) and --allow-results."""
    parser.add_argument("--out", type=Path, default=default, metavar="DIR",
                        help=f"folder for {what}, created; files of an earlier run there are "
                             "overwritten (the default is relative to the repository)")
    parser.add_argument("--allow-results", action="store_true",
                        help="allow --out under results/, where the shipped checkpoints live "
                             "(refused otherwise, so that a run never overwrites them)")


def check_out_dir(out, allow_results: bool, *, flag: str = "--out", keep=()) -> Path:
    """Returns `out` resolved, or raises MwError: a file, a folder under results/ without
    --allow-results, or one of the folders in `keep` (the inputs of the run)."""
    from mw_lib import RESULTS_DIR

    out = repo_path(out).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise MwError(f"{flag} {out} is a file, not a folder")
    if is_under(out, RESULTS_DIR) and not allow_results:
        raise MwError(f"{flag} {out} is under {RESULTS_DIR} (the shipped checkpoints and results); "
                      "pass --allow-results to write there, or pick another folder")
    for other in keep:
        if other is not None and repo_path(other).resolve() == out:
            raise MwError(f"{flag} {out} is also the run's input folder; pick another one")
    return out


@contextlib.contextmanager
def stdout_to_stderr():
    """Sends what the work prints (SB3's log, progress bars, the runner's lines) to stderr, so that
    stdout holds only the command's result (one JSON object with --json)."""
    with contextlib.redirect_stdout(sys.stderr):
        yield


def training_result(out: Path, sidecar: dict, command_wall_s: float, **extra) -> dict:
    """The JSON-able summary a training command returns: where its files are and how fast it ran."""
    return {
        "out": str(out),
        "checkpoint": str(out / "policy.zip"),
        "vecnormalize": str(out / "vecnormalize.pkl"),
        "sidecar": str(out / "policy.json"),
        "tensorboard": str(out / "tensorboard"),
        "steps": int(sidecar["env_steps"]),
        "wall_time_s": float(sidecar["wall_time_s"]),
        "steps_per_s": float(sidecar["env_steps_per_s"]),
        "command_wall_s": float(command_wall_s),
        "seed": sidecar["seed"],
        "git_commit": sidecar.get("git_commit"),
        **extra,
    }

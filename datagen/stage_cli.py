"""One command-line style for every stage (`distnav <job>` or `python -m <stage module>`).

Each stage's `main()` builds its parser with `stage_parser`: a jsonargparse parser whose
`--help` shows every option's type and default, that reads YAML with `--config` (given
several times, later files override earlier ones; flags override files, in the order
given), and prints the resolved settings with `--print_config`. The option names of the
YAML are those of the flags with `_` for `-` (`--num-shards 2` is `num_shards: 2`). A run
writes the settings it resolved beside its outputs (`save_config`), so that
`--config <that file>` runs it again. LightningCLI (`distnav train`) is the same
jsonargparse underneath and saves its own `config.yaml` into each run's log folder.

Bad settings are refused before a stage does anything, with a message that says where:

- a `--config` file is checked when it is read (`ConfigFile`): its syntax (YAML, or JSON
  for a `.json` file), that it is a mapping, that every key is a setting of this stage
  (given once), and each value against its option's type and choices; `null` only where
  the option's default is null. Every error names the file, the line and the key:
  `config file bad.yaml, line 2: num_shards: Expected a <class 'int'>. Got value: many`.
- a config dataclass checks its own fields (`check_field_types`: an int field holds an
  int, not a bool or a float; a str a str; ...) and ranges, raising `FieldError`, which
  names the field and the value; `checked` turns it into the parser's error and adds the
  config file and line the value came from (`field_source`).

It lives at the bottom layer so that every stage (datagen, model, navigator) may use it.
"""

from __future__ import annotations

import argparse
import contextvars
import dataclasses
import difflib
import json
import math
import re
import sys
import types
import typing
from collections.abc import Callable
from pathlib import Path

import yaml
from jsonargparse import ActionConfigFile, ArgumentParser, DefaultHelpFormatter, Namespace, get_loader

T = typing.TypeVar("T")


class HelpFormatter(DefaultHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Type and default after every option; the module docstring's commands kept as written."""


class ConfigFileError(TypeError):
    """A `--config` file (or string) that is not valid settings of this stage; the message
    names the file, the line and the key. A TypeError, which jsonargparse reports as the
    parser's error (usage, then `error: <message>`, exit status 2)."""


class FieldError(ValueError):
    """A config field of the wrong type or out of range: `field` names it, `value` is what
    was received (both also in the message)."""

    def __init__(self, field: str, value: object, message: str):
        self.field, self.value = field, value
        super().__init__(message)


def require(ok: bool, field: str, value: object, message: str) -> None:
    """Raise FieldError(field, value, message) unless `ok`."""
    if not ok:
        raise FieldError(field, value, message)


def require_counts(obj, *names: str) -> None:
    """Each named field of the config `obj` an integer >= 1 (a bool is not one), else a
    FieldError naming the class and the field: `<Class>.<name> must be an integer >= 1`."""
    for name in names:
        v = getattr(obj, name)
        require(isinstance(v, int) and not isinstance(v, bool) and v >= 1, name, v,
                f"{type(obj).__name__}.{name} must be an integer >= 1, got {v!r}")


_TYPE_WORDS = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}


def _plain_hint(hint) -> tuple[type | None, bool]:
    """(the simple type of a field, whether None is allowed); None for a type this does not check."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        rest = [a for a in args if a is not type(None)]
        return (rest[0] if len(rest) == 1 and rest[0] in _TYPE_WORDS else None), type(None) in args
    return (hint if hint in _TYPE_WORDS else None), False


def check_field_types(obj) -> None:
    """Check that each bool / int / float / str field (or `X | None`) of a dataclass holds a
    value of that type: a bool is not an int, an int or float is not a str, NaN is no number.
    An int given for a float field becomes that float (1 -> 1.0), so that a recorded config
    is the same whichever was typed. Raises FieldError naming the first bad field."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        kind, optional = _plain_hint(hints[f.name])
        if kind is None or (value is None and optional):
            continue
        if kind is float:
            ok = isinstance(value, int | float) and not isinstance(value, bool) and not math.isnan(value)
            if ok and not isinstance(value, float):
                object.__setattr__(obj, f.name, float(value))
        elif kind is int:
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            ok = isinstance(value, kind)
        if not ok:
            what = _TYPE_WORDS[kind] + (" or null" if optional else "")
            raise FieldError(f.name, value, f"{f.name} must be {what}, got {value!r} ({type(value).__name__})")


_NOT_SETTINGS = ("help", "config", "print_config", "print_shtab", argparse.SUPPRESS)


class ConfigFile(ActionConfigFile):
    """`--config`: jsonargparse's config file action, which first checks the file (syntax,
    keys, each value) so that every error names the file, the line and the key."""

    def __call__(self, parser, cfg, values, option_string=None):
        if not isinstance(values, str):  # a dict given through the Python API: jsonargparse's own checks
            return super().__call__(parser, cfg, values, option_string)
        source, text, is_json = _read_config(values)
        lines = _key_lines(source, text, is_json)
        known = {a.dest.split(".")[0] for a in parser._actions if a.dest not in _NOT_SETTINGS}
        for key, line in lines.items():
            if key.split(".")[0] not in known:
                close = difflib.get_close_matches(key, sorted(known), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else f" (the settings: {', '.join(sorted(known))})"
                raise ConfigFileError(f"{source}, line {line}: unknown setting {key!r}{hint}")
        try:
            loaded = get_loader(parser.parser_mode)(text)
        except (ValueError, TypeError, yaml.YAMLError) as e:  # the loader's own checks (YAML aliases)
            raise ConfigFileError(f"{source}: cannot be loaded: {_tidy(e)}") from e
        for key, line in lines.items():
            _check_value(parser, key, loaded.get(key), f"{source}, line {line}")
        self.apply_config(parser, cfg, self.dest, values)
        origins = parser.__dict__.setdefault("_config_origins", {})
        for key, line in lines.items():
            origins[key] = (source, line, cfg.get(key))


def _read_config(values: str) -> tuple[str, str, bool]:
    """(how to name it, its text, whether it is JSON) of a --config value: a file, or YAML text."""
    path = Path(values)
    try:
        is_file, is_dir = path.is_file(), path.is_dir()
    except OSError:  # a long inline YAML string is no file name
        is_file = is_dir = False
    if is_file:
        try:
            return f"config file {path}", path.read_text(encoding="utf-8"), path.suffix.lower() == ".json"
        except (OSError, UnicodeDecodeError) as e:
            raise ConfigFileError(f"config file {path} cannot be read: {e}") from e
    if is_dir:
        raise ConfigFileError(f"config file {path} is a folder, not a YAML file")
    if "\n" in values or values.lstrip()[:1] in ("{", "[") or ": " in values:
        return "the --config string", values, False
    raise ConfigFileError(f"config file not found: {values} (relative to {Path.cwd()})")


def _key_lines(source: str, text: str, is_json: bool) -> dict[str, int]:
    """The top-level keys of a YAML / JSON mapping and the line of each (1-based)."""
    if is_json:
        try:
            json.loads(text)
        except json.JSONDecodeError as e:
            raise ConfigFileError(f"{source}, line {e.lineno}, column {e.colno}: invalid JSON: {e.msg}") from e
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f", line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = ", ".join(str(p) for p in (getattr(e, "context", None), getattr(e, "problem", None)) if p) or str(e)
        raise ConfigFileError(f"{source}{at}: invalid YAML: {what}") from e
    if node is None:
        raise ConfigFileError(f"{source} holds no settings (expected a mapping, e.g. `seed: 0`)")
    if not isinstance(node, yaml.MappingNode):
        kind = "list" if isinstance(node, yaml.SequenceNode) else f"single value {node.value!r}"
        raise ConfigFileError(f"{source}, line {node.start_mark.line + 1}: expected a mapping of setting names to values, got a {kind}")
    lines: dict[str, int] = {}
    for key, _ in node.value:
        line = key.start_mark.line + 1
        if not isinstance(key, yaml.ScalarNode):
            raise ConfigFileError(f"{source}, line {line}: a setting's name must be a plain word")
        if key.value in lines:
            raise ConfigFileError(f"{source}, line {line}: {key.value} is given twice (first on line {lines[key.value]})")
        lines[key.value] = line
    return lines


def _admits_none(action: argparse.Action) -> bool:
    if action.default is None:
        return True
    hint = getattr(action, "_typehint", None)
    return hint is typing.Any or type(None) in typing.get_args(hint)


def _tidy(e: BaseException) -> str:
    """jsonargparse's message on one line, without its `Parser key "x":` prefix."""
    return " ".join(re.sub(r'^Parser key "[^"]*":', "", str(e).strip()).split()) or type(e).__name__


def _check_value(parser: ArgumentParser, key: str, value, where: str) -> None:
    action = next((a for a in parser._actions if a.dest == key), None)
    if value is None and action is not None and not _admits_none(action):
        raise ConfigFileError(f"{where}: {key}: null is not a value of this setting (default {action.default!r}); leave the key out for the default")
    ns = Namespace()
    ns[key] = value
    try:  # in a fresh context: the parse in progress has jsonargparse's lenient checks on
        contextvars.Context().run(parser.validate, ns, skip_required=True)
    except (TypeError, ValueError, KeyError, AssertionError) as e:
        raise ConfigFileError(f"{where}: {key}: {_tidy(e)}") from e


class StageParser(ArgumentParser):
    """A jsonargparse parser that remembers, per parse, which config file and line each
    setting came from (for `field_source`)."""

    def parse_args(self, *args, **kwargs) -> Namespace:  # type: ignore[override]
        self._config_origins: dict[str, tuple[str, int, object]] = {}
        return super().parse_args(*args, **kwargs)


def stage_parser(doc: str | None, prog: str | None = None) -> ArgumentParser:
    """A stage's parser with `--config` (YAML, checked as it is read) and `--print_config`."""
    parser = StageParser(prog=prog, description=doc, formatter_class=HelpFormatter)
    parser.add_argument(
        "--config", action=ConfigFile,
        help="a YAML file of these settings (keys: the option names with _ for -); flags after it override it",
    )
    return parser


def field_source(parser: ArgumentParser, cfg: Namespace, key: str) -> str:
    """` (config file <path>, line <n>)` when the value of `key` in the parsed settings is the
    one a --config file gave (no later flag replaced it); else the empty string."""
    origin = getattr(parser, "_config_origins", {}).get(key)
    if origin is None or key not in cfg or cfg[key] != origin[2]:
        return ""
    return f" ({origin[0]}, line {origin[1]})"


def checked(parser: ArgumentParser, cfg: Namespace, build: Callable[[], T]) -> T:
    """`build()` (a config dataclass from the parsed settings), its FieldError or ValueError
    reported as the parser's error, with the config file and line of the field's value."""
    try:
        return build()
    except FieldError as e:
        parser.error(f"{e}{field_source(parser, cfg, e.field)}")
    except (ValueError, FileNotFoundError) as e:
        parser.error(str(e))


def resolved(parser: ArgumentParser, cfg: Namespace) -> str:
    """The settings of a parsed command line as YAML, without the --config files themselves."""
    cfg = cfg.clone()
    if "config" in cfg:
        del cfg["config"]
    return parser.dump(cfg)


def save_config(parser: ArgumentParser, cfg: Namespace, path: str | Path) -> Path:
    """Write the resolved settings to `path` (a YAML file, its folder made if needed)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"# {invocation()}\n" + resolved(parser, cfg))
    return path


def save_results(parser: ArgumentParser, cfg: Namespace, out: str | Path, results: dict, name: str = "results.json") -> Path:
    """Write a job's numbers to `out/<name>` (JSON) and its resolved settings to
    `out/config.yaml`; returns the JSON file's path."""
    path = Path(out) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=2))
    save_config(parser, cfg, path.parent / "config.yaml")
    return path


def invocation(module: str | None = None) -> str:
    """The command that started this process, as typed: `distnav <job> ...` when the
    dispatcher (navigator/cli.py) runs it, else `python -m <module> ...`."""
    first = Path(sys.argv[0]) if sys.argv and sys.argv[0] else Path("python")
    if first.name == "distnav" or first.parts[-2:] == ("navigator", "cli.py"):
        return " ".join(["distnav", *sys.argv[1:]])
    return " ".join([f"python -m {module}" if module else first.name, *sys.argv[1:]])

"""One command-line style for every stage (`distnav <job>` or `python -m <stage module>`).

Each stage's `main()` builds its parser with `stage_parser`: a jsonargparse parser whose
`--help` shows every option's type and default, that reads YAML with `--config` (given
several times, later files override earlier ones; flags override files, in the order
given), and prints the resolved settings with `--print_config`. The option names of the
YAML are those of the flags with `_` for `-` (`--num-shards 2` is `num_shards: 2`). A run
writes the settings it resolved beside its outputs (`save_config`), so that
`--config <that file>` runs it again. LightningCLI (`distnav train`) is the same
jsonargparse underneath and saves its own `config.yaml` into each run's log folder.

It lives at the bottom layer so that every stage (datagen, model, navigator) may use it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from jsonargparse import ActionConfigFile, ArgumentParser, DefaultHelpFormatter, Namespace


class HelpFormatter(DefaultHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Type and default after every option; the module docstring's commands kept as written."""


def stage_parser(doc: str | None, prog: str | None = None) -> ArgumentParser:
    """A stage's parser with `--config` (YAML) and `--print_config`."""
    parser = ArgumentParser(prog=prog, description=doc, formatter_class=HelpFormatter)
    parser.add_argument(
        "--config", action=ActionConfigFile,
        help="a YAML file of these settings (keys: the option names with _ for -); flags after it override it",
    )
    return parser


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

"""Validate before writing: every setting of `distnav data` (DataGenConfig, RunOptions,
--out) and every --config file of any stage (datagen/stage_cli.py) is checked first; a bad
one gives an error that names the file, the line and the field, and creates nothing."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from datagen.dataset import generate
from datagen.dataset.generate import DataGenConfig, RunOptions, run
from datagen.dataset.lock import StoreFolderError, lock_path
from datagen.dataset.store import open_store
from datagen.stage_cli import FieldError, checked, stage_parser
from navigator import cli

TINY = ["--world", "small", "--num-shards", "1", "--episodes-per-shard", "1", "--steps-per-episode", "8", "--sample-every-steps", "8", "--workers", "1"]


def fails(capsys, argv: list[str], main=generate.main) -> str:
    """The stderr of a run that must end in the parser's error (exit status 2)."""
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2, (argv, e.value.code)
    return " ".join(capsys.readouterr().err.split())


def test_a_negative_seed_is_refused_creating_nothing_and_the_retry_works(tmp_path, capsys):
    """--seed -1 used to crash inside numpy after creating an empty store, whose config then
    refused the retry; now it is a named error before anything exists."""
    out = tmp_path / "s.zarr"
    err = fails(capsys, ["--out", str(out), "--seed", "-1", *TINY])
    assert "seed must be in [0, 2**63), got -1" in err
    assert list(tmp_path.iterdir()) == []  # no store, no lock file, no config file
    generate.main(["--out", str(out), "--seed", "0", *TINY])
    assert json.loads(capsys.readouterr().out)["complete_shards"] == 1
    assert open_store(out)["complete"][...].all() and open_store(out).attrs["seed"] == 0


def write(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("name, text, named", [
    ("bad.json", '{"num_shards": 2,,}', ["line 1, column 18", "invalid JSON"]),
    ("syntax.yaml", "num_shards: 2\nsteps_per_episode: [8,\n", ["line 3", "invalid YAML"]),
    ("many.yaml", "seed: 1\nnum_shards: many\n", ["line 2", "num_shards", "many"]),
    ("half.yaml", "num_shards: 2.5\n", ["line 1", "num_shards", "2.5"]),
    ("bool.yaml", "num_shards: true\n", ["line 1", "num_shards", "True"]),
    ("null.yaml", "\n\nfirst_house: null\n", ["line 3", "first_house", "null"]),
    ("typo.yaml", "num_shards: 2\nnum_shardz: 3\n", ["line 2", "unknown setting 'num_shardz'", "did you mean 'num_shards'"]),
    ("twice.yaml", "seed: 1\nseed: 2\n", ["line 2", "seed is given twice (first on line 1)"]),
    ("choice.yaml", "backend: slurm\n", ["line 1", "backend", "slurm"]),
    ("list.yaml", "- 1\n- 2\n", ["line 1", "expected a mapping", "list"]),
    ("empty.yaml", "", ["holds no settings"]),
    ("negative.yaml", "num_shards: 1\nseed: -1\n", ["seed must be in [0, 2**63), got -1", "line 2"]),
])
def test_a_bad_config_file_is_named_with_its_line_and_field(tmp_path, capsys, name, text, named):
    config = write(tmp_path, name, text)
    out = tmp_path / "out.zarr"
    err = fails(capsys, ["--config", str(config), "--out", str(out), "--workers", "1"])
    assert f"config file {config}" in err, err
    for s in named:
        assert s in err, (s, err)
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # nothing created


def test_a_missing_config_file_and_a_bad_inline_config_are_named(tmp_path, capsys):
    err = fails(capsys, ["--config", str(tmp_path / "nowhere.yaml")])
    assert f"config file not found: {tmp_path / 'nowhere.yaml'}" in err
    err = fails(capsys, ["--config", '{"num_shards": 2,,}'])
    assert "the --config string, line 1, column 18: invalid YAML" in err


def test_a_flag_after_the_file_replaces_its_value_and_is_not_blamed_on_it(tmp_path, capsys):
    config = write(tmp_path, "c.yaml", "seed: 5\n")
    err = fails(capsys, ["--config", str(config), "--seed", "-2", "--out", str(tmp_path / "o")])
    assert "got -2" in err and "c.yaml" not in err


def small_parser():
    """A stage parser like inspect's / export's (a positional) and eval's (choices, lists)."""
    ap = stage_parser("a job")
    ap.add_argument("store", type=str, help="a positional, as `distnav inspect` has")
    ap.add_argument("--houses", type=int, default=3)
    ap.add_argument("--methods", nargs="+", default=["a"], choices=["a", "b"])
    ap.add_argument("--address", type=str | None, default=None)
    return ap


@pytest.mark.parametrize("text, named", [
    ("store: s\nhouses: lots\n", ["line 2", "houses", "lots"]),
    ("store: s\nmethods: [a, c]\n", ["line 2", "methods", "'c'"]),
    ("store: s\nhoused: 3\n", ["line 2", "unknown setting 'housed'"]),
    ("store: s\n  houses: 3\n", ["line 2", "invalid YAML"]),
    ("store: s\nhouses: null\n", ["line 2", "houses: null is not a value"]),
])
def test_every_stage_parser_names_the_file_line_and_key(tmp_path, capsys, text, named):
    config = write(tmp_path, "job.yaml", text)
    err = fails(capsys, ["--config", str(config)], main=small_parser().parse_args)
    assert f"config file {config}" in err
    for s in named:
        assert s in err, (s, err)


def test_a_good_file_parses_and_a_field_error_names_where_its_value_came_from(tmp_path, capsys):
    config = write(tmp_path, "job.yaml", "# a comment\nstore: s\naddress: null\nhouses: -4\n")
    ap = small_parser()
    args = ap.parse_args(["--config", str(config)])
    assert args.houses == -4 and args.store == "s" and args.address is None

    def build():
        if args.houses < 0:
            raise FieldError("houses", args.houses, f"houses must be >= 0, got {args.houses}")

    err = fails(capsys, [], main=lambda _: checked(ap, args, build))
    assert f"houses must be >= 0, got -4 (config file {config}, line 4)" in err


def test_distnav_eval_and_inspect_name_the_bad_config_file(tmp_path, capsys):
    bad = write(tmp_path, "bad.yaml", "houses: 2\nmax_steps: [\n")
    err = fails(capsys, ["eval", "--config", str(bad)], main=cli.main)
    assert f"config file {bad}, line 3" in err and "invalid YAML" in err
    typed = write(tmp_path, "typed.yaml", f"store: {tmp_path}\nmax_samples: 1.5\n")
    err = fails(capsys, ["inspect", "--config", str(typed)], main=cli.main)
    assert f"config file {typed}, line 2: max_samples" in err


@pytest.mark.parametrize("field, value, named", [
    ("num_shards", "2", "num_shards must be an integer or null, got '2'"),
    ("num_shards", True, "num_shards must be an integer or null, got True"),
    ("steps_per_episode", 16.0, "steps_per_episode must be an integer, got 16.0"),
    ("first_house", None, "first_house must be an integer, got None"),
    ("seed", 2**63, "seed must be in [0, 2**63)"),
    ("seed", -1, "got -1"),
    ("split", 3, "split must be a string, got 3"),
    ("frontier_fraction", math.nan, "frontier_fraction must be a number"),
    ("frontier_fraction", "0.5", "frontier_fraction must be a number"),
    ("min_band_overlap_m", math.inf, "min_band_overlap_m must be >= 0 and finite"),
    ("semantic_mode", "lidar", "semantic_mode must be"),
    ("collision", "bounce", "collision must be"),
])
def test_every_datagen_field_is_type_and_range_checked(field, value, named):
    """Wrong types are FieldErrors naming the field, never a TypeError from a comparison."""
    with pytest.raises(FieldError, match=named.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[").replace("*", r"\*")) as e:
        DataGenConfig(**{field: value})
    assert e.value.field == field


def test_an_int_for_a_float_field_is_recorded_as_that_float():
    cfg = DataGenConfig(world="small", frontier_fraction=1, min_band_overlap_m=0)
    assert dataclasses.asdict(cfg) == dataclasses.asdict(DataGenConfig(world="small", frontier_fraction=1.0, min_band_overlap_m=0.0))
    assert isinstance(cfg.frontier_fraction, float) and isinstance(cfg.min_band_overlap_m, float)


@pytest.mark.parametrize("kwargs, named", [
    ({"workers": 0}, "workers must be >= 1, got 0"),
    ({"workers": 1.5}, "workers must be an integer"),
    ({"backend": "slurm"}, "backend must be one of"),
    ({"address": "auto"}, "address is a Ray cluster's"),
])
def test_run_options_are_checked_before_anything_is_written(tmp_path, capsys, kwargs, named):
    with pytest.raises(FieldError, match=named):
        RunOptions(**kwargs)
    with pytest.raises(FieldError, match=named):
        run(tmp_path / "s.zarr", DataGenConfig(world="small", num_shards=1, episodes_per_shard=1, steps_per_episode=8), progress=False, **kwargs)
    flag = {"workers": "--workers", "backend": "--backend", "address": "--address"}
    (key, value), = kwargs.items()
    args = ["--out", str(tmp_path / "s.zarr"), *TINY, "--backend", "local", flag[key], str(value)]
    assert key in fails(capsys, args)
    assert list(tmp_path.iterdir()) == []


def test_an_out_that_is_no_store_is_refused_untouched(tmp_path, capsys):
    folder = tmp_path / "photos"
    folder.mkdir()
    (folder / "cat.jpg").write_bytes(b"\xff\xd8 not a store")
    err = fails(capsys, ["--out", str(folder), *TINY])
    assert f"--out {folder} is a non-empty folder that is not a distnav store" in err
    assert [p.name for p in folder.iterdir()] == ["cat.jpg"] and (folder / "cat.jpg").read_bytes() == b"\xff\xd8 not a store"
    assert not lock_path(folder).exists()
    a_file = tmp_path / "notes.txt"
    a_file.write_text("hello")
    assert f"--out {a_file} is a file" in fails(capsys, ["--out", str(a_file), *TINY])
    assert a_file.read_text() == "hello"
    with pytest.raises(StoreFolderError, match="not a distnav store"):
        run(folder, DataGenConfig(world="small", num_shards=1, episodes_per_shard=1, steps_per_episode=8), progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "photos"]


def test_an_empty_folder_becomes_the_store(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    summary = run(out, DataGenConfig(world="small", num_shards=1, episodes_per_shard=1, steps_per_episode=8), progress=False)
    assert summary["complete_shards"] == 1 and open_store(out)["complete"][...].all()


@pytest.mark.parametrize("flags, message", [
    (["--houses", "0"], "num_houses (--houses) must be >= 1, got 0"),
    (["--seed", "-1"], "seed (--seed) must be >= 0, got -1"),
    (["--first-house", "-2"], "first_house (--first-house) must be >= 0, got -2"),
    (["--max-steps", "0"], "max_steps (--max-steps) must be >= 1, got 0"),
    (["--workers", "0"], "workers (--workers) must be an integer >= 1, got 0"),
    (["--figures", "-1"], "figures (--figures) must be an integer >= 0, got -1"),
    (["--episodes-per-house", "101"], "episodes_per_house (--episodes-per-house) must be <= 100"),
])
def test_distnav_eval_names_each_bad_flag_and_creates_nothing(tmp_path, capsys, flags, message):
    out = tmp_path / "eval"
    with pytest.raises(SystemExit) as e:
        cli.main(["eval", "--methods", "RandomExp", "--out", str(out), *flags])
    assert e.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("make, field", [
    ("model.semexp_net:SemExpNetConfig", "hidden"),
    ("model.door_net:DoorNetConfig", "width"),
    ("navigator.rl.train:SemExpTrainConfig", "n_envs"),
])
@pytest.mark.parametrize("value", [0, -3, 2.0, True])
def test_counts_must_be_integers_of_at_least_one(make, field, value):
    import importlib

    from datagen.stage_cli import FieldError

    module, name = make.split(":")
    cls = getattr(importlib.import_module(module), name)
    with pytest.raises(FieldError, match=rf"{name}\.{field} must be an integer >= 1, got {value!r}") as e:
        cls(**{field: value})
    assert e.value.field == field and e.value.value is value

"""The `distnav` command (navigator/cli.py): one subcommand per job, each configured by flags
and YAML (`--config`) in one style (datagen/stage_cli.py), its --help showing every default,
its resolved settings written beside its outputs; the stage modules imported lazily."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from datagen.dataset.generate import DataGenConfig, config_path, run
from datagen.dataset.store import open_store
from datagen.stage_cli import save_results, stage_parser
from navigator import cli

REPO = Path(__file__).resolve().parents[1]
JOBS = ("data", "door-data", "inspect", "draw", "scan-report", "stats", "train", "train-doors", "train-ssc", "train-semexp", "door-metrics", "export", "ablate", "eval", "merge", "table", "compare", "bench")
# a tiny store: one house, one episode of 24 steps, a sample every 8: 3 samples
TINY = {"world": "small", "num_shards": 1, "episodes_per_shard": 1, "steps_per_episode": 24, "sample_every_steps": 8}


def help_of(capsys, monkeypatch, *argv: str) -> str:
    monkeypatch.setenv("COLUMNS", "250")  # one line per option, so that a default is not wrapped apart
    with pytest.raises(SystemExit) as e:
        cli.main([*argv, "--help"])
    assert e.value.code in (0, None)
    return " ".join(capsys.readouterr().out.split())


def test_distnav_help_lists_every_job_without_importing_the_stages():
    """The console script of pyproject.toml is installed and `distnav --help` lists every
    job with a line; it imports no stage (no torch, no jsonargparse), so it answers at once."""
    script = Path(sys.executable).parent / "distnav"
    assert script.is_file(), "pyproject's [project.scripts] distnav is not installed (make install)"
    out = subprocess.run([str(script), "--help"], capture_output=True, text=True, check=True).stdout
    listed = [line.split()[0] for line in out.splitlines() if line.startswith("  ")]
    assert listed == list(JOBS) == list(cli.JOBS)
    probe = "import sys; from navigator import cli; cli.main(['--help']); print(sorted({'torch', 'jsonargparse'} & set(sys.modules)))"
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=REPO)
    assert res.stdout.splitlines()[-1] == "[]"


@pytest.mark.parametrize("argv, shown", [
    (["data"], ["--num-shards", "null: 600, or one per floor of --scenes-dir", "--min-band-overlap-m", "metres", "default: 0.1", "--config", "--print_config"]),
    (["eval"], ["--max-steps", "default: 500", "--value-smoothing-m", "sigma (m)", "default: data/exports/mp3d", "--world", "default: mp3d", "RandomExp",
                "--overwrite"]),
    (["merge"], ["RUN_DIR", "--out", "--overwrite", "distnav merge data/eval/h0_19 data/eval/h20_79 --out data/eval/h0_79"]),
    (["table"], ["RUN_DIR", "--out", "--overwrite", "distnav table data/eval/mp3d_detector data/eval/mp3d_pp data/eval/mp3d_ssc"]),
    (["draw"], ["--target", "default: chair", "default: data/figures"]),
    (["stats"], ["--houses", "default: 200", "default: data/stats"]),
    (["inspect"], ["--max-samples", "default: 200"]),
    (["export"], ["--limit-val-batches", "default: 60", "default: bf16-mixed"]),
    (["ablate"], ["--train-config", "model/configs/mp3d.yaml", "default: data/ablate"]),
    (["bench", "world"], ["--houses", "default: 40", "default: data/bench/world"]),
    (["bench", "nav"], ["--max-steps", "default: 200", "(actions)", "default: data/exports/mp3d"]),
    (["bench", "data"], ["--shards", "default: 4", "default: data/bench/data"]),
    (["bench", "train"], ["--batch", "default: 8", "samples per step", "default: data/bench/train"]),
])
def test_each_job_help_shows_its_defaults_and_units(capsys, monkeypatch, argv, shown):
    text = help_of(capsys, monkeypatch, *argv)
    for s in shown:
        assert s in text, f"distnav {' '.join(argv)} --help lacks {s!r}"


def test_train_help_is_lightning_fit_with_defaults(capsys, monkeypatch):
    text = help_of(capsys, monkeypatch, "train")
    assert "--trainer.max_steps" in text and "--model.width" in text and "default: 16" in text and "--export_dir" in text


def test_unknown_job_or_benchmark_is_refused():
    with pytest.raises(SystemExit, match="unknown job 'trian'"):
        cli.main(["trian"])
    with pytest.raises(SystemExit, match="unknown benchmark 'gpu'"):
        cli.main(["bench", "gpu"])


def files_of(store: Path) -> dict[str, bytes]:
    return {str(p.relative_to(store)): p.read_bytes() for p in sorted(store.rglob("*")) if p.is_file()}


def test_data_from_yaml_and_from_flags_make_the_same_store_and_save_its_config(tmp_path, capsys):
    """`distnav data --config x.yaml` and the same settings as flags make the same store, byte
    for byte, and the one that run() makes from the same DataGenConfig; each writes the
    settings it resolved to <store>.config.yaml (outside the Zarr hierarchy), which runs again."""
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump({"out": str(tmp_path / "yaml.zarr"), **TINY}))
    cli.main(["data", "--config", str(config), "--workers", "1"])
    flags = [a for k, v in TINY.items() for a in (f"--{k.replace('_', '-')}", str(v))]
    cli.main(["data", "--out", str(tmp_path / "flags.zarr"), *flags, "--workers", "1"])
    run(tmp_path / "direct.zarr", DataGenConfig(**TINY), workers=1, progress=False)
    capsys.readouterr()
    a, b, c = (files_of(tmp_path / f"{n}.zarr") for n in ("yaml", "flags", "direct"))
    assert a.keys() == b.keys() == c.keys() and "zarr.json" in a and len(a) > 5
    assert a == b == c
    saved = yaml.safe_load(config_path(tmp_path / "yaml.zarr").read_text())
    assert saved == {**yaml.safe_load(config_path(tmp_path / "flags.zarr").read_text()), "out": str(tmp_path / "yaml.zarr")}
    assert {k: saved[k] for k in TINY} == TINY and saved["split"] == "train" and saved["workers"] == 1
    root = open_store(tmp_path / "yaml.zarr")
    assert root.attrs["config"] == {**DataGenConfig(world="small").__dict__, **TINY} and root["complete"][...].all()
    np.testing.assert_array_equal(root["step"][...], [8, 16, 24])


def test_eval_refuses_a_bad_value_naming_it(tmp_path, capsys):
    out = tmp_path / "out"
    for argv, named in [
        (["--methods", "Ours-XY"], "'Ours-XY'"),
        (["--stall-window-steps", "-3"], "window_steps"),
        (["--houses", "many"], "houses"),
    ]:
        with pytest.raises(SystemExit) as e:
            cli.main(["eval", "--out", str(out), "--methods", "RandomExp", *argv])
        assert e.value.code != 0 and named in capsys.readouterr().err, argv
    typo = tmp_path / "typo.yaml"
    typo.write_text("housess: 3\n")
    with pytest.raises(SystemExit):
        cli.main(["eval", "--config", str(typo)])
    assert "housess" in capsys.readouterr().err
    assert not out.exists()


def test_eval_never_imports_lightning_and_saves_its_config(tmp_path):
    """`distnav eval` with the default export (data/exports/mp3d; Ours-CF) and a baseline, one episode of 5
    steps, in a fresh process: Lightning is never imported, and <out>/config.yaml is the
    resolved settings, which `--config` reads back."""
    out = tmp_path / "eval"
    probe = (
        "import sys; from navigator import cli; "
        f"cli.main(['eval', '--out', {str(out)!r}, '--world', 'small', '--houses', '1', '--episodes-per-house', '1', '--max-steps', '5', "
        "'--methods', 'RandomExp', 'Ours-CF', '--semantics', 'detector', '--figures', '0', '--workers', '1']); "
        "print('lightning' in sys.modules, 'pytorch_lightning' in sys.modules)"
    )
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.splitlines()[-1] == "False False"
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["methods"] == ["RandomExp", "Ours-CF"] and saved["max_steps"] == 5 and saved["export"] == "data/exports/mp3d"
    from navigator.eval.evaluate import parser

    again = parser().parse_args(["--config", str(out / "config.yaml")])
    assert again.max_steps == 5 and again.out == str(out) and (out / "results.json").is_file()


@pytest.mark.parametrize("config", sorted((REPO / "datagen" / "configs").glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_data_configs_resolve_to_valid_settings(config):
    """Every YAML of datagen/configs/ parses (no unknown key) into a valid DataGenConfig,
    and names its store after itself (data/datasets/<name>, or data/<name>/dataset)."""
    import dataclasses

    from datagen.dataset.generate import parser

    args = parser().parse_args(["--config", str(config)])
    cfg = DataGenConfig(**{f.name: args[f.name] for f in dataclasses.fields(DataGenConfig)})
    assert cfg.num_samples > 0
    assert args.out in (f"data/datasets/{config.stem}", f"data/{config.stem}/dataset")


@pytest.mark.parametrize("config", sorted((REPO / "navigator" / "configs").glob("*.yaml")), ids=lambda p: p.name)
def test_named_eval_suites_resolve_to_valid_settings(config):
    """Every suite of navigator/configs/ (make eval SUITE=<name>) parses into a valid suite
    whose report goes to data/eval/<name> (or data/<name>/eval)."""
    from navigator.eval.episodes import SuiteConfig
    from navigator.eval.evaluate import parser

    a = parser().parse_args(["--config", str(config)])
    SuiteConfig(world=a.world, split=a.split, first_house=a.first_house, num_houses=a.houses, episodes_per_house=a.episodes_per_house,
                max_steps=a.max_steps, seed=a.seed, min_start_margin_m=a.min_start_margin_m)
    assert a.out in (f"data/eval/{config.stem}", f"data/{config.stem}/eval")


def test_save_results_writes_the_numbers_and_the_resolved_settings(tmp_path):
    """The benchmarks and stats write their numbers and the settings that rerun them."""
    ap = stage_parser("a job")
    ap.add_argument("--houses", type=int, default=3)
    cfg = ap.parse_args(["--houses", "5"])
    path = save_results(ap, cfg, tmp_path / "out", {"houses_per_s": 1.5}, "stats.json")
    assert path == tmp_path / "out" / "stats.json"
    assert yaml.safe_load(path.read_text()) == {"houses_per_s": 1.5}
    assert yaml.safe_load((tmp_path / "out" / "config.yaml").read_text()) == {"houses": 5}

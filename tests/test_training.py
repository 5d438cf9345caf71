"""Training end to end through the LightningCLI (`model.train.cli.main`), on a tiny store with a
width-4 network and two batches: what a run leaves behind (resolved config, checkpoint,
CSV metrics, export), the regression variant, resuming, failure messages, and 2-process DDP."""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

import model.train.module as module_mod
from datagen.dataset.integrity import StoreIntegrityError
from datagen.world.bins import DEFAULT_PARTITION_M
from model.export import load_export
from model.train.cli import main
from model.train.cpu_precision import cpu_precision
from model.train.datamodule import DistanceDataModule
from model.train.dataset import ShardSamples, list_shards
from model.train.module import DistanceModel

REPO = Path(__file__).resolve().parents[1]


def fit_args(store: Path, root: Path, *extra: str, config: Path | None = None) -> list[str]:
    """`fit` on the tiny store: width 4, 2 train batches of 1 sample, 1 validation batch, CSV logs in root."""
    return [
        "fit", *(["--config", str(config)] if config else []),
        "--model.width=4", f"--data.stores=[{store}]", "--data.num_workers=0", "--data.batch_size=1",
        "--data.pin_memory=false", "--trainer.limit_train_batches=2", "--trainer.limit_val_batches=1",
        f"--trainer.default_root_dir={root}", "--trainer.enable_progress_bar=false",
        "--trainer.enable_model_summary=false", "--trainer.log_every_n_steps=1",
        *([] if config else ["--trainer.logger=lightning.pytorch.loggers.CSVLogger", f"--trainer.logger.save_dir={root}"]),
        *extra,
    ]


def checkpoint_fit_args(store: Path, root: Path, *extra: str, **checkpoint: object) -> list[str]:
    """fit_args with one ModelCheckpoint(**checkpoint), given in a config file under root."""
    callbacks = root / "callbacks.yaml"
    callbacks.write_text(yaml.safe_dump({"trainer": {"callbacks": [{
        "class_path": "lightning.pytorch.callbacks.ModelCheckpoint", "init_args": checkpoint,
    }]}}))
    args = fit_args(store, root, *extra)
    args[1:1] = ["--config", str(callbacks)]
    return args


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def last_value(rows: list[dict[str, str]], key: str) -> float:
    vals = [float(r[key]) for r in rows if r.get(key) not in (None, "")]
    assert vals, f"no {key} in the metrics"
    return vals[-1]


def _paths_into(cfg: dict, root: Path, export: Path) -> dict:
    cfg["trainer"]["default_root_dir"] = str(root)
    for lg in cfg["trainer"]["logger"]:
        lg["init_args"]["save_dir"] = str(root)
    cfg["export_dir"] = str(export)
    return cfg


def test_fit_with_the_default_yaml_leaves_config_checkpoint_metrics_and_export(tiny_model_store, tmp_path):
    """The shipped default.yaml (bf16-mixed, TensorBoard + CSV, ModelCheckpoint on val_loss),
    with only its paths pointed into tmp and the network shrunk; its precision as this CPU
    resolves bf16 (model/train/cpu_precision.py: 32-true without bf16 kernels)."""
    cfg = _paths_into(yaml.safe_load((REPO / "model/configs/default.yaml").read_text()), tmp_path, tmp_path / "export")
    cfg["trainer"]["max_epochs"] = 1
    if "val_check_interval" in cfg["trainer"]:  # sized for the full dataset: validate after our 2 batches
        cfg["trainer"]["val_check_interval"] = 2
    config = tmp_path / "run.yaml"
    config.write_text(yaml.safe_dump(cfg))
    cli = main(args=fit_args(tiny_model_store, tmp_path, config=config))
    trainer = cli.trainer
    assert trainer.global_step == 2
    # the resolved config in the run's log folder
    log_dir = Path(trainer.log_dir)
    assert log_dir.is_relative_to(tmp_path)
    resolved = yaml.safe_load((log_dir / "config.yaml").read_text())
    assert resolved["model"]["width"] == 4 and resolved["data"]["stores"] == [str(tiny_model_store)]
    assert resolved["trainer"]["precision"] == cpu_precision("bf16-mixed") == str(trainer.precision)
    # a checkpoint (best on val_loss, and last)
    ckpts = sorted(tmp_path.rglob("*.ckpt"))
    assert {p.name for p in ckpts} >= {"last.ckpt"} and len(ckpts) == 2
    ck = torch.load(trainer.checkpoint_callback.best_model_path, map_location="cpu", weights_only=False)
    assert ck["global_step"] == 2 and "optimizer_states" in ck
    # CSV metrics with the table-I metrics of validation
    (csv_path,) = tmp_path.glob("csv/version_*/metrics.csv")
    rows = read_csv(csv_path)
    assert math.isfinite(last_value(rows, "val_loss"))
    assert 0.0 <= last_value(rows, "val_mean_precision") <= 1.0
    assert 0.0 <= last_value(rows, "val_mean_recall") <= 1.0
    assert math.isfinite(last_value(rows, "train_loss_step"))
    assert list(tmp_path.glob("tb/version_*/events.out.tfevents.*"))
    # the export reads back as the trained network
    net, ecfg = load_export(tmp_path / "export")
    assert ecfg.partition_m == DEFAULT_PARTITION_M and ecfg.network.width == 4 and ecfg.network.num_bins == 5
    assert ecfg.provenance["global_step"] == 2 and "val_loss" in ecfg.provenance["metrics"]
    assert ecfg.provenance["precision"] == cpu_precision("bf16-mixed")
    trained = cli.model.net.state_dict()
    assert all(torch.equal(v, trained[k]) for k, v in net.state_dict().items())
    x = torch.rand(1, 17, 240, 240)
    cli.model.eval()
    with torch.no_grad():
        assert torch.allclose(net(x), cli.model.net(x), atol=1e-5)


def test_regression_variant_trains_and_exports_without_partition(tiny_model_store, tmp_path):
    cli = main(args=fit_args(tiny_model_store, tmp_path, "--model.regression=true", "--trainer.max_epochs=1",
                             "--model.max_distance_m=10.0", "--data.frontier_radius_m=0.75",
                             f"--export_dir={tmp_path / 'export'}"))
    assert cli.trainer.global_step == 2
    # data.frontier_radius_m is linked into the model (and so into the export)
    assert cli.model.hparams.frontier_radius_m == 0.75 == cli.datamodule.train_set.frontier_radius_m
    raw = json.loads((tmp_path / "export" / "config.json").read_text())
    assert raw["partition_m"] is None and raw["max_distance_m"] == 10.0
    net, ecfg = load_export(tmp_path / "export")
    assert ecfg.partition_m is None and ecfg.network.num_bins == 0 and ecfg.frontier_radius_m == 0.75
    with torch.no_grad():
        assert net(torch.rand(1, 17, 64, 64)).shape == (1, 6, 64, 64)
    rows = read_csv(next(tmp_path.glob("lightning_logs/version_*/metrics.csv")))
    assert math.isfinite(last_value(rows, "val_loss")) and last_value(rows, "val_mae_m") >= 0
    assert 0.0 <= last_value(rows, "val_mean_precision") <= 1.0


def adam_steps(optimizer_state: dict) -> set[int]:
    return {int(s["step"]) for s in optimizer_state["state"].values()}


def test_resume_continues_the_global_step_and_restores_the_optimizer(tiny_model_store, tmp_path, monkeypatch):
    ckdir = tmp_path / "ckpt"
    base = checkpoint_fit_args(tiny_model_store, tmp_path, "--trainer.num_sanity_val_steps=0",
                               dirpath=str(ckdir), save_last=True)
    first = main(args=[*base, "--trainer.max_epochs=1"])
    assert first.trainer.global_step == 2
    last = ckdir / "last.ckpt"
    ck = torch.load(last, map_location="cpu", weights_only=False)
    assert ck["global_step"] == 2 and ck["epoch"] == 1  # saved after the fit: epoch 0 is done
    assert adam_steps(ck["optimizer_states"][0]) == {2}

    seen: dict = {}

    def on_train_start(self):
        opt = self.trainer.optimizers[0]
        seen.update(step=self.global_step, epoch=self.current_epoch, adam=adam_steps(opt.state_dict()),
                    data_epoch=self.trainer.datamodule.train_set.epoch,
                    same_weights=all(torch.equal(v, ck["state_dict"][k]) for k, v in self.state_dict().items()))

    monkeypatch.setattr(DistanceModel, "on_train_start", on_train_start, raising=False)
    second = main(args=[*base, "--trainer.max_epochs=2", f"--ckpt_path={last}"])
    assert seen == {"step": 2, "epoch": 1, "adam": {2}, "data_epoch": 1, "same_weights": True}
    assert second.trainer.global_step == 4 and second.trainer.current_epoch == 2
    assert adam_steps(second.trainer.optimizers[0].state_dict()) == {4}  # 2 restored + 2 new
    assert torch.load(last, map_location="cpu", weights_only=False)["global_step"] == 4  # the final step


def test_nan_loss_raises_naming_the_step_and_batch(tiny_model_store, tmp_path, monkeypatch):
    real = module_mod.weighted_ce  # the per-cell loss the module reduces
    calls = []

    def poisoned(*args, **kw):
        loss = real(*args, **kw)
        if torch.is_grad_enabled():
            calls.append(1)
            if len(calls) == 2:  # the second training batch
                return loss * float("nan")
        return loss

    monkeypatch.setattr(module_mod, "weighted_ce", poisoned)
    with pytest.raises(FloatingPointError, match=r"non-finite train loss \(nan\) at global step 1, batch 1"):
        main(args=fit_args(tiny_model_store, tmp_path, "--trainer.max_epochs=1", f"--export_dir={tmp_path / 'export'}"))
    assert not (tmp_path / "export").exists()


def corrupt_copy(store: Path, tmp_path: Path, shard: int) -> Path:
    bad = tmp_path / "corrupt.zarr"
    shutil.copytree(store, bad)
    f = bad / "maps" / "c" / str(shard) / "0"
    assert f.is_file()
    f.write_bytes(b"not a zarr shard " * 50)
    return bad


def test_corrupt_shard_raises_naming_the_store_and_shard(tiny_model_store, tmp_path):
    """A shard object overwritten with other bytes (another size): the reader, the shard list
    and the data module all refuse it, naming store, shard, house and array, before training
    (tests/test_faults_store.py tries every kind of object and fault)."""
    bad = corrupt_copy(tiny_model_store, tmp_path, shard=2)
    named = r"shard 2 \(samples 4..5, house \d+\): array maps: object maps/c/2/0 has 850 bytes"
    with pytest.raises(StoreIntegrityError, match=rf"store {bad}: 1 damaged shard .*\n  {named}"):
        list_shards([str(bad)])
    ds = ShardSamples([str(bad)], [(0, 1), (0, 2)], shuffle=False)
    assert len(ds.read_shard((0, 1))) == 2  # its neighbours still read
    with pytest.raises(StoreIntegrityError, match=rf"store {bad}: {named}"):
        ds.read_shard((0, 2))
    # the data module refuses the store before training starts
    dm = DistanceDataModule(stores=[str(bad)], num_workers=0, batch_size=8, val_fraction=0.0, augment=False,
                            pin_memory=False)
    with pytest.raises(StoreIntegrityError, match=rf"(?s)store {bad}: .*{named}"):
        dm.prepare_data()
    with pytest.raises(StoreIntegrityError, match=rf"(?s)store {bad}: .*{named}"):
        dm.setup("fit")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_ddp_on_two_cpu_processes_trains_and_exports(tiny_model_store, tmp_path):
    """`--trainer.strategy=ddp` with 2 CPU (gloo) processes: the launcher re-runs the command
    for rank 1, each rank reads its own shard, validation metrics are gathered, rank 0 exports."""
    args = fit_args(
        tiny_model_store, tmp_path, "--trainer.accelerator=cpu", "--trainer.devices=2", "--trainer.strategy=ddp",
        "--trainer.max_epochs=1", "--data.batch_size=1", "--data.val_fraction=0.5",
        f"--export_dir={tmp_path / 'export'}",
    )
    env = {**os.environ, "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(free_port()), "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-m", "model.train.cli", *args], cwd=REPO, env=env, capture_output=True,
                         text=True, timeout=150, check=False)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    _, ecfg = load_export(tmp_path / "export")
    assert ecfg.network.width == 4
    prov = ecfg.provenance
    # 2 train houses, one per rank, 2 samples each in batches of 1: 2 steps per rank
    assert prov["global_step"] == 2
    assert math.isfinite(prov["metrics"]["val_loss"]) and 0 <= prov["metrics"]["val_mean_precision"] <= 1
    rows = read_csv(next(tmp_path.glob("lightning_logs/version_*/metrics.csv")))
    assert math.isfinite(last_value(rows, "val_loss"))
    assert (Path(next(tmp_path.glob("lightning_logs/version_*"))) / "config.yaml").is_file()


def test_ablate_trains_each_variant_and_tabulates_its_export_metrics(tiny_model_store, tmp_path):
    from model.train.ablate import main as ablate_main
    from model.train.ablate import variants

    names = [n for n, _ in variants()]
    assert names == ["bins_1_2_4_8_inf", "bins_1_2_4_inf", "bins_1_2_inf", "bins_1_inf", "bins_2_4_8_12_inf", "regression"]
    out = tmp_path / "ablate"
    extra = fit_args(tiny_model_store, tmp_path)[1:]  # the tiny-run overrides, without "fit"
    extra = [a for a in extra if not a.startswith(("--trainer.logger", "--trainer.default_root_dir"))]
    extra.append("--trainer.val_check_interval=1.0")  # the default yaml validates every 250 batches
    ablate_main(["--out", str(out), "--max-epochs", "1", "--variants", "bins_1_inf", "regression", "--", *extra])
    rows = json.loads((out / "table.json").read_text())
    assert [r["variant"] for r in rows] == ["bins_1_inf", "regression"]
    saved = yaml.safe_load((out / "config.yaml").read_text())  # the resolved settings, beside the table
    assert saved["variants"] == ["bins_1_inf", "regression"] and saved["train_config"] == ["model/configs/mp3d.yaml"]
    for r in rows:
        _, cfg = load_export(r["export"])
        assert cfg.provenance["metrics"]["val_loss"] == pytest.approx(r["val_loss"])
    assert load_export(rows[0]["export"])[1].partition_m == (1.0, math.inf)
    assert load_export(rows[1]["export"])[1].partition_m is None and rows[1]["mae_m"] is not None
    table = (out / "table.md").read_text().splitlines()
    assert len(table) == 4 and table[2].startswith("| bins_1_inf | [1.0, inf] |") and "| regression | regression |" in table[3]
    with pytest.raises(SystemExit):
        ablate_main(["--out", str(out), "--variants", "bins_3_inf"])


def test_shuffle_seed_redraws_the_order_but_keeps_the_split(tiny_model_store):
    def sets(**kw):
        dm = DistanceDataModule(stores=[str(tiny_model_store)], num_workers=0, val_fraction=0.5, **kw)
        dm.setup("fit")
        return dm.train_set, dm.val_set

    t0, v0 = sets()
    t1, v1 = sets(shuffle_seed=1)
    assert sorted(t0.shards) == sorted(t1.shards) and v0.shards == v1.shards  # same houses on each side
    orders0 = [t0.my_shards(e) for e in range(6)]
    orders1 = [t1.my_shards(e) for e in range(6)]
    assert orders0 != orders1  # 2 shards: some epoch's order differs
    assert orders0 == [sets()[0].my_shards(e) for e in range(6)]  # and the default is reproducible


def test_export_ckpt_exports_a_checkpoint_with_fresh_validation_metrics(tiny_model_store, tmp_path):
    from model.train.export_ckpt import export_checkpoint

    cli = main(args=fit_args(tiny_model_store, tmp_path, "--trainer.max_epochs=1"))
    ckpt = Path(cli.trainer.checkpoint_callback.best_model_path or cli.trainer.checkpoint_callback.last_model_path)
    assert ckpt.is_file()
    net, cfg = load_export(export_checkpoint(ckpt, tmp_path / "exp", limit_val_batches=1, precision="32-true"))
    state = torch.load(ckpt, map_location="cpu", weights_only=False)["state_dict"]
    for k, v in net.state_dict().items():
        assert torch.equal(v, state[f"net.{k}"]), k
    assert cfg.provenance["global_step"] == 2 and cfg.provenance["checkpoint"] == str(ckpt)
    assert math.isfinite(cfg.provenance["metrics"]["val_loss"])
    with pytest.raises(FileNotFoundError, match="no.ckpt"):
        export_checkpoint(tmp_path / "no.ckpt", tmp_path / "exp2")


def test_lr_factor_warms_up_then_follows_the_cosine():
    from model.train.module import lr_factor

    assert lr_factor(0, "cosine", 4, 104, 0.05) == pytest.approx(0.25)
    assert lr_factor(3, "cosine", 4, 104, 0.05) == pytest.approx(1.0)
    assert lr_factor(4, "cosine", 4, 104, 0.05) == pytest.approx(1.0)
    assert lr_factor(54, "cosine", 4, 104, 0.05) == pytest.approx(0.05 + 0.95 * 0.5)  # half way
    assert lr_factor(104, "cosine", 4, 104, 0.05) == pytest.approx(0.05)
    assert lr_factor(500, "cosine", 4, 104, 0.05) == pytest.approx(0.05)  # held after the end
    values = [lr_factor(s, "cosine", 4, 104, 0.05) for s in range(4, 105)]
    assert all(a >= b for a, b in zip(values, values[1:]))
    assert lr_factor(2, "constant", 4, 104, 0.05) == pytest.approx(0.75) and lr_factor(50, "constant", 4, 104, 0.05) == 1.0


def test_cosine_schedule_reaches_its_floor_at_max_steps(tiny_model_store, tmp_path):
    """A fit of 4 steps (2 epochs of 2 batches) with lr 1e-2: the learning rate the optimiser
    ends with is 5% of the peak, and the logged lr falls step by step."""
    cli = main(args=fit_args(tiny_model_store, tmp_path, "--model.lr=1e-2", "--model.lr_schedule=cosine",
                             "--trainer.max_epochs=2", "--trainer.max_steps=4", "--trainer.num_sanity_val_steps=0",
                             "--trainer.callbacks=lightning.pytorch.callbacks.LearningRateMonitor",
                             "--trainer.callbacks.logging_interval=step"))
    assert cli.trainer.global_step == 4
    assert cli.trainer.optimizers[0].param_groups[0]["lr"] == pytest.approx(1e-2 * 0.05)
    (csv_path,) = tmp_path.glob("lightning_logs/version_*/metrics.csv")
    lrs = [float(r["lr"]) for r in read_csv(csv_path) if r.get("lr")]
    assert len(lrs) == 4 and lrs[0] == pytest.approx(1e-2) and all(a > b for a, b in zip(lrs, lrs[1:]))


def test_cosine_schedule_without_a_step_count_is_refused(tiny_model_store, tmp_path):
    with pytest.raises(ValueError, match="max_steps"):
        main(args=fit_args(tiny_model_store, tmp_path, "--model.lr_schedule=cosine", "--trainer.max_epochs=-1",
                           "--trainer.max_steps=-1", "--trainer.max_time=00:00:00:05"))
    with pytest.raises(ValueError, match="lr_schedule"):
        DistanceModel(lr_schedule="step")


def test_export_metrics_describe_the_exported_weights(tiny_model_store, tmp_path):
    """A run that stops between two validations (max_steps 3 inside the second epoch of 2
    batches) is validated once more before the export: the export's metrics are those of
    its own weights at step 3, the same as a fresh validation of the export."""
    import lightning as L

    cli = main(args=fit_args(tiny_model_store, tmp_path, "--trainer.max_epochs=2", "--trainer.max_steps=3",
                             "--trainer.num_sanity_val_steps=0", "--trainer.precision=32", f"--export_dir={tmp_path / 'export'}"))
    assert cli.trainer.global_step == 3
    net, cfg = load_export(tmp_path / "export")
    assert cfg.provenance["global_step"] == 3 and cfg.provenance["metrics_at_step"] == 3
    fresh = DistanceModel(width=4)
    fresh.net.load_state_dict(net.state_dict())
    dm = DistanceDataModule(stores=[str(tiny_model_store)], num_workers=0, batch_size=1, pin_memory=False)
    # on the batches the run validates: fit_args' limit_val_batches=1 is one batch (an int),
    # while 1.0 (a float) would be all of them, here two
    trainer = L.Trainer(accelerator="cpu", devices=1, limit_val_batches=cli.trainer.limit_val_batches, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False)
    trainer.validate(fresh, datamodule=dm, verbose=False)
    assert cfg.provenance["metrics"]["val_loss"] == pytest.approx(float(trainer.callback_metrics["val_loss"]), rel=1e-4)


def test_continue_yaml_resumes_the_default_run_for_a_second_cosine_cycle(tiny_model_store, tmp_path):
    """Stage 3 of `make reproduce`: default.yaml, then continue.yaml, resumed from the default run's
    last.ckpt. Shrunk: make train of 5 steps, stopped by max_steps after the step-4
    validation (its last.ckpt is still the final step's), continued to 8: the run goes on
    from step 5 to 8 (max_steps stops it, not the epochs), the learning rate restarts on
    the longer cosine and ends at 5% of the peak again, and the export is the step-8
    weights."""
    from model.train.module import lr_factor

    default = yaml.safe_load((REPO / "model/configs/default.yaml").read_text())
    default_steps = default["trainer"]["max_steps"]
    default["trainer"].update(max_steps=5, max_epochs=3, val_check_interval=2)
    default["model"].update(lr=1e-2, warmup_steps=1)
    first_cfg = tmp_path / "default.yaml"
    first_cfg.write_text(yaml.safe_dump(_paths_into(default, tmp_path / "first", tmp_path / "first_export")))
    first = main(args=fit_args(tiny_model_store, tmp_path, config=first_cfg))
    assert first.trainer.global_step == 5
    (last,) = (tmp_path / "first").glob("tb/version_*/checkpoints/last.ckpt")
    assert torch.load(last, map_location="cpu", weights_only=False)["global_step"] == 5  # the final step

    cont = yaml.safe_load((REPO / "model/configs/continue.yaml").read_text())
    assert cont["trainer"]["max_steps"] == 2 * default_steps and cont["export_dir"] == "data/exports/continue"
    cont["trainer"].update(max_steps=8, max_epochs=10)
    cont_cfg = tmp_path / "continue.yaml"
    cont_cfg.write_text(yaml.safe_dump(_paths_into(cont, tmp_path / "long", tmp_path / "export")))
    args = fit_args(tiny_model_store, tmp_path, f"--ckpt_path={last}", config=first_cfg)
    args[3:3] = ["--config", str(cont_cfg)]
    second = main(args=args)
    assert second.trainer.global_step == 8
    assert second.trainer.optimizers[0].param_groups[0]["lr"] == pytest.approx(1e-2 * 0.05)
    (csv_path,) = (tmp_path / "long").glob("csv/version_*/metrics.csv")
    lrs = [float(r["lr"]) for r in read_csv(csv_path) if r.get("lr")]
    # the first resumed step runs at the checkpoint's rate (the floor of the 5-step cosine),
    # the next ones on the longer cosine: a restart above it, falling to the floor at step 8
    assert lrs[0] == pytest.approx(1e-2 * lr_factor(5, "cosine", 1, 5, 0.05))
    assert lrs[1:] == pytest.approx([1e-2 * lr_factor(s, "cosine", 1, 8, 0.05) for s in range(6, 8)])
    assert lrs[1] > lrs[0]
    _, ecfg = load_export(tmp_path / "export")
    assert ecfg.provenance["global_step"] == 8


def make(tmp_path: Path, *args: str, check: bool = False) -> subprocess.CompletedProcess:
    """The repository's Makefile run in tmp_path with `echo distnav` for distnav, the
    installed environment faked (a stamp newer than pyproject.toml)."""
    (tmp_path / "pyproject.toml").write_text("")
    (tmp_path / "stamp").write_text("")
    os.utime(tmp_path / "pyproject.toml", (1_000_000_000, 1_000_000_000))
    cmd = ["make", "-s", "-C", str(tmp_path), "-f", str(REPO / "Makefile"), *args, "DISTNAV=echo distnav", "STAMP=stamp"]
    return subprocess.run(cmd, capture_output=True, text=True, check=check)


def fake_last_ckpts(tmp_path: Path, run: str) -> Path:
    """Two versions of run's last.ckpt; version_0 is the newer, the one to take."""
    for i, mtime in ((0, 2_000_000_000), (1, 1_000_000_000)):
        ck = tmp_path / f"data/runs/{run}/tb/version_{i}/checkpoints/last.ckpt"
        ck.parent.mkdir(parents=True)
        ck.write_bytes(b"")
        os.utime(ck, (mtime, mtime))
    return Path(f"data/runs/{run}/tb/version_0/checkpoints/last.ckpt")


CHAIN = ["default", "continue", "extra", "context"]


def test_make_reproduce_small_runs_the_chain_in_order_from_each_newest_last_ckpt(tmp_path):
    """`make reproduce-small`, the small world's export's recipe (model/configs/context.yaml's header):
    the default store, then each training stage with the YAMLs of the stages before plus its
    own, resuming (or, for context, initialised from) the newest last.ckpt of the stage
    before; the extra store before the stage that reads it. A stage without its
    predecessor's checkpoint stops and names it; a stage whose export exists is skipped."""
    chain = lambda n: " ".join(f"--config model/configs/{c}.yaml" for c in CHAIN[:n])  # noqa: E731
    expected = [
        "distnav data --config datagen/configs/default.yaml --workers 2",
        f"distnav train {chain(1)}",
        f"distnav train {chain(2)} --ckpt_path data/runs/default/tb/version_0/checkpoints/last.ckpt",
        "distnav data --config datagen/configs/extra.yaml --workers 2",
        f"distnav train {chain(3)} --ckpt_path data/runs/continue/tb/version_0/checkpoints/last.ckpt",
        f"distnav train {chain(4)} --model.init_from data/runs/extra/tb/version_0/checkpoints/last.ckpt",
    ]
    for stage, run in ((2, "default"), (4, "continue"), (5, "extra")):
        out = make(tmp_path, "reproduce-small")
        assert out.returncode != 0 and f"no data/runs/{run}/tb/version_*/checkpoints/last.ckpt" in out.stderr
        assert out.stdout.splitlines() == expected[:stage]
        fake_last_ckpts(tmp_path, run)
    out = make(tmp_path, "reproduce-small", check=True).stdout.splitlines()
    assert out[:-1] == expected and "data/exports/context" in out[-1]
    # the stages compose: extra.yaml reads the store that datagen/configs/extra.yaml writes
    extra_store = yaml.safe_load((REPO / "datagen/configs/extra.yaml").read_text())["out"]
    assert yaml.safe_load((REPO / "model/configs/extra.yaml").read_text())["data"]["stores"] == ["data/datasets/default", extra_store]
    (tmp_path / "data/exports/continue").mkdir(parents=True)
    (tmp_path / "data/exports/continue/config.json").write_text("{}")
    out = make(tmp_path, "reproduce-small", check=True).stdout
    assert "continue: data/exports/continue exists, skipped" in out and "--ckpt_path data/runs/default" not in out
    # make -n shows the same stages, in order
    dry = make(tmp_path, "-n", "reproduce-small", check=True).stdout
    at = [dry.index(f"train {chain(n)}") for n in range(1, 5)]
    assert at == sorted(at) and dry.index("datagen/configs/extra.yaml") < at[2]


def test_make_reproduce_trains_the_default_export_beside_the_tracked_one(tmp_path):
    """`make reproduce`, the default export's recipe (data/exports/mp3d/TRAINING.md): the mp3d
    store, then model/configs/mp3d.yaml exported to data/exports/mp3d_reproduced (never over
    the tracked data/exports/mp3d), from scratch or resumed from the newest last.ckpt of
    data/runs/mp3d; skipped once that export exists."""
    train = "distnav train --config model/configs/mp3d.yaml --export_dir data/exports/mp3d_reproduced"
    out = make(tmp_path, "reproduce", check=True).stdout.splitlines()
    assert out[:2] == ["distnav data --config datagen/configs/mp3d.yaml --workers 2", train]
    assert "data/exports/mp3d_reproduced" in out[-1] and "data/exports/mp3d " in out[-1] + " "
    ckpt = fake_last_ckpts(tmp_path, "mp3d")
    assert make(tmp_path, "reproduce", check=True).stdout.splitlines()[1] == f'{train} --ckpt_path {ckpt}'
    (tmp_path / "data/exports/mp3d_reproduced").mkdir(parents=True)
    (tmp_path / "data/exports/mp3d_reproduced/config.json").write_text("{}")
    out = make(tmp_path, "reproduce", check=True).stdout
    assert "mp3d_reproduced: data/exports/mp3d_reproduced exists, skipped" in out and "distnav train" not in out
    # the defaults of make data, train and eval are the default world's
    assert make(tmp_path, "data", check=True).stdout.startswith("distnav data --config datagen/configs/mp3d.yaml")
    assert make(tmp_path, "train", check=True).stdout.startswith("distnav train --config model/configs/mp3d.yaml")
    assert make(tmp_path, "eval", check=True).stdout.startswith("distnav eval --config navigator/configs/mp3d.yaml --workers 2")


def test_the_reproduce_chain_composes_into_the_shipped_exports_settings(capsys, monkeypatch):
    """The four YAMLs of the chain, given in order to the training CLI, resolve to the shipped
    export's run: the context network on both stores, 3,000 steps, run and export named
    context, the default partition (no YAML repeats it)."""
    monkeypatch.setattr(sys, "argv", ["distnav"])
    args = ["fit", *(a for c in CHAIN for a in ("--config", str(REPO / f"model/configs/{c}.yaml"))), "--print_config"]
    with pytest.raises(SystemExit):
        main(args=args)
    cfg = yaml.safe_load(capsys.readouterr().out)
    assert cfg["trainer"]["max_steps"] == 3000 and cfg["trainer"]["default_root_dir"] == "data/runs/context"
    assert [lg["init_args"]["save_dir"] for lg in cfg["trainer"]["logger"]] == ["data/runs/context"] * 2
    assert cfg["export_dir"] == "data/exports/context" and cfg["model"]["context_dilations"] == [2, 4, 8]
    assert cfg["data"]["stores"] == ["data/datasets/default", "data/datasets/extra"]
    assert cfg["model"]["partition_m"] == list(DEFAULT_PARTITION_M) and cfg["model"]["width"] == 16
    shipped = json.loads((REPO / "data/exports/shipped/config.json").read_text())
    assert shipped["network"]["context_dilations"] == [2, 4, 8] and shipped["network"]["width"] == 16


@pytest.mark.parametrize("config", sorted((REPO / "model/configs").glob("*.yaml")), ids=lambda p: p.name)
def test_each_training_yaml_names_its_run_and_export_after_itself(config):
    """make train CONFIG=<x>.yaml writes data/runs/<x>/ and data/exports/<x>/ (demo and smoke:
    data/<x>/runs/ and data/<x>/export/); the partition is written only where it is changed."""
    cfg = yaml.safe_load(config.read_text())
    runs = {f"data/runs/{config.stem}", f"data/{config.stem}/runs"}
    assert cfg["trainer"]["default_root_dir"] in runs
    assert all(lg["init_args"]["save_dir"] == cfg["trainer"]["default_root_dir"] for lg in cfg["trainer"]["logger"])
    assert cfg["export_dir"] in (f"data/exports/{config.stem}", f"data/{config.stem}/export")
    part = cfg.get("model", {}).get("partition_m")
    assert part is None or [float(e) for e in part] != [float(e) for e in DEFAULT_PARTITION_M]


def test_make_help_lists_every_target_and_train_names_the_run(tmp_path):
    phony = next(line for line in (REPO / "Makefile").read_text().splitlines() if line.startswith(".PHONY:")).split()[1:]
    assert {"install", "lint", "test", "smoke", "demo", "data", "train", "eval", "ablate", "bench", "draw", "stats",
            "reproduce", "reproduce-small", "clean"} <= set(phony)
    helped = [line.split()[1] for line in make(tmp_path, "help", check=True).stdout.splitlines()]
    assert sorted(helped) == sorted(set(phony) - {"help"})
    out = make(tmp_path, "train", "CONFIG=model/configs/default.yaml model/configs/continue.yaml", check=True).stdout
    assert out.startswith("distnav train --config model/configs/default.yaml --config model/configs/continue.yaml")
    assert "data/runs/continue/, export data/exports/continue/" in out
    smoke = make(tmp_path, "-n", "smoke", check=True).stdout
    jobs = [line.split("distnav ", 1)[1].split()[0] for line in smoke.splitlines() if "distnav " in line]
    assert jobs == ["data", "train", "train", "export", "eval"] and "--ckpt_path" in smoke
    assert "--config navigator/configs/val.yaml" in make(tmp_path, "eval", "SUITE=val", check=True).stdout


def test_context_yaml_fine_tunes_a_plain_run_with_context_blocks(tiny_model_store, tmp_path):
    """Stage 6 of `make reproduce` (context.yaml), shrunk: a plain run of 3 steps, then default.yaml + ... +
    context.yaml initialised from its checkpoint: a fresh run (step 0 to 2, not 3 to 5) of the network
    with the context blocks, whose other weights start as the plain run's, exported with
    its dilations."""
    first = main(args=fit_args(tiny_model_store, tmp_path / "plain", "--trainer.max_steps=3", "--trainer.max_epochs=2",
                               "--trainer.num_sanity_val_steps=0",
                               f"--export_dir={tmp_path / 'plain_export'}"))
    (last,) = (tmp_path / "plain").rglob("*.ckpt")  # the default ModelCheckpoint: the final step
    ctx = yaml.safe_load((REPO / "model/configs/context.yaml").read_text())
    assert ctx["model"]["context_dilations"] == [2, 4, 8] and ctx["export_dir"] == "data/exports/context"
    ctx["trainer"].update(max_steps=2, max_epochs=1)
    ctx_cfg = tmp_path / "context.yaml"
    ctx_cfg.write_text(yaml.safe_dump(_paths_into(ctx, tmp_path / "context", tmp_path / "export")))
    seen = {}
    init = module_mod.init_weights

    def spy(net, source):
        seen["source"] = source
        new = init(net, source)
        seen["after"] = {k: v.clone() for k, v in net.state_dict().items()}
        return new

    module_mod.init_weights = spy
    try:
        cli = main(args=fit_args(tiny_model_store, tmp_path, "--trainer.num_sanity_val_steps=0", f"--model.init_from={last}", config=ctx_cfg))
    finally:
        module_mod.init_weights = init
    assert cli.trainer.global_step == 2 and seen["source"] == str(last)
    assert cli.model.new_weights and all(k.startswith("context.") for k in cli.model.new_weights)
    plain = first.model.net.state_dict()
    assert all(torch.equal(seen["after"][k], v) for k, v in plain.items())
    _, ecfg = load_export(tmp_path / "export")
    assert ecfg.network.context_dilations == (2, 4, 8) and ecfg.network.width == 4
    # its checkpoint exports on its own: the init_from source is not needed again
    from model.train.export_ckpt import export_checkpoint

    (ctx_last,) = (tmp_path / "context").rglob("*.ckpt")
    last.unlink()
    net, cfg = load_export(export_checkpoint(ctx_last, tmp_path / "exp2", limit_val_batches=1, precision="32-true"))
    assert cfg.network.context_dilations == (2, 4, 8)


def test_unseen_yaml_fine_tunes_a_context_run_on_the_unseen_pairs(tiny_model_store, tmp_path):
    """unseen.yaml after the chain, shrunk: a context run of 3 steps, then unseen.yaml initialised
    from its checkpoint: the loss is the unseen pairs' (val_loss = val_loss_unseen), the
    unseen metrics are logged, and a run with the default weight logs val_loss_unseen too,
    different from its val_loss (the tiny store's maps show some targets)."""
    first = main(args=fit_args(tiny_model_store, tmp_path / "ctx", "--trainer.max_steps=3", "--trainer.max_epochs=2",
                               "--trainer.num_sanity_val_steps=0", "--model.context_dilations=[2, 4, 8]",
                               f"--export_dir={tmp_path / 'ctx_export'}"))
    plain = first.trainer.callback_metrics
    assert "val_loss_unseen" in plain and float(plain["val_loss_unseen"]) != pytest.approx(float(plain["val_loss"]))
    (last,) = (tmp_path / "ctx").rglob("*.ckpt")
    cfg = yaml.safe_load((REPO / "model/configs/unseen.yaml").read_text())
    assert cfg["model"]["seen_target_weight"] == 0.0 and cfg["export_dir"] == "data/exports/unseen"
    cfg["trainer"].update(max_steps=2, max_epochs=1)
    path = tmp_path / "unseen.yaml"
    path.write_text(yaml.safe_dump(_paths_into(cfg, tmp_path / "unseen", tmp_path / "export")))
    cli = main(args=fit_args(tiny_model_store, tmp_path, "--trainer.num_sanity_val_steps=0", "--model.context_dilations=[2, 4, 8]",
                             f"--model.init_from={last}", config=path))
    m = cli.trainer.callback_metrics
    assert cli.trainer.global_step == 2 and cli.model.hparams.seen_target_weight == 0.0 and not cli.model.new_weights
    assert float(m["val_loss"]) == pytest.approx(float(m["val_loss_unseen"]), rel=1e-5)
    assert {"val_unseen_mean_precision", "val_unseen_recall_bin0", "val_unseen_precision_bin4"} <= set(m)
    assert len(cli.model.last_metrics["unseen_precision"]) == 5
    _, ecfg = load_export(tmp_path / "export")
    assert ecfg.network.context_dilations == (2, 4, 8)


def test_a_linked_last_checkpoint_is_not_written_through(tiny_model_store, tmp_path):
    """With save_last="link", last.ckpt links to the best checkpoint: the final save after
    fit makes it the final step's (3) and leaves that checkpoint as it was (step 2, the
    only validation)."""
    ckdir = tmp_path / "ckpt"
    cli = main(args=checkpoint_fit_args(tiny_model_store, tmp_path, "--trainer.num_sanity_val_steps=0",
                                        "--trainer.max_epochs=2", "--trainer.max_steps=3",
                                        dirpath=str(ckdir), save_last="link", monitor="val_loss", filename="best"))
    assert cli.trainer.global_step == 3
    assert torch.load(ckdir / "best.ckpt", map_location="cpu", weights_only=False)["global_step"] == 2
    assert torch.load(ckdir / "last.ckpt", map_location="cpu", weights_only=False)["global_step"] == 3

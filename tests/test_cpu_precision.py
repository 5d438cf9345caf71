"""bf16 only where the CPU computes it natively (model/precision.py): the rule, the training
CLIs' --cpu_bf16 (model/train/cpu_precision.py) and the navigator's network precision."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from jsonargparse import Namespace

import model.precision as precision
import navigator.agent.distance as distance
from datagen.world.bins import DEFAULT_PARTITION_M
from model.export import ExportConfig, save_export
from model.network import DistanceUNet, UNetConfig
from model.train.cpu_precision import apply_cpu_bf16, cpu_precision, runs_on_cpu
from navigator.agent.distance import CompletionDistance, ModelDistance


@pytest.fixture(params=[True, False], ids=["native", "avx2"])
def native(request, monkeypatch):
    """The CPU with and without bf16 kernels, whatever this machine's is."""
    monkeypatch.setattr(precision, "cpu_bf16_is_native", lambda: request.param)
    monkeypatch.setattr(distance, "cpu_bf16_is_native", lambda: request.param)
    return request.param


def test_the_rule_is_onednns_own_test_of_this_cpu():
    precision.cpu_bf16_is_native.cache_clear()
    assert precision.cpu_bf16_is_native() is bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


def test_resolve_auto_follows_the_cpu_on_and_off_are_fixed(native):
    assert precision.resolve_cpu_bf16("auto") is native
    assert precision.resolve_cpu_bf16("on") is True
    assert precision.resolve_cpu_bf16("off") is False
    with pytest.raises(ValueError, match=r"cpu_bf16 must be one of \('auto', 'on', 'off'\), got 'yes'"):
        precision.resolve_cpu_bf16("yes")


def cfg(prec="bf16-mixed", accelerator="cpu", setting="auto") -> Namespace:
    return Namespace(cpu_bf16=setting, trainer=Namespace(precision=prec, accelerator=accelerator))


def test_a_bf16_cpu_run_becomes_fp32_only_where_bf16_is_not_native(native, capsys):
    c = cfg()
    msg = apply_cpu_bf16(c)
    if native:
        assert msg is None and c.trainer.precision == "bf16-mixed"
    else:
        assert c.trainer.precision == "32-true"
        assert "bf16-mixed -> 32-true" in msg and "no bf16 kernels" in msg and msg in capsys.readouterr().err
    # "on" keeps it, "off" always drops it; fp32 and GPU runs are never touched
    assert apply_cpu_bf16(c := cfg(setting="on")) is None and c.trainer.precision == "bf16-mixed"
    assert "--cpu_bf16 off" in apply_cpu_bf16(c := cfg(setting="off")) and c.trainer.precision == "32-true"
    assert apply_cpu_bf16(c := cfg(prec="32-true")) is None and c.trainer.precision == "32-true"
    assert apply_cpu_bf16(c := cfg(accelerator="gpu", setting="off")) is None and c.trainer.precision == "bf16-mixed"
    assert cpu_precision("bf16-true", "auto") == ("bf16-true" if native else "32-true")
    assert cpu_precision("16-mixed", "off") == "16-mixed"
    with pytest.raises(ValueError, match=r"--cpu_bf16 must be one of .*got 'fast'"):
        apply_cpu_bf16(cfg(setting="fast"))
    with pytest.raises(ValueError, match=r"--cpu_bf16 must be one of .*got 'fast'"):
        apply_cpu_bf16(cfg(accelerator="gpu", setting="fast"))


def test_auto_accelerator_is_the_cpu_without_a_gpu():
    assert runs_on_cpu("cpu") and not runs_on_cpu("gpu") and not runs_on_cpu("cuda")
    assert runs_on_cpu("auto") is (not torch.cuda.is_available() and not torch.backends.mps.is_available())


def test_the_training_cli_builds_its_trainer_in_the_resolved_precision(native, tmp_path):
    from model.train.cli import DistanceCLI
    from model.train.datamodule import DistanceDataModule
    from model.train.module import DistanceModel

    args = ["--model.width=4", f"--data.stores=[{tmp_path / 'none.zarr'}]", "--trainer.accelerator=cpu",
            "--trainer.precision=bf16-mixed", "--trainer.logger=false", f"--trainer.default_root_dir={tmp_path}"]
    cli = DistanceCLI(DistanceModel, DistanceDataModule, run=False, args=args)
    assert cli.trainer.precision == ("bf16-mixed" if native else "32-true")
    assert cli.config.trainer.precision == cli.trainer.precision  # what config.yaml saves
    cli = DistanceCLI(DistanceModel, DistanceDataModule, run=False, args=[*args, "--cpu_bf16=on"])
    assert cli.trainer.precision == "bf16-mixed"


def test_the_small_models_cli_resolves_too(native, tmp_path):
    from model.train.doors import DoorCLI, DoorDataModule, DoorModule

    args = [f"--data.train_store={tmp_path / 'none'}", "--trainer.accelerator=cpu", "--trainer.precision=bf16-mixed",
            "--trainer.logger=false", f"--trainer.default_root_dir={tmp_path}"]
    cli = DoorCLI(DoorModule, DoorDataModule, run=False, args=args)
    assert cli.trainer.precision == ("bf16-mixed" if native else "32-true")


def test_the_navigators_network_runs_bf16_only_where_native(native, tmp_path):
    torch.manual_seed(0)
    net = DistanceUNet(UNetConfig(width=4)).eval()
    folder = save_export(net, tmp_path / "export", ExportConfig(network=net.config, partition_m=DEFAULT_PARTITION_M))
    src = ModelDistance.from_export(folder)
    assert src.bf16 is native
    assert ModelDistance.from_export(folder, bf16=True).bf16 is True and ModelDistance.from_export(folder, bf16=False).bf16 is False
    x = (np.random.default_rng(0).random((17, 240, 240)) < 0.1).astype(np.float32)
    with torch.inference_mode():
        fp32 = net(torch.from_numpy(x)[None]).view(1, 6, 5, 240, 240)[0]
    out = ModelDistance.from_export(folder, bf16=False).raw(x)
    torch.testing.assert_close(out, fp32, rtol=1e-4, atol=1e-4)  # fp32: the network's own output
    assert CompletionDistance(net, {}, threshold=0.5).bf16 is native


def test_local_sessions_say_whether_the_networks_ran_in_bf16(native):
    from navigator.eval.records import session_line
    from navigator.eval.suite_report import runs_line

    local = session_line(6, 120.0, 2, "local")
    assert local == {"kind": "session", "runs": 6, "wall_s": 120.0, "workers": 2, "backend": "local", "network_bf16": native}
    assert "network_bf16" not in session_line(6, 120.0, 2, "ray")  # Ray workers decide on their machines
    line = runs_line(6, [local])
    assert line == f"- 6 episode runs in 2.0 min on 2 worker process(es), networks in {'bf16' if native else 'fp32'}: 180 episodes per hour"
    older = {k: v for k, v in local.items() if k != "network_bf16"}  # records from before the setting
    assert runs_line(6, [older]) == "- 6 episode runs in 2.0 min on 2 worker process(es): 180 episodes per hour"

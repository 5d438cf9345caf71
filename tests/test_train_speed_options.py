"""The training module's speed options (model/train/module.py): `compile` (torch.compile of
the network) gives the loss and gradients of the eager network, within bf16 tolerance,
under bf16 autocast in channels_last, and keeps the weights' names (checkpoints, init_from
and export read them).

The equivalence is checked with the "aot_eager" backend: it captures the forward with
dynamo and the backward with AOT autograd, as inductor does, without generating code
(inductor takes about 45 s to compile even this width-4 net on 2 cores). The inductor
path's plumbing (the default backend, compiled lazily) is checked without running it.
"""

from __future__ import annotations

import pytest
import torch

from datagen.world.categories import NUM_MAP_CHANNELS
from model.train.module import DistanceModel


def tiny_batch(seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    maps = (torch.rand(2, NUM_MAP_CHANNELS, 32, 32, generator=g) < 0.2).to(torch.uint8)
    dist = torch.rand(2, 6, 32, 32, generator=g) * 10
    mask = torch.rand(2, 32, 32, generator=g) < 0.5
    return {"map": maps, "distance": dist, "mask": mask}


def loss_and_grads(model: DistanceModel, batch: dict) -> tuple[float, dict[str, torch.Tensor]]:
    model.train()
    model.zero_grad()
    with torch.autocast("cpu", dtype=torch.bfloat16):
        loss = model._common_step(batch, "train", 0)
    loss.backward()
    return float(loss.detach()), {k: p.grad.detach().clone() for k, p in model.net.named_parameters()}


def test_compiled_network_gives_the_eager_loss_and_gradients_in_bf16_channels_last():
    torch.manual_seed(0)
    eager = DistanceModel(width=4, log_images=False, channels_last=True)
    compiled = DistanceModel(width=4, log_images=False, channels_last=True, compile=True, compile_backend="aot_eager")
    compiled.load_state_dict(eager.state_dict())
    batch = tiny_batch()
    loss_e, grads_e = loss_and_grads(eager, batch)
    loss_c, grads_c = loss_and_grads(compiled, batch)
    assert loss_c == pytest.approx(loss_e, rel=2e-2)
    assert grads_c.keys() == grads_e.keys()
    for name, ge in grads_e.items():
        gc = grads_c[name]
        scale = float(ge.abs().max()) + 1e-6
        assert float((gc - ge).abs().max()) <= 5e-2 * scale, name
    # the same BatchNorm running statistics after the step: the compiled graph updates them too
    se, sc = eager.net.state_dict(), compiled.net.state_dict()
    for name in ("stem.1.running_mean", "up1.bn2.running_var"):
        assert torch.allclose(sc[name], se[name], rtol=2e-2, atol=1e-3), name


def test_compile_keeps_the_weight_names_and_compiles_lazily_with_inductor():
    plain = DistanceModel(width=4, log_images=False)
    lazy = DistanceModel(width=4, log_images=False, compile=True)  # inductor; nothing compiled until a call
    assert list(lazy.state_dict()) == list(plain.state_dict())
    assert lazy.net._compiled_call_impl is not None
    assert plain.net._compiled_call_impl is None
    assert lazy.hparams.compile is True and lazy.hparams.compile_backend == "inductor"


@pytest.mark.parametrize(("compile_", "backend"), [(True, "cudagraphs"), ("yes", "inductor"), (False, 3)])
def test_bad_compile_options_are_refused(compile_, backend):
    with pytest.raises(ValueError, match="compile"):
        DistanceModel(width=4, compile=compile_, compile_backend=backend)


def test_nearest_upsampling_trains_and_is_what_the_module_builds():
    """`upsample: nearest` (model/network.py): the module builds that network, trains a
    step on it, and another value is refused by name."""
    model = DistanceModel(width=4, upsample="nearest", log_images=False)
    assert model.net.config.upsample == "nearest" and DistanceModel(width=4).net.config.upsample == "bilinear"
    loss, grads = loss_and_grads(model, tiny_batch(3))
    assert loss > 0 and all(torch.isfinite(g).all() for g in grads.values())
    with pytest.raises(ValueError, match="upsample must be one of"):
        DistanceModel(width=4, upsample="cubic")

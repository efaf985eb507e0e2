"""ASAM's two passes against a step computed by hand, batch-norm statistics, the cosine schedule, refusals."""

from __future__ import annotations

import copy
import math
from types import SimpleNamespace

import lightning as L
import pytest
import torch
import torch.nn.functional as F

from geoloc.errors import InputError
from geoloc.training.losses import MultiViewInfoNCE
from geoloc.training.module import GeolocLightningModule
from geoloc.training.optimizers import build_optimizer, build_scheduler, frozen_batch_norm_statistics
from tests.training import standins
from tests.training.standins import TinyDataModule

ASAM = {"_target_": "geoloc.training.optimizers.asam", "_partial_": True, "lr": 1e-2, "weight_decay": 0.03,
        "rho": 2.5, "adaptive": True, "scale_lr_by_world_size": False}
ADAMW = {"_target_": "torch.optim.AdamW", "_partial_": True, "lr": 1e-2, "weight_decay": 0.03}
SCHEDULER = {"_target_": "torch.optim.lr_scheduler.CosineAnnealingLR", "_partial_": True, "T_max": None,
             "eta_min": 0.0}


def tiny_module(optimizer, batch_norm=True, **model):
    torch.manual_seed(0)
    return GeolocLightningModule(
        model={"_target_": "tests.training.standins.TinyModel", "batch_norm": batch_norm, **model},
        optimizer=optimizer, scheduler=SCHEDULER, evaluation={"export_embeddings": False})


def one_step(module, tmp_path, batches=1, epochs=1):
    trainer = L.Trainer(max_epochs=epochs, limit_train_batches=batches, limit_val_batches=0, accelerator="cpu",
                        devices=1, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, default_root_dir=tmp_path)
    trainer.fit(module, datamodule=TinyDataModule(seed=0))
    return trainer


def first_batch():
    loader = TinyDataModule(seed=0).train_dataloader()
    loader.sampler.set_epoch(0)
    return next(iter(loader))


def test_asam_step_equals_the_step_computed_by_hand(tmp_path):
    module = tiny_module(ASAM, batch_norm=False)
    model = copy.deepcopy(module.model)
    batch = first_batch()

    def loss_of(net):
        b = batch["panorama"].shape[0]
        q = net.embed_panorama(batch["panorama"].flatten(0, 1)).view(b, 2, -1)
        r = net.embed_map(batch["tile"].flatten(0, 1)).view(b, 2, -1)
        return MultiViewInfoNCE()(q, r)["loss"]

    # ASAM by hand: e = rho |w|^2 g / || |w| g ||, gradient at w + e, AdamW step from w.
    params = list(model.parameters())
    loss_of(model).backward()
    g1 = [p.grad.clone() for p in params]
    norm = torch.sqrt(sum(((p.abs() * g) ** 2).sum() for p, g in zip(params, g1, strict=True)))
    perturbed = copy.deepcopy(model)
    with torch.no_grad():
        for p, q, g in zip(perturbed.parameters(), params, g1, strict=True):
            p.copy_(q + 2.5 * q.pow(2) * g / (norm + 1e-12))
    perturbed.zero_grad()
    loss_of(perturbed).backward()
    adamw = torch.optim.AdamW(params, lr=1e-2, weight_decay=0.03)
    for p, q in zip(params, perturbed.parameters(), strict=True):
        p.grad = q.grad.clone()
    adamw.step()

    standins.FORWARDS["panorama"] = 0
    one_step(module, tmp_path)
    assert standins.FORWARDS["panorama"] == 2  # two passes
    for got, want in zip(module.model.parameters(), params, strict=True):
        assert torch.allclose(got, want, atol=1e-6, rtol=1e-5)

    plain = tiny_module(ADAMW, batch_norm=False)
    standins.FORWARDS["panorama"] = 0
    one_step(plain, tmp_path)
    assert standins.FORWARDS["panorama"] == 1
    moved = [(a - b).abs().max().item() for a, b in zip(plain.model.parameters(), module.model.parameters(),
                                                        strict=True)]
    assert max(moved) > 1e-4  # ASAM and AdamW take different steps from the same weights


def test_second_pass_leaves_batch_norm_statistics_alone(tmp_path):
    asam, adamw = tiny_module(ASAM), tiny_module(ADAMW)
    one_step(asam, tmp_path)
    one_step(adamw, tmp_path)
    # the first pass is the same forward in both, and ASAM's perturbed pass must not add to it
    for a, b in zip(asam.model.buffers(), adamw.model.buffers(), strict=True):
        assert torch.equal(a, b)


def test_frozen_batch_norm_uses_batch_statistics_but_keeps_buffers():
    bn = torch.nn.BatchNorm1d(3)
    bn.train()
    x = torch.randn(16, 3) * 3 + 1
    with frozen_batch_norm_statistics(bn):
        y = bn(x)
    assert torch.equal(bn.running_mean, torch.zeros(3)) and torch.equal(bn.running_var, torch.ones(3))
    assert int(bn.num_batches_tracked) == 0 and bn.momentum == 0.1
    assert torch.allclose(y, F.batch_norm(x, None, None, training=True), atol=1e-6)


def test_cosine_schedule_reaches_zero_after_the_last_epoch():
    optimizer = torch.optim.AdamW([torch.zeros(1, requires_grad=True)], lr=1e-4)
    scheduler = build_scheduler(SCHEDULER, optimizer, max_epochs=4)
    rates = []
    for _ in range(4):
        rates.append(optimizer.param_groups[0]["lr"])
        scheduler.step()
    assert rates == pytest.approx([1e-4 / 2 * (1 + math.cos(math.pi * e / 4)) for e in range(4)], rel=1e-12)
    assert optimizer.param_groups[0]["lr"] == pytest.approx(0.0, abs=1e-20)


def test_module_steps_the_schedule_once_per_epoch(tmp_path):
    module = tiny_module(ADAMW)
    one_step(module, tmp_path, batches=2, epochs=3)
    scheduler = module.lr_schedulers()
    assert scheduler.last_epoch == 3
    assert module.optimizers().optimizer.param_groups[0]["lr"] == pytest.approx(0.0, abs=1e-20)


def test_learning_rate_scales_with_the_world_size():
    params = [torch.zeros(1, requires_grad=True)]
    assert build_optimizer({**ADAMW, "scale_lr_by_world_size": True}, params, world_size=4).param_groups[0]["lr"] \
        == pytest.approx(4e-2)
    assert build_optimizer({**ADAMW, "scale_lr_by_world_size": False}, params, world_size=4).param_groups[0]["lr"] \
        == pytest.approx(1e-2)


def test_asam_refuses_16_bit_gradient_scaling():
    module = tiny_module(ASAM)
    module._trainer = SimpleNamespace(precision="16-mixed", world_size=1, max_epochs=2)
    with pytest.raises(InputError, match="bf16-mixed"):
        module.configure_optimizers()
    module._trainer = SimpleNamespace(precision="bf16-mixed", world_size=1, max_epochs=2)
    assert module.configure_optimizers()["optimizer"] is not None

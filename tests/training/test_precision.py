"""trainer.precision=auto: bf16 autocast only where the hardware has bf16 matrix instructions."""

from __future__ import annotations

import pytest
import torch

from geoloc.training import precision as p


@pytest.mark.parametrize(("amx", "avx512_bf16", "expected"), [
    (False, False, "32-true"), (True, False, "bf16-mixed"), (False, True, "bf16-mixed")])
def test_auto_follows_the_cpu_instructions(monkeypatch, amx, avx512_bf16, expected):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: amx, raising=False)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16, raising=False)
    assert p.choose_precision("auto") == p.choose_precision(None) == expected


def test_a_named_precision_is_kept(monkeypatch):
    monkeypatch.setattr(p, "bf16_available", lambda: True)
    assert p.choose_precision("32-true") == "32-true" and p.choose_precision("16-mixed") == "16-mixed"

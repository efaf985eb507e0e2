"""Safe checkpoint reading, mismatch messages that name the keys, and ckpt_path resolution."""

from __future__ import annotations

import pytest
import torch

from geoloc.errors import InputError
from geoloc.training.callbacks import rng_state, set_rng_state
from geoloc.training.checkpoints import check_state_dict, load_checkpoint, resolve_ckpt_path, state_dict_mismatch


def test_mismatch_names_missing_unexpected_and_shape_keys():
    model = {"a.weight": torch.zeros(2, 3), "b.weight": torch.zeros(4), "c.bias": torch.zeros(1)}
    found = {"a.weight": torch.zeros(3, 3), "b.weight": torch.zeros(4), "d.weight": torch.zeros(1)}
    missing, unexpected, shapes = state_dict_mismatch(model, found)
    assert missing == ["c.bias"] and unexpected == ["d.weight"]
    assert shapes == ["a.weight (checkpoint (3, 3), model (2, 3))"]
    with pytest.raises(InputError) as err:
        check_state_dict(model, found, "run.ckpt")
    message = str(err.value)
    assert "run.ckpt was written for another model config" in message
    assert "missing: c.bias" in message and "unexpected: d.weight" in message
    assert "shape mismatch: a.weight (checkpoint (3, 3), model (2, 3))" in message
    check_state_dict(model, dict(model), "same.ckpt")  # no error


def test_long_key_lists_are_shortened():
    model = {f"layer{i}.weight": torch.zeros(1) for i in range(20)}
    with pytest.raises(InputError, match=r"\(\+14 more\)"):
        check_state_dict(model, {}, "x.ckpt")


def test_checkpoints_are_read_as_plain_data_only(tmp_path):
    good = tmp_path / "good.ckpt"
    torch.save({"state_dict": {"w": torch.ones(2)}, "rng": rng_state()}, good)
    assert torch.equal(load_checkpoint(good)["state_dict"]["w"], torch.ones(2))

    evil = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "object": torch.nn.Linear(1, 1)}, evil)  # a pickled module: code on load
    with pytest.raises(InputError, match="not a plain-data checkpoint"):
        load_checkpoint(evil)
    broken = tmp_path / "broken.ckpt"
    broken.write_bytes(good.read_bytes()[:100])
    with pytest.raises(InputError, match="cannot read the checkpoint"):
        load_checkpoint(broken)
    with pytest.raises(InputError, match="checkpoint not found"):
        load_checkpoint(tmp_path / "absent.ckpt")


def test_rng_state_round_trips():
    state = rng_state()
    a = (torch.rand(3), __import__("numpy").random.rand(3).tolist(), __import__("random").random())
    set_rng_state(state)
    b = (torch.rand(3), __import__("numpy").random.rand(3).tolist(), __import__("random").random())
    assert torch.equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2]


def test_ckpt_path_resolution(tmp_path):
    run = tmp_path / "run"
    assert resolve_ckpt_path(None, run) is None
    assert resolve_ckpt_path("last", run) is None  # nothing to resume yet: start from scratch
    with pytest.raises(InputError, match="ckpt_path=best"):
        resolve_ckpt_path("best", run)
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "last.ckpt").write_bytes(b"x")
    assert resolve_ckpt_path("last", run) == run / "checkpoints" / "last.ckpt"
    with pytest.raises(InputError, match="checkpoint not found"):
        resolve_ckpt_path(str(tmp_path / "nope.ckpt"), run)

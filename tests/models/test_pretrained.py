"""Pretrained weights: local checkpoints as published (state_dict wrapper, module. prefix), ImageNet offline."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torchvision

from geoloc.errors import InputError
from geoloc.models import pretrained
from geoloc.models.backbones import ResNetBackbone


@pytest.fixture(scope="module")
def resnet18_state() -> dict[str, torch.Tensor]:
    torch.manual_seed(0)
    return torchvision.models.resnet18(weights=None).state_dict()


def test_places365_style_checkpoint_loads_by_name(tmp_path, resnet18_state):
    # Places365 publishes {"epoch", "arch", "state_dict": {"module.conv1.weight": ...}, "best_prec1"}
    # (DataParallel keys; the score may be a NumPy scalar)
    path = tmp_path / "resnet18_places365.pth.tar"
    state = {f"module.{k}": v for k, v in resnet18_state.items()}
    torch.save({"epoch": 90, "arch": "resnet18", "state_dict": state, "best_prec1": np.float64(54.7)}, path)
    backbone = ResNetBackbone("resnet18", 8, pretrained=str(path), branch="tile")
    own = backbone.state_dict()
    assert torch.equal(own["conv1.weight"], resnet18_state["conv1.weight"])
    assert torch.equal(own["layer4.0.conv2.weight"], resnet18_state["layer4.0.conv2.weight"])
    assert torch.equal(own["layer3.1.bn2.running_var"], resnet18_state["layer3.1.bn2.running_var"])
    assert "layer4.1.conv1.weight" not in own and "fc.weight" not in own  # dropped block and fc ignored


def test_plain_torchvision_file_loads(tmp_path, resnet18_state):
    path = tmp_path / "resnet18.pth"
    torch.save(resnet18_state, path)
    backbone = ResNetBackbone("resnet18", 8, pretrained=str(path))
    key = "layer2.0.downsample.0.weight"
    assert torch.equal(backbone.state_dict()[key], resnet18_state[key])


def test_missing_and_mismatched_keys_are_named(tmp_path, resnet18_state):
    missing = dict(resnet18_state)
    del missing["layer1.0.conv1.weight"]
    torch.save(missing, tmp_path / "missing.pth")
    with pytest.raises(InputError, match=r"missing 1 key\(s\): layer1.0.conv1.weight"):
        ResNetBackbone("resnet18", 8, pretrained=str(tmp_path / "missing.pth"))
    wrong = dict(resnet18_state, **{"bn1.weight": torch.ones(32)})
    torch.save(wrong, tmp_path / "wrong.pth")
    with pytest.raises(InputError, match=r"mismatched shapes: bn1.weight \(32,\) != \(64,\)"):
        ResNetBackbone("resnet18", 8, pretrained=str(tmp_path / "wrong.pth"))
    torch.save(resnet18_state, tmp_path / "r18.pth")
    with pytest.raises(InputError, match=r"missing 70 key\(s\): layer1.2.conv1.weight"):
        ResNetBackbone("resnet34", 8, pretrained=str(tmp_path / "r18.pth"))  # another architecture
    with pytest.raises(InputError, match="does not exist"):
        ResNetBackbone("resnet18", 8, pretrained=str(tmp_path / "nowhere.pth"))


def test_a_file_of_something_else_is_refused(tmp_path):
    (tmp_path / "notes.pth").write_text("not a checkpoint")
    with pytest.raises(InputError, match="cannot be read as tensors"):
        ResNetBackbone("resnet18", 8, pretrained=str(tmp_path / "notes.pth"))


def test_imagenet_offline_names_the_cache_file(tmp_path, monkeypatch):
    monkeypatch.setattr(torch.hub, "get_dir", lambda: str(tmp_path / "hub"))
    monkeypatch.setattr(pretrained, "_reachable", lambda url: False)
    with pytest.raises(InputError, match=str(tmp_path / "hub" / "checkpoints" / "resnet18-f37072fd.pth")):
        ResNetBackbone("resnet18", 8, pretrained="imagenet")


def test_imagenet_from_the_hub_cache_needs_no_network(tmp_path, monkeypatch, resnet18_state):
    monkeypatch.setattr(torch.hub, "get_dir", lambda: str(tmp_path / "hub"))
    monkeypatch.setattr(pretrained, "_reachable", lambda url: pytest.fail("looked for the network"))
    cache = tmp_path / "hub" / "checkpoints"
    cache.mkdir(parents=True)
    torch.save(resnet18_state, cache / "resnet18-f37072fd.pth")
    backbone = ResNetBackbone("resnet18", 8, pretrained="imagenet")
    assert torch.equal(backbone.state_dict()["layer1.1.conv2.weight"], resnet18_state["layer1.1.conv2.weight"])


def test_random_weights_are_said_once(caplog):
    pretrained._said_random.discard(("probe", "resnet18"))
    with caplog.at_level("INFO", logger="geoloc.models.pretrained"):
        ResNetBackbone("resnet18", 8, branch="probe")
        ResNetBackbone("resnet18", 8, branch="probe")
    assert sum("random weights" in r.getMessage() for r in caplog.records) == 1

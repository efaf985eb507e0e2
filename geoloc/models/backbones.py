"""Image backbones: torchvision ResNets cut and extended as the paper's published code does.

Layer4 loses its last block and a new ``layer5`` brings the channels to ``width`` (512 in the paper),
keeping the 1/32 resolution:
- Bottleneck ResNets (resnet50, the panorama branch): Conv 1x1 2048 -> width (no bias), BN,
  Conv 3x3 width -> width (no bias), no final ReLU. resnet50: 22,454,336 parameters.
- BasicBlock ResNets (resnet18 / resnet34, the tile branch): Conv 3x3 512 -> width, BN, ReLU,
  Conv 3x3 width -> width, no bias. resnet18: 11,175,488 parameters.
The module keeps torchvision's names (conv1, bn1, layer1..layer4), so published ImageNet and Places365
state dicts load by name (see ``geoloc.models.pretrained``). A 448 x 224 panorama gives 512 x 7 x 14,
a 224 tile 512 x 7 x 7.

Beyond the paper, ``stages=3`` (a truncated ResNet for small CPU runs such as ``make demo``) drops layer4
entirely and puts layer5 on layer3 (256 channels for resnet18/34, 1024 for resnet50): a 1/16 feature
map at a quarter of the parameters of resnet18 (2,782,784 before layer5), so a 64 x 128 panorama still gives
4 x 8 positions. ``stages=4`` (the default) is the published cut above.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import torch
import torchvision
from torch import nn
from torchvision.models.resnet import BasicBlock, Bottleneck

from geoloc.errors import InputError
from geoloc.models.pretrained import load_pretrained

log = logging.getLogger(__name__)

ARCHS = ("resnet18", "resnet34", "resnet50")
# Each stride-2 stage of a ResNet (conv1, maxpool, layer2, layer3, layer4) maps n to ceil(n / 2).
STRIDE_STAGES = 5
# Residual stages kept: 4 (layer1..layer4, the published cut) or 3 (layer4 dropped, stride 16).
STAGES = (3, 4)


def feature_size(size: int, stages: int = 4) -> int:
    """Side of the backbone's feature map for an input side ``size`` (224 -> 7, 112 -> 4; stages=3: 64 -> 4)."""
    for _ in range(STRIDE_STAGES - (4 - stages)):
        size = (size + 1) // 2
    return size


class ResNetBackbone(nn.Module):
    """image (B, 3, H, W) -> feature map (B, width, ceil(H/32), ceil(W/32)) (stages=3: ceil(H/16), ceil(W/16)).

    ``branch`` names the branch in messages (and in the one log line about random weights);
    ``pretrained`` is null (random), ``imagenet`` (torchvision's weights) or a checkpoint path;
    ``stages`` is 4 (the published cut) or 3 (layer4 dropped; see the module docstring); ``channels_last``
    runs the convolutions on NHWC tensors (faster on CPUs and GPUs alike; the same numbers up to rounding).
    """

    def __init__(
        self, arch: str = "resnet50", width: int = 512, pretrained: str | None = None, branch: str = "image",
        stages: int = 4, channels_last: bool = True,
    ) -> None:
        super().__init__()
        if arch not in ARCHS:
            raise InputError(f"model.{branch}_backbone.arch must be one of {', '.join(ARCHS)}, got {arch!r}")
        if stages not in STAGES:
            raise InputError(f"model.{branch}_backbone.stages must be 3 or 4, got {stages!r}")
        self.arch, self.out_channels, self.branch, self.stages = arch, width, branch, int(stages)
        net = getattr(torchvision.models, arch)(weights=None)
        self.conv1, self.bn1, self.relu, self.maxpool = net.conv1, net.bn1, net.relu, net.maxpool
        self.layer1, self.layer2, self.layer3 = net.layer1, net.layer2, net.layer3
        last = net.layer4[-1]
        if self.stages == 4:
            self.layer4 = nn.Sequential(*list(net.layer4.children())[:-1])
            # Blocks whose published weights are not used (the dropped block of layer4, fc).
            self.dropped_prefixes = (f"layer4.{len(net.layer4) - 1}.", "fc.")
        else:
            self.layer4 = nn.Identity()
            self.dropped_prefixes = ("layer4.", "fc.")
            last = net.layer3[-1]  # layer5 takes layer3's output, shaped like the input of layer3's last block
        if isinstance(last, Bottleneck):
            in_channels = last.conv1.in_channels
            self.layer5 = nn.Sequential(
                nn.Conv2d(in_channels, width, kernel_size=1, bias=False),
                nn.BatchNorm2d(width),
                nn.Conv2d(width, width, kernel_size=3, padding=1, bias=False),
            )
        elif isinstance(last, BasicBlock):
            in_channels = last.conv1.in_channels
            self.layer5 = nn.Sequential(
                nn.Conv2d(in_channels, width, kernel_size=3, padding=1, bias=False),
                nn.BatchNorm2d(width),
                nn.ReLU(inplace=True),
                nn.Conv2d(width, width, kernel_size=3, padding=1, bias=False),
            )
        else:  # pragma: no cover - ARCHS only holds these two block types
            raise InputError(f"unsupported ResNet block {type(last).__name__}")
        for module in self.layer5.modules():  # torchvision's own initialisation for the new layers
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, mode="fan_out", nonlinearity="relu")
        load_pretrained(self, pretrained, arch=arch, branch=branch)
        # NHWC inside the backbone: oneDNN's convolutions and pooling (and cuDNN's under autocast) are faster
        # on it; the feature map leaves as an ordinary contiguous (B, C, h, w) tensor.
        self.channels_last = bool(channels_last)
        if self.channels_last:
            self.to(memory_format=torch.channels_last)

    def output_size(self, size: Sequence[int]) -> tuple[int, int]:
        """(H, W) of the input -> (h, w) of the feature map."""
        return feature_size(int(size[0]), self.stages), feature_size(int(size[1]), self.stages)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        return self.layer5(x).contiguous()

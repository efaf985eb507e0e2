"""SAFA, flatten + FC and the fusion blocks on inputs with known answers."""

from __future__ import annotations

import torch

from geoloc.models.flatten_fc import FlattenFC
from geoloc.models.fusion import GlobalFusion, PixelToPointFusion, PointToPixelFusion
from geoloc.models.fusion.point_to_pixel import FusionAwareInterpolation
from geoloc.models.safa import SAFA


def test_safa_equals_its_definition():
    torch.manual_seed(0)
    safa = SAFA(6, heads=2)
    f = torch.randn(3, 4, 2, 3)  # (B, C, h, w), HW = 6
    flat = f.flatten(2)
    mask = flat.max(dim=1).values
    out = torch.empty(3, 4, 2)
    for d in range(2):
        hidden = mask @ safa.w1[:, :, d] + safa.b1[0, :, d]
        weights = hidden @ safa.w2[:, :, d] + safa.b2[0, :, d]  # (B, HW)
        out[:, :, d] = torch.einsum("bci,bi->bc", flat, weights)
    assert torch.allclose(safa(f), out.flatten(1), atol=1e-6)
    assert safa(f).shape == (3, 8)


def test_safa_init_is_published():
    safa = SAFA(98, 8)
    assert safa.w1.shape == (98, 49, 8) and safa.w2.shape == (49, 98, 8)
    assert torch.all(safa.b1 == 0.1) and torch.all(safa.b2 == 0.1)
    assert abs(safa.w1.std().item() - 0.005) < 5e-4


def test_flatten_fc_maps_to_the_embedding():
    head = FlattenFC(4 * 2 * 3, 5, 7).eval()
    assert head(torch.randn(2, 4, 2, 3)).shape == (2, 7)


def test_global_fusion_orders_points_first_and_adds():
    concat = GlobalFusion("concat", 2, 3, 1)
    with torch.no_grad():
        concat.fc.weight.copy_(torch.tensor([[1.0, 10.0, 100.0, 1000.0, 10000.0]]))
        concat.fc.bias.zero_()
    tile, point = torch.tensor([[1.0, 2.0]]), torch.tensor([[3.0, 4.0, 5.0]])
    assert concat(tile, point).item() == 3 + 40 + 500 + 1000 + 20000
    add = GlobalFusion("add", 2, 2, 2)
    with torch.no_grad():
        add.fc.weight.copy_(torch.eye(2))
        add.fc.bias.zero_()
    assert add(tile, point[:, :2]).tolist() == [[4.0, 6.0]]


def test_pixel_to_point_samples_the_map_where_each_point_projects():
    fusion = PixelToPointFusion(tile_channels=1, point_channels=1, embedding_dim=1).eval()
    with torch.no_grad():  # make the block pass the sampled value straight to the max pool
        for module in fusion.mlp:
            if isinstance(module, torch.nn.Conv1d):
                module.weight.fill_(1.0)
                module.bias.zero_()
        fusion.fuse[0].weight.copy_(torch.tensor([[[1.0], [0.0]]]))
        fusion.fuse[0].bias.zero_()
    tile_map = torch.zeros(1, 1, 28, 28)
    tile_map[0, 0, 0, 14] = 5.0  # the top edge, near the centre column
    xyz = torch.tensor([[[0.0, 0.0, -76.0], [0.0, 0.0, 0.0]]])  # 76 m ahead, at the location
    xyz[0, 0, 0] = (14 * 151 / 27) - 76  # exactly onto column 14
    out = fusion(tile_map, torch.zeros(1, 1, 2), xyz)
    assert torch.allclose(out, torch.tensor([[5.0]]), atol=1e-4)


def test_point_to_pixel_interpolation_takes_the_nearest_point():
    interp = FusionAwareInterpolation(point_channels=2)
    tile_map = torch.ones(1, 3, 4, 4)
    uv = torch.tensor([[[0.0, 0.0], [3.0, 3.0]]])  # two points on opposite corners
    features = torch.tensor([[[1.0, 2.0], [10.0, 20.0]]])  # (B, P=2, N=2)
    captured = {}
    interp.mlp.register_forward_hook(lambda m, inp, out: captured.setdefault("x", inp[0]))
    interp(tile_map, features, uv)
    x = captured["x"][0]  # (P + 3, H, W): offset u, offset v, correlation, features
    assert x[3:, 0, 0].tolist() == [1.0, 10.0] and x[3:, 3, 3].tolist() == [2.0, 20.0]
    assert x[:2, 0, 1].tolist() == [-1.0, 0.0]  # pixel (row 0, col 1) -> point at (0, 0)
    assert torch.allclose(x[2], torch.ones(4, 4))  # mean over channels of 1 x 1


def test_point_to_pixel_projects_to_the_embedding_only_when_safa_differs():
    assert PointToPixelFusion(8, 4, (4, 4), embedding_dim=64, heads=8).projection is None
    block = PointToPixelFusion(8, 4, (4, 4), embedding_dim=10, heads=8).eval()
    out = block(torch.randn(2, 8, 4, 4), torch.randn(2, 4, 30), torch.randn(2, 30, 3) * 50)
    assert out.shape == (2, 10)

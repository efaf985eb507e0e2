"""Point encoders: output shapes of both forms, invariance to point order, the label input."""

from __future__ import annotations

import pytest
import torch

from geoloc.errors import InputError
from geoloc.models.point_encoders import DGCNN, PointNet, PointNet2, PointTransformer

SMALL = {"embedding_channels": 16, "per_point_channels": 8, "per_point_hidden": 16}


def small(cls, **kwargs):
    extra = {"d_model": 16} if cls is PointTransformer else {}
    return cls(**SMALL, **extra, **kwargs)


def cloud(batch=2, n=128, seed=0):
    gen = torch.Generator().manual_seed(seed)
    points = torch.rand(batch, n, 3, generator=gen) * 2 - 1
    labels = torch.nn.functional.one_hot(torch.randint(0, 24, (batch, n), generator=gen), 24).float()
    return points, labels


@pytest.mark.parametrize(
    ("cls", "points_out"),
    [(PointNet, 128), (DGCNN, 128), (PointNet2, 1), (PointTransformer, 128 // 64)],
)
@pytest.mark.parametrize("labels", [False, True])
def test_shapes_of_both_forms(cls, points_out, labels):
    encoder = small(cls, semantic_labels=labels, per_point=True).eval()
    points, onehot = cloud()
    with torch.no_grad():
        volume = encoder(points, onehot if labels else None)
        assert volume.shape == (2, 16, points_out)
        assert encoder.global_vector(volume).shape == (2, 32)
        assert encoder.per_point_features(volume).shape == (2, 8, points_out)
    assert encoder.keeps_points == (points_out == 128)


@pytest.mark.parametrize("cls", [PointNet, DGCNN])
def test_global_vector_is_invariant_to_point_order(cls):
    encoder = small(cls, semantic_labels=True).eval()
    points, labels = cloud(n=96, seed=3)
    perm = torch.randperm(96, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        volume = encoder(points, labels)
        permuted = encoder(points[:, perm], labels[:, perm])
    assert torch.allclose(encoder.global_vector(volume), encoder.global_vector(permuted), atol=1e-5)
    # per-point features follow their points
    assert torch.allclose(volume[..., perm], permuted, atol=1e-5)


def test_labels_change_the_features_and_are_required_when_configured():
    encoder = small(DGCNN, semantic_labels=True).eval()
    points, labels = cloud()
    with torch.no_grad():
        a = encoder(points, labels)
        b = encoder(points, labels.roll(1, dims=-1))
    assert not torch.allclose(a, b)
    with pytest.raises(InputError, match="semantic_labels"):
        encoder(points)


def test_fewer_points_than_the_sampling_asks_for_still_encode():
    encoder = small(PointNet2).eval()  # 512 and 128 centres from 100 points: every point is a centre
    with torch.no_grad():
        assert encoder(cloud(n=100)[0]).shape == (2, 16, 1)


def test_edge_conv_equals_convolving_the_edge_features():
    from geoloc.models.point_encoders.dgcnn import EdgeConv
    from geoloc.models.point_encoders.neighbors import knn_indices

    torch.manual_seed(0)
    conv = EdgeConv(5, 7, k=4).eval()
    with torch.no_grad():  # non-trivial BN statistics, negative scales included
        conv.bn.running_mean.normal_()
        conv.bn.running_var.uniform_(0.5, 2.0)
        conv.bn.weight.normal_()
        conv.bn.bias.normal_()
    x = torch.randn(2, 5, 30)
    idx = knn_indices(x.transpose(1, 2), x.transpose(1, 2), 4)  # (B, N, k)
    centre = x.unsqueeze(-1).expand(-1, -1, -1, 4)
    neighbour = torch.stack([x[b][:, idx[b]] for b in range(2)])  # (B, C, N, k)
    edge = torch.cat([neighbour - centre, centre], dim=1)  # DGCNN's (x_j - x_i, x_i)
    expected = torch.nn.functional.leaky_relu(conv.bn(conv.conv(edge)), 0.2).amax(dim=-1)
    with torch.no_grad():
        assert torch.allclose(conv(x), expected, atol=1e-5)
    # in training, BN normalises by the statistics of the same B x N x k edges whatever their layout
    conv.train()
    reference = torch.nn.BatchNorm2d(7).train()
    reference.load_state_dict(conv.bn.state_dict())
    with torch.no_grad():
        expected = torch.nn.functional.leaky_relu(reference(conv.conv(edge)), 0.2).amax(dim=-1)
        assert torch.allclose(conv(x), expected, atol=1e-5)
        assert torch.allclose(conv.bn.running_mean, reference.running_mean, atol=1e-6)

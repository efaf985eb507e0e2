"""Multi-view InfoNCE against values computed by hand and by an independent numpy loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from geoloc.training.losses import MultiViewInfoNCE, info_nce, neighbour_exclusion, symmetric_info_nce


def test_orthonormal_views_give_the_closed_form():
    # Two locations, identical orthonormal views, tau = 1: every similarity matrix is the identity,
    # so each l(z_i, h_i) = -log(e / (e + 1)) = log(1 + 1/e), and so is every term.
    e = torch.eye(2)
    views = torch.stack([e, e], dim=1)  # (B=2, V=2, D=2)
    terms = MultiViewInfoNCE(temperature=1.0)(views, views)
    expected = math.log(1 + math.exp(-1))
    for name in ("pano", "map", "cross"):
        assert terms[name].item() == pytest.approx(expected, abs=1e-7)
    assert terms["loss"].item() == pytest.approx(3 * expected, abs=1e-6)


def test_info_nce_by_hand():
    # q = [1, 0], keys [1, 0] and [0.6, 0.8]: cosines 1 and 0.6; tau 0.5 -> logits 2 and 1.2.
    q = torch.tensor([[2.0, 0.0]])  # not normalised: d is the cosine
    k = torch.tensor([[1.0, 0.0], [3.0, 4.0]])
    loss = info_nce(q, k, torch.tensor([0]), temperature=0.5)
    assert loss.item() == pytest.approx(-math.log(math.exp(2.0) / (math.exp(2.0) + math.exp(1.2))), abs=1e-6)
    # with key 1 excluded only the positive is left: loss 0
    assert info_nce(q, k, torch.tensor([0]), 0.5, exclude=torch.tensor([[False, True]])).item() == pytest.approx(0.0)


def _numpy_paper_loss(q1, q2, r1, r2, tau, weights):
    """The paper's equations, written out with loops."""
    def cos(a, b):
        return float(a @ b / np.linalg.norm(a) / np.linalg.norm(b))

    def nce(z, h, i):
        num = math.exp(cos(z[i], h[i]) / tau)
        den = sum(math.exp(cos(z[i], h[k]) / tau) for k in range(len(h)))
        return -math.log(num / den)

    def term(a, b):
        n = len(a)
        return sum(nce(a, b, i) + nce(b, a, i) for i in range(n)) / (2 * n)

    q, r = (q1 + q2) / 2, (r1 + r2) / 2
    pano, map_, cross = term(q1, q2), term(r1, r2), term(q, r)
    return pano, map_, cross, weights[0] * pano + weights[1] * map_ + weights[2] * cross


def test_three_terms_match_the_paper_equations():
    rng = np.random.default_rng(0)
    b, d = 5, 4
    q1, q2, r1, r2 = (rng.normal(size=(b, d)) for _ in range(4))
    weights = (1.0, 0.5, 2.0)
    pano, map_, cross, total = _numpy_paper_loss(q1, q2, r1, r2, 0.07, weights)
    criterion = MultiViewInfoNCE(0.07, *weights)
    t = lambda *xs: torch.tensor(np.stack(xs, axis=1))  # noqa: E731
    terms = criterion(t(q1, q2), t(r1, r2))
    assert terms["pano"].item() == pytest.approx(pano, rel=1e-9)
    assert terms["map"].item() == pytest.approx(map_, rel=1e-9)
    assert terms["cross"].item() == pytest.approx(cross, rel=1e-9)
    assert terms["loss"].item() == pytest.approx(total, rel=1e-9)


def test_symmetric_term_is_symmetric():
    rng = np.random.default_rng(1)
    a, b = (torch.tensor(rng.normal(size=(6, 3))) for _ in range(2))
    assert symmetric_info_nce(a, b, 0.1).item() == pytest.approx(symmetric_info_nce(b, a, 0.1).item(), rel=1e-12)


def test_neighbours_closer_than_the_radius_leave_the_denominator():
    # locations 0 and 1 are ~5.6 m apart (0.00005 deg of latitude), location 2 is ~1.1 km away
    lat = torch.tensor([40.75, 40.75005, 40.76], dtype=torch.float64)
    lon = torch.tensor([-73.99, -73.99, -73.99], dtype=torch.float64)
    positive = torch.arange(3)
    mask = neighbour_exclusion(lat, lon, lat, lon, 10.0, positive)
    assert mask.tolist() == [[False, True, False], [True, False, False], [False, False, False]]
    assert not neighbour_exclusion(lat, lon, lat, lon, 5.0, positive).any()

    rng = np.random.default_rng(2)
    views = torch.tensor(rng.normal(size=(3, 2, 4)))
    masked = MultiViewInfoNCE(0.07, neighbour_radius_m=10.0)(views, views, lat, lon)
    plain = MultiViewInfoNCE(0.07)(views, views, lat, lon)
    # by hand: the pano term with keys {0, 2} for query 0, {1, 2} for query 1, all three for query 2
    q1, q2 = views[:, 0], views[:, 1]
    excl = torch.tensor([[False, True, False], [True, False, False], [False, False, False]])
    by_hand = (info_nce(q1, q2, positive, 0.07, excl).sum() + info_nce(q2, q1, positive, 0.07, excl).sum()) / 6
    assert masked["pano"].item() == pytest.approx(by_hand.item(), rel=1e-12)
    assert masked["pano"].item() < plain["pano"].item()


def test_gradients_flow_to_both_views():
    views = torch.randn(4, 2, 8, requires_grad=True)
    maps = torch.randn(4, 2, 8, requires_grad=True)
    MultiViewInfoNCE()(views, maps)["loss"].backward()
    assert views.grad.abs().sum() > 0 and maps.grad.abs().sum() > 0


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match=r"\(B, 2, D\)"):
        MultiViewInfoNCE()(torch.randn(4, 1, 8), torch.randn(4, 1, 8))
    with pytest.raises(ValueError, match="temperature"):
        MultiViewInfoNCE(temperature=0)

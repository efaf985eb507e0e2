"""Multi-view InfoNCE: the paper's three symmetric contrastive terms.

With q^{t1}, q^{t2} the panorama embeddings of two augmented views and r^{t1}, r^{t2} the map
embeddings of two augmented views of the same B locations (paper, "Model Training"):

    L_pano  = 1/(2B) sum_i [ l(q_i^{t1}, q_i^{t2}) + l(q_i^{t2}, q_i^{t1}) ]
    L_map   = 1/(2B) sum_i [ l(r_i^{t1}, r_i^{t2}) + l(r_i^{t2}, r_i^{t1}) ]
    L_cross = 1/(2B) sum_i [ l(q_i, r_i) + l(r_i, q_i) ],  q_i = (q^{t1} + q^{t2}) / 2, r_i likewise
    l(z_i, h_i) = -log exp(d(z_i, h_i) / tau) / sum_k exp(d(z_i, h_k) / tau)

with d the cosine similarity and tau = 0.07; L = w_pano L_pano + w_map L_map + w_cross L_cross
(weights 1, 1, 1 in the paper). The softmax is ``torch.nn.functional.cross_entropy``; what is
written here is the bookkeeping of views, negatives and masks that no library has in this form.

Two options go beyond the paper and are off by default (the published code has neither):
- ``gather_distributed``: the keys (negatives) of every term are gathered from all DDP ranks with
  their gradients (``torch.distributed.nn.functional.all_gather``), so each query sees
  ``world_size * B - 1`` negatives instead of ``B - 1``;
- ``neighbour_radius_m``: a negative whose location lies closer than this to the positive's is
  left out of the denominator (the published code counts neighbours 10 m apart as negatives).
"""

from __future__ import annotations

import functools

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F
from torch import Tensor, nn

from geoloc.world.projection import LocalProjection


def info_nce(queries: Tensor, keys: Tensor, positive: Tensor, temperature: float,
             exclude: Tensor | None = None) -> Tensor:
    """Per-query InfoNCE ``l(z_i, h_{positive_i})`` against every key.

    queries ``(B, D)``, keys ``(K, D)`` (not necessarily normalised: d is the cosine similarity),
    positive ``(B,)`` int64 key row of each query's positive, exclude ``(B, K)`` bool (True: key
    left out of that query's denominator; never the positive) -> ``(B,)`` losses.
    """
    logits = F.normalize(queries, dim=-1) @ F.normalize(keys, dim=-1).T / temperature
    if exclude is not None:
        logits = logits.masked_fill(exclude, float("-inf"))
    return F.cross_entropy(logits, positive, reduction="none")


def symmetric_info_nce(a: Tensor, b: Tensor, temperature: float, a_keys: Tensor | None = None,
                       b_keys: Tensor | None = None, offset: int = 0, exclude: Tensor | None = None) -> Tensor:
    """``1/(2B) sum_i [l(a_i, b_i) + l(b_i, a_i)]``, the form of each of the paper's three terms.

    a, b ``(B, D)``: two embeddings of the same B locations. a_keys, b_keys ``(K, D)``: the keys
    the queries of the other side are scored against (default: a and b themselves; under
    ``gather_distributed`` every rank's, with this rank's rows at ``offset : offset + B``).
    exclude ``(B, K)`` bool: keys left out of row i's denominator.
    """
    a_keys = a if a_keys is None else a_keys
    b_keys = b if b_keys is None else b_keys
    positive = torch.arange(a.shape[0], device=a.device) + offset
    forward = info_nce(a, b_keys, positive, temperature, exclude)
    backward = info_nce(b, a_keys, positive, temperature, exclude)
    return (forward.sum() + backward.sum()) / (2 * a.shape[0])


@functools.lru_cache(maxsize=8)
def _projection(lat0: float, lon0: float) -> LocalProjection:
    return LocalProjection(lat0, lon0)


def neighbour_exclusion(lat_q: Tensor, lon_q: Tensor, lat_k: Tensor, lon_k: Tensor, radius_m: float,
                        positive: Tensor) -> Tensor:
    """``(B, K)`` bool: key k lies closer than ``radius_m`` to query i's location and is not its positive.

    lat_q, lon_q ``(B,)`` and lat_k, lon_k ``(K,)`` in degrees. Distances are planar in the one
    local projection (``geoloc.world.projection``), centred on the first key (rounded to 0.01
    degrees so the projection is built once per city).
    """
    lat_all = torch.cat([lat_q, lat_k]).detach().double().cpu().numpy()
    lon_all = torch.cat([lon_q, lon_k]).detach().double().cpu().numpy()
    projection = _projection(round(float(lat_all[-1]), 2), round(float(lon_all[-1]), 2))
    x, y = projection.to_local(lat_all, lon_all)
    xy = torch.from_numpy(np.stack([x, y], axis=1)).to(lat_q.device)
    b = lat_q.shape[0]
    close = torch.cdist(xy[:b], xy[b:]) < radius_m
    close[torch.arange(b, device=close.device), positive] = False
    return close


def gather_with_gradients(x: Tensor) -> tuple[Tensor, int]:
    """Every rank's ``x`` ``(B, ...)`` stacked along dim 0, gradients flowing back to each rank.

    Returns the gathered tensor ``(world_size * B, ...)`` and this rank's row offset. Every rank
    must hold the same B (the training loader drops its last incomplete batch).
    """
    if not (dist.is_available() and dist.is_initialized()) or dist.get_world_size() == 1:
        return x, 0
    from torch.distributed.nn.functional import all_gather

    sizes = [torch.zeros(1, dtype=torch.int64, device=x.device) for _ in range(dist.get_world_size())]
    dist.all_gather(sizes, torch.tensor([x.shape[0]], device=x.device))
    if len({int(s) for s in sizes}) != 1:
        raise RuntimeError(
            f"loss.gather_distributed needs the same batch size on every rank, got {[int(s) for s in sizes]}; "
            "let the training loader drop its last incomplete batch"
        )
    return torch.cat(all_gather(x), dim=0), dist.get_rank() * x.shape[0]


class MultiViewInfoNCE(nn.Module):
    """The weighted sum of the three symmetric InfoNCE terms (paper eqs. L_pano, L_map, L_cross)."""

    def __init__(self, temperature: float = 0.07, weight_pano: float = 1.0, weight_map: float = 1.0,
                 weight_cross: float = 1.0, gather_distributed: bool = False, neighbour_radius_m: float = 0.0):
        super().__init__()
        if temperature <= 0:
            raise ValueError(f"loss.temperature must be positive, got {temperature}")
        if neighbour_radius_m < 0:
            raise ValueError(f"loss.neighbour_radius_m must be >= 0, got {neighbour_radius_m}")
        self.temperature = float(temperature)
        self.weights = {"pano": float(weight_pano), "map": float(weight_map), "cross": float(weight_cross)}
        self.gather_distributed = bool(gather_distributed)
        self.neighbour_radius_m = float(neighbour_radius_m)

    def forward(self, panorama: Tensor, map_: Tensor, lat: Tensor | None = None,
                lon: Tensor | None = None) -> dict[str, Tensor]:
        """panorama ``(B, 2, D)`` and map_ ``(B, 2, D)`` embeddings of two views; lat, lon ``(B,)``.

        Returns ``{"loss", "pano", "map", "cross"}`` (scalars; ``loss`` is the weighted sum).
        """
        if panorama.ndim != 3 or panorama.shape[1] != 2 or map_.shape != panorama.shape:
            raise ValueError(
                f"multi-view InfoNCE needs (B, 2, D) panorama and map embeddings, got {tuple(panorama.shape)} "
                f"and {tuple(map_.shape)}"
            )
        q1, q2 = panorama[:, 0], panorama[:, 1]
        r1, r2 = map_[:, 0], map_[:, 1]
        q, r = (q1 + q2) / 2, (r1 + r2) / 2
        pairs = {"pano": (q1, q2), "map": (r1, r2), "cross": (q, r)}

        offset = 0
        keys: dict[str, tuple[Tensor, Tensor]] = {}
        lat_k, lon_k = lat, lon
        if self.gather_distributed:
            for name, (a, b) in pairs.items():
                a_all, offset = gather_with_gradients(a)
                b_all, _ = gather_with_gradients(b)
                keys[name] = (a_all, b_all)
            if lat is not None and lon is not None:
                lat_k, _ = gather_with_gradients(lat)
                lon_k, _ = gather_with_gradients(lon)

        exclude = None
        if self.neighbour_radius_m > 0:
            if lat is None or lon is None:
                raise ValueError("loss.neighbour_radius_m > 0 needs the batch's lat and lon")
            positive = torch.arange(lat.shape[0], device=lat.device) + offset
            exclude = neighbour_exclusion(lat, lon, lat_k, lon_k, self.neighbour_radius_m, positive)

        terms = {}
        for name, (a, b) in pairs.items():
            a_keys, b_keys = keys.get(name, (None, None))
            terms[name] = symmetric_info_nce(a, b, self.temperature, a_keys, b_keys, offset, exclude)
        terms["loss"] = sum(self.weights[name] * terms[name] for name in pairs)
        return terms

"""The HMM's temperature, fitted without labels: the value at which the test routes' queries are most probable.

The log evidence log p(q_1..q_T) of a route's queries under the HMM (``route_hmm``) needs the queries,
the maps and the street graph only, never which location a query was taken at, so the temperature
that maximises its mean over routes is a calibration on no labels at all (and may be fitted on the
area evaluated, or on any other). The temperature is in units of each area's median distance from a
map to its nearest query, so one value serves embeddings of any scale. Refit with

    geoloc-routes embeddings=<file.npz> calibrate=true [pca_dim=16]

which prints the value to put into ``evaluation.route.hmm.temperature`` (conf/eval.yaml, conf/train.yaml)
and ``hmm.temperature`` (conf/routes.yaml). The maximum is found by a bounded scalar search over log T
(``scipy.optimize.minimize_scalar``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from geoloc.evaluation.embeddings import EmbeddingFile
from geoloc.evaluation.route_hmm import DEFAULT_SINKHORN, Emission, hmm_route_localization

log = logging.getLogger(__name__)

# The search range of the temperature (in units of the emission scale) and its resolution in log T.
LOWEST, HIGHEST = 0.01, 2.0
TOLERANCE = 0.01


@dataclass(frozen=True)
class Calibration:
    """The fitted temperature (units of ``scale``) and the mean log evidence per route there, with every
    temperature tried (``tried``: (temperature, mean log evidence) pairs, in the order tried)."""

    temperature: float
    log_evidence: float
    scale: float
    tried: tuple[tuple[float, float], ...]


def mean_log_evidence(file: EmbeddingFile, temperature: float, *, routes: np.ndarray | None = None,
                      culling: float | None = 50.0, min_candidates: int = 100, overlap: int = 5,
                      scale: float | None = None, sinkhorn: int = DEFAULT_SINKHORN) -> float:
    """Mean over routes of log p(route's queries) under the HMM at ``temperature`` (no label is read)."""
    result = hmm_route_localization(file.map_embeddings, file.query_embeddings, file.neighbor_ptr, file.neighbor_idx,
                                    file.test_routes if routes is None else routes, temperature=temperature,
                                    culling=culling, min_candidates=min_candidates, overlap=overlap, scale=scale,
                                    sinkhorn=sinkhorn)
    return float(np.mean(result.log_evidence))


def fit_temperature(file: EmbeddingFile, *, routes: np.ndarray | None = None, culling: float | None = 50.0,
                    min_candidates: int = 100, overlap: int = 5, sinkhorn: int = DEFAULT_SINKHORN) -> Calibration:
    """The temperature in [LOWEST, HIGHEST] that maximises ``mean_log_evidence`` on ``file``'s routes."""
    scale = Emission(file.map_embeddings, file.query_embeddings, 1.0).scale
    tried: list[tuple[float, float]] = []

    def loss(log_t: float) -> float:
        value = mean_log_evidence(file, math.exp(log_t), routes=routes, culling=culling,
                                  min_candidates=min_candidates, overlap=overlap, scale=scale, sinkhorn=sinkhorn)
        tried.append((math.exp(log_t), value))
        log.info("temperature %.4f: mean log evidence %.3f per route", math.exp(log_t), value)
        return -value if np.isfinite(value) else math.inf

    best = minimize_scalar(loss, bounds=(math.log(LOWEST), math.log(HIGHEST)), method="bounded",
                           options={"xatol": TOLERANCE})
    return Calibration(float(math.exp(best.x)), float(-best.fun), scale, tuple(tried))

"""Which route search localises the test routes: the paper's (``paper``, the default) or the HMM filter (``hmm``).

``RouteMethod`` is the ``route`` node of the configs: ``evaluation.route`` in conf/eval.yaml and
conf/train.yaml, ``method`` and ``hmm`` at the top of conf/routes.yaml. ``localize_routes`` runs the
chosen search. ``culling`` is the paper's setting (its culling sweep); the HMM has its own
``hmm.culling``; ``min_candidates`` and ``overlap`` are shared.

    paper: geoloc.evaluation.route_localization, the authors' search reproduced decision for decision;
    hmm:   geoloc.evaluation.route_hmm, a forward filter over windows of the street graph with
           inverted-softmax emissions at a calibrated temperature (geoloc.evaluation.route_calibration).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from geoloc.errors import InputError
from geoloc.evaluation.route_hmm import DEFAULT_SINKHORN, DEFAULT_TEMPERATURE, check_hmm, hmm_route_localization
from geoloc.evaluation.route_localization import (
    DEFAULT_CULLING,
    DEFAULT_MIN_CANDIDATES,
    DEFAULT_OVERLAP,
    RouteLocalization,
    check_culling,
    route_localization,
)

METHODS = ("paper", "hmm")


@dataclass(frozen=True)
class HMMSettings:
    """The HMM search's parameters (``hmm`` node): temperature in units of the area's median distance from a
    map to its nearest query; window: states are the last ``window`` nodes (None: overlap); culling: % of
    windows kept per step while more than min_candidates remain (None: none); sinkhorn: balancing iterations
    of the emission kernel (0: the inverted softmax alone)."""

    temperature: float = DEFAULT_TEMPERATURE
    window: int | None = None
    culling: float | None = DEFAULT_CULLING
    sinkhorn: int = DEFAULT_SINKHORN


@dataclass(frozen=True)
class RouteMethod:
    """The route search of a run: ``method`` (paper | hmm) and the HMM's settings."""

    method: str = "paper"
    hmm: HMMSettings = field(default_factory=HMMSettings)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"route.method must be one of {', '.join(METHODS)}, got {self.method!r}")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None, where: str = "evaluation.route") -> RouteMethod:
        """From a ``route`` node ``{method, hmm: {temperature, window, culling, sinkhorn}}`` (None: the paper's).

        Unknown keys and bad values are one InputError naming ``where`` and the key.
        """
        cfg = dict(cfg or {})
        unknown = sorted(set(cfg) - {"method", "hmm"})
        if unknown:
            raise InputError(f"{where}: unknown key '{unknown[0]}' (known: method, hmm)")
        hmm = dict(cfg.get("hmm") or {})
        known = {"temperature", "window", "culling", "sinkhorn"}
        if set(hmm) - known:
            first = sorted(set(hmm) - known)[0]
            raise InputError(f"{where}.hmm: unknown key '{first}' (known: {', '.join(sorted(known))})")
        settings = HMMSettings(**hmm)
        try:
            check_hmm(settings.temperature, settings.window, 1, settings.sinkhorn)
            check_culling(settings.culling, DEFAULT_MIN_CANDIDATES, DEFAULT_OVERLAP)
        except InputError as e:
            raise InputError(f"{where}.{e}" if str(e).startswith("hmm.") else f"{where}.hmm.{e}") from None
        method = cfg.get("method", "paper")
        if method not in METHODS:
            raise InputError(f"{where}.method must be one of {', '.join(METHODS)}, got {method!r}")
        return cls(method=str(method), hmm=settings)

    @property
    def name(self) -> str:
        """The variant's name in metrics.json and figures: ``paper`` or ``hmm``."""
        return self.method

    def label(self, culling: float | None = None) -> str:
        """A legend label: ``paper, 50 % culling``, ``HMM (T 0.1), 50 % culling``."""
        cull = self.hmm.culling if self.method == "hmm" else culling
        what = "paper" if self.method == "paper" else f"HMM (T {self.hmm.temperature:g})"
        return f"{what}, {'no culling' if cull is None else f'{cull:g} % culling'}"


def localize_routes(
    map_embeddings: np.ndarray,
    query_embeddings: np.ndarray,
    neighbor_ptr: np.ndarray,
    neighbor_idx: np.ndarray,
    routes: np.ndarray,
    *,
    method: RouteMethod | None = None,
    culling: float | None = DEFAULT_CULLING,
    min_candidates: int = DEFAULT_MIN_CANDIDATES,
    overlap: int = DEFAULT_OVERLAP,
    progress: bool = False,
) -> RouteLocalization:
    """Localise the routes (R, T) on map and query embeddings (K, D) and the CSR street graph with ``method``.

    culling: the paper's search's percentage (the HMM uses ``method.hmm.culling``).
    """
    method = method or RouteMethod()
    args = (map_embeddings, query_embeddings, neighbor_ptr, neighbor_idx, routes)
    if method.method == "paper":
        return route_localization(*args, culling=culling, min_candidates=min_candidates, overlap=overlap,
                                  progress=progress)
    hmm = method.hmm
    return hmm_route_localization(*args, temperature=hmm.temperature, window=hmm.window, culling=hmm.culling,
                                  sinkhorn=hmm.sinkhorn, min_candidates=min_candidates, overlap=overlap,
                                  progress=progress)

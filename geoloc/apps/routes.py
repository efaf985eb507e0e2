"""``geoloc-routes``: route localisation and a retrieval summary on any embedding file.

    geoloc-routes embeddings=<file.npz> culling=50|100 [method=paper|hmm] [pca_dim=16] [routes=<routes.npz>]
    geoloc-routes embeddings=<file.npz> calibrate=true     # fit hmm.temperature, no labels read
    geoloc-routes embeddings=<file.npz> figure=true [figure_route=0] [figure_steps=10]   # the search, drawn

Prints the route accuracy per step and writes into the run folder: ``metrics.json``
(``route_accuracy`` per step in %, ``recall@1``, ``recall@5``, ``recall@10``, ``recall@1%`` in %,
``num_queries``, and the settings), ``metrics.md``, ``route_accuracy.png`` and ``top_percent.png``.
With ``figure=true``, ``route_figure/``: both searches (paper and hmm) along route ``figure_route`` drawn
step by step (``step01.png``.., ``route.gif``, ``steps.json``; ``geoloc.evaluation.route_figure``).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from geoloc.apps.runtime import app_main, task_wrapper
from geoloc.errors import InputError

log = logging.getLogger(__name__)


def load_routes(path: str | Path) -> np.ndarray:
    """(R, T) test routes from a ``.npz`` holding ``test_routes`` or an ``.npy``."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"routes={path}: no such file")
    if path.suffix == ".npy":
        return np.load(path, allow_pickle=False)
    if path.suffix != ".npz":
        raise InputError(f"routes={path}: expected a .npz with test_routes or an .npy (R, T)")
    with np.load(path, allow_pickle=False) as data:
        if "test_routes" not in data.files:
            raise InputError(f"routes={path}: missing key 'test_routes'")
        return data["test_routes"]


@task_wrapper("geoloc-routes")
def routes(cfg: DictConfig) -> float:
    """Run the evaluation of ``cfg.embeddings``; returns the route accuracy at step 10 (or the last)."""
    from geoloc.evaluation.area_metrics import evaluate_area, metrics_markdown
    from geoloc.evaluation.embeddings import read_embeddings
    from geoloc.evaluation.metric_curves import route_accuracy_figure, top_percent_figure
    from geoloc.evaluation.retrieval import top_percent_k
    from geoloc.evaluation.route_method import RouteMethod
    from geoloc.evaluation.search import SearchConfig
    from geoloc.files import atomic_write_text

    if not cfg.embeddings:
        raise InputError("embeddings=<file.npz> is required")
    file = read_embeddings(cfg.embeddings)
    test_routes = load_routes(cfg.routes) if cfg.routes else None
    method = RouteMethod.from_config({"method": cfg.method, "hmm": OmegaConf.to_container(cfg.hmm)}, where="routes")
    if cfg.calibrate:
        return _calibrate(cfg, file, test_routes, method)
    try:
        search = SearchConfig(**OmegaConf.to_container(cfg.search, resolve=True))
    except TypeError as e:
        raise InputError(f"search: {e}") from None
    retrieval = cfg.retrieval
    result = evaluate_area(
        file,
        culling=cfg.culling,
        min_candidates=cfg.min_candidates,
        overlap=cfg.overlap,
        pca_dim=cfg.pca_dim,
        routes=test_routes,
        ks=tuple(retrieval.ks),
        percent=retrieval.percent,
        curve_max_percent=retrieval.curve_max_percent,
        search=search,
        method=method,
        progress=cfg.progress,
    )
    metrics = {"task": "routes", "embeddings": str(Path(cfg.embeddings).resolve()), **result.metrics()}
    out = Path(cfg.paths.output_dir)
    accuracy = metrics["route_accuracy"]
    for step, value in enumerate(accuracy, start=1):
        log.info("step %2d: route top-1 accuracy %5.1f %%", step, value)
    summary = ", ".join(f"{k} {metrics[k]:.2f}" for k in metrics if k.startswith("recall@"))
    log.info("retrieval over %d queries: %s", metrics["num_queries"], summary)
    if "published_agreement" in metrics:
        a = metrics["published_agreement"]
        log.info("agrees with the file's %s on %d of %d route steps", a["ranking"], a["equal_steps"], a["steps"])
    if cfg.figure:
        metrics["route_figure"] = _draw_route(cfg, file, test_routes, method, out)
    atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    name = file.area or Path(cfg.embeddings).stem
    atomic_write_text(out / "metrics.md", metrics_markdown(metrics, title=f"geoloc-routes: {name}"))
    if cfg.figures:
        label = "no culling" if cfg.culling is None else f"{cfg.culling:g} % culling"
        route_accuracy_figure({f"{name} ({label})": accuracy}, out / "route_accuracy.png", title=name)
        percents = np.linspace(0, retrieval.curve_max_percent, 51)[1:]
        ks = sorted({top_percent_k(file.num_locations, p) for p in percents})
        x = [100.0 * k / file.num_locations for k in ks]
        top_percent_figure(
            {name: (x, result.ranks.recall_curve(ks))},
            out / "top_percent.png",
            top1={name: metrics["recall@1"]} if "recall@1" in metrics else None,
            title=name,
        )
    log.info("wrote %s", out / "metrics.json")
    return float(accuracy[min(10, len(accuracy)) - 1])


def _draw_route(cfg: DictConfig, file, test_routes, method, out: Path) -> str:
    """Frames and a GIF of both searches along route ``figure_route`` (route_figure/ in the run folder)."""
    from geoloc.evaluation.area_metrics import reduced
    from geoloc.evaluation.route_figure import route_search_figure

    reduced_file, _ = reduced(file, cfg.pca_dim)
    where = out / "route_figure"
    drawn = route_search_figure(reduced_file, where, route_index=cfg.figure_route, routes=test_routes,
                                steps=cfg.figure_steps, culling=cfg.culling, method=method,
                                min_candidates=cfg.min_candidates, overlap=cfg.overlap)
    log.info("route %s step by step: %s", cfg.figure_route, where / drawn["gif"])
    return str((where / drawn["gif"]).relative_to(out))


def _calibrate(cfg: DictConfig, file, test_routes, method) -> float:
    """Fit the HMM's temperature on ``file``'s routes (labels unread); calibration.json in the run folder."""
    from geoloc.evaluation.area_metrics import reduced
    from geoloc.evaluation.route_calibration import fit_temperature
    from geoloc.files import atomic_write_text

    reduced_file, _ = reduced(file, cfg.pca_dim)
    fit = fit_temperature(reduced_file, routes=test_routes, culling=method.hmm.culling,
                          min_candidates=cfg.min_candidates, overlap=cfg.overlap, sinkhorn=method.hmm.sinkhorn)
    out = Path(cfg.paths.output_dir)
    payload = {"embeddings": str(Path(cfg.embeddings).resolve()), "temperature": round(fit.temperature, 4),
               "mean_log_evidence": fit.log_evidence, "scale": fit.scale, "culling": method.hmm.culling,
               "tried": [list(t) for t in fit.tried]}
    atomic_write_text(out / "calibration.json", json.dumps(payload, indent=2) + "\n")
    log.info("hmm temperature %.4f (mean log evidence %.3f per route): set hmm.temperature / "
             "evaluation.route.hmm.temperature to it", fit.temperature, fit.log_evidence)
    return fit.temperature


@app_main("routes", "geoloc-routes")
def main(cfg: DictConfig) -> float:
    return routes(cfg)


if __name__ == "__main__":
    main()

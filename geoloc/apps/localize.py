"""``geoloc-localize``: the top-k locations of an area for query panoramas, with a checkpoint.

    geoloc-localize ckpt_path=<file.ckpt> dataset_dir=<folder> queries=<panorama file or folder> [area=<name>] [top_k=5]

The module is rebuilt from the checkpoint (``GeolocLightningModule.from_checkpoint``) and the
area's map embeddings come from geoloc-eval's cache (exported there first when missing, with the
checkpoint's data settings). Each query panorama is embedded and the area's locations ranked by
similarity (``geoloc.evaluation.query_ranking``). Printed as a table and written into the run folder:
``localize.json`` (per query: the candidates with pano id, lat/lon, similarity; the true location
and its rank when the query file is named ``<pano_id>.<ext>`` after a location of the area),
``localize.csv`` (one row per query and rank) and ``candidates/<query>.png``.

    geoloc-localize ckpt_path=<file.ckpt> dataset_dir=<folder> queries=<folder or [a.jpg,b.jpg,..]> sequence=true

With ``sequence=true`` the queries are consecutive panoramas along one route (a folder sorted by name,
or a list in route order): both route searches (the paper's, the HMM filter) localise the route step by
step on the area's street graph; localize.json's ``route`` gives each step's best location by each, and
``route_figure/`` draws it (``geoloc.evaluation.route_figure``; the true route too when the files are
named after the area's pano ids and form a walk of its street graph).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, ListConfig

from geoloc.apps import eval as eval_app
from geoloc.apps.runtime import app_main, task_wrapper
from geoloc.errors import InputError
from geoloc.naming import path_safe

log = logging.getLogger("geoloc.localize")


def print_table(results: list, file: Any) -> None:
    """The candidates of every query as a rich table on the console."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"top-{len(results[0].rows) if results else 0} locations in {file.area}")
    for name in ("query", "rank", "pano id", "lat", "lon", "similarity", "true"):
        table.add_column(name, justify="right" if name in ("rank", "lat", "lon", "similarity") else "left")
    for r in results:
        for rank, (row, sim) in enumerate(zip(r.rows.tolist(), r.similarity.tolist(), strict=True), start=1):
            mark = "yes" if r.true_row == row else ""
            table.add_row(r.query.name if rank == 1 else "", str(rank), str(file.pano_id[row]),
                          f"{file.lat[row]:.6f}", f"{file.lon[row]:.6f}", f"{sim:.4f}", mark)
        if r.true_row is not None and r.true_row not in r.rows:
            table.add_row("", f"({r.true_rank + 1})", str(file.pano_id[r.true_row]), f"{file.lat[r.true_row]:.6f}",
                          f"{file.lon[r.true_row]:.6f}", "", "true")
    Console(width=140).print(table)


@task_wrapper("geoloc-localize")
def localize(cfg: DictConfig) -> list[dict]:
    """Localise ``cfg.queries`` in ``cfg.area``; returns the candidate records (also written to the run folder)."""
    from geoloc.data.formats import read_area_split
    from geoloc.evaluation.query_ranking import (
        candidate_records,
        candidates_figure,
        check_query_images,
        embed_queries,
        load_query_panorama,
        query_files,
        write_candidates_csv,
    )
    from geoloc.evaluation.query_ranking import localize as rank
    from geoloc.files import atomic_write_text

    if not cfg.get("queries"):
        raise InputError("queries=<panorama file or folder> is required")
    sequence = cfg.get("sequence", False)
    if not isinstance(sequence, bool):
        raise InputError(f"sequence must be true or false, got {sequence!r}")
    top_k = cfg.get("top_k")
    if isinstance(top_k, bool) or not isinstance(top_k, int) or top_k < 1:
        raise InputError(f"top_k must be a positive integer, got {top_k!r}")
    listed = cfg.queries if isinstance(cfg.queries, list | ListConfig) else [cfg.queries]
    paths = [p for entry in listed for p in query_files(str(entry))]
    check_query_images(paths)
    loaded = eval_app.load_model(cfg.get("ckpt_path"))
    eval_app.apply_checkpoint_data(cfg, loaded)
    datamodule = eval_app.build_datamodule(cfg, areas=[str(cfg.area)] if cfg.get("area") else None,
                                          model_extent=getattr(loaded.module.model, "tile_extent_m", None))
    area = datamodule.test_areas[0]
    if not cfg.get("area"):
        log.info("no area given: ranking the locations of %s (the dataset's first test area)", area)
    datamodule.test_areas = [area]
    device = eval_app.select_device(cfg.get("device"))
    export = eval_app.export_areas(cfg, loaded, datamodule, device)[area]
    file = export.read()
    size = datamodule.sample_config.panorama_size
    queries = embed_queries(loaded.module, paths, size, device=device)
    results = rank(queries, paths, file, top_k)
    records = candidate_records(results, file)

    out = Path(str(cfg.paths.output_dir))
    print_table(results, file)
    figures = {}
    if cfg.get("figures", True):
        split = read_area_split(datamodule.layout, area)
        xy = np.column_stack([split.x, -split.minus_y])  # the split's (x, -y) back to east, north
        for r in results:
            name = path_safe(r.query.stem)
            figures[str(r.query)] = candidates_figure(
                r, file, xy, load_query_panorama(r.query, size), out / "candidates" / f"{name}.png",
                title=f"{area}: top-{len(r.rows)} locations for {r.query.name}")
    payload = {
        "ckpt_path": str(loaded.path), "dataset_dir": str(datamodule.root), "area": area, "top_k": top_k,
        "embeddings": str(export.path),
        "queries": [{
            "query": str(r.query),
            "true_pano_id": None if r.true_row is None else str(file.pano_id[r.true_row]),
            "true_rank": None if r.true_rank is None else r.true_rank + 1,
            "candidates": [rec for rec in records if rec["query"] == str(r.query)],
            "figure": str(figures[str(r.query)].relative_to(out)) if str(r.query) in figures else None,
        } for r in results],
    }
    atomic_write_text(out / "localize.json", json.dumps(payload, indent=2) + "\n")
    write_candidates_csv(out / "localize.csv", records)
    if sequence:
        payload["route"] = localize_route(cfg, file, results, queries, out, area)
        atomic_write_text(out / "localize.json", json.dumps(payload, indent=2) + "\n")
    known = [r for r in results if r.true_rank is not None]
    if known:
        hits = sum(r.true_rank < top_k for r in known)
        log.info("%d of %d queries with a known location have it among the top %d", hits, len(known), top_k)
    log.info("candidates: %s", out / "localize.json")
    return records


def localize_route(cfg: DictConfig, file: Any, results: list, queries: np.ndarray, out: Path, area: str) -> dict:
    """The queries as consecutive panoramas along one route: both route searches step by step on the area's street
    graph (PCA ``route_dim`` fitted on its maps, as geoloc-eval searches), printed, drawn into route_figure/ and
    returned for localize.json (per step and method: the best location; localised when the true route is known)."""
    from geoloc.evaluation.area_metrics import area_pca
    from geoloc.evaluation.route_figure import route_figure
    from geoloc.evaluation.route_graph import check_graph, check_routes
    from geoloc.evaluation.route_hmm import DEFAULT_SINKHORN, DEFAULT_TEMPERATURE
    from geoloc.evaluation.route_method import RouteMethod
    from geoloc.evaluation.route_trace import localised, trace_route

    hmm = RouteMethod.from_config({"method": "hmm", "hmm": {
        "temperature": cfg.get("hmm_temperature", DEFAULT_TEMPERATURE), "culling": cfg.get("hmm_culling", 50.0),
        "sinkhorn": cfg.get("hmm_sinkhorn", DEFAULT_SINKHORN)}}, where="localize")
    maps, area_queries = np.asarray(file.map_embeddings, np.float64), np.asarray(file.query_embeddings, np.float64)
    sequence = np.asarray(queries, np.float64)
    pca = area_pca(file).pca(cfg.get("route_dim", 16))
    if pca is not None:
        maps, area_queries, sequence = pca.transform(maps), pca.transform(area_queries), pca.transform(sequence)
    truth = None
    rows = [r.true_row for r in results]
    if all(row is not None for row in rows):  # named after the area's pano ids: the true route, if it is one
        try:
            truth = check_routes(np.array([rows]), check_graph(file.neighbor_ptr, file.neighbor_idx, len(maps)),
                                 source="queries")[0]
        except InputError as e:
            log.warning("the queries' locations are not a route of the street graph (%s): drawn without it", e)
    common = dict(sequence=sequence, min_candidates=int(cfg.get("min_candidates", 100)),
                  overlap=int(cfg.get("overlap", 5)))
    arrays = (maps, area_queries, file.neighbor_ptr, file.neighbor_idx)
    culling = cfg.get("culling", 50.0)
    panels = {"paper": (RouteMethod().label(culling), trace_route(*arrays, method=RouteMethod(), culling=culling,
                                                                  **common)),
              "hmm": (hmm.label(), trace_route(*arrays, method=hmm, **common))}
    steps = []
    for t, r in enumerate(results):
        entry: dict[str, Any] = {"step": t + 1, "query": str(r.query)}
        for kind, (_, traced) in panels.items():
            node = traced[t].best_node
            entry[kind] = {"row": node, "pano_id": None if file.pano_id is None else str(file.pano_id[node]),
                           "lat": None if file.lat is None else float(file.lat[node]),
                           "lon": None if file.lon is None else float(file.lon[node]),
                           "localised": None if truth is None else localised(traced[t], truth, t, common["overlap"])}
        steps.append(entry)
    print_route(steps, area)
    record: dict[str, Any] = {"true_route": None if truth is None else truth.tolist(), "steps": steps,
                              "settings": {"route_dim": None if pca is None else pca.dim, "culling": culling,
                                           "hmm": hmm.label()}}
    if cfg.get("figures", True):
        drawn = route_figure(file, None, panels, out / "route_figure", overlap=common["overlap"], route=truth,
                             title=f"{area}: {len(results)} query panoramas along a route")
        record["figure"] = str((out / "route_figure" / drawn["gif"]).relative_to(out))
        log.info("the route step by step: %s", out / record["figure"])
    return record


def print_route(steps: list[dict], area: str) -> None:
    """Each step's best location by both searches as a rich table."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"the route in {area}, step by step")
    for name in ("step", "query", "paper: pano id", "lat, lon", "hmm: pano id", "lat, lon "):
        table.add_column(name, justify="right" if name == "step" else "left")
    for s in steps:
        cells = []
        for kind in ("paper", "hmm"):
            hit = {True: " (right)", False: " (wrong)", None: ""}[s[kind]["localised"]]
            where = "" if s[kind]["lat"] is None else f"{s[kind]['lat']:.6f}, {s[kind]['lon']:.6f}"
            cells += [f"{s[kind]['pano_id'] or s[kind]['row']}{hit}", where]
        table.add_row(str(s["step"]), Path(s["query"]).name, *cells)
    Console(width=160).print(table)


@app_main("localize", "geoloc-localize")
def main(cfg: DictConfig) -> None:
    localize(cfg)


if __name__ == "__main__":
    main()

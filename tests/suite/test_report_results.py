"""geoloc-report --all on hand-written sweep folders: seeds merged, the paper's directions judged, heights gains,
sweeps not run listed as such, the culling figure's curves told apart by model and route search."""

from __future__ import annotations

import json

from PIL import Image

from geoloc.apps.report import results_options
from geoloc.report import sweep_figures
from geoloc.report.collect import collect_sweep
from geoloc.report.results_page import sweep_file, write_results
from geoloc.report.seeds import merge_seeds
from tests.suite.test_report import FUSION_SPEC, _job, _multirun

ROWS = {"paper/fusion/concat": "Concatenate", "paper/fusion/pixel_to_point_upsampled": "Pixel-to-Point*"}
# Top-1 per seed at (HR, WS, US) = (test_riverside, test_irregular, test_grid). The paper: Pixel-to-Point* beats
# Concatenate everywhere. Ours: at HR too (paired diffs -10, -9, -8: mean -9, std 1: reproduced); at WS the
# opposite (+10 each seed); at US the mean diff is 0 with std 9.17 (within noise).
TOP1 = {"Concatenate": ((50, 70, 50), (52, 70, 60), (54, 70, 40)),
        "Pixel-to-Point*": ((60, 60, 52), (61, 60, 50), (62, 60, 48))}


def _metrics(hr: float, ws: float, us: float) -> dict:
    areas = {area: {"recall@1": float(v), "route_accuracy": [float(v)] * 10, "num_queries": 50}
             for area, v in (("test_riverside", hr), ("test_irregular", ws), ("test_grid", us))}
    return {"areas": areas}


def _fusion(root):
    sweep = root / "train" / "multirun" / "fusion"
    _multirun(sweep, "fusion", FUSION_SPEC, list(ROWS), ["sweep=fusion", "scale=laptop", "seed=0,1,2"])
    num = 0
    for experiment, label in ROWS.items():
        for seed in range(3):
            config = {"paper_row": label, "report": FUSION_SPEC, "seed": seed,
                      "model": {"embedding_dim": 512}, "trainer": {"max_epochs": 3}}
            _job(sweep, f"{num}_{experiment.rsplit('/', 1)[1]},scale=laptop,seed={seed}",
                 [f"experiment={experiment}", "sweep=fusion", "scale=laptop", f"seed={seed}"], config,
                 _metrics(*TOP1[label][seed]))
            num += 1
    (sweep / "wall_time.json").write_text(json.dumps({"runs": [{"seconds": 3600}, {"seconds": 1800}]}))
    return sweep


def _heights(root):
    sweep = root / "train" / "multirun" / "heights"
    spec = sweep_file("heights")[0]  # the sweep file's report spec: the gains real - flat, flat - 2-D, real - 2-D
    rows = {"real": ("Real heights", (30, 30, 30)), "flat": ("Flat heights", (20, 25, 30)),
            "safa_pol": ("SAFA-Pol (2-D)", (10, 15, 10))}
    _multirun(sweep, "heights", spec, [f"paper/heights/{r}" for r in rows], ["sweep=heights", "scale=laptop"])
    for num, (row, (label, top1)) in enumerate(rows.items()):
        _job(sweep, f"{num}_{row},scale=laptop", [f"experiment=paper/heights/{row}", "sweep=heights", "scale=laptop"],
             {"paper_row": label, "report": spec}, _metrics(*top1))


def test_seeds_are_merged_into_mean_and_spread(tmp_path):
    rows = merge_seeds(collect_sweep(_fusion(tmp_path)).jobs)
    assert [(j.row, len(j.runs)) for j in rows] == [("Concatenate", 3), ("Pixel-to-Point*", 3)]
    assert rows[0].area("test_riverside")["recall@1"] == 52.0 and rows[1].area("test_grid")["recall@1"] == 50.0


def test_results_page_judges_directions_and_lists_what_did_not_run(tmp_path):
    root = tmp_path / "outputs"
    _fusion(root)
    _heights(root)
    bad = root / "train" / "multirun" / "points"  # a half-written metrics.json: that sweep alone is not readable
    _multirun(bad, "points", {"paper": "points"}, ["paper/points/points_256"], ["sweep=points"])
    _job(bad, "0_points_256", ["experiment=paper/points/points_256", "sweep=points"], {})
    (bad / "0_points_256" / "metrics.json").write_text("{")
    out = tmp_path / "docs" / "results"
    text = write_results(root, out).read_text()
    assert (tmp_path / "docs" / "results.md").is_file()
    # the summary: 1 of fusion's 3 directions; heights has no paper numbers; the others not run
    assert "| [fusion](#fusion) | 6 / 6 | 3 | 1 / 3 | 1.5 h |" in text
    assert "| [heights](#heights) | 3 / 3 | 1 | - (no paper numbers) |" in text
    assert "| [sampling](#sampling) | not run yet | - | - | - |" in text
    assert '<a id="sampling"></a>' in text and "**Not run yet.**" in text
    assert "| [points](#points) | not readable | - | - | - |" in text
    assert f"**Not readable**: {bad}/0_points_256/metrics.json: not readable as JSON" in text
    # ours (mean ± std over seeds) beside the paper's, and the verdict per area against the reference row
    assert ("| Concatenate | 52.00 ± 2.00 | 63.38 | 70.00 ± 0.00 | 56.98 | 50.00 ± 10.00 | 74.10 | HR ✓ WS ✗ US ≈ |"
            in text)
    assert "| Pixel-to-Point* | 61.00 ± 1.00 | 67.70 | 60.00 ± 0.00 | 60.66 | 50.00 ± 2.00 | 82.96 | reference |" \
        in text
    # heights: real - flat, flat - 2-D, real - 2-D, and the heights' share of the whole gain
    assert "| Real heights − Flat heights | +10.00 | +5.00 | +0.00 | +5.00 |" in text
    assert "| Flat heights − SAFA-Pol (2-D) | +10.00 | +10.00 | +20.00 | +13.33 |" in text
    assert "| 50 | 33 | 0 | 27 |" in text and "Beyond the paper (it has no such ablation), so no paper numbers." in text
    # what the scale leaves out: the paper's row composed at scale=paper beside ours
    assert "| embedding size | 4096 | 512 |" in text and "| epochs | 60 | 3 |" in text
    with Image.open(out / "fusion" / "bars.png") as image:
        assert image.format == "PNG" and image.width <= 800
    assert "(results/fusion/bars.png)" in text


def test_all_and_out_options_become_overrides():
    assert results_options(["--all", "outputs", "--out=docs/results", "print=false"]) == [
        "all_dir='outputs'", "results_dir='docs/results'", "print=false"]


def test_culling_curves_are_labelled_by_model_and_route_search(tmp_path, monkeypatch):
    sweep = tmp_path / "culling"
    spec = {"title": "Culling", "paper": "culling", "table": "areas", "metric": "route@10", "figures": ["culling"]}
    rows = ["paper/culling/culling_50", "paper/culling/hmm_culling_50", "paper/culling/hmm_no_culling"]
    _multirun(sweep, "culling", spec, rows, ["sweep=culling"])
    for num, (row, method, culling) in enumerate(zip(rows, ("paper", "hmm", "hmm"), (50.0, 50.0, None),
                                                     strict=True)):
        metrics = {"areas": {"test_grid": {"route_accuracy": [float(num)] * 10, "route_method": method,
                                           "culling": culling}}, "ckpt_path": "/runs/5_p2p/checkpoints/best.ckpt"}
        _job(sweep, f"{num}_{row.rsplit('/', 1)[1]}", [f"experiment={row}", "sweep=culling"], {"report": spec},
             metrics)
    drawn = {}
    monkeypatch.setattr(sweep_figures, "culling_figure",
                        lambda with_c, without_c, path, **_: drawn.update(w=dict(with_c), wo=dict(without_c)) or path)
    sweep_figures.culling_figures(collect_sweep(sweep).jobs, tmp_path / "figures")
    assert drawn["w"] == {"5_p2p, paper's search": [0.0] * 10, "5_p2p, HMM": [1.0] * 10}
    assert drawn["wo"] == {"5_p2p, HMM": [2.0] * 10}


def test_a_mapping_reference_compares_each_row_with_its_own(tmp_path):
    """The optimizer sweep: each model with Adam (*) against itself with ASAM; one seed, so the sign decides."""
    from omegaconf import OmegaConf

    from geoloc.report.collect import Job
    from geoloc.report.directions import direction_cells, sweep_directions

    top1 = {"SAFA*": (10, 30), "SAFA": (20, 20), "SAFA-Pol*": (5, 5), "SAFA-Pol": (6, 6)}  # (Wall Street, Union Sq.)
    jobs = [Job(num, tmp_path, [], OmegaConf.create({"paper_row": row}),
                {"areas": {"test_irregular": {"recall@1": ws}, "test_grid": {"recall@1": us}}})
            for num, (row, (ws, us)) in enumerate(top1.items())]
    spec = {"paper": "optimizer", "table": "areas", "metric": "recall@1",
            "reference": {"SAFA*": "SAFA", "SAFA-Pol*": "SAFA-Pol"}}
    found = sweep_directions("optimizer", jobs, spec)
    assert [(d.row, d.reference, d.column, d.ours, d.verdict) for d in found] == [
        ("SAFA*", "SAFA", "WS", -10.0, "yes"), ("SAFA-Pol*", "SAFA-Pol", "WS", -1.0, "yes"),
        ("SAFA*", "SAFA", "US", 10.0, "no"), ("SAFA-Pol*", "SAFA-Pol", "US", -1.0, "yes")]
    assert direction_cells(found, "SAFA*") == "vs SAFA: WS ✓ US ✗" and direction_cells(found, "SAFA") == "reference"

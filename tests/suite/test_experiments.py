"""Every paper experiment file composes at scale=cpu and scale=paper and builds its model; its deltas are its row's."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from geoloc.models import build_model
from geoloc.models.parameters import summarize
from tests.suite.paper_rows import DELTAS, MODELS, POINT_COUNTS
from tests.suite.sweep_runs import EXPERIMENTS, SWEEPS, sweep_rows

EXPERIMENT_FILES = sorted(p.relative_to(EXPERIMENTS.parent).with_suffix("").as_posix()
                          for p in EXPERIMENTS.rglob("*.yaml"))
SWEEP_NAMES = sorted(p.stem for p in SWEEPS.glob("*.yaml") if not p.stem.startswith("_"))
# Sweeps whose rows vary only the evaluation of one checkpoint (geoloc-eval); the others train each row.
EVAL_SWEEPS = {"embedding_dim", "culling"}

def _compose(cfg_factory, experiment: str, *overrides: str):
    return cfg_factory("train", [f"experiment={experiment}", *overrides])


def test_every_experiment_file_is_known_and_in_a_sweep():
    covered = {row for name in SWEEP_NAMES for row in sweep_rows(name)}
    assert covered == set(EXPERIMENT_FILES)
    known = {f"paper/{k}" for k in (*MODELS, *DELTAS)}
    assert set(EXPERIMENT_FILES) == known
    for name in EXPERIMENT_FILES:
        text = (EXPERIMENTS.parent / f"{name}.yaml").read_text()
        assert text.startswith("# @package _global_\n"), name
        assert "paper_row:" in text, name


@pytest.mark.parametrize("experiment", EXPERIMENT_FILES)
def test_experiment_composes_and_builds_its_model(cfg_factory, experiment):
    """At scale=cpu (scale=paper: the parameter-count test below; composing costs 0.3 s a time)."""
    row = experiment.removeprefix("paper/")
    cfg = _compose(cfg_factory, experiment, "scale=cpu")
    assert cfg.hydra.runtime.choices.experiment == experiment
    assert OmegaConf.select(cfg, "paper_row")
    for key, value in DELTAS.get(row, {}).items():
        assert OmegaConf.select(cfg, key) == value, (experiment, key)
    if row in MODELS:
        name, encoder, upsample = MODELS[row]
        assert cfg.model.name == name and cfg.model.get("upsample") == upsample, experiment
        with torch.device("meta"):
            model = build_model(OmegaConf.to_container(cfg.model, resolve=True))
        assert model.uses_points == (encoder is not None)
        assert (summarize(model)["point"] > 0) == (encoder is not None)
        if encoder is not None:
            assert type(model.point).__name__ == encoder, experiment
        assert (getattr(model, "upsample", None) is not None) == bool(upsample), experiment


def test_the_paper_scale_rows_have_the_paper_parameter_counts(cfg_factory):
    """Table backbone's "Params" column: the point branch of each row at scale=paper (FACTS.md)."""
    expected = {"encoders/pointnet": 283_456, "encoders/pointnet2": 1_335_104, "encoders/point_transformer": 7_462_464,
                "encoders/dgcnn": 1_144_192, "encoders/pointnet_pixel_to_point": 2_907_456,
                "encoders/dgcnn_pixel_to_point": 3_768_192, "semantic_label/with": 3_768_648}
    for row, count in expected.items():
        cfg = _compose(cfg_factory, f"paper/{row}", "scale=paper")
        with torch.device("meta"):
            model = build_model(OmegaConf.to_container(cfg.model, resolve=True))
        assert summarize(model)["point"] == count, row


def test_the_point_count_rows_keep_the_papers_ratio_at_every_scale(cfg_factory):
    """The paper's 256-2048 points rows at each scale: its own counts at scale=paper; at the smaller scales the
    same ratios to the scale's num_points (a 2048-point DGCNN step is ~100x a demo step on a CPU)."""
    for scale, counts in POINT_COUNTS.items():
        for n, expected in counts.items():
            rows = [f"paper/points/points_{n}"] + ([f"paper/sampling/rps_{n}"] if n == 2048 else [])
            for row in rows:
                assert _compose(cfg_factory, row, f"scale={scale}").data.sampling.num_points == expected, (row, scale)
        base = _compose(cfg_factory, "paper/fusion/pixel_to_point", f"scale={scale}").data.sampling.num_points
        assert counts[1024] == base, scale  # the paper's 1024 is the scale's own point count


@pytest.mark.parametrize("name", SWEEP_NAMES)
def test_sweep_file_composes_names_its_folder_and_lists_its_rows(cfg_factory, name, tmp_path):
    text = (SWEEPS / f"{name}.yaml").read_text()
    app = "geoloc-eval" if name in EVAL_SWEEPS else "geoloc-train"
    assert f"{app} -m sweep={name}" in text and "geoloc-report outputs/" in text and "Regenerates" in text
    if name in EVAL_SWEEPS:
        import geoloc.apps.eval  # noqa: F401  (registers geoloc_path_key, which names eval folders)

        cfg = cfg_factory("eval", [f"sweep={name}", "ckpt_path=/runs/fusion/5_x/checkpoints/best.ckpt"])
        assert cfg.hydra.sweep.dir.startswith(f"{tmp_path}/outputs/eval/multirun/5_x.best-")
        assert cfg.hydra.sweep.dir.endswith(f"/{name}")
        for row in sweep_rows(name):  # each row's deltas, composed as geoloc-eval composes them
            row_cfg = cfg_factory("eval", [f"sweep={name}", f"experiment={row}"])
            for key, value in DELTAS[row.removeprefix("paper/")].items():
                assert OmegaConf.select(row_cfg, key) == value, (row, key)
    else:
        cfg = cfg_factory("train", [f"sweep={name}", "scale=cpu"])
        assert cfg.hydra.sweep.dir == f"{tmp_path}/outputs/train/multirun/{name}"
    assert cfg.sweep_name == name
    assert cfg.report.paper and cfg.report.table in ("areas", "grid", "complexity")
    rows = sweep_rows(name)
    assert rows and all((EXPERIMENTS.parent / f"{r}.yaml").is_file() for r in rows)
    assert all(r.startswith(f"paper/{name}/") for r in rows)


def test_job_folder_is_named_after_the_row_file():
    from geoloc.naming import job_name

    assert job_name(4, "paper/fusion/point_to_pixel_upsampled", "scale=cpu") == "4_point_to_pixel_upsampled,scale=cpu"
    assert job_name(0, "paper/fusion/concat", "") == "0_concat"
    assert job_name(2, None, "seed=1") == "2_seed=1"


def test_every_sweep_and_experiment_file_is_deltas_only():
    """No sweep or experiment file repeats whole configs: no _target_ of a model, data module or trainer."""
    for path in [*EXPERIMENTS.rglob("*.yaml"), *SWEEPS.glob("*.yaml")]:
        cfg = OmegaConf.load(path)
        for key in ("model._target_", "data._target_", "trainer._target_"):
            assert OmegaConf.select(cfg, key) is None, (path, key)
    assert Path(SWEEPS.parent / "conf" / "sweep").resolve() == SWEEPS.resolve()

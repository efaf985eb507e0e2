"""Typed configs (geoloc.config_schema): every config file of conf/ passes its app's schema, and each mistake of
issue 16 is one line naming the key, the value and what is allowed, before any work and without a run folder."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from hydra.errors import ConfigCompositionException
from omegaconf import DictConfig, OmegaConf, open_dict

from geoloc.config_schema import check_app_config, schema_for
from geoloc.config_schema.check import check_config, swept_keys
from geoloc.config_schema.data import DataSchema
from geoloc.config_schema.roots import ROOTS
from geoloc.errors import InputError
from geoloc.naming import CONF_DIR

REPO = Path(__file__).resolve().parents[2]
APPS = sorted(ROOTS)
# The apps whose configs take experiment files (the others have no experiment slot).
EXPERIMENT_APPS = ("train", "eval", "prepare", "routes", "localize")


def _options(group: str) -> list[str]:
    """Every option of a group folder of conf/, sub-folders as ``sub/option``."""
    folder = CONF_DIR / group
    return sorted(p.relative_to(folder).with_suffix("").as_posix() for p in folder.rglob("*.yaml"))


@contextmanager
def _hydra() -> Iterator[None]:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        yield


def _compose(app: str, overrides: Sequence[str], tmp_path: Path) -> DictConfig:
    cfg = compose(app, overrides=[f"paths.output_root={tmp_path}", *overrides], return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(tmp_path / "run")
        cfg.hydra.runtime.cwd = str(REPO)
        cfg.hydra.job.num = 0
    HydraConfig.instance().set_config(cfg)
    return cfg


def _passes(app: str, overrides: Sequence[str], tmp_path: Path) -> None:
    """``app`` composed with ``overrides`` passes its schema (the required keys given, swept keys left out)."""
    given = {"eval": ["ckpt_path=x.ckpt"], "localize": ["ckpt_path=x.ckpt"], "export": ["ckpt_path=x.ckpt"],
             "routes": ["embeddings=x.npz"]}.get(app, [])
    cfg = _compose(app, [*given, *overrides], tmp_path)
    try:
        check_app_config(cfg, app, tuple(swept_keys(cfg)))
    except InputError as e:
        raise AssertionError(f"{app} {' '.join(overrides)}: {e}") from None


# -- the guard: a key added to conf/ without its schema fails here ---------------------------------------
@pytest.mark.parametrize("app", APPS)
def test_every_app_config_passes_its_schema(app, tmp_path):
    assert (CONF_DIR / f"{app}.yaml").is_file() and schema_for(app) is ROOTS[app]
    with _hydra():
        _passes(app, [], tmp_path)


@pytest.mark.slow  # ~80 compositions
def test_every_experiment_file_passes_the_schema_of_an_app_that_takes_it(tmp_path):
    with _hydra():
        for experiment in _options("experiment"):
            for app in EXPERIMENT_APPS:  # the first app it composes with (train's keys are the most)
                try:
                    _passes(app, [f"experiment={experiment}"], tmp_path)
                    break
                except ConfigCompositionException:
                    continue  # an option of another app (e.g. override /model: train's)
            else:
                raise AssertionError(f"experiment={experiment} composes with no app")


@pytest.mark.slow  # ~90 compositions
def test_every_group_option_of_train_passes_its_schema(tmp_path):
    """Every option of each train group, every scale with every model (the scale/model deltas), every sweep and
    hyper-parameter search (their swept keys are each job's)."""
    def top(group: str) -> list[str]:  # sub-folders of these are groups of their own (data/sampling, scale/model)
        return [o for o in _options(group) if "/" not in o]

    runs = [[f"{group}={option}"] for group in ("data", "data/sampling", "data/augmentation", "data/categories",
                                                 "callbacks", "logger", "trainer", "optimizer", "debug", "sweep",
                                                 "hparams_search", "model/point_encoder") for option in top(group)]
    runs += [[f"model={m}", f"scale={s}"] for m in top("model") for s in top("scale")]
    with _hydra():
        for overrides in runs:
            _passes("train", overrides, tmp_path)


def test_prepare_takes_every_world_and_gap(tmp_path):
    with _hydra():
        for world in _options("world"):
            _passes("prepare", [f"world={world}", *(["world.path=x.osm"] if world == "osm" else [])], tmp_path)
        for gap in _options("views/gap"):
            _passes("prepare", [f"views/gap={gap}"], tmp_path)


def test_the_data_schema_has_the_data_configs_keys():
    """The data group's keys have one reader (geoloc.data.config.DataConfig); the schema types the same keys."""
    from geoloc.data.config import DataConfig

    def keys(cls: type) -> list[str]:
        return sorted(f.name for f in dataclasses.fields(cls))

    assert keys(DataSchema) == keys(DataConfig)


# -- the mistakes, each one line -------------------------------------------------------------------------
REFUSED = [
    ("train", ["trainer.max_epochs=abc"], "trainer.max_epochs=abc: must be an integer >= -1"),
    ("train", ["trainer.max_epochs=-5"], "trainer.max_epochs=-5: must be an integer >= -1"),
    ("train", ["loss.temperature=0"], "loss.temperature=0: must be a number > 0"),
    ("train", ["loss.temperature=-0.1"], "loss.temperature=-0.1: must be a number > 0"),
    ("train", ["evaluation.culling=150"], "evaluation.culling=150: must be a value or a list of values in (0, 100]"),
    ("train", ["evaluation.culling=0"], "evaluation.culling=0: must be"),
    ("train", ["evaluation.route.method=viterbi"], "evaluation.route.method=viterbi: must be one of paper, hmm"),
    ("train", ["data.batch_size=0"], "data.batch_size=0: must be an integer >= 1"),
    ("train", ["data.augmentation.points.remove_fraction=[0.1,1.5]"],
     "data.augmentation.points.remove_fraction=[0.1, 1.5]: must be"),
    ("train", ["scheduler.warmup.start_factor=2"], "scheduler.warmup.start_factor=2: must be a number in [0, 1]"),
    ("train", ["+trainer.max_epoch=5"], "trainer.max_epoch=5: unknown key; trainer takes"),
    ("train", ["optimizer=adam", "+optimizer.momentum=0.9"], "optimizer.momentum=0.9: unknown key; optimizer takes"),
    ("train", ["model=safa_pol", "model.width=abc"], "model.width='abc' must be int or null"),
    ("train", ["finetune.freeze=[tile,tiles]"], "finetune.freeze=[tile, tiles]: must be a list of values each one of"),
    ("eval", [], "ckpt_path is required"),
    ("eval", ["ckpt_path=x.ckpt", "evaluation.percent=0"], "evaluation.percent=0: must be a number in (0, 100]"),
    ("eval", ["ckpt_path=x.ckpt", "evaluation.search.kind=hnsw"], "evaluation.search.kind=hnsw: must be one of"),
    ("summary", ["model=safa_pol", "model.width=abc"], "model=safa_pol: model.width='abc' must be int or null"),
    ("summary", ["format=yaml"], "format=yaml: must be one of table, json"),
    ("routes", ["embeddings=x.npz", "culling=101"], "culling=101: must be"),
    ("prepare", ["views.gap.parked_cars=2"], "views.gap.parked_cars"),
    ("prepare", ["world.extent_m=abc"], "world.extent_m='abc'"),
]


@pytest.mark.parametrize(("app", "overrides", "message"), REFUSED, ids=[" ".join(r[1]) or r[0] for r in REFUSED])
def test_a_bad_value_is_one_line_naming_it(app, overrides, message, tmp_path):
    with _hydra():
        cfg = _compose(app, overrides, tmp_path)
    with pytest.raises(InputError) as refused:
        check_app_config(cfg, app)
    assert message in str(refused.value) and "\n" not in str(refused.value)


def test_an_open_section_takes_its_targets_arguments(tmp_path):
    """trainer and optimizer keys beyond the schema are fine when the target takes them (a Trainer argument, Adam's
    betas), and typed ones are still typed."""
    with _hydra():
        check_app_config(_compose("train", ["+trainer.max_time=00:00:01:00", "optimizer=adam",
                                            "+optimizer.betas=[0.9,0.99]"], tmp_path), "train")
        cfg = _compose("train", ["+trainer.max_time=00:00:01:00", "trainer.precision=bf16-mixed"], tmp_path)
    check_app_config(cfg, "train")


def test_a_multirun_leaves_its_swept_keys_to_each_job(tmp_path):
    """``geoloc-eval -m ckpt_path=a.ckpt,b.ckpt``: the sweep's config has no ckpt_path yet (each job has its own)."""
    with _hydra():
        cfg = _compose("eval", [], tmp_path)
    values = OmegaConf.to_container(cfg)
    values["hydra"]["overrides"]["task"] = ["ckpt_path=a.ckpt,b.ckpt", "evaluation.percent=2"]
    cfg = OmegaConf.create(values)
    assert swept_keys(cfg) == {"ckpt_path"}
    with pytest.raises(InputError, match="ckpt_path is required"):
        check_config(cfg, ROOTS["eval"])
    check_config(cfg, ROOTS["eval"], swept_keys(cfg))


# -- the apps, as a user runs them: one line on stderr, status 2, no folder --------------------------------
def _app(tmp_path: Path, module: str, *overrides: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("HYDRA_FULL_ERROR", "GEOLOC_HYDRA_FULL_ERROR_SET")}
    env["PYTHONPATH"] = str(REPO)
    return subprocess.run([sys.executable, "-m", f"geoloc.apps.{module}", *overrides], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize(("module", "overrides", "message"), [
    # (a dataset_dir that is not there: were the value let through, the app would stop at once all the same)
    ("train", ["dataset_dir=/nonexistent", "trainer.max_epochs=abc"],
     "geoloc-train: error: trainer.max_epochs=abc: must be an integer >= -1"),
    ("train", ["dataset_dir=/nonexistent", "trainer.max_epoch=5"],
     "geoloc-train: error: trainer.max_epoch: no such key in the config"),
    ("summary", ["model=safa_pol", "model.width=abc"],
     "geoloc-summary: error: model=safa_pol: model.width='abc' must be int or null"),
    ("eval", [], "geoloc-eval: error: ckpt_path is required"),
])
def test_the_app_prints_one_line_and_writes_nothing(module, overrides, message, tmp_path):
    result = _app(tmp_path, module, *overrides)
    assert result.returncode == 2, result.stderr[-2000:]
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == [lines[0]] and lines[0].startswith(message), result.stderr[-2000:]
    assert "Traceback" not in result.stderr and not list(tmp_path.iterdir())  # no outputs/ folder


def test_config_time_resolvers_come_with_the_config_location(tmp_path):
    """Composing with geoloc.naming alone (as a test fixture or a benchmark does) resolves every interpolation of
    the prepare and eval configs, the --help template's resolver included."""
    code = ("import geoloc.naming as n; from hydra import compose, initialize_config_dir; from omegaconf import "
            "OmegaConf\nfrom hydra.core.hydra_config import HydraConfig\n"
            "with initialize_config_dir(config_dir=str(n.CONF_DIR), version_base='1.3'):\n"
            "    for app in ('prepare', 'eval'):\n"
            "        cfg = compose(app, overrides=['ckpt_path=a.ckpt'] if app == 'eval' else [], "
            "return_hydra_config=True)\n"
            "        cfg.hydra.runtime.output_dir = '.'; HydraConfig.instance().set_config(cfg)\n"
            "        OmegaConf.to_container(cfg.hydra.help, resolve=True)\n"
            "        OmegaConf.to_container(cfg.evaluation if app == 'eval' else cfg, resolve=True)\n"
            "import sys; print(sorted(m for m in sys.modules if m.startswith('geoloc')))\n")
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    assert result.returncode == 0, result.stderr[-2000:]
    assert "geoloc.apps" not in result.stdout  # the ground floor alone


@pytest.mark.parametrize(("overrides", "line"), [
    (["model=foo"], "model=foo: no such option; model: add, concat, es, es_pol, pixel_to_point, point_to_pixel, "
                    "safa, safa_pol"),
    (["trainer.max_epoch=5"], "trainer.max_epoch: no such key in the config (a new key is added with "
                              "+trainer.max_epoch=...)"),
])
def test_hydras_composition_errors_are_one_line(overrides, line):
    from geoloc.apps.runtime import one_line

    with _hydra(), pytest.raises(ConfigCompositionException) as refused:
        compose("summary" if overrides[0].startswith("model") else "train", overrides=overrides)
    assert one_line(refused.value) == line

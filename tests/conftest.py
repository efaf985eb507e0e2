"""Shared fixtures: compose the real configs of conf/ with output folders under tmp_path."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict
from prepared_city import SMALL_CITY, run_prepare

from geoloc.naming import CONF_DIR

REPO = Path(__file__).resolve().parents[1]
SHARED_REFERENCE = REPO.parent / "shared" / "reference"
PUBLISHED_EXAMPLES = SHARED_REFERENCE / "published-examples" / "datasets"
PUBLISHED_ROUTES = SHARED_REFERENCE / "published-routes"


def compose_config(
    config_name: str, overrides: Sequence[str] = (), output_dir: Path | None = None
) -> DictConfig:
    """Compose ``conf/<config_name>.yaml`` as Hydra's app would, with outputs under ``output_dir``.

    The returned config has its ``hydra`` node filled (run folder = ``output_dir / "run"``) and is
    registered with HydraConfig, so ``${hydra:...}`` interpolations resolve as in a real run.
    """
    extra = [f"paths.output_root={output_dir / 'outputs'}"] if output_dir is not None else []
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name, overrides=[*extra, *overrides], return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str((output_dir or REPO / "outputs") / "run")
        cfg.hydra.runtime.cwd = str(REPO)
        cfg.hydra.job.num = 0
    HydraConfig.instance().set_config(cfg)
    return cfg


def pytest_configure(config: pytest.Config) -> None:
    """Byte-compile geoloc/ and tests/ once, before any test (in the xdist controller, before its workers start).

    Under PYTHONDONTWRITEBYTECODE (set on this machine and in CI) no import writes a .pyc, so every worker and every
    ``python -m geoloc.apps.<app>`` a test starts (a few hundred in a run, with their loky, DDP and submitit
    children) compiled geoloc's modules again: 0.8 s CPU for the package. Python reads existing caches under that
    variable, and recompiles (in memory) a module whose source changed since, so the caches cannot be stale.
    """
    if hasattr(config, "workerinput"):  # an xdist worker: the controller has compiled already
        return
    import compileall

    for folder in ("geoloc", "tests"):
        compileall.compile_dir(REPO / folder, quiet=2, workers=1)


@pytest.fixture(autouse=True)
def one_torch_thread():
    """One intra-op thread in every test: on a shared 2-core machine torch's thread pool spins, and tiny ops ran
    up to 25x slower with two threads per process."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def cfg_factory(tmp_path: Path) -> Callable[..., DictConfig]:
    """``cfg_factory("train", ["model=es"])`` -> a composed config writing under ``tmp_path``."""

    def factory(config_name: str, overrides: Sequence[str] = ()) -> DictConfig:
        return compose_config(config_name, overrides, output_dir=tmp_path)

    return factory


@pytest.fixture
def published_examples() -> Path:
    """The real published files of one Union Square location (skip when this checkout lacks them)."""
    if not PUBLISHED_EXAMPLES.is_dir():
        pytest.skip(f"published examples not found at {PUBLISHED_EXAMPLES}")
    return PUBLISHED_EXAMPLES


@pytest.fixture
def published_routes() -> Path:
    """The authors' published route-localisation embeddings (skip when this checkout lacks them)."""
    if not PUBLISHED_ROUTES.is_dir():
        pytest.skip(f"published routes not found at {PUBLISHED_ROUTES}")
    return PUBLISHED_ROUTES


def built_once(tmp_path_factory, name: str, build: Callable[[Path], Path]) -> Path:
    """What ``build(<empty folder>)`` returns, built once per test run for a session fixture.

    Alone, in a folder of this run's temporary root. Under pytest-xdist (``make test`` runs two workers), in the
    root that the workers share, under a file lock: the first worker to ask builds it, the others wait and
    reuse it (tests only read session data). A failed build leaves no record, so the next worker tries again.
    """
    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        return build(tmp_path_factory.mktemp(name))
    from filelock import FileLock

    shared = tmp_path_factory.getbasetemp().parent  # <run>/popen-gw<N> is each worker's own
    record = shared / f"{name}.built"
    with FileLock(str(shared / f"{name}.lock")):
        if record.is_file():
            return Path(record.read_text())
        where = shared / name
        shutil.rmtree(where, ignore_errors=True)
        where.mkdir()
        result = build(where)
        record.write_text(str(result))
    return result


def _prepare_small_city(where: Path) -> Path:
    root = where / "small-city"
    run_prepare(root, SMALL_CITY)
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["complete"], manifest
    return root


@pytest.fixture(scope="session")
def prepared_dataset(tmp_path_factory) -> Path:
    """A complete dataset written by ``geoloc-prepare`` for the small synthetic city (built once)."""
    return built_once(tmp_path_factory, "prepared", _prepare_small_city)

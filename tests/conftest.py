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


# -- the longest files first -------------------------------------------------------------------------------------
# make test hands whole files to its two workers (--dist loadfile) in collection order (--no-loadscope-reorder;
# xdist's default order, most tests first, put the one- and two-test files of 40-120 s last, where one worker ran
# them while the other had finished). Longest first, the run ends on short files. A file's length: its seconds in
# the last run (written to pytest's cache, .pytest_cache/), else those of the slowest files in the 2026-12-17 run
# (commit d2d8f1e, the call phases of its 25 slowest tests), else an estimate from its slow-marked tests. Only the
# order depends on these numbers.
FILE_SECONDS = "geoloc/file_seconds"
KNOWN_SECONDS = {
    "tests/suite/test_sweeps.py": 315, "tests/demo/test_demo.py": 132,
    "tests/training/test_finetune_comparison.py": 124, "tests/apps/test_schemas.py": 105,
    "tests/suite/test_launchers.py": 95, "tests/benchmarks/test_gpu_check.py": 76, "tests/prepare/test_prepare.py": 62,
    "tests/suite/test_hparams_search.py": 59, "tests/training/test_ddp.py": 56, "tests/suite/test_eval_sweeps.py": 51,
    "tests/training/test_resume.py": 48, "tests/benchmarks/test_fixed_budget.py": 43,
    "tests/training/test_ddp_consistency.py": 34,
}
SLOW_FUNCTION_SECONDS, TEST_SECONDS = 10.0, 0.2  # the estimate: "slow" marks tests over ~10 s


def _file(nodeid: str) -> str:
    return nodeid.split("::", 1)[0]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    cache = getattr(config, "cache", None)
    measured = cache.get(FILE_SECONDS, {}) if cache is not None else {}
    estimate: dict[str, float] = {}
    slow: set[tuple[str, str]] = set()  # (file, test function): a parametrized slow test counts once
    for item in items:
        file = _file(item.nodeid)
        estimate[file] = estimate.get(file, 0.0) + TEST_SECONDS
        if item.get_closest_marker("slow"):
            slow.add((file, getattr(item, "originalname", item.name)))
    for file, _ in slow:
        estimate[file] += SLOW_FUNCTION_SECONDS

    def seconds(file: str) -> float:
        return float(measured.get(file, KNOWN_SECONDS.get(file, estimate[file])))

    order = sorted(estimate, key=lambda f: -seconds(f))  # stable: ties keep their collection order
    rank = {f: i for i, f in enumerate(order)}
    items.sort(key=lambda item: rank[_file(item.nodeid)])  # stable: a file's tests keep their order


_seconds: dict[str, float] = {}


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    """Each file's seconds (setup, call and teardown), in the process that writes the cache (not an xdist worker)."""
    _seconds[_file(report.nodeid)] = _seconds.get(_file(report.nodeid), 0.0) + report.duration


def pytest_sessionfinish(session: pytest.Session) -> None:
    cache = getattr(session.config, "cache", None)
    if cache is None or hasattr(session.config, "workerinput") or not _seconds:
        return
    cache.set(FILE_SECONDS, {**cache.get(FILE_SECONDS, {}), **{f: round(s, 2) for f, s in _seconds.items()}})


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

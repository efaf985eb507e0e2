"""``geoloc-report``: a sweep's output folder -> the paper's table (Markdown, CSV) and figures (PNG).

    geoloc-report outputs/train/multirun/fusion             # = geoloc-report sweep_dir=outputs/train/multirun/fusion
    geoloc-report outputs/train/multirun/sampling report_dir=<folder>
    geoloc-report --all outputs --out docs/results          # = all_dir=outputs results_dir=docs/results

Reads every job's ``metrics.json`` (and ``complexity.json``), ``.hydra/overrides.yaml`` and config, and
writes ``report.md``, one CSV per table and the PNG figures into ``<sweep folder>/report/`` (or
``report_dir``), the paper's own numbers beside ours. Jobs that failed or never started are listed.
With ``--all <root>`` every sweep folder under the root goes into one results page, ``<out>.md``
(docs/results.md) with its figures in ``<out>/`` (geoloc/report/results_page.py).
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from omegaconf import DictConfig

import geoloc.apps.runtime  # noqa: F401  (registers the resolvers; must come first)
from geoloc.apps.runtime import app_main, task_wrapper
from geoloc.errors import InputError
from geoloc.naming import report_dir

log = logging.getLogger("geoloc.report")


def as_override(arg: str) -> str:
    """A bare folder argument becomes ``sweep_dir='<folder>'``; options and overrides pass unchanged."""
    if arg.startswith("-") or ("=" in arg and not Path(arg).is_dir()):
        return arg
    return f"sweep_dir={quoted(arg)}"


def quoted(value: str) -> str:
    """A folder as a quoted Hydra override value (backslashes and quotes escaped)."""
    escaped = value.replace("\\", "\\\\").replace("'", "\\'")
    return f"'{escaped}'"


@task_wrapper("geoloc-report")
def report(cfg: DictConfig) -> Path:
    from rich.console import Console
    from rich.markdown import Markdown

    from geoloc.report.collect import collect_sweep
    from geoloc.report.results_page import write_results
    from geoloc.report.sweep_report import write_report
    from geoloc.report.trials import has_study, read_search, write_trials

    if cfg.get("all_dir"):
        if not Path(str(cfg.all_dir)).expanduser().is_dir():
            raise InputError(f"--all {cfg.all_dir}: no such folder (the root of the sweep folders, e.g. outputs)")
        path = write_results(str(cfg.all_dir), str(cfg.results_dir))
        log.info("results page: %s (figures in %s/)", path, cfg.results_dir)
        return path
    if not cfg.get("sweep_dir"):
        raise InputError("which sweep? geoloc-report <sweep output folder> (e.g. outputs/train/multirun/fusion)")
    folder = Path(report_dir(cfg.sweep_dir, cfg.get("report_dir"), str(cfg.paths.output_root)))
    if has_study(cfg.sweep_dir):  # an hparams_search: its trials (geoloc/report/trials.py), not a paper table
        path = write_trials(read_search(cfg.sweep_dir), folder)
        if cfg.get("print", True):
            Console().print(Markdown(path.read_text()))
        log.info("trials: %s", path)
        return path
    sweep = collect_sweep(cfg.sweep_dir)
    path = write_report(sweep, folder)
    if cfg.get("print", True):
        Console().print(Markdown(path.read_text()))
    for job in sweep.problems:
        log.warning("job %d (%s): %s: %s", job.num, job.row, job.status, job.error)
    log.info("report: %s", path)
    return path


@app_main("report", "geoloc-report")
def _main(cfg: DictConfig) -> None:
    report(cfg)


def results_options(args: list[str]) -> list[str]:
    """``--all <root>`` and ``--out <folder>`` (also ``--all=<root>``) become ``all_dir=`` / ``results_dir=``."""
    out, names = [], {"--all": "all_dir", "--out": "results_dir"}
    i = 0
    while i < len(args):
        flag, eq, value = args[i].partition("=")
        if flag in names:
            if not eq:
                if i + 1 >= len(args):
                    raise SystemExit(f"geoloc-report: error: {flag} needs a folder")
                value, i = args[i + 1], i + 1
            out.append(f"{names[flag]}={quoted(value)}")
        else:
            out.append(args[i])
        i += 1
    return out


def main() -> None:
    sys.argv[1:] = [as_override(a) for a in results_options(sys.argv[1:])]
    _main()


if __name__ == "__main__":
    main()

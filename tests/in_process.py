"""Running a geoloc app's command line in the test's own process: ``main()`` under a patched ``sys.argv``.

A ``python -m geoloc.apps.<app>`` subprocess spends 6-17 s CPU importing torch and Lightning before its first
batch (docs/performance.md, "Test suite time"); a test that checks what an app's run writes, not how its command
line starts, runs the same Hydra entry here instead: the same argument parsing, config composition, schema
check, basic launcher (a multirun's jobs run one after the other in one process, as in a subprocess) and error
handling, with the exit status returned as a subprocess's would be. The process-wide state such a run changes is
put back afterwards: ``sys.argv``, the working folder, ``os.environ`` (the app sets ``HYDRA_FULL_ERROR``, Lightning
``PL_GLOBAL_SEED``), the logging set-up (Hydra's ``dictConfig`` and its job log files), Hydra's global instances,
warning filters, the SIGINT and SIGTERM handlers (Lightning's), the random generators and torch's thread count (1
during the run, as ``OMP_NUM_THREADS=1`` gave the subprocess). Each app's console entry point stays tested as a
real command line elsewhere (tests/suite/test_launchers.py, tests/evaluation/test_eval_app.py, ...).
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import io
import logging
import os
import random
import signal
import subprocess
import sys
import traceback
import warnings
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@contextlib.contextmanager
def _logging_restored() -> Iterator[None]:
    manager = logging.Logger.manager
    loggers = [logging.getLogger(), *(lg for lg in manager.loggerDict.values() if isinstance(lg, logging.Logger))]
    saved = {id(lg): (lg, lg.handlers[:], lg.level, lg.propagate, lg.disabled) for lg in loggers}
    before = {id(h) for _, handlers, *_ in saved.values() for h in handlers}
    disable = logging.root.manager.disable
    try:
        yield
    finally:
        added = {}
        for lg in [logging.getLogger(), *manager.loggerDict.values()]:
            if isinstance(lg, logging.Logger):
                added.update({id(h): h for h in lg.handlers if id(h) not in before})
                if id(lg) not in saved:  # a logger the run created: keep it, without the run's handlers
                    lg.handlers[:] = [h for h in lg.handlers if id(h) in before]
        for lg, handlers, level, propagate, disabled in saved.values():
            lg.handlers[:], lg.level, lg.propagate, lg.disabled = handlers, level, propagate, disabled
        logging.disable(disable)
        for handler in added.values():  # Hydra's job log files among them
            handler.close()


@contextlib.contextmanager
def _globals_restored() -> Iterator[None]:
    import numpy as np
    import torch
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig

    argv, cwd, environ = sys.argv[:], os.getcwd(), dict(os.environ)
    threads = torch.get_num_threads()
    # the legacy global NumPy state is the one Lightning's seed_everything seeds
    rng = (random.getstate(), np.random.get_state(), torch.random.get_rng_state())  # noqa: NPY002
    torch_flags = (torch.get_default_dtype(), torch.get_float32_matmul_precision(),
                   torch.are_deterministic_algorithms_enabled(), torch.is_deterministic_algorithms_warn_only_enabled())
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}  # Lightning sets them
    global_hydra = GlobalHydra.instance().hydra
    hydra_cfg = HydraConfig.instance().cfg
    try:
        with _logging_restored(), warnings.catch_warnings():
            yield
    finally:
        sys.argv[:] = argv
        os.chdir(cwd)
        os.environ.clear()
        os.environ.update(environ)
        torch.set_num_threads(threads)
        random.setstate(rng[0])
        np.random.set_state(rng[1])  # noqa: NPY002
        torch.random.set_rng_state(rng[2])
        torch.set_default_dtype(torch_flags[0])
        torch.set_float32_matmul_precision(torch_flags[1])
        torch.use_deterministic_algorithms(torch_flags[2], warn_only=torch_flags[3])
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
        GlobalHydra.instance().hydra = global_hydra
        HydraConfig.instance().cfg = hydra_cfg
        gc.collect()


def run_app_here(app: str, *overrides: str, check: bool = True) -> subprocess.CompletedProcess:
    """``geoloc-<app> <overrides>`` run in this process from the repository root, as ``sweep_runs.run_app`` runs it.

    Returns the exit status (0, or the ``SystemExit`` code; 1 for an exception that escaped, as the interpreter
    gives) with what the run printed; with ``check`` a non-zero status fails the test with the stderr tail.
    """
    import torch

    module = importlib.import_module(f"geoloc.apps.{app}")
    out, err = io.StringIO(), io.StringIO()
    status: int = 0
    with _globals_restored(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        sys.argv[:] = [f"geoloc-{app}", *overrides]
        os.chdir(REPO)
        # sweep_runs.run_app's environment, which the processes a launcher starts inherit as from a subprocess
        os.environ.update(PYTHONPATH=os.fspath(REPO), OMP_NUM_THREADS="1", WANDB_MODE="offline")
        torch.set_num_threads(1)
        try:
            module.main()
        except SystemExit as done:
            code = done.code
            status = code if isinstance(code, int) else (0 if code is None else 1)
            if not isinstance(code, int | None):
                print(code, file=sys.stderr)
        except Exception:
            traceback.print_exc()
            status = 1
    done = subprocess.CompletedProcess([f"geoloc-{app}", *overrides], status, out.getvalue(), err.getvalue())
    if check and status != 0:
        raise AssertionError(f"geoloc-{app} {' '.join(overrides)} failed ({status}):\n{done.stderr[-4000:]}")
    return done


class AppsHere:
    """Stands in for the ``subprocess`` module of a script that starts ``python -m geoloc.apps.<app> ...``
    commands (``monkeypatch.setattr(script, "subprocess", AppsHere())``): each such command runs through
    ``run_app_here`` and returns its exit status as ``subprocess.run`` would; any other command is refused."""

    CompletedProcess = subprocess.CompletedProcess

    def __init__(self) -> None:
        self.commands: list[list[str]] = []

    def run(self, cmd, **_: object) -> subprocess.CompletedProcess:
        cmd = [str(c) for c in cmd]
        if cmd[:2] != [sys.executable, "-m"] or not cmd[2].startswith("geoloc.apps."):
            raise AssertionError(f"not a geoloc app command: {cmd}")
        self.commands.append(cmd)
        done = run_app_here(cmd[2].removeprefix("geoloc.apps."), *cmd[3:], check=False)
        if done.returncode != 0:  # the script reports the status; the run's own words go to the test's output
            print(done.stdout[-4000:], done.stderr[-4000:], sep="\n", file=sys.stderr)
        return done

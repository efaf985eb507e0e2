"""Lightning's CSV logger, appending to the metrics.csv that an earlier process of the run wrote.

One run folder is written by several processes when a run is resumed with ``ckpt_path=last``, or
when the test stage follows a ``ddp_spawn`` fit (each stage runs in fresh processes). Lightning's
writer deletes an existing metrics.csv when it starts, and when new metric names appear it rewrites
the file under the names *this process* logged only, failing on earlier rows that carry others.
This writer keeps the file and writes every row under the union of the names.
"""

from __future__ import annotations

import csv

from lightning.pytorch.loggers import CSVLogger as LightningCSVLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter
from lightning.pytorch.loggers.logger import rank_zero_experiment


class AppendingExperimentWriter(ExperimentWriter):
    """Lightning's ExperimentWriter whose header is the union of the file's and this process's metric names."""

    def _check_log_dir_exists(self) -> None:
        """Lightning deletes an existing metrics.csv here; a resumed run appends to it instead."""

    def _file_header(self) -> list[str]:
        if not self._fs.isfile(self.metrics_file_path):
            return []
        with self._fs.open(self.metrics_file_path, "r", newline="") as file:
            return next(csv.reader(file), [])

    def save(self) -> None:
        if not self.metrics:
            return
        header = self._file_header()
        keys = sorted(set(header) | set(self.metrics_keys) | set().union(*self.metrics))
        if header and keys != header:
            self._rewrite_with_new_header(keys)  # earlier rows keep their values under the wider header
        with self._fs.open(self.metrics_file_path, mode="a" if header else "w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=keys)
            if not header:
                writer.writeheader()
            writer.writerows(self.metrics)
        self.metrics_keys = keys
        self.metrics = []


class CSVLogger(LightningCSVLogger):
    """``lightning.pytorch.loggers.CSVLogger`` with the appending writer above."""

    @property
    @rank_zero_experiment
    def experiment(self) -> ExperimentWriter:
        if self._experiment is None:
            self._fs.makedirs(self.root_dir, exist_ok=True)
            self._experiment = AppendingExperimentWriter(log_dir=self.log_dir)
        return self._experiment

"""metrics.csv keeps every process's rows when a later process logs other metric names."""

from __future__ import annotations

import csv

from geoloc.training.csv_logger import CSVLogger


def test_a_second_process_appends_under_a_wider_header(tmp_path):
    first = CSVLogger(save_dir=tmp_path, name="csv", version="")
    first.log_metrics({"train/loss": 1.5}, step=0)
    first.log_metrics({"train/loss": 1.25, "val/recall@1": 10.0}, step=1)
    first.save()
    second = CSVLogger(save_dir=tmp_path, name="csv", version="")  # e.g. the resumed run, or the test stage
    second.log_metrics({"test/a/recall@1": 50.0}, step=2)
    second.save()
    second.log_metrics({"train/loss": 1.0}, step=3)
    second.save()
    with open(tmp_path / "csv" / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["step"] for r in rows] == ["0", "1", "2", "3"]
    assert rows[1]["val/recall@1"] == "10.0" and rows[2]["test/a/recall@1"] == "50.0"
    assert rows[0]["train/loss"] == "1.5" and rows[3]["train/loss"] == "1.0" and rows[3]["val/recall@1"] == ""

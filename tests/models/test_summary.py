"""geoloc-summary: per-branch parameter counts as a table or as JSON."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from geoloc.apps.summary import summary_task

from .conftest import REPO_ROOT

EXPECTED_DGCNN_LABELS = {
    "panorama": 22_532_344,
    "tile": 11_175_488,
    "point": 3_768_648,
    "fusion": 4_989_440,
    "total": 42_465_920,
}


def test_json_has_the_branch_counts(cfg_factory, capsys):
    cfg = cfg_factory("summary", ["model=pixel_to_point", "model/point_encoder=dgcnn", "model.semantic_labels=true",
                                  "format=json"])
    summary_task(cfg)
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"panorama", "tile", "point", "fusion", "total", "size_mb"}
    assert {k: out[k] for k in EXPECTED_DGCNN_LABELS} == EXPECTED_DGCNN_LABELS
    assert out["size_mb"] == 162.25


def test_table_names_every_branch(cfg_factory, capsys):
    summary_task(cfg_factory("summary", ["model=safa_pol"]))
    text = capsys.readouterr().out
    for word in ("panorama", "tile", "point", "fusion", "total", "22,532,344", "11,253,496", "model=safa_pol"):
        assert word in text


def test_a_meaningless_combination_is_one_line_and_status_2(cfg_factory, capsys):
    cfg = cfg_factory("summary", ["model=pixel_to_point", "model/point_encoder=point_transformer"])
    with pytest.raises(SystemExit) as exit_info:
        summary_task(cfg)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "geoloc-summary: error: model=pixel_to_point fuses per point" in err
    assert "Traceback" not in err


@pytest.mark.slow
def test_the_command_prints_only_json_on_stdout(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "geoloc.apps.summary", "model=pixel_to_point", "model/point_encoder=dgcnn",
         "model.semantic_labels=true", "format=json", f"hydra.run.dir={tmp_path}"],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=300, check=True,
    )
    out = json.loads(result.stdout)
    assert {k: out[k] for k in EXPECTED_DGCNN_LABELS} == EXPECTED_DGCNN_LABELS

"""geoloc-train finds its dataset from dataset_dir or data.root, and says so when it cannot."""

from __future__ import annotations

import subprocess
import sys

from prepared_city import REPO


def _train(tmp_path, *overrides):
    cmd = [sys.executable, "-m", "geoloc.apps.train", f"hydra.run.dir={tmp_path / 'run'}", *overrides]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)


def test_published_data_needs_its_root(tmp_path):
    result = _train(tmp_path, "data=published")
    assert result.returncode == 2
    assert "data=published needs the release's datasets folder: data.root=<folder>" in result.stderr
    assert "Traceback" not in result.stderr


def test_a_missing_data_root_is_named(tmp_path):
    result = _train(tmp_path, "data=published", f"data.root={tmp_path / 'nowhere'}")
    assert result.returncode == 2
    assert f"data.root={tmp_path / 'nowhere'}: folder not found" in result.stderr

"""A write that fails half-way leaves neither a truncated target nor a temporary file."""

from __future__ import annotations

import pytest

from geoloc.data.atomic import atomic_write, atomic_write_text


def test_complete_write_replaces_target(tmp_path):
    target = tmp_path / "sub" / "a.txt"
    atomic_write_text(target, "old")
    atomic_write_text(target, "new")
    assert target.read_text() == "new"
    assert [p.name for p in target.parent.iterdir()] == ["a.txt"]


def test_interrupted_write_keeps_the_old_file_and_no_part(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("complete")
    with pytest.raises(RuntimeError), atomic_write(target) as f:
        f.write("half")
        raise RuntimeError("killed")
    assert target.read_text() == "complete"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_written_files_get_the_usual_permissions(tmp_path):
    import os

    atomic_write_text(tmp_path / "a.txt", "x")
    plain = tmp_path / "b.txt"
    plain.write_text("x")
    assert os.stat(tmp_path / "a.txt").st_mode == os.stat(plain).st_mode

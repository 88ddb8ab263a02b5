"""Atomic outputs: a reader never sees half a file, and the file has the mode a plain
open() gives it (not mkstemp's private 0600: a farm's maps are read by others)."""

from __future__ import annotations

import os
import stat

import pytest

from processing.atomic import atomic_path, write_text


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def test_an_atomic_file_has_the_usual_mode(tmp_path):
    p = write_text(tmp_path / "plants.csv", "plant_id\n")
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    assert stat.S_IMODE(os.stat(p).st_mode) == stat.S_IMODE(os.stat(plain).st_mode)
    assert stat.S_IMODE(os.stat(p).st_mode) == 0o666 & ~_umask()


def test_a_failed_write_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "report.png") as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("killed")
    assert list(tmp_path.iterdir()) == []

"""One atomic-write helper: the target is old or complete new content, never a leftover temp file."""
import os

import pytest

from gainsynth._io import atomic_write, check_writable
from gainsynth.errors import BadInputError


def test_writes_and_replaces(tmp_path):
    p = tmp_path / "a.json"
    atomic_write(p, "one\n")
    atomic_write(p, b"two\n")
    assert p.read_text() == "two\n" and os.listdir(tmp_path) == ["a.json"]


def test_directory_or_missing_folder_is_bad_input(tmp_path):
    with pytest.raises(BadInputError, match="is a directory"):
        atomic_write(tmp_path, "x")
    with pytest.raises(BadInputError, match="does not exist"):
        check_writable(tmp_path / "no" / "f.json")
    assert os.listdir(tmp_path) == []


def test_failure_mid_write_leaves_old_content_and_no_temp(tmp_path, monkeypatch):
    p = tmp_path / "a.json"
    p.write_text("old")

    def boom(*a):
        raise OSError("disk full")
    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        atomic_write(p, "new")
    assert p.read_text() == "old" and os.listdir(tmp_path) == ["a.json"]


def test_written_file_has_normal_permissions(tmp_path):
    import gainsynth._io as io
    p = atomic_write(tmp_path / "f.txt", "x")
    assert p.stat().st_mode & 0o777 == 0o666 & ~io._UMASK

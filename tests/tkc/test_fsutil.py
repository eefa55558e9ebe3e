"""tkc.fsutil's atomic writes: a file is whole or as it was, never half written."""
from __future__ import annotations

import os

import pytest

from tkc.fsutil import atomic_path, atomic_write_text


def test_atomic_path_replaces_the_file_only_on_a_clean_exit(tmp_path):
    target = tmp_path / "sub" / "summary.json"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash while writing")
    assert target.read_text() == "old" and os.listdir(target.parent) == ["summary.json"]
    with atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp.name.endswith(".json") and tmp != target
        tmp.write_text("new")
    assert target.read_text() == "new" and os.listdir(target.parent) == ["summary.json"]


def test_an_atomic_file_gets_the_umasks_mode_not_mkstemps(tmp_path):
    old = os.umask(0o027)
    try:
        p = atomic_write_text(tmp_path / "t.txt", "x")
    finally:
        os.umask(old)
    assert p.stat().st_mode & 0o777 == 0o640

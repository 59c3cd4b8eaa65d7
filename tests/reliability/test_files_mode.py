"""Atomic writes leave files with the mode a plain ``open(path, "w")`` gives (not mkstemp's private 0600)."""

from __future__ import annotations

import os
import stat

import pytest

from fbperl.files import atomic_write_bytes, atomic_write_json


@pytest.mark.skipif(not hasattr(os, "fchmod"), reason="POSIX file modes")
@pytest.mark.parametrize("mask", [0o022, 0o077])
def test_atomic_writes_follow_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        atomic_write_bytes(tmp_path / "table.md", b"| a |\n")
        atomic_write_json(tmp_path / "run.json", {"a": 1})
        with open(tmp_path / "plain.txt", "w") as fh:
            fh.write("x")
    finally:
        os.umask(old)
    expected = stat.S_IMODE(os.stat(tmp_path / "plain.txt").st_mode)
    assert expected == 0o666 & ~mask
    for name in ("table.md", "run.json"):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == expected
    assert (tmp_path / "table.md").read_bytes() == b"| a |\n"

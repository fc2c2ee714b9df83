"""Atomic writes (lvs6d.atomic): the whole file or the old one, never part; a failure names the file."""

import errno
import os

import pytest

from lvs6d import atomic
from lvs6d.atomic import WriteError, atomic_write_bytes


def test_writes_the_bytes_and_makes_the_folder(tmp_path):
    p = tmp_path / "a" / "b" / "f.bin"
    atomic_write_bytes(p, b"\x00one")
    atomic_write_bytes(p, b"two")
    assert p.read_bytes() == b"two"
    assert sorted(x.name for x in p.parent.iterdir()) == ["f.bin"]   # no temporary sibling left


def test_a_failed_write_names_the_file_and_keeps_the_old_content(tmp_path, monkeypatch):
    p = tmp_path / "f.txt"
    atomic_write_bytes(p, b"old")

    def full(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.os, "replace", full)
    with pytest.raises(WriteError) as e:
        atomic_write_bytes(p, b"new")
    assert isinstance(e.value, OSError) and e.value.errno == errno.ENOSPC
    assert str(p) in str(e.value) and "No space left" in str(e.value)
    assert p.read_bytes() == b"old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f.txt"]

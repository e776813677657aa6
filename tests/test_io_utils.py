"""Atomic writes: all or nothing, and files readable like any other the user makes."""

import os
import stat

import pytest

from toho_core.errors import InputError
from toho_core.io_utils import atomic_write_bytes


def test_new_file_gets_the_umask_mode_and_replaces_keep_theirs(tmp_path):
    old = os.umask(0o022)
    try:
        p = atomic_write_bytes(tmp_path / "a.bin", b"1")
        assert stat.S_IMODE(p.stat().st_mode) == 0o644        # not mkstemp's owner-only 0600
        os.chmod(p, 0o640)
        atomic_write_bytes(p, b"22")
        assert stat.S_IMODE(p.stat().st_mode) == 0o640 and p.read_bytes() == b"22"
    finally:
        os.umask(old)
    assert [q.name for q in tmp_path.iterdir()] == ["a.bin"]  # no temporary left behind


def test_missing_folder_is_a_clear_error(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        atomic_write_bytes(tmp_path / "nope" / "a.bin", b"1")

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


def test_stale_temporaries_of_dead_writers_go_live_ones_and_other_files_stay(tmp_path):
    import subprocess
    import sys
    import time

    from toho_core.io_utils import LEGACY_TMP_AGE_S, clean_stale_temp_files
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    names = {f".take.glb.toho-{dead.pid}-abcd1234.tmp": False,       # its writer is gone
             f".take.glb.toho-{os.getppid()}-abcd1234.tmp": True,    # a live writer: never touched
             ".old.glb.k2j4h5g6.tmp": False,                          # pid-less, older than an hour
             ".fresh.glb.k2j4h5g7.tmp": True,                         # pid-less, could be writing
             ".hidden-notes.tmp": True, "take.glb.tmp": True, ".bashrc": True}
    for n in names:
        (tmp_path / n).write_bytes(b"x")
    old = time.time() - LEGACY_TMP_AGE_S - 10
    os.utime(tmp_path / ".old.glb.k2j4h5g6.tmp", (old, old))
    removed = {p.name for p in clean_stale_temp_files(tmp_path)}
    assert removed == {n for n, keep in names.items() if not keep}
    assert {p.name for p in tmp_path.iterdir()} == {n for n, keep in names.items() if keep}

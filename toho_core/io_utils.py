"""Atomic file writes (temporary file beside the target, fsync, rename) and bounded JSON reads.

A writer killed between the temporary file and the rename (kill -9, power loss) leaves that file
behind. Temporary names carry the writer's pid (``.NAME.toho-PID-XXXX.tmp``), so the next write
to the same folder (by each process: once a minute at most) removes those whose process is gone;
a live writer's file is never touched.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import stat
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from .errors import InputError
from .limits import MAX_JSON_BYTES, MAX_JSON_DEPTH

_TMP = re.compile(r"^\..+\.toho-(\d+)-[A-Za-z0-9_]+\.tmp$")
# written before temporary names carried a pid (mkstemp's 8 random characters): removed once
# they are older than any write can take (writes are of bytes already in memory)
_LEGACY_TMP = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp$")
LEGACY_TMP_AGE_S = 3600.0


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists (another user's), or we cannot tell: keep its file
    return True


def clean_stale_temp_files(folder: str | os.PathLike) -> list[Path]:
    """Remove temporary files of our atomic writes in ``folder`` whose writer has died (and
    pid-less ones from older versions after an hour). Returns what was removed; never raises."""
    removed: list[Path] = []
    now = time.time()
    try:
        entries = list(os.scandir(Path(folder)))
    except OSError:
        return removed
    for e in entries:
        name = e.name
        if not (name.startswith(".") and name.endswith(".tmp")):
            continue
        m = _TMP.match(name)
        try:
            if m:
                pid = int(m.group(1))
                if pid == os.getpid() or _pid_alive(pid) or not e.is_file(follow_symlinks=False):
                    continue
            elif _LEGACY_TMP.match(name) and ".toho-" not in name:
                if not e.is_file(follow_symlinks=False) or now - e.stat().st_mtime < LEGACY_TMP_AGE_S:
                    continue
            else:
                continue
            os.unlink(e.path)
            removed.append(Path(e.path))
        except OSError:
            continue
    return removed


_CLEANED: dict[str, float] = {}   # folder -> when this process last cleaned it
CLEAN_EVERY_S = 60.0              # a folder written thousands of times is scanned once a minute


def _clean_now_and_then(folder: Path) -> None:
    key, now = str(folder.resolve()), time.monotonic()
    if now - _CLEANED.get(key, -CLEAN_EVERY_S) >= CLEAN_EVERY_S:
        _CLEANED[key] = now
        clean_stale_temp_files(folder)


def _temp_file(path: Path, parent: Path) -> tuple[int, str]:
    """A new temp file beside ``path`` (the atomic writers' name), InputError when the folder
    refuses it: permission bits alone do not say (root passes them everywhere, and /proc or a
    read-only mount refuses new files to everyone)."""
    try:
        return tempfile.mkstemp(prefix=f".{path.name}.toho-{os.getpid()}-", suffix=".tmp", dir=parent)
    except OSError as e:
        raise InputError(f"cannot write {path}: folder '{parent}' is not writable "
                         f"({e.strerror or type(e).__name__})") from None


def check_writable_folder(path: str | os.PathLike, probe: bool = True) -> Path:
    """The folder ``path`` would be written into; InputError when it does not exist or is not
    writable. ``probe``: make (and remove) a temp file there, the one sure test."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"cannot write {path}: folder '{parent}' does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"cannot write {path}: folder '{parent}' is not writable")
    if probe:
        fd, tmp = _temp_file(path, parent)
        os.close(fd)
        os.unlink(tmp)
    return parent


def _plain_mode(path: Path) -> int:
    """The mode a plain open() would give ``path`` (or the mode of the file it replaces): mkstemp
    makes its temporary files owner-only (0600)."""
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one, never half."""
    path = Path(path)
    parent = check_writable_folder(path, probe=False)
    _clean_now_and_then(parent)
    fd, tmp = _temp_file(path, parent)
    try:
        if hasattr(os, "fchmod"):
            os.fchmod(fd, _plain_mode(path))
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj, indent: int = 2) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=indent, sort_keys=False) + "\n")


@contextlib.contextmanager
def atomic_outputs(paths: Sequence[str | os.PathLike]) -> Iterator[list[Path]]:
    """Temporary files beside ``paths`` (the atomic writers' names) for writers that stream to a
    file, such as an encoder process, rather than hand over bytes. When the block ends they are
    fsynced and renamed onto ``paths``, all of them after the last one is complete, so a failure
    halfway leaves none of them written; when the block raises they are removed."""
    targets = [Path(p) for p in paths]
    temps: list[Path] = []
    try:
        for path in targets:
            parent = check_writable_folder(path, probe=False)
            _clean_now_and_then(parent)
            fd, name = _temp_file(path, parent)
            os.close(fd)
            temps.append(Path(name))
        yield list(temps)
        for tmp, path in zip(temps, targets):
            os.chmod(tmp, _plain_mode(path))
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
        for tmp, path in zip(temps, targets):
            os.replace(tmp, path)
    except BaseException:
        for tmp in temps:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        raise


# ------------------------------------------------------------------ bounded JSON reading
def json_depth(obj: Any) -> int:
    """Nesting depth of a parsed JSON value (iterative: a deep value cannot exhaust the stack)."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        o, d = stack.pop()
        if isinstance(o, (dict, list)):
            deepest = max(deepest, d)
            if d > MAX_JSON_DEPTH:
                return d
            stack.extend((v, d + 1) for v in (o.values() if isinstance(o, dict) else o))
    return deepest


def parse_json(text: str, where: str) -> Any:
    """``json.loads`` with one InputError for every way a text can fail: syntax (line and column),
    nesting deeper than MAX_JSON_DEPTH, numbers Python will not read."""
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"{where} is not valid JSON (line {e.lineno}, column {e.colno}: {e.msg}). "
                         "The file may be truncated or edited by hand") from e
    except RecursionError:
        raise InputError(f"{where} nests deeper than {MAX_JSON_DEPTH} levels; not a file this "
                         "software writes") from None
    except ValueError as e:  # e.g. an integer literal longer than Python's digit limit
        raise InputError(f"{where} is not valid JSON ({e})") from e
    if json_depth(obj) > MAX_JSON_DEPTH:
        raise InputError(f"{where} nests deeper than {MAX_JSON_DEPTH} levels; not a file this "
                         "software writes")
    return obj


def read_text(path: str | os.PathLike, max_bytes: int, kind: str = "text") -> str:
    """A UTF-8 text file of at most ``max_bytes`` (InputError naming the file otherwise: missing,
    not a file, too big, unreadable, not UTF-8). ``kind`` names the files in the message."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if not p.is_file():
            raise InputError(f"'{p}' is not a file")
        if size > max_bytes:
            raise InputError(f"'{p.name}' is {size / 2 ** 20:.0f} MB; {kind} files are read up to "
                             f"{max_bytes // 2 ** 20} MB")
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"'{p}' does not exist; pick another file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"could not read '{p}': {e}") from e


def read_json(path: str | os.PathLike) -> Any:
    """A JSON file of at most MAX_JSON_BYTES, parsed by :func:`parse_json` (InputError otherwise)."""
    return parse_json(read_text(path, MAX_JSON_BYTES, "JSON"), f"'{Path(path).name}'")

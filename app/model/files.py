"""Scene files (``.toho.json``), autosave and crash recovery.

A file holds the scene, each variant with its plan (seed, latent or pinned pose, refined grasp
keyframes: see ``toho_core.variant``), the timing curve and frames/fps: a reopen rebuilds exactly
the motions that were saved. A small fingerprint of each motion lets a reader check that. The
format, reading, validation and the file's dict live in the core (``toho_core.scenefile``); this
module writes files atomically and recovers autosaves.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from PySide6.QtCore import QObject, QTimer, Signal

from toho_core.errors import InputError
from toho_core.io_utils import atomic_write_json
# the format itself is Qt-free and shared with `toho export`: re-exported here for the studio
from toho_core.scenefile import (FILE_VERSION, FORMAT, SUFFIX, fingerprint_distance,  # noqa: F401
                                 parse_document_dict, read_document_file, scene_file_dict,
                                 take_fingerprint)

from .document import Document

__all__ = ["FILE_VERSION", "FORMAT", "SUFFIX", "Autosaver", "document_to_dict", "drop_recovery",
           "fingerprint_distance", "open_document", "parse_document_dict", "pending_recovery",
           "read_document_file", "restore_recovery", "save_document", "take_fingerprint"]


def config_dir() -> Path:
    """The studio's config directory (honours ``XDG_CONFIG_HOME``)."""
    base = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config")
    d = base / "toho-studio"
    d.mkdir(parents=True, exist_ok=True)
    return d


def recovery_dir() -> Path:
    d = config_dir() / "recovery"
    d.mkdir(parents=True, exist_ok=True)
    return d


def recovery_path(pid: int | None = None) -> Path:
    """This studio process's autosave file (one per process: two open studios never share one)."""
    return recovery_dir() / f"autosave-{os.getpid() if pid is None else pid}{SUFFIX}"


def document_to_dict(doc: Document, with_fingerprints: bool = True) -> dict:
    """The scene file of ``doc``: the scene, each variant with its plan, timing, frames."""
    fps = {}
    if with_fingerprints:
        for v in doc.variants:
            rt = doc.runtime.get(v.uid)
            if rt is not None and rt.interaction is not None:
                try:
                    fps[v.uid] = take_fingerprint(doc.take(v.uid))
                except Exception:  # a fingerprint is a courtesy, never a reason to lose a save
                    pass
            elif v.uid in doc.saved_fingerprints:
                fps[v.uid] = doc.saved_fingerprints[v.uid]
    return scene_file_dict(doc.scene, doc.variants, chosen=doc.chosen_uid, current=doc.current_uid,
                           timing=doc.timing, n_frames=doc.n_frames, fps=doc.fps,
                           sample_seed=doc.sample_seed, body=doc._body_id or None, fingerprints=fps)


def save_document(doc: Document, path: str | os.PathLike) -> Path:
    """Atomically write the document and mark it clean."""
    path = Path(path)
    if not path.name.endswith(".json"):
        path = path.with_name(path.name + SUFFIX)
    atomic_write_json(path, document_to_dict(doc))
    doc.undo_stack.setClean()
    doc.set_path(str(path))
    return path


def open_document(doc: Document, path: str | os.PathLike) -> dict:
    """Load ``path`` into ``doc`` (the doc is untouched if the file is bad)."""
    state = read_document_file(path)
    doc.load_state(state, path=str(path))
    return state


DEBOUNCE_S = 1.0  # an edit reaches the recovery file 1 s after the last one (a drag writes once)


class Autosaver(QObject):
    """Writes the document to the recovery file ``debounce_s`` after every change (an undoable
    edit, or a generated plan arriving), and every ``interval_s`` as a backstop, while it has
    unsaved changes: a crash loses at most the last second of work, not the last minute."""

    saved = Signal(str)
    failed = Signal(str)

    def __init__(self, doc: Document, interval_s: float = 60.0, path: Path | None = None,
                 parent: QObject | None = None, debounce_s: float = DEBOUNCE_S) -> None:
        super().__init__(parent)
        self.doc = doc
        self.path = Path(path) if path is not None else recovery_path()
        self._last_revision = doc.revision
        self.timer = QTimer(self)
        self.timer.setInterval(int(interval_s * 1000))
        self.timer.timeout.connect(self.autosave)
        self.debounce = QTimer(self)
        self.debounce.setSingleShot(True)
        self.debounce.setInterval(int(debounce_s * 1000))
        self.debounce.timeout.connect(self.autosave)
        self._running = False
        doc.changed.connect(self._changed)
        doc.undo_stack.cleanChanged.connect(self._clean_changed)

    def start(self) -> None:
        self._running = True
        self.timer.start()

    def stop(self) -> None:
        self._running = False
        self.timer.stop()
        self.debounce.stop()

    def _changed(self) -> None:
        if self._running:
            self.debounce.start()   # restarts: one write after a burst of changes

    def _clean_changed(self, clean: bool) -> None:
        if clean:  # saved by the user (or undone back to the saved state): nothing to recover
            self.discard()

    def autosave(self) -> bool:
        """Write the recovery file if something changed since the last write. True if written."""
        if self.doc.revision == self._last_revision or not self.doc.dirty:
            return False
        d = document_to_dict(self.doc, with_fingerprints=False)
        d["fingerprints"] = dict(self.doc.saved_fingerprints)
        d["recovery"] = {"source_path": self.doc.path, "saved_at": time.time(), "pid": os.getpid()}
        try:
            atomic_write_json(self.path, d)
        except (OSError, InputError) as e:
            self.failed.emit(str(e))
            return False
        self._last_revision = self.doc.revision
        self.saved.emit(str(self.path))
        return True

    def discard(self) -> None:
        """Remove the recovery file (after a save or a clean exit)."""
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
        self._last_revision = self.doc.revision


def pending_recovery(path: Path | None = None) -> dict | None:
    """The newest autosave left by a session that did not exit cleanly, parsed; None if there is
    none (files of studios still running and unreadable files are skipped)."""
    if path is None:
        cands = sorted(recovery_dir().glob(f"autosave-*{SUFFIX}"), key=lambda q: q.stat().st_mtime,
                       reverse=True)
        for q in cands:
            st = pending_recovery(q)
            if st is not None:
                return st
        return None
    p = Path(path)
    if not p.exists():
        return None
    try:
        state = read_document_file(p)
    except InputError:
        return None
    pid = (state.get("recovery") or {}).get("pid")
    if pid and pid != os.getpid() and _pid_alive(int(pid)):
        return None
    state["recovery_file"] = str(p)
    return state


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def restore_recovery(doc: Document, state: dict) -> None:
    """Load a recovery state into ``doc``: it keeps the original file path and stays unsaved."""
    src = (state.get("recovery") or {}).get("source_path")
    doc.load_state(state, path=src)
    doc.undo_stack.resetClean()  # restored work is not saved yet


def drop_recovery(state: dict) -> None:
    """Delete the autosave a recovery state came from (restored into our own, or discarded)."""
    f = state.get("recovery_file")
    if f and Path(f) != recovery_path():
        try:
            Path(f).unlink()
        except FileNotFoundError:
            pass

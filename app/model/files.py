"""Scene files (``.toho.json``), autosave and crash recovery.

A file holds the scene, each variant with its plan (seed, latent or pinned pose, refined grasp
keyframes: see ``toho_core.variant``), the timing curve and frames/fps: a reopen rebuilds exactly
the motions that were saved. A small fingerprint of each motion lets a reader check that. The
format, reading, validation and the atomic writer live in the core (``toho_core.scenefile``);
this module turns a document into its file and back, and finds autosaves to recover. No Qt: the
timers that write autosaves are the Qt layer's (``app.qt.autosave.Autosaver``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

from toho_core.errors import InputError

# the format itself is shared with `toho export`: re-exported here for the studio
from toho_core.scenefile import (
    FILE_VERSION,
    FORMAT,
    SUFFIX,
    fingerprint_distance,
    parse_document_dict,
    read_document_file,
    scene_file_dict,
    take_fingerprint,
    write_scene_file,
)

from .document import DocumentModel

__all__ = ["FILE_VERSION", "FORMAT", "SUFFIX", "document_to_dict", "drop_recovery",
           "fingerprint_distance", "open_document", "parse_document_dict", "pending_recovery",
           "read_document_file", "recovery_dict", "restore_recovery", "save_document",
           "take_fingerprint", "write_recovery"]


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


def document_to_dict(doc: DocumentModel, with_fingerprints: bool = True) -> dict:
    """The scene file of ``doc``: the scene, each variant with its plan, timing, frames."""
    fps = {}
    if with_fingerprints:
        for v in doc.variants:
            rt = doc.runtime.get(v.uid)
            if rt is not None and rt.interaction is not None:
                try:
                    fps[v.uid] = take_fingerprint(doc.take(v.uid))
                except Exception:  # noqa: BLE001 - a fingerprint is a courtesy, never a reason to lose a save
                    pass
            elif v.uid in doc.saved_fingerprints:
                fps[v.uid] = doc.saved_fingerprints[v.uid]
    return scene_file_dict(doc.scene, doc.variants, chosen=doc.chosen_uid, current=doc.current_uid,
                           timing=doc.timing, n_frames=doc.n_frames, fps=doc.fps, plant_feet=doc.plant_feet,
                           sample_seed=doc.sample_seed, body=doc.body_id or None, fingerprints=fps)


def save_document(doc: DocumentModel, path: str | os.PathLike,
                  run: Callable[[Callable[[], Path]], Path] | None = None) -> Path:
    """Atomically write the document (the core's writer) and mark it clean. ``run`` runs the
    write (the studio: on a worker thread, ``app.threads.wait_off_ui``); the document is read
    here, on the calling thread."""
    data = document_to_dict(doc)
    path = run(lambda: write_scene_file(path, data)) if run else write_scene_file(path, data)
    doc.undo_stack.set_clean()
    doc.set_path(str(path))
    return path


def recovery_dict(doc: DocumentModel) -> dict:
    """What an autosave holds: the document (with the fingerprints it was opened with: no take
    is rendered for an autosave) and where it came from."""
    d = document_to_dict(doc, with_fingerprints=False)
    d["fingerprints"] = dict(doc.saved_fingerprints)
    d["recovery"] = {"source_path": doc.path, "saved_at": time.time(), "pid": os.getpid()}
    return d


def write_recovery(doc: DocumentModel, path: str | os.PathLike,
                   run: Callable[[Callable[[], Path]], Path] | None = None) -> Path:
    """Atomically write the recovery file of ``doc`` to ``path`` (OSError or InputError if it
    cannot); ``run`` as in :func:`save_document`."""
    data = recovery_dict(doc)
    return run(lambda: write_scene_file(path, data)) if run else write_scene_file(path, data)


def open_document(doc: DocumentModel, path: str | os.PathLike) -> dict:
    """Load ``path`` into ``doc`` (the doc is untouched if the file is bad)."""
    state = read_document_file(path)
    doc.load_state(state, path=str(path))
    return state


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


def restore_recovery(doc: DocumentModel, state: dict) -> None:
    """Load a recovery state into ``doc``: it keeps the original file path and stays unsaved."""
    src = (state.get("recovery") or {}).get("source_path")
    doc.load_state(state, path=src)
    doc.undo_stack.reset_clean()  # restored work is not saved yet


def drop_recovery(state: dict) -> None:
    """Delete the autosave a recovery state came from (restored into our own, or discarded)."""
    f = state.get("recovery_file")
    if f and Path(f) != recovery_path():
        try:
            Path(f).unlink()
        except FileNotFoundError:
            pass

"""Scene files (``.toho.json``), autosave and crash recovery.

A file holds the scene, each variant's seed/latent/pinned final pose, the timing curve and
frames/fps: enough to regenerate the same motions. It also keeps a small fingerprint of each
generated motion so a reload can tell whether regeneration reproduced it.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal

from toho_core.errors import InputError
from toho_core.io_utils import atomic_write_json
from toho_core.scene import Scene

from .document import Document
from toho_core.motion.timing import TimingCurve
from .variant import Variant

FORMAT = "toho-studio-scene"
FILE_VERSION = 1
SUFFIX = ".toho.json"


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


def take_fingerprint(take: Any) -> dict:
    """A few numbers that identify a baked motion (root and object tracks at 5 frames)."""
    t = take.n_frames
    idx = sorted({0, t // 4, t // 2, (3 * t) // 4, t - 1})
    tr = take.transl.detach().cpu().numpy()[idx]
    ot = take.obj_transl.detach().cpu().numpy()[idx]
    pose = take.pose.detach().cpu().numpy()
    return {"n_frames": t, "fps": float(take.fps), "frames": idx,
            "transl": np.round(tr, 6).tolist(), "obj_transl": np.round(ot, 6).tolist(),
            "pose_mean": round(float(pose.mean()), 7), "pose_abs_mean": round(float(np.abs(pose).mean()), 7)}


def fingerprint_distance(a: dict, b: dict) -> float:
    """Largest difference between two fingerprints (inf if not comparable)."""
    if a.get("n_frames") != b.get("n_frames") or a.get("frames") != b.get("frames"):
        return math.inf
    d = [np.abs(np.asarray(a[k]) - np.asarray(b[k])).max() for k in ("transl", "obj_transl")]
    d += [abs(a[k] - b[k]) for k in ("pose_mean", "pose_abs_mean")]
    return float(max(d))


def document_to_dict(doc: Document, with_fingerprints: bool = True) -> dict:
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
    return {
        "format": FORMAT, "version": FILE_VERSION,
        "scene": doc.scene.to_dict(),
        "variants": [v.to_dict() for v in doc.variants],
        "chosen": doc.chosen_uid, "current": doc.current_uid,
        "timing": doc.timing.to_dict(), "n_frames": int(doc.n_frames), "fps": float(doc.fps),
        "sample_seed": int(doc.sample_seed),
        "body": doc._body_id or None,
        "fingerprints": fps,
    }


def parse_document_dict(d: Any, where: str = "the file") -> dict:
    """Validate a loaded JSON dict; raises InputError saying what is wrong and what to do."""
    if not isinstance(d, dict):
        raise InputError(f"{where} is not a TOHO scene (expected a JSON object)")
    if d.get("format") != FORMAT:
        if "task" in d and "object" in d:  # a bare core Scene (e.g. from `toho generate`)
            d = {"format": FORMAT, "version": FILE_VERSION, "scene": d, "variants": []}
        else:
            raise InputError(f"{where} is not a TOHO Studio scene (no \"format\": \"{FORMAT}\")")
    v = d.get("version")
    if not isinstance(v, int) or v < 1:
        raise InputError(f"{where} has no valid version number")
    if v > FILE_VERSION:
        raise InputError(f"{where} was written by a newer TOHO Studio (file version {v}, this build "
                         f"reads up to {FILE_VERSION}); update the studio to open it")
    try:
        scene = Scene.from_dict(d["scene"])
        variants = [Variant.from_dict(x) for x in d.get("variants", [])]
        uids = [x.uid for x in variants]
        if len(set(uids)) != len(uids):
            raise InputError("two variants share one id")
        timing = TimingCurve.from_dict(d.get("timing") or TimingCurve.preset("uniform").to_dict())
        n_frames, fps = int(d.get("n_frames", 120)), float(d.get("fps", 30.0))
        if not 2 <= n_frames <= 2048 or not 1 <= fps <= 240:
            raise InputError(f"frames/fps out of range ({n_frames} frames at {fps} fps)")
    except InputError as e:
        raise InputError(f"{where} is damaged: {e}") from e
    except (KeyError, TypeError, ValueError) as e:
        raise InputError(f"{where} is damaged or incomplete ({type(e).__name__}: {e})") from e
    return {"scene": scene.to_dict(), "variants": [x.to_dict() for x in variants],
            "chosen": d.get("chosen"), "current": d.get("current"), "timing": timing.to_dict(),
            "n_frames": n_frames, "fps": fps, "sample_seed": int(d.get("sample_seed", 0)),
            "fingerprints": d.get("fingerprints") or {}, "body": d.get("body"),
            "recovery": d.get("recovery")}


def read_document_file(path: str | os.PathLike) -> dict:
    """Read and validate a ``.toho.json`` file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"'{p}' does not exist; pick another file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"could not read '{p}': {e}") from e
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"'{p.name}' is not valid JSON (line {e.lineno}, column {e.colno}: {e.msg}). "
                         "The file may be truncated or edited by hand; open another file or "
                         "restore a backup") from e
    return parse_document_dict(d, f"'{p.name}'")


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


class Autosaver(QObject):
    """Writes the document to the recovery file every ``interval_s`` while it has unsaved changes."""

    saved = Signal(str)
    failed = Signal(str)

    def __init__(self, doc: Document, interval_s: float = 60.0, path: Path | None = None,
                 parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.path = Path(path) if path is not None else recovery_path()
        self._last_revision = doc.revision
        self.timer = QTimer(self)
        self.timer.setInterval(int(interval_s * 1000))
        self.timer.timeout.connect(self.autosave)
        doc.undo_stack.cleanChanged.connect(self._clean_changed)

    def start(self) -> None:
        self.timer.start()

    def stop(self) -> None:
        self.timer.stop()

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

"""Autosave timers: the document reaches its recovery file shortly after every change."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import QObject, QTimer, Signal

from toho_core.errors import InputError

from ..model.files import recovery_path, write_recovery
from ..threads import wait_off_ui
from .document import Document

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
        doc.cleanChanged.connect(self._clean_changed)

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
        try:   # read here; written and fsynced off the UI thread (a stalled disk must not freeze it)
            write_recovery(self.doc, self.path, run=lambda write: wait_off_ui(write, "toho-autosave"))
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

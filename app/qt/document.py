"""The Qt adapter of the document: the Qt-free ``DocumentModel`` whose plain-Python events are
re-emitted as Qt signals for the views, plus the playback clock and undo/redo actions.

The state and every edit are the model's (``app.model.document``); this class only connects.
"""

from __future__ import annotations

from typing import Any

from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QAction

from ..model.document import DocumentModel
from .playback import PlaybackClock


class Document(QObject, DocumentModel):
    """A ``DocumentModel`` with Qt signals (emitted synchronously, on the thread that edits: the UI's)."""

    sceneChanged = Signal(str)            # part: task | object | table | human | all
    variantsChanged = Signal()            # list, names, status, chosen
    variantStateChanged = Signal(str)     # uid: runtime state / progress
    takeChanged = Signal(str)             # uid: its take must be re-read
    currentVariantChanged = Signal(str)   # uid or ""
    timingChanged = Signal()
    framesChanged = Signal()              # n_frames or fps
    currentFrameChanged = Signal(int)
    playingChanged = Signal(bool)
    loopChanged = Signal(bool)
    pathChanged = Signal(str)
    bodyChanged = Signal()
    analysisChanged = Signal(str)         # uid: contact/figures of its take arrived
    liveEnded = Signal()
    message = Signal(str)                 # short status-bar text
    changed = Signal()                    # the revision moved: an edit, undo/redo, a load, a new plan
    # the undo stack
    undoIndexChanged = Signal(int)
    cleanChanged = Signal(bool)
    canUndoChanged = Signal(bool)
    canRedoChanged = Signal(bool)
    undoTextChanged = Signal(str)
    redoTextChanged = Signal(str)

    def __init__(self, parent: QObject | None = None) -> None:
        QObject.__init__(self, parent)   # PySide6 runs DocumentModel.__init__ from here (cooperative
        if not hasattr(self, "undo_stack"):   # multiple inheritance); bindings that do not: now
            DocumentModel.__init__(self)
        self.clock = PlaybackClock(self.playback, self)   # before the signals: the timer runs
        sm, vl, rm, pb, ud = (self.scene_model.events, self.variant_list.events,  # when views hear
                              self.runtime_model.events, self.playback.events, self.undo_stack.events)
        pairs: list[tuple[Any, Any]] = [
            (sm.changed, self.sceneChanged), (sm.timing, self.timingChanged),
            (vl.changed, self.variantsChanged), (vl.current, self.currentVariantChanged),
            (rm.state, self.variantStateChanged), (rm.take, self.takeChanged),
            (rm.analysis, self.analysisChanged), (rm.body, self.bodyChanged),
            (rm.live_ended, self.liveEnded),
            (pb.frames, self.framesChanged), (pb.frame, self.currentFrameChanged),
            (pb.playing, self.playingChanged), (pb.loop, self.loopChanged),
            (self.events.changed, self.changed), (self.events.path, self.pathChanged),
            (self.events.message, self.message),
            (ud.index, self.undoIndexChanged), (ud.clean, self.cleanChanged),
            (ud.can_undo, self.canUndoChanged), (ud.can_redo, self.canRedoChanged),
            (ud.undo_text, self.undoTextChanged), (ud.redo_text, self.redoTextChanged)]
        for event, signal in pairs:
            event.connect(signal.emit)

    def undo_action(self, parent: QObject, prefix: str = "&Undo") -> QAction:
        """An action that undoes, named after the step it undoes and enabled when there is one."""
        return self._stack_action(parent, prefix, self.undo_stack.undo, self.canUndoChanged,
                                  self.undoTextChanged, self.undo_stack.can_undo(), self.undo_stack.undo_text())

    def redo_action(self, parent: QObject, prefix: str = "&Redo") -> QAction:
        return self._stack_action(parent, prefix, self.undo_stack.redo, self.canRedoChanged,
                                  self.redoTextChanged, self.undo_stack.can_redo(), self.undo_stack.redo_text())

    @staticmethod
    def _stack_action(parent: QObject, prefix: str, run: Any, can: Any, text: Any,
                      enabled: bool, current: str) -> QAction:
        a = QAction(parent)

        def name(t: str) -> None:
            a.setText(f"{prefix} {t}" if t else prefix)
        a.setEnabled(enabled)
        name(current)
        a.triggered.connect(lambda *_: run())
        can.connect(a.setEnabled)
        text.connect(name)
        return a

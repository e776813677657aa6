"""Side-by-side view: one small viewport per visible variant in a grid, all sharing one camera and
showing the same frame, each with its name and figures (contact ratio, penetration, skating).

Focus modes (the *Focus* box above the grid): *grid* (all cards the same size), *current large*
(the current variant's card over the whole width, the others in a strip below it; click a card's
header to bring it up) and *hand close-up* (every card's camera follows its own variant's right
hand, from the shared camera's direction: the grasps side by side)."""

from __future__ import annotations

import math
from typing import Any

import vtk
from PySide6.QtCore import Qt, QTimer
from PySide6.QtGui import QMouseEvent
from PySide6.QtWidgets import (
    QComboBox,
    QGridLayout,
    QHBoxLayout,
    QLabel,
    QSizePolicy,
    QToolButton,
    QVBoxLayout,
    QWidget,
)

from ..qt.document import Document
from .render import DisplayOptions
from .variants_panel import metrics_text, quality_html
from .viewport import Viewport


class _Header(QWidget):
    def __init__(self, grid: SideBySide, uid: str) -> None:
        super().__init__()
        self.grid, self.uid = grid, uid
        outer = QVBoxLayout(self)
        outer.setContentsMargins(6, 2, 6, 2)
        outer.setSpacing(0)
        lay = QHBoxLayout()
        self.title = QLabel()
        self.figures = QLabel()
        self.figures.setStyleSheet("color: #404050;")
        for w in (self.title, self.figures):
            w.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
            w.setMinimumWidth(10)
        self.choose = QToolButton()
        self.choose.setText("✓")
        self.choose.setCheckable(True)
        self.choose.setToolTip("Mark as the chosen take")
        self.choose.clicked.connect(lambda on: grid.doc.set_chosen(uid if on else None))
        self.quality = QLabel()
        self.quality.setTextFormat(Qt.TextFormat.RichText)
        self.quality.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        lay.addWidget(self.title, 1)
        lay.addWidget(self.choose)
        outer.addLayout(lay)
        outer.addWidget(self.figures)
        outer.addWidget(self.quality)

    def mousePressEvent(self, e: QMouseEvent) -> None:
        self.grid.doc.set_current(self.uid)
        super().mousePressEvent(e)


class _Card(QWidget):
    def __init__(self, grid: SideBySide, uid: str) -> None:
        super().__init__()
        self.uid = uid
        self.setObjectName(f"card-{uid}")
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.setSpacing(0)
        self.header = _Header(grid, uid)
        self.setMinimumSize(160, 140)
        self.viewport = Viewport(grid.doc, interactive=False, variant_uid=uid, options=grid.options,
                                 camera=grid.camera)
        lay.addWidget(self.header)
        lay.addWidget(self.viewport, 1)
        st = self.viewport.style
        for ev in ("InteractionEvent", "EndInteractionEvent"):
            st.AddObserver(ev, lambda *_: grid.sync(self))


FOCUS_MODES = (("grid", "Grid (all the same size)"), ("large", "Current variant large"),
               ("hand", "Hand close-up (all)"))
STRIP_MIN_PX, STRIP_MAX_PX = 70, 100   # card heights in the strip under the large one
HAND_CLOSE_UP_M = 0.55   # camera distance from the right wrist in the hand close-up


class SideBySide(QWidget):
    """A grid of synchronized viewports, one per visible variant."""

    def __init__(self, doc: Document, camera: Any | None = None, options: DisplayOptions | None = None,
                 parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.setObjectName("sideBySide")
        self.camera = camera if camera is not None else vtk.vtkCamera()
        self.options = options or DisplayOptions()
        self.cards: dict[str, _Card] = {}
        self.focus = "grid"
        outer = QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        outer.setSpacing(2)
        bar = QHBoxLayout()
        bar.setContentsMargins(6, 2, 6, 0)
        bar.addWidget(QLabel("Focus:"))
        self.focus_box = QComboBox()
        self.focus_box.setObjectName("focusMode")
        for key, text in FOCUS_MODES:
            self.focus_box.addItem(text, key)
        self.focus_box.setToolTip("One variant large, or every variant's hand close up")
        self.focus_box.currentIndexChanged.connect(lambda i: self.set_focus(self.focus_box.itemData(i)))
        bar.addWidget(self.focus_box)
        bar.addStretch(1)
        outer.addLayout(bar)
        holder = QWidget()
        outer.addWidget(holder, 1)
        self.grid = QGridLayout(holder)
        self.grid.setContentsMargins(0, 0, 0, 0)
        self.grid.setSpacing(3)
        self.placeholder = QLabel("Sample some variants to compare them side by side.")
        self.placeholder.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.grid.addWidget(self.placeholder, 0, 0)
        self._metrics_timer = QTimer(self)
        self._metrics_timer.setSingleShot(True)
        self._metrics_timer.setInterval(30)
        self._metrics_timer.timeout.connect(self.refresh_headers)
        doc.variantsChanged.connect(self.rebuild)
        doc.variantStateChanged.connect(self._metrics_timer.start)
        doc.analysisChanged.connect(self._metrics_timer.start)
        doc.currentVariantChanged.connect(self._current_changed)
        self.active = False

    def _current_changed(self, *_: Any) -> None:
        if self.focus == "large":
            self.rebuild()
        else:
            self.refresh_headers()

    def set_focus(self, mode: str) -> None:
        """'grid', 'large' (the current variant over the whole width) or 'hand' (close-ups)."""
        if mode not in dict(FOCUS_MODES):
            raise ValueError(f"focus mode must be one of {', '.join(dict(FOCUS_MODES))}, not {mode!r}")
        self.focus = mode
        i = self.focus_box.findData(mode)
        if self.focus_box.currentIndex() != i:
            self.focus_box.setCurrentIndex(i)   # comes back here once
            return
        self.rebuild()
        for c in self.cards.values():
            self._apply_focus(c)
            c.viewport.schedule()

    def _apply_focus(self, card: _Card) -> None:
        """A close-up card has a camera of its own that follows its hand; else the shared one."""
        vp = card.viewport
        if self.focus == "hand":
            if vp.follow_hand is None:
                own = vtk.vtkCamera()
                own.DeepCopy(self.camera)
                vp.plotter.renderer.SetActiveCamera(own)
            vp.follow_hand = HAND_CLOSE_UP_M
        elif vp.follow_hand is not None:
            vp.follow_hand = None
            vp.plotter.renderer.SetActiveCamera(self.camera)
            vp.schedule()

    def set_active(self, on: bool) -> None:
        """Only a visible grid builds/updates its viewports."""
        self.active = on
        if on:
            self.rebuild()
            for c in self.cards.values():
                c.viewport.schedule()

    def rebuild(self, *_: Any) -> None:
        if not self.active:
            return
        want = [v.uid for v in self.doc.visible_variants()]
        for uid in list(self.cards):
            if uid not in want:
                card = self.cards.pop(uid)
                self.grid.removeWidget(card)
                card.viewport.close_plotter()
                card.setParent(None)
                card.deleteLater()
        for uid in want:
            if uid not in self.cards:
                self.cards[uid] = _Card(self, uid)
                self._apply_focus(self.cards[uid])
        for card in self.cards.values():
            self.grid.removeWidget(card)
        for r in range(self.grid.rowCount()):
            self.grid.setRowStretch(r, 0)
        n = len(want)
        cur = self.doc.current_uid if self.doc.current_uid in want else (want[0] if want else None)
        large = self.focus == "large" and n > 1 and cur is not None
        for uid, card in self.cards.items():   # the strip under the large card: small cards
            small = large and uid != cur
            card.setMinimumHeight(STRIP_MIN_PX if small else 140)
            card.setMaximumHeight(STRIP_MAX_PX if small else 16777215)
        if large:
            others = [u for u in want if u != cur]
            self.grid.addWidget(self.cards[cur], 0, 0, 1, len(others))
            for i, uid in enumerate(others):
                self.grid.addWidget(self.cards[uid], 1, i)
            self.grid.setRowStretch(0, 3)
            self.grid.setRowStretch(1, 1)
        else:
            cols = max(1, math.ceil(math.sqrt(n)))
            for i, uid in enumerate(want):
                self.grid.addWidget(self.cards[uid], i // cols, i % cols)
        self.placeholder.setVisible(n == 0)
        self.refresh_headers()

    def sync(self, source: _Card | None) -> None:
        """The shared camera moved in one card: redraw the others (a close-up takes the new
        direction for its own camera)."""
        if self.focus == "hand" and source is not None:
            src = source.viewport.plotter.renderer.GetActiveCamera()
            self.camera.DeepCopy(src)
            for c in self.cards.values():
                if c is not source:
                    c.viewport.plotter.renderer.GetActiveCamera().DeepCopy(src)
        for c in self.cards.values():
            if c is not source:
                c.viewport.schedule()

    def refresh_headers(self) -> None:
        doc = self.doc
        for uid, card in self.cards.items():
            v = doc.variant(uid)
            if v is None:
                continue
            cur = doc.current_uid == uid
            mark = " ★" if v.status == "kept" else ""
            card.header.title.setText(f"<span style='color:{v.colour}; font-size:14px'>●</span> "
                                      f"<b>{v.name}</b>{mark}")
            card.header.setStyleSheet(f"background: {'#fff3d6' if cur else '#eef0f4'};")
            card.header.choose.setChecked(doc.chosen_uid == uid)
            rt = doc.rt(uid)
            if rt.state == "ready":
                m = doc.metrics(uid)
                if m is None and rt.metrics is not None and "error" not in rt.metrics:
                    m = rt.metrics  # the last figures while the new ones are computed
                card.header.figures.setText(metrics_text(m, short=True))
                html, tip = quality_html((m or {}).get("quality"))
                if html != card.header.quality.text():
                    card.header.quality.setText(html)
                    card.header.quality.setToolTip(tip)
            else:
                card.header.figures.setText(rt.state)
                card.header.quality.setText("")

    def viewports(self) -> list[Viewport]:
        return [c.viewport for c in self.cards.values()]

    def close_all(self) -> None:
        for c in self.cards.values():
            c.viewport.close_plotter()

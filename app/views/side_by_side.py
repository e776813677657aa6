"""Side-by-side view: one small viewport per visible variant in a grid, all sharing one camera and
showing the same frame, each with its name and figures (contact ratio, penetration, skating)."""

from __future__ import annotations

import math
from typing import Any

import vtk
from PySide6.QtCore import Qt, QTimer
from PySide6.QtGui import QMouseEvent
from PySide6.QtWidgets import QGridLayout, QHBoxLayout, QLabel, QSizePolicy, QToolButton, QVBoxLayout, QWidget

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
        self.grid = QGridLayout(self)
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
        doc.currentVariantChanged.connect(lambda *_: self.refresh_headers())
        self.active = False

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
        for card in self.cards.values():
            self.grid.removeWidget(card)
        n = len(want)
        cols = max(1, math.ceil(math.sqrt(n)))
        for i, uid in enumerate(want):
            self.grid.addWidget(self.cards[uid], i // cols, i % cols)
        self.placeholder.setVisible(n == 0)
        self.refresh_headers()

    def sync(self, source: _Card | None) -> None:
        """The shared camera moved in one card: redraw the others."""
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

"""Timing-curve editor (QPainter): tau (motion time) against output time, with draggable control
points, and under it the right-hand speed of the current take. Dragging a point re-renders the
current variant's Interaction at the new timing (no network run): viewport and timeline follow live.

Mouse: drag a point to move it (kept monotone by the core's TimingCurve), double-click to add a
point, right-click a point to remove it. End points are pinned at (0, 0) and (1, 1).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from PySide6.QtCore import QPointF, QRectF, QSignalBlocker, Qt, QTimer, Signal
from PySide6.QtGui import QBrush, QColor, QFont, QMouseEvent, QPainter, QPen, QPixmap, QPolygonF
from PySide6.QtWidgets import QComboBox, QHBoxLayout, QLabel, QSizePolicy, QSpinBox, QVBoxLayout, QWidget

from toho_core import limits
from toho_core.errors import InputError
from toho_core.motion.timing import PRESETS

from ..model.frames import FrameSource
from ..qt.document import Document

PICK_PX = 9


class _Plot(QWidget):
    """Shared plot frame: margins, axes and value <-> pixel mapping; the static layer (everything
    but the current-frame cursor) is drawn once into a pixmap and reused while only the frame moves."""

    MARGIN = (48, 8, 12, 20)  # left, top, right, bottom
    _layer: QPixmap | None = None
    _layer_key: Any = None

    def layer(self, key: Any, draw: Any) -> QPixmap:
        key = (key, self.width(), self.height(), self.devicePixelRatioF())
        if self._layer is None or self._layer_key != key:
            dpr = self.devicePixelRatioF()
            pm = QPixmap(int(self.width() * dpr), int(self.height() * dpr))
            pm.setDevicePixelRatio(dpr)
            pm.fill(QColor("#fafafc"))
            qp = QPainter(pm)
            qp.setRenderHint(QPainter.RenderHint.Antialiasing)
            draw(qp)
            qp.end()
            self._layer, self._layer_key = pm, key
        return self._layer

    def polyline(self, xs: np.ndarray, ys: np.ndarray, y_max: float = 1.0) -> QPolygonF:
        """Pixel polygon of data points (vectorised: a drag redraws these every move)."""
        r = self.plot_rect()
        px = r.left() + np.asarray(xs, dtype=np.float64) * r.width()
        py = r.bottom() - np.asarray(ys, dtype=np.float64) / y_max * r.height()
        return QPolygonF([QPointF(a, b) for a, b in zip(px.tolist(), py.tolist())])

    def draw_cursor(self, qp: QPainter, f: float) -> None:
        r = self.plot_rect()
        qp.setPen(QPen(QColor("#31a354"), 1.5))
        x = r.left() + f * r.width()
        qp.drawLine(QPointF(x, r.top()), QPointF(x, r.bottom()))

    def plot_rect(self) -> QRectF:
        left, t, r, b = self.MARGIN
        return QRectF(left, t, max(self.width() - left - r, 10), max(self.height() - t - b, 10))

    def to_px(self, x: float, y: float, y_max: float = 1.0) -> QPointF:
        r = self.plot_rect()
        return QPointF(r.left() + x * r.width(), r.bottom() - (y / y_max) * r.height())

    def from_px(self, p: QPointF, y_max: float = 1.0) -> tuple[float, float]:
        r = self.plot_rect()
        return (p.x() - r.left()) / r.width(), (r.bottom() - p.y()) / r.height() * y_max

    def draw_frame(self, qp: QPainter, x_label: str, y_label: str, duration: float, y_max: float,
                   y_ticks: list[float]) -> None:
        r = self.plot_rect()
        qp.fillRect(self.rect(), QColor("#fafafc"))
        qp.fillRect(r, QColor("#ffffff"))
        qp.setPen(QPen(QColor("#e3e3ea"), 1))
        for k in range(1, 10):
            x = r.left() + r.width() * k / 10
            qp.drawLine(QPointF(x, r.top()), QPointF(x, r.bottom()))
        for yv in y_ticks:
            p = self.to_px(0, yv, y_max)
            qp.drawLine(QPointF(r.left(), p.y()), QPointF(r.right(), p.y()))
        qp.setPen(QPen(QColor("#9090a0"), 1))
        qp.drawRect(r)
        f = QFont(self.font())
        f.setPointSizeF(max(f.pointSizeF() - 1, 7))
        qp.setFont(f)
        qp.setPen(QColor("#505060"))
        for k in range(0, 11, 2):
            x = r.left() + r.width() * k / 10
            txt = f"{duration * k / 10:.1f}" + (" s" if k == 10 else "")
            align = Qt.AlignmentFlag.AlignRight if k == 10 else Qt.AlignmentFlag.AlignHCenter
            qp.drawText(QRectF(x - (60 if k == 10 else 30), r.bottom() + 2, 60, 14), align, txt)
        for yv in y_ticks:
            p = self.to_px(0, yv, y_max)
            qp.drawText(QRectF(0, p.y() - 7, self.MARGIN[0] - 4, 14),
                        Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter, f"{yv:g}")
        qp.save()
        qp.translate(2, r.center().y())
        qp.rotate(-90)
        qp.drawText(QRectF(-r.height() / 2 - 20, 0, r.height() + 40, 14), Qt.AlignmentFlag.AlignHCenter, y_label)
        qp.restore()


class TimingCurveEditor(_Plot):
    """Plot of tau(u) with draggable control points."""

    dragMoved = Signal(int, float, float)   # point index, u, tau (after the doc applied it)
    dragFinished = Signal()

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.setObjectName("timingEditor")
        self.setMinimumSize(260, 100)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Expanding)
        self.setMouseTracking(True)
        self._drag: tuple[int, int] | None = None   # (point index, token)
        self._hover: int | None = None
        doc.timingChanged.connect(self.update)
        doc.currentFrameChanged.connect(self.update)
        doc.framesChanged.connect(self.update)
        doc.currentVariantChanged.connect(self.update)
        doc.variantStateChanged.connect(self.update)

    # ------------------------------------------------------------------ geometry
    def point_px(self, i: int) -> QPointF:
        u, t = self.doc.timing.points[i]
        return self.to_px(u, t)

    def point_at(self, pos: QPointF) -> int | None:
        best, best_d = None, PICK_PX
        for i in range(len(self.doc.timing.points)):
            p = self.point_px(i)
            d = ((p.x() - pos.x()) ** 2 + (p.y() - pos.y()) ** 2) ** 0.5
            if d <= best_d:
                best, best_d = i, d
        return best

    def _grasp_tau(self) -> float | None:
        rt = self.doc.runtime.get(self.doc.current_uid or "")
        inter = rt.interaction if rt is not None else None
        g = getattr(inter, "grasp_tau", None)
        return float(g) if isinstance(g, (int, float)) else None

    # ------------------------------------------------------------------ painting
    def paintEvent(self, _e: Any) -> None:
        doc = self.doc
        key = (tuple(doc.timing.points), doc.timing.name, tuple(doc.timing.end_slopes), doc.timing.interp,
               doc.n_frames, doc.fps, self._grasp_tau(), self._hover,
               None if self._drag is None else self._drag[0])
        qp = QPainter(self)
        qp.drawPixmap(0, 0, self.layer(key, self._draw_static))
        qp.setRenderHint(QPainter.RenderHint.Antialiasing)
        self.draw_cursor(qp, doc.frame / max(doc.n_frames - 1, 1))
        qp.end()

    def _draw_static(self, qp: QPainter) -> None:
        doc = self.doc
        duration = (doc.n_frames - 1) / doc.fps
        self.draw_frame(qp, "output time (s)", "τ", duration, 1.0, [0, 0.25, 0.5, 0.75, 1.0])
        r = self.plot_rect()
        qp.setPen(QPen(QColor("#b0b0c0"), 1, Qt.PenStyle.DashLine))
        qp.drawLine(self.to_px(0, 0), self.to_px(1, 1))
        g = self._grasp_tau()
        if g is not None:
            qp.setPen(QPen(QColor("#e6550d"), 1, Qt.PenStyle.DotLine))
            p = self.to_px(0, g)
            qp.drawLine(QPointF(r.left(), p.y()), QPointF(r.right(), p.y()))
            qp.drawText(QRectF(r.left() + 4, p.y() - 15, 80, 14), Qt.AlignmentFlag.AlignLeft, "grasp")
        u = np.linspace(0, 1, 161)
        tau = np.asarray(doc.timing.evaluate(u))
        qp.setPen(QPen(QColor("#3182bd"), 2.2))
        qp.drawPolyline(self.polyline(u, tau))
        pts = doc.timing.points
        for i, (a, b) in enumerate(pts):
            c = self.to_px(a, b)
            end = i in (0, len(pts) - 1)
            active = self._drag is not None and self._drag[0] == i
            qp.setPen(QPen(QColor("#1f3b73"), 1.5))
            qp.setBrush(QBrush(QColor("#ffcc33" if active else ("#9ab" if end else
                                                                  ("#ffe680" if i == self._hover else "#ffffff")))))
            rad = 6.5 if active or i == self._hover else 5.0
            qp.drawEllipse(c, rad, rad)
        qp.setPen(QColor("#505060"))
        qp.drawText(QRectF(r.left() + 6, r.top() + 2, r.width() - 12, 14), Qt.AlignmentFlag.AlignLeft,
                    f"{doc.timing.name}  ·  {len(pts)} points  ·  drag / double-click add / right-click remove")

    # ------------------------------------------------------------------ mouse
    def mousePressEvent(self, e: QMouseEvent) -> None:
        pos = e.position()
        i = self.point_at(pos)
        if e.button() == Qt.MouseButton.RightButton:
            if i is not None and 0 < i < len(self.doc.timing.points) - 1:
                self._guard(lambda: self.doc.remove_timing_point(i))
            return
        if e.button() == Qt.MouseButton.LeftButton and i is not None and 0 < i < len(self.doc.timing.points) - 1:
            self._drag = (i, self.doc.begin_drag())
            self.doc.begin_live()
            self.update()

    def mouseMoveEvent(self, e: QMouseEvent) -> None:
        if self._drag is None:
            h = self.point_at(e.position())
            if h != self._hover:
                self._hover = h
                self.update()
            return
        i, tok = self._drag
        u, tau = self.from_px(e.position())
        self._guard(lambda: self.doc.move_timing_point(i, u, tau, tok))
        pu, pt = self.doc.timing.points[i]
        self.dragMoved.emit(i, pu, pt)

    def mouseReleaseEvent(self, e: QMouseEvent) -> None:
        if self._drag is not None:
            self._drag = None
            self.doc.end_live()
            self.update()
            self.dragFinished.emit()

    def mouseDoubleClickEvent(self, e: QMouseEvent) -> None:
        if self.point_at(e.position()) is not None:
            return
        u, tau = self.from_px(e.position())
        if 0 < u < 1:
            self._guard(lambda: self.doc.add_timing_point(u, min(max(tau, 0.0), 1.0)))

    def _guard(self, fn: Any) -> None:
        try:
            fn()
        except InputError as e:
            w = self.window()
            if hasattr(w, "statusBar"):
                w.statusBar().showMessage(str(e), 4000)


class VelocityPlot(_Plot):
    """Right-hand (wrist) speed of the current take over output time."""

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.setObjectName("velocityPlot")
        self.setMinimumSize(260, 60)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Expanding)
        self.speed: np.ndarray | None = None
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(15)
        self._timer.timeout.connect(self.recompute)
        for s in (doc.takeChanged, doc.currentVariantChanged, doc.variantStateChanged, doc.bodyChanged):
            s.connect(lambda *_: self._timer.start())
        doc.currentFrameChanged.connect(self.update)

    def recompute(self) -> None:
        uid = self.doc.current_uid
        take = self.doc.take(uid) if uid and self.doc.rt(uid).state == "ready" else None
        if take is None or self.doc.body is None:
            self.speed = None
        else:
            self.speed = FrameSource(take, self.doc.body).hand_speed()
        self.update()

    def paintEvent(self, _e: Any) -> None:
        doc = self.doc
        qp = QPainter(self)
        qp.drawPixmap(0, 0, self.layer((id(self.speed), doc.n_frames, doc.fps), self._draw_static))
        qp.setRenderHint(QPainter.RenderHint.Antialiasing)
        self.draw_cursor(qp, doc.frame / max(doc.n_frames - 1, 1))
        qp.end()

    def _draw_static(self, qp: QPainter) -> None:
        doc = self.doc
        duration = (doc.n_frames - 1) / doc.fps
        sp = self.speed
        top = 1.0 if sp is None or not len(sp) else max(0.5, float(np.ceil(sp.max() * 2) / 2))
        ticks = [0, top / 2, top]
        self.draw_frame(qp, "output time (s)", "m/s", duration, top, ticks)
        r = self.plot_rect()
        qp.setPen(QColor("#505060"))
        qp.drawText(QRectF(r.left() + 6, r.top() + 2, r.width() - 12, 14), Qt.AlignmentFlag.AlignLeft,
                    "right-hand speed")
        if sp is not None and len(sp) > 1:
            x = np.linspace(0, 1, len(sp))
            line = self.polyline(x, sp, top)
            area = QPolygonF(line)
            area.append(self.to_px(1, 0, top))
            area.prepend(self.to_px(0, 0, top))
            qp.setPen(Qt.PenStyle.NoPen)
            qp.setBrush(QColor(230, 85, 13, 50))
            qp.drawPolygon(area)
            qp.setBrush(Qt.BrushStyle.NoBrush)
            qp.setPen(QPen(QColor("#e6550d"), 1.8))
            qp.drawPolyline(line)
        else:
            qp.setPen(QColor("#808090"))
            qp.drawText(r, Qt.AlignmentFlag.AlignCenter, "no motion yet")


class TimingPanel(QWidget):
    """Presets, frame count, the curve editor and the hand-speed plot."""

    errorOccurred = Signal(str, object)

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        lay = QVBoxLayout(self)
        lay.setContentsMargins(6, 4, 6, 4)
        lay.setSpacing(4)
        top = QHBoxLayout()
        top.addWidget(QLabel("Preset"))
        self.preset = QComboBox()
        self.preset.setObjectName("timingPreset")
        self.preset.addItem("custom", None)
        for p in PRESETS:
            self.preset.addItem(p, p)
        self.preset.activated.connect(self._preset)
        top.addWidget(self.preset)
        top.addSpacing(12)
        top.addWidget(QLabel("Frames"))
        self.frames = QSpinBox()
        self.frames.setObjectName("frameCount")
        self.frames.setRange(2, limits.MAX_FRAMES)
        self.frames.setKeyboardTracking(False)
        self.frames.valueChanged.connect(self._frames)
        top.addWidget(self.frames)
        self.duration = QLabel()
        top.addWidget(self.duration)
        top.addStretch(1)
        lay.addLayout(top)
        self.editor = TimingCurveEditor(doc)
        self.velocity = VelocityPlot(doc)
        lay.addWidget(self.editor, 3)
        lay.addWidget(self.velocity, 2)
        doc.timingChanged.connect(self.refresh)
        doc.framesChanged.connect(self.refresh)
        self.refresh()

    def _preset(self, index: int) -> None:
        name = self.preset.itemData(index)
        if name:
            try:
                self.doc.apply_preset(name)
            except InputError as e:
                self.errorOccurred.emit("Timing preset", e)

    def _frames(self, n: int) -> None:
        try:
            self.doc.set_frames(n_frames=n)
        except InputError as e:
            self.errorOccurred.emit("Frame count", e)
            self.refresh()

    def refresh(self, *_: Any) -> None:
        with QSignalBlocker(self.preset):
            i = self.preset.findData(self.doc.timing.name)
            self.preset.setCurrentIndex(max(i, 0))
        with QSignalBlocker(self.frames):
            self.frames.setValue(self.doc.n_frames)
        self.duration.setText(f"{(self.doc.n_frames - 1) / self.doc.fps:.2f} s at {self.doc.fps:g} fps")

"""Small shared widgets."""

from __future__ import annotations

from typing import Any

from PySide6.QtCore import QRectF, QSize, Qt
from PySide6.QtGui import QColor, QPainter
from PySide6.QtWidgets import QSizePolicy, QWidget


class ProgressStrip(QWidget):
    """A progress bar that repaints lazily (``update``). QProgressBar.setValue repaints
    synchronously on every percent, and each synchronous repaint recomposites the whole window
    (its OpenGL viewport included): ~25 ms apiece on a software renderer."""

    def __init__(self, parent: QWidget | None = None, height: int = 8, show_text: bool = False) -> None:
        super().__init__(parent)
        self._value = 0
        self._text = ""
        self._h = height
        self.show_text = show_text
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)

    def sizeHint(self) -> QSize:
        return QSize(120, self._h)

    def value(self) -> int:
        return self._value

    def setValue(self, v: int) -> None:
        v = int(max(0, min(100, v)))
        if v != self._value:
            self._value = v
            self.update()

    def setFormat(self, text: str) -> None:
        if text != self._text:
            self._text = text
            self.update()

    def paintEvent(self, _e: Any) -> None:
        qp = QPainter(self)
        r = QRectF(self.rect()).adjusted(0.5, 0.5, -0.5, -0.5)
        qp.setPen(QColor("#b8bcc8"))
        qp.setBrush(QColor("#eef0f4"))
        qp.drawRoundedRect(r, 3, 3)
        qp.setPen(Qt.PenStyle.NoPen)
        qp.setBrush(QColor("#3182bd"))
        qp.drawRoundedRect(QRectF(r.left(), r.top(), r.width() * self._value / 100, r.height()), 3, 3)
        if self.show_text and self._text:
            qp.setPen(QColor("#202030"))
            qp.drawText(r, Qt.AlignmentFlag.AlignCenter, self._text)
        qp.end()

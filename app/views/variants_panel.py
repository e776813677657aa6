"""The variants panel: Sample k, generate/cancel, and one row per variant (colour, name, state or
progress, figures, keep / choose / re-roll / discard). Clicking a row makes it the current variant."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from PySide6.QtCore import QSignalBlocker, Qt, QTimer, Signal
from PySide6.QtGui import QMouseEvent
from PySide6.QtWidgets import (
    QCheckBox,
    QDoubleSpinBox,
    QFrame,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QScrollArea,
    QSpinBox,
    QToolButton,
    QVBoxLayout,
    QWidget,
)

from toho_core import limits
from toho_core.errors import InputError

from ..qt.document import Document
from .widgets import ProgressStrip

STATE_TEXT = {"empty": "not generated", "queued": "queued", "generating": "generating",
              "ready": "ready", "failed": "failed", "outdated": "outdated (scene changed)"}


def metrics_text(m: dict | None, short: bool = False) -> str:
    if m is None:
        return "computing figures…"
    if "error" in m:
        return f"figures unavailable: {m['error']}"
    c = 100 * m.get("contact_ratio", float("nan"))
    p = 1000 * m.get("penetration_mean_m", float("nan"))
    pm = 1000 * m.get("penetration_max_m", float("nan"))
    s = 100 * m.get("skating_ratio", float("nan"))
    if short:
        return f"contact {c:.0f}% · pen {p:.1f} mm · skate {s:.0f}%"
    return f"contact {c:.0f}% · skating {s:.0f}%\npenetration {p:.1f} mm (max {pm:.1f} mm)"


FAIL_COLOUR, OK_COLOUR = "#c0392b", "#2e7d32"


def quality_html(h: dict | None) -> tuple[str, str]:
    """(rich text, tooltip) of the quality suite's headline: a failing measure in red, so a broken
    take never looks perfect on its card."""
    if not h:
        return "", ""
    tp, sl, an, pops, task = h["table_penetration"], h["slip"], h["anatomy"], h["pops"], h["task"]
    items = [("table_penetration", f"in table {100 * tp['past_edge_m']:.0f} cm"),
             ("pops", f"pops {pops['count']}"),
             ("slip", f"slip {sl['mm']:.0f} mm"),
             ("task", f"{task['task']} {'✓' if task['pass'] else '✗'}"),
             ("anatomy", f"joints {an['violations']}")]
    html = " · ".join(f'<span style="color:{OK_COLOUR if h[k]["pass"] else FAIL_COLOUR}">{t}</span>'
                      for k, t in items)
    tip = (f"body inside the table: {100 * tp['past_edge_m']:.1f} cm past its edge, "
           f"{100 * tp['depth_m']:.1f} cm deep, {tp['frames']} frames\n"
           f"pops (joint acceleration spikes): {pops['count']} at frames {pops['frames'][:8]}\n"
           f"object slip in the hand: {sl['mm']:.1f} mm, {sl['deg']:.1f} deg\n"
           f"task '{task['task']}': {'done' if task['pass'] else 'not done'}\n"
           f"joint-range violations: {an['violations']} (worst {an['worst_deg']:.0f} deg at "
           f"{an['worst_joint']})")
    return html, tip


class VariantRow(QFrame):
    clicked = Signal(str)

    def __init__(self, panel: VariantsPanel, uid: str) -> None:
        super().__init__()
        self.panel, self.uid = panel, uid
        self.setObjectName(f"variantRow-{uid}")
        self.setFrameShape(QFrame.Shape.StyledPanel)
        outer = QVBoxLayout(self)
        outer.setContentsMargins(6, 4, 6, 4)
        outer.setSpacing(2)
        top = QHBoxLayout()
        self.swatch = QLabel()
        self.swatch.setFixedSize(14, 14)
        self.name_edit = QLineEdit()
        self.name_edit.setFrame(False)
        self.name_edit.setToolTip("Click to rename")
        self.name_edit.editingFinished.connect(self._renamed)
        self.keep = QToolButton()
        self.keep.setText("★")
        self.keep.setCheckable(True)
        self.keep.setToolTip("Keep this variant")
        self.keep.clicked.connect(lambda on: panel.call("Keep", lambda: panel.doc.keep_variant(uid, on)))
        self.choose = QToolButton()
        self.choose.setText("✓")
        self.choose.setCheckable(True)
        self.choose.setToolTip("Mark as the chosen take (what export uses)")
        self.choose.clicked.connect(lambda on: panel.call("Choose", lambda: panel.doc.set_chosen(uid if on else None)))
        self.reroll = QToolButton()
        self.reroll.setText("↻")
        self.reroll.setToolTip("Re-roll: draw a new sample for this variant")
        self.reroll.clicked.connect(lambda: panel.call("Re-roll", lambda: panel.reroll(uid)))
        self.discard = QToolButton()
        self.discard.setText("✕")
        self.discard.setToolTip("Discard (undo or 'show discarded' brings it back)")
        self.discard.clicked.connect(self._discard)
        for w in (self.swatch, self.name_edit, self.keep, self.choose, self.reroll, self.discard):
            top.addWidget(w)
        top.setStretch(1, 1)
        outer.addLayout(top)
        self.state = QLabel()
        self.state.setStyleSheet("color: #555;")
        self.progress = ProgressStrip(height=8)
        self._style = ""
        self.figures = QLabel()
        self.quality = QLabel()
        self.quality.setTextFormat(Qt.TextFormat.RichText)
        outer.addWidget(self.state)
        outer.addWidget(self.progress)
        outer.addWidget(self.figures)
        outer.addWidget(self.quality)

    def mousePressEvent(self, e: QMouseEvent) -> None:
        self.clicked.emit(self.uid)
        super().mousePressEvent(e)

    def _renamed(self) -> None:
        v = self.panel.doc.variant(self.uid)
        if v is not None and self.name_edit.text().strip() and self.name_edit.text() != v.name:
            self.panel.call("Rename", lambda: self.panel.doc.rename_variant(self.uid, self.name_edit.text()))

    def _discard(self) -> None:
        v = self.panel.doc.variant(self.uid)
        if v is None:
            return
        if v.status == "discarded":
            self.panel.call("Restore", lambda: self.panel.doc.restore_variant(self.uid))
        else:
            self.panel.call("Discard", lambda: self.panel.doc.discard_variant(self.uid))

    def refresh(self) -> None:
        doc = self.panel.doc
        v = doc.variant(self.uid)
        if v is None:
            return
        rt = doc.rt(self.uid)
        swatch = f"background: {v.colour}; border-radius: 7px;"
        if self.swatch.styleSheet() != swatch:   # a style sheet re-polishes: only on a change
            self.swatch.setStyleSheet(swatch)
        if not self.name_edit.hasFocus():
            with QSignalBlocker(self.name_edit):
                self.name_edit.setText(v.name)
        with QSignalBlocker(self.keep):
            self.keep.setChecked(v.status == "kept")
        with QSignalBlocker(self.choose):
            self.choose.setChecked(doc.chosen_uid == self.uid)
        self.discard.setText("↺" if v.status == "discarded" else "✕")
        self.discard.setToolTip("Restore" if v.status == "discarded" else "Discard")
        txt = STATE_TEXT.get(rt.state, rt.state)
        if rt.state == "generating" and rt.stage:
            txt += f": {rt.stage} ({100 * rt.progress:.0f}%)"
        if rt.state == "failed" and rt.error:
            txt += f": {rt.error}"
        extras = []
        if v.pinned:
            extras.append("pinned pose")
        if doc.chosen_uid == self.uid:
            extras.append("chosen take")
        if v.status == "discarded":
            extras.append("discarded")
        self.state.setText(txt + (f"  [{', '.join(extras)}]" if extras else ""))
        self.state.setToolTip(rt.error or "")
        busy = rt.state in ("queued", "generating")
        if self.progress.isHidden() == busy:     # showing/hiding relayouts the row: only on a change
            self.progress.setVisible(busy)
        self.progress.setValue(int(100 * rt.progress))
        current = doc.current_uid == self.uid
        style = (f"VariantRow {{ border: 2px solid {v.colour if current else '#d0d0d8'}; "
                 f"border-radius: 4px; background: {'#fffaf0' if current else 'palette(base)'}; }}")
        if style != self._style:  # re-polishing is not free: only when it changes
            self._style = style
            self.setStyleSheet(style)
        if rt.state != "ready":
            self.figures.setText("")
            self.quality.setText("")

    def refresh_metrics(self) -> None:
        doc = self.panel.doc
        if doc.rt(self.uid).state == "ready":
            m = doc.metrics(self.uid)
            stale = doc.rt(self.uid).metrics
            if m is None and stale is not None and "error" not in stale:
                text, style = metrics_text(stale).replace("\n", " (updating)\n", 1), "color: #8a8a96;"
            else:
                text, style = metrics_text(m), ""
            if text != self.figures.text():
                self.figures.setText(text)
            if style != self.figures.styleSheet():  # re-polishing costs: only on a change
                self.figures.setStyleSheet(style)
            html, tip = quality_html((m or {}).get("quality"))
            if html != self.quality.text():
                self.quality.setText(html)
                self.quality.setToolTip(tip)


class VariantsPanel(QWidget):
    """Sample k / generate / cancel and the list of variants."""

    errorOccurred = Signal(str, object)
    sampleRequested = Signal(int)
    generateRequested = Signal()
    cancelRequested = Signal()
    rerollRequested = Signal(str)

    def _set_temperature(self, value: float) -> None:
        self.doc.grasp_temperature = None if value == limits.GRASP_TEMPERATURE else float(value)

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        lay = QVBoxLayout(self)
        lay.setContentsMargins(6, 6, 6, 6)
        top = QHBoxLayout()
        self.k = QSpinBox()
        self.k.setObjectName("sampleK")
        self.k.setRange(1, 16)
        self.k.setValue(4)
        self.k.setToolTip("How many variants to sample")
        self.sample_btn = QPushButton("Sample")
        self.sample_btn.setObjectName("sampleButton")
        self.sample_btn.setToolTip("Draw k variants (final object poses) and generate their motions")
        self.sample_btn.clicked.connect(lambda: self.sampleRequested.emit(self.k.value()))
        top.addWidget(self.sample_btn)
        top.addWidget(self.k)
        self.temperature = QDoubleSpinBox()
        self.temperature.setObjectName("graspTemperature")
        self.temperature.setRange(*limits.TEMPERATURE_RANGE)
        self.temperature.setSingleStep(0.1)
        self.temperature.setDecimals(2)
        self.temperature.setPrefix("variety ")
        self.temperature.setValue(limits.GRASP_TEMPERATURE)
        self.temperature.setToolTip("Grasp variety of the next sampled variants: the goal net's latent "
                                    "temperature (0: every variant takes the same, mean grasp; 1: the "
                                    "training prior). Each variant keeps the value it was sampled with.")
        self.temperature.valueChanged.connect(self._set_temperature)
        top.addWidget(self.temperature)
        self.generate_btn = QPushButton("Generate")
        self.generate_btn.setToolTip("Generate the variants whose motion is missing or outdated")
        self.generate_btn.clicked.connect(self.generateRequested)
        self.cancel_btn = QPushButton("Cancel")
        self.cancel_btn.setEnabled(False)
        self.cancel_btn.clicked.connect(self.cancelRequested)
        top.addWidget(self.generate_btn)
        top.addWidget(self.cancel_btn)
        lay.addLayout(top)
        self.show_discarded = QCheckBox("Show discarded")
        self.show_discarded.toggled.connect(self.rebuild)
        lay.addWidget(self.show_discarded)
        self.scroll = QScrollArea()
        self.scroll.setWidgetResizable(True)
        self.inner = QWidget()
        self.rows_lay = QVBoxLayout(self.inner)
        self.rows_lay.setContentsMargins(0, 0, 0, 0)
        self.rows_lay.addStretch(1)
        self.scroll.setWidget(self.inner)
        lay.addWidget(self.scroll, 1)
        self.empty = QLabel("No variants yet: pick a task and press Sample.")
        self.empty.setWordWrap(True)
        self.empty.setStyleSheet("color: #666;")
        lay.addWidget(self.empty)
        self.rows: dict[str, VariantRow] = {}
        self._metrics_timer = QTimer(self)
        self._metrics_timer.setSingleShot(True)
        self._metrics_timer.setInterval(250)
        self._metrics_timer.timeout.connect(self._refresh_metrics)
        doc.variantsChanged.connect(self.rebuild)
        doc.currentVariantChanged.connect(lambda *_: self._refresh_all())
        doc.variantStateChanged.connect(self._state_changed)
        doc.takeChanged.connect(self._analysis_changed)
        doc.analysisChanged.connect(self._analysis_changed)
        self.rebuild()

    def call(self, title: str, fn: Callable[[], Any]) -> None:
        try:
            fn()
        except (InputError, KeyError) as e:
            self.errorOccurred.emit(title, e)

    def reroll(self, uid: str) -> None:
        self.rerollRequested.emit(uid)

    def set_busy(self, busy: bool) -> None:
        self.cancel_btn.setEnabled(busy)

    def rebuild(self, *_: Any) -> None:
        shown = [v for v in self.doc.variants if v.status != "discarded" or self.show_discarded.isChecked()]
        want = [v.uid for v in shown]
        for uid in list(self.rows):
            if uid not in want:
                row = self.rows.pop(uid)
                row.setParent(None)
                row.deleteLater()
        for i, uid in enumerate(want):
            row = self.rows.get(uid)
            if row is None:
                row = VariantRow(self, uid)
                row.clicked.connect(self.doc.set_current)
                self.rows[uid] = row
            self.rows_lay.insertWidget(i, row)
        self.empty.setVisible(not self.doc.variants)
        self._refresh_all()
        self._metrics_timer.start()

    def _refresh_all(self) -> None:
        for row in self.rows.values():
            row.refresh()

    def _state_changed(self, uid: str) -> None:
        row = self.rows.get(uid)
        if row is not None:
            row.refresh()
            row.refresh_metrics()

    def _analysis_changed(self, uid: str) -> None:
        row = self.rows.get(uid)
        if row is not None:
            row.refresh_metrics()

    def _refresh_metrics(self) -> None:
        for row in self.rows.values():
            row.refresh_metrics()

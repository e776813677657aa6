"""The timeline: play/pause, a scrub slider, loop, the frame counter and the fps."""

from __future__ import annotations

from PySide6.QtCore import QSignalBlocker, Qt, Signal
from PySide6.QtWidgets import QCheckBox, QDoubleSpinBox, QHBoxLayout, QLabel, QSlider, QStyle, QToolButton, QWidget

from toho_core import limits
from toho_core.errors import InputError

from ..qt.document import Document


class Timeline(QWidget):
    errorOccurred = Signal(str, object)

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        lay = QHBoxLayout(self)
        lay.setContentsMargins(6, 2, 6, 2)
        self.play_btn = QToolButton()
        self.play_btn.setObjectName("playButton")
        self.play_btn.setToolTip("Play / pause (Space)")
        self.play_btn.clicked.connect(doc.toggle_play)
        self.back_btn = QToolButton()
        self.back_btn.setIcon(self.style().standardIcon(QStyle.StandardPixmap.SP_MediaSeekBackward))
        self.back_btn.setToolTip("Previous frame (Left)")
        self.back_btn.clicked.connect(lambda: doc.step(-1))
        self.fwd_btn = QToolButton()
        self.fwd_btn.setIcon(self.style().standardIcon(QStyle.StandardPixmap.SP_MediaSeekForward))
        self.fwd_btn.setToolTip("Next frame (Right)")
        self.fwd_btn.clicked.connect(lambda: doc.step(1))
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setObjectName("scrubSlider")
        self.slider.valueChanged.connect(doc.set_frame)
        self.loop = QCheckBox("Loop")
        self.loop.toggled.connect(doc.set_loop)
        self.plant = QCheckBox("Planted feet")
        self.plant.setObjectName("plantFeet")
        self.plant.setToolTip("Plant the feet while they carry weight (a contact clean-up);\n"
                              "off: the network's own legs, which may slide")
        self.plant.toggled.connect(doc.set_plant_feet)
        self.counter = QLabel()
        self.counter.setObjectName("frameCounter")
        self.counter.setMinimumWidth(120)
        self.counter.setAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
        self.fps = QDoubleSpinBox()
        self.fps.setRange(*limits.FPS_RANGE)
        self.fps.setDecimals(0)
        self.fps.setSuffix(" fps")
        self.fps.setKeyboardTracking(False)
        self.fps.valueChanged.connect(self._fps)
        for w in (self.back_btn, self.play_btn, self.fwd_btn):
            lay.addWidget(w)
        lay.addWidget(self.slider, 1)
        lay.addWidget(self.counter)
        lay.addWidget(self.plant)
        lay.addWidget(self.loop)
        lay.addWidget(self.fps)
        doc.currentFrameChanged.connect(self._frame)
        doc.framesChanged.connect(self.refresh)
        doc.playingChanged.connect(self._playing)
        doc.loopChanged.connect(self.refresh)
        self.refresh()
        self._playing(doc.playing)

    def _fps(self, v: float) -> None:
        try:
            self.doc.set_frames(fps=v)
        except InputError as e:
            self.errorOccurred.emit("Frame rate", e)
            self.refresh()

    def _playing(self, on: bool) -> None:
        self.play_btn.setIcon(self.style().standardIcon(
            QStyle.StandardPixmap.SP_MediaPause if on else QStyle.StandardPixmap.SP_MediaPlay))
        self.play_btn.setText("Pause" if on else "Play")

    def _frame(self, i: int) -> None:
        with QSignalBlocker(self.slider):
            self.slider.setValue(i)
        n = self.doc.n_frames
        self.counter.setText(f"{i + 1} / {n}   {i / self.doc.fps:5.2f} s")

    def refresh(self, *_: object) -> None:
        with QSignalBlocker(self.slider):
            self.slider.setRange(0, self.doc.n_frames - 1)
        with QSignalBlocker(self.loop):
            self.loop.setChecked(self.doc.loop)
        with QSignalBlocker(self.plant):
            self.plant.setChecked(self.doc.plant_feet)
        with QSignalBlocker(self.fps):
            self.fps.setValue(self.doc.fps)
        self._frame(self.doc.frame)

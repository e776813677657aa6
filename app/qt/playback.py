"""The playback clock: a precise Qt timer that tells the model how much time passed.

The model (``app.model.playback.PlaybackState``) decides which frame that is; this only keeps
time. It runs while the model plays and restarts its count when the model says so.
"""

from __future__ import annotations

from PySide6.QtCore import QElapsedTimer, QObject, Qt, QTimer

from ..model.playback import PlaybackState


class PlaybackClock(QObject):
    """Drives ``playback.advance`` from wall-clock time while ``playback.playing``."""

    def __init__(self, playback: PlaybackState, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.playback = playback
        self.timer = QTimer(self)
        self.timer.setTimerType(Qt.TimerType.PreciseTimer)
        self.timer.timeout.connect(self._tick)
        self.elapsed = QElapsedTimer()
        playback.events.restarted.connect(self.elapsed.restart)
        playback.events.playing.connect(self._playing)

    def _playing(self, on: bool) -> None:
        if on:
            self.timer.start(self.playback.tick_interval_ms())
        else:
            self.timer.stop()

    def _tick(self) -> None:
        self.playback.advance(self.elapsed.elapsed())

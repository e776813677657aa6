"""Python's cyclic garbage collector, run on the UI thread only, while a studio window is open.

The collector runs in whichever thread happens to allocate when a generation fills up. On a
worker thread (generation, analysis, saving) it can free a VTK object that belonged to the
viewport: VTK's own collector then waits for its lock while the UI thread, inside a render that
holds that lock, waits for the GIL: a deadlock (seen here: a test run hung with the analysis
thread in ``vtkGarbageCollector::Collect`` and the UI thread in ``vtkRenderWindow::Render``).
So the automatic collector is switched off and the same thresholds are checked from a timer on
the UI thread, the common remedy for Qt applications in Python. Reference counting still frees
everything that is not in a cycle at once, on any thread.
"""

from __future__ import annotations

import gc

from PySide6.QtCore import QObject, QTimer

INTERVAL_MS = 100


class MainThreadCollector(QObject):
    """Collects on the UI thread every :data:`INTERVAL_MS` the generations Python would have.
    Nested: the automatic collector is off while any collector is started (until ``stop`` or
    the collector's deletion), on again after the last."""

    _started = 0
    _was_enabled = True

    def __init__(self, parent: QObject | None = None, interval_ms: int = INTERVAL_MS) -> None:
        super().__init__(parent)
        self.timer = QTimer(self)
        self.timer.setInterval(interval_ms)
        self.timer.timeout.connect(self.check)
        self._state: dict[str, bool] = {"on": False}

    def start(self) -> None:
        if self._state["on"]:
            return
        if MainThreadCollector._started == 0:
            MainThreadCollector._was_enabled = gc.isenabled()
            gc.disable()
        MainThreadCollector._started += 1
        self._state = state = {"on": True}
        self.destroyed.connect(lambda *_: _release(state))   # a window deleted without stop()
        self.timer.start()

    def stop(self) -> None:
        self.timer.stop()
        _release(self._state)

    def check(self) -> int:
        """Collect the oldest generation whose count passed its threshold; returns it (-1: none)."""
        counts, limits = gc.get_count(), gc.get_threshold()
        gen = -1
        for g in range(3):
            if limits[g] and counts[g] > limits[g]:
                gen = g
        if gen >= 0:
            gc.collect(gen)
        return gen


def _release(state: dict[str, bool]) -> None:
    if not state.get("on"):
        return
    state["on"] = False
    MainThreadCollector._started -= 1
    if MainThreadCollector._started == 0 and MainThreadCollector._was_enabled:
        gc.enable()

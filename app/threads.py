"""Background work on Qt pool threads, below the UI thread's CPU priority."""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable
from typing import Any

from PySide6.QtCore import QRunnable

BACKGROUND_NICE = 10


def lower_priority() -> None:
    """Give the calling thread a lower CPU priority: on two cores the UI thread must win every time
    it has work. Linux only (its threads are scheduled one by one); elsewhere lowering the calling
    thread would lower the whole studio, UI included, so nothing is done. (The generation process
    lowers itself with ``os.nice``.)"""
    import os
    if not sys.platform.startswith("linux"):
        return
    try:
        who = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, who, max(os.getpriority(os.PRIO_PROCESS, who), BACKGROUND_NICE))
    except (AttributeError, OSError):  # not allowed: run as is
        pass


class Task(QRunnable):
    """Background work on a pool thread, at a lower CPU priority than the UI thread."""

    def __init__(self, fn: Callable[[], None]) -> None:
        super().__init__()
        self.fn = fn
        self.setAutoDelete(True)

    def run(self) -> None:
        lower_priority()
        self.fn()


def emit_safely(signal: Any, *args: Any) -> None:
    """Emit from a worker thread; if the receiving object is gone (window closed), drop it."""
    try:
        signal.emit(*args)
    except RuntimeError:  # "Signal source has been deleted": nobody is left to tell
        pass

"""Background work on Qt pool threads, below the UI thread's CPU priority."""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable
from typing import Any

from PySide6.QtCore import QEventLoop, QRunnable, QTimer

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


def wait_off_ui(fn: Callable[[], Any], name: str = "toho-off-ui") -> Any:
    """``fn()`` on a worker thread while the UI thread keeps painting and running its timers;
    returns its result or raises its error. User input waits until it is done: for the short
    steps of a save (baking takes, writing and fsyncing the file), where an edit in between
    would change what is being saved, but a disk that stalls a fsync must not freeze the window."""
    out: dict[str, Any] = {}

    def work() -> None:
        lower_priority()
        try:
            out["value"] = fn()
        except BaseException as e:  # noqa: BLE001 - re-raised on the calling thread
            out["error"] = e

    thread = threading.Thread(target=work, daemon=True, name=name)
    loop = QEventLoop()
    poll = QTimer()
    poll.setInterval(5)
    poll.timeout.connect(lambda: None if thread.is_alive() else loop.quit())
    thread.start()
    poll.start()
    loop.exec(QEventLoop.ProcessEventsFlag.ExcludeUserInputEvents)
    poll.stop()
    thread.join()
    if "error" in out:
        raise out["error"]
    return out.get("value")

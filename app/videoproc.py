"""The export dialog's preview videos, rendered in a child process.

Why not a worker thread: each frame's VTK render holds the GIL for tens of milliseconds (the UI
thread would stutter for the whole video, as generation did before ``genproc``), and it draws with
OpenGL beside the studio's own viewports. A child process has its own interpreter and its own
off-screen GL context; it runs ``app.video.render_video`` (the same code as ``toho render``) and
reports ``Progress`` / ``Done`` / ``Failed`` (``app.messages``). A cancel is checked before every
frame; the files are written atomically, so a cancel or a failure leaves nothing behind.

No Qt here: the Qt side (``app.workers.VideoJob``) re-emits the messages as signals.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .genproc import exit_with_parent
from .messages import Done, Failed, Message, Progress


@dataclass(frozen=True)
class VideoRequest:
    """Render ``takes`` on ``body`` to ``path`` (``app.video.render_video``'s arguments)."""

    job: int
    takes: list
    path: str
    body: Any
    options: Any            # app.video.VideoOptions
    table: Any = None       # toho_core.scene.TableSpec
    task: str | None = None


def _child(requests: Any, results: Any, cancel: Any, parent_pid: int, use_pdeathsig: bool) -> None:
    exit_with_parent(parent_pid, use_pdeathsig)
    try:  # below the studio's UI thread
        os.nice(10)
    except (AttributeError, OSError):
        pass
    req: VideoRequest = requests.get()
    try:
        import torch
        torch.set_num_threads(1)
        from .video import render_video
        last = [0.0]

        def progress(done: int, total: int) -> None:
            now = time.monotonic()
            if now - last[0] > 0.1 or done >= total:
                last[0] = now
                results.put(Progress(req.job, done / max(total, 1), f"frame {done} / {total}"))
        paths = render_video(req.takes, req.path, req.body, req.options, table=req.table,
                             task=req.task, progress=progress, cancel=cancel)
        results.put(Done(req.job, [str(p) for p in paths]))
    except BaseException as e:  # noqa: BLE001 - reported to the parent
        results.put(Failed.of(req.job, e))


class VideoRender:
    """One render in its own process; ``on_message`` gets its messages on a reader thread (and a
    ``Failed`` if the process dies without a word)."""

    def __init__(self, request: VideoRequest, on_message: Callable[[Message], None]) -> None:
        ctx = mp.get_context("spawn")  # no fork of a process with Qt and GL state
        self.job = request.job
        self.requests, self.results, self.cancel_event = ctx.Queue(), ctx.Queue(), ctx.Event()
        main = threading.current_thread() is threading.main_thread()
        self.proc = ctx.Process(target=_child, args=(self.requests, self.results, self.cancel_event,
                                                     os.getpid(), main), daemon=True, name="toho-video")
        self.on_message = on_message
        self.proc.start()
        self.requests.put(request)   # pickled on the queue's feeder thread, not in start()
        self._reader = threading.Thread(target=self._read, daemon=True, name="toho-video-reader")
        self._reader.start()

    def _read(self) -> None:
        while True:
            try:
                msg = self.results.get(timeout=0.5)
            except Exception:  # noqa: BLE001 - queue.Empty, or the queue closed at shutdown
                if not self.proc.is_alive():
                    try:  # its last words may have arrived just before it ended
                        msg = self.results.get(timeout=0.5)
                    except Exception:  # noqa: BLE001
                        from toho_core.errors import TohoError
                        self.on_message(Failed.of(self.job, TohoError(
                            f"the video process ended unexpectedly (exit code {self.proc.exitcode})")))
                        return
                else:
                    continue
            self.on_message(msg)
            if isinstance(msg, (Done, Failed)):
                self.proc.join(5.0)
                return

    @property
    def running(self) -> bool:
        return self._reader.is_alive()

    def cancel(self) -> None:
        self.cancel_event.set()

    def shutdown(self, timeout_s: float = 3.0) -> None:
        """Cancel and wait for the process; end it if it does not stop in time."""
        self.cancel_event.set()
        self.proc.join(timeout_s)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(1.0)

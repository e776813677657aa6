"""Where generation jobs run: a worker thread of the studio, or the generation process.

Both backends take ``Job``s and answer with the typed messages of ``app.messages`` (``Progress``,
``Done``, ``Failed``; the process also ``Ready`` and ``Fatal``), delivered on the UI thread
through ``deliver``. The generator (``app.workers.Generator``) keeps the books; it never needs
to know which backend runs a job.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable
from typing import Any, Protocol

from PySide6.QtCore import QObject, QThreadPool, Signal

from toho_core.errors import Cancelled
from toho_core.regenerate import regenerate

from .messages import Done, Failed, Fatal, GenerateRequest, Job, Message, Progress, Ready
from .pipeline_api import GenerationPipeline
from .threads import Task, emit_safely

Deliver = Callable[[Message], None]


class GenerationBackend(Protocol):
    """Runs jobs one after another, off the UI thread."""

    def submit(self, job: Job) -> None:
        """Queue ``job``; it answers with Progress, then Done or Failed (cancelled or not)."""

    def cancel(self) -> None:
        """The running job stops at its next check (its events are set); queued ones end now."""

    def resume(self) -> None:
        """The last Done was taken in: the next queued job may start."""

    def result(self, item: Any, pipe: GenerationPipeline) -> Any:
        """The Interaction of one of Done's results (the process sends fields: see genproc)."""

    def shutdown(self) -> None:
        """Stop; unfinished jobs end as cancelled."""


def cancelled(job: Job) -> Failed:
    return Failed.of(job.id, Cancelled("generation cancelled"))


class ThreadBackend(QObject):
    """Jobs on one worker thread of this process, on the host's pipeline."""

    _message = Signal(object)   # from the worker thread, queued onto the UI thread

    def __init__(self, pipeline: Callable[[], GenerationPipeline], deliver: Deliver,
                 parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.pipeline = pipeline
        self.pool = QThreadPool(self)
        self.pool.setMaxThreadCount(1)
        self._message.connect(deliver)

    def submit(self, job: Job) -> None:
        pipe = self.pipeline()

        def work() -> None:
            if job.cancel.is_set():
                return emit_safely(self._message, cancelled(job))

            def progress(fraction: float, stage: str = "") -> None:
                emit_safely(self._message, Progress(job.id, float(fraction), str(stage)))
            try:
                inters = regenerate(pipe, job.scene, [i.variant for i in job.items],
                                    progress=progress, cancel=job.cancel)
            except BaseException as e:  # noqa: BLE001 - reported per variant
                if isinstance(e, Cancelled) or job.cancel.is_set():
                    return emit_safely(self._message, cancelled(job))
                traceback.print_exc()
                return emit_safely(self._message, Failed.of(job.id, e))
            emit_safely(self._message, cancelled(job) if job.cancel.is_set() else Done(job.id, list(inters)))
        self.pool.start(Task(work))

    def cancel(self) -> None:
        pass   # the jobs' events are set: a queued job ends as soon as it starts

    def resume(self) -> None:
        pass   # the pool queues jobs itself

    def result(self, item: Any, pipe: GenerationPipeline) -> Any:
        return item

    def wait(self, timeout_s: float) -> bool:
        return self.pool.waitForDone(int(timeout_s * 1000))

    def shutdown(self) -> None:
        pass


class ProcessBackend(QObject):
    """Jobs in the generation process (``genproc``), one at a time; queued until it has loaded.
    On ``Fatal`` (it could not load, or died) the generator takes the unfinished jobs back
    (``take_jobs``) and runs them on a thread."""

    _message = Signal(object)   # from the process's reader thread, queued onto the UI thread
    handled = Signal(object)    # the same message, after it was handled

    def __init__(self, recipe: Any, deliver: Deliver, parent: QObject | None = None) -> None:
        super().__init__(parent)
        from .genproc import GenerationProcess
        self.deliver = deliver
        self.ready = False
        self.closed = False   # shut down: late messages (the reader's exit notice) are dropped
        self.queue: list[Job] = []
        self.running: Job | None = None
        self._message.connect(self._on_message)
        self.proc = GenerationProcess(recipe, self._message.emit, threads=1)

    def submit(self, job: Job) -> None:
        self.queue.append(job)
        self.resume()

    def resume(self) -> None:
        if not self.ready or self.running is not None:
            return
        while self.queue:
            job = self.queue.pop(0)
            if job.cancel.is_set():
                self.deliver(cancelled(job))
                continue
            self.running = job
            self.proc.submit(GenerateRequest(job.id, job.scene.to_dict(),
                                             [i.variant.to_dict() for i in job.items]))
            return

    def cancel(self) -> None:
        if self.running is not None:
            self.proc.cancel()
        queued, self.queue = self.queue, []
        for job in queued:
            self.deliver(cancelled(job))

    def result(self, item: Any, pipe: GenerationPipeline) -> Any:
        from .genproc import rebuild
        return rebuild(item, pipe)

    def take_jobs(self) -> list[Job]:
        """The running and queued jobs (the backend forgets them)."""
        jobs = ([self.running] if self.running is not None else []) + self.queue
        self.running, self.queue = None, []
        return jobs

    def shutdown(self) -> None:
        self.ready, self.closed = False, True
        self.proc.shutdown()
        for job in self.take_jobs():
            self.deliver(cancelled(job))

    def _on_message(self, msg: Message) -> None:
        if self.closed:
            return
        self._handle(msg)
        self.handled.emit(msg)

    def _handle(self, msg: Message) -> None:
        if isinstance(msg, Ready):
            self.ready = True
            self.resume()
        elif isinstance(msg, Fatal):
            self.ready = False
            self.deliver(msg)
        elif isinstance(msg, (Progress, Done, Failed)) and self.running is not None \
                and msg.job == self.running.id:
            if not isinstance(msg, Progress):
                self.running = None          # the next job waits for ``resume``
            self.deliver(msg)
            if isinstance(msg, Failed):
                self.resume()

"""Generation in a child process, so the UI thread never waits for the GIL.

A worker *thread* running the pipeline stalls the UI thread for 0.3-0.5 s at a time (parts of
the grasp refinement and the object's SDF build hold the GIL); a child process does not (measured:
max UI gap 26 ms). The child builds its own pipeline from a picklable ``Recipe`` (the UI process
builds the same one for display and re-timing), runs ``generate_variants`` (each variant from
its plan, or planned anew) and sends each
Interaction back without its body and inbetweener (the UI side plugs in its own, identical ones).
Requests and replies are the typed messages of ``app.messages``; an error keeps its type across
(``Failed.error()`` is a ``Cancelled``, an ``InputError``, ...).

No Qt here: the child imports only the core. The child ends with the studio, kill -9 included
(``exit_with_parent``).
"""

from __future__ import annotations

import dataclasses
import importlib
import multiprocessing as mp
import os
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .messages import Done, Failed, Fatal, GenerateRequest, Message, Progress, Quit, Ready

_SHARED = ("body", "inbetweener")  # Interaction fields the UI process supplies itself


@dataclass(frozen=True)
class Recipe:
    """``module.func(*args, **kwargs)`` builds the pipeline (picklable, so a child can run it)."""

    module: str
    func: str
    args: tuple = ()
    kwargs: dict = field(default_factory=dict)

    def __call__(self) -> Any:
        return getattr(importlib.import_module(self.module), self.func)(*self.args, **self.kwargs)


def load_pipeline(weights_dir: str | None = None, smplx_dir: str | None = None) -> Any:
    """The default recipe: ``Pipeline.load`` on the bundled (or given) weights and body. A body
    that cannot be loaded raises ``BodyLoadError`` (the studio then offers the default body)."""
    from toho_core.body import BodyModel
    from toho_core.errors import BodyLoadError, InputError
    from toho_core.pipeline import Pipeline
    try:
        body = BodyModel.load(smplx_dir)
    except BodyLoadError:
        raise
    except (InputError, OSError) as e:
        raise BodyLoadError(str(e)) from e
    return Pipeline.load(weights_dir=weights_dir, body=body)


def lean(inter: Any) -> dict:
    """An Interaction's fields without the shared body/inbetweener (what crosses the pipe)."""
    return {f.name: getattr(inter, f.name) for f in dataclasses.fields(inter) if f.name not in _SHARED}


def rebuild(fields: dict, pipe: Any) -> Any:
    """The Interaction again, on the UI process's body and inbetweener."""
    from toho_core.motion.interaction import Interaction
    return Interaction(body=pipe.body, inbetweener=pipe.inbetweener, **fields)


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def exit_with_parent(parent_pid: int, use_pdeathsig: bool = True) -> None:
    """End this process when the studio does, even by kill -9: a worker holding ~0.5 GB and
    waiting on its queue would otherwise live on forever.

    Linux: the kernel sends SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG)``; only when
    the parent created us from its main thread, since the signal follows the creating *thread*).
    Everywhere, and as a backstop: a thread waits on the pipe multiprocessing keeps to the parent,
    which closes when the parent dies. A parent already gone before either was set: exit now."""
    if use_pdeathsig and sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    parent = mp.parent_process()
    if parent is not None:
        def watch() -> None:
            parent.join()          # returns when the parent's end of the pipe closes
            os._exit(0)
        threading.Thread(target=watch, daemon=True, name="toho-parent-watch").start()
    if os.getppid() != parent_pid:  # it died before we were watching
        os._exit(0)


def _child(recipe: Recipe, requests: Any, results: Any, cancel: Any, threads: int,
           parent_pid: int = 0, use_pdeathsig: bool = False) -> None:
    exit_with_parent(parent_pid or os.getppid(), use_pdeathsig)
    import torch

    from toho_core.errors import Cancelled
    from toho_core.regenerate import regenerate
    try:  # below the studio's UI thread: generation takes the CPU the UI leaves
        os.nice(10)
    except (AttributeError, OSError):
        pass
    torch.set_num_threads(threads)
    try:
        pipe = recipe()
    except BaseException as e:  # noqa: BLE001 - reported to the parent
        results.put(Fatal.of(e))
        return
    results.put(Ready(os.getpid()))
    from toho_core.scene import Scene
    from toho_core.variant import Variant
    while True:
        req = requests.get()
        if isinstance(req, Quit):
            return
        assert isinstance(req, GenerateRequest), req
        last = [0.0]

        def progress(frac: float, stage: str = "", job: int = req.job, last: list = last) -> None:
            now = time.monotonic()
            if now - last[0] > 0.05 or frac >= 1.0:
                last[0] = now
                results.put(Progress(job, float(frac), str(stage)))
        try:
            scene = Scene.from_dict(req.scene)
            variants = [Variant.from_dict(d) for d in req.variants]
            inters = regenerate(pipe, scene, variants, progress=progress, cancel=cancel)
            results.put(Done(req.job, [lean(i) for i in inters]))
        except BaseException as e:  # noqa: BLE001 - reported to the parent
            if isinstance(e, Cancelled) or cancel.is_set():
                e = Cancelled(str(e) or "generation cancelled")
            else:
                traceback.print_exc()
            results.put(Failed.of(req.job, e))


class GenerationProcess:
    """The child process and a reader thread that hands its messages to ``on_message``
    (called on the reader thread: the Qt side re-emits them as queued signals)."""

    def __init__(self, recipe: Recipe, on_message: Callable[[Message], None], threads: int = 1) -> None:
        ctx = mp.get_context("spawn")  # no fork of a process with Qt and GL state
        self.requests = ctx.Queue()
        self.results = ctx.Queue()
        self.cancel_event = ctx.Event()
        main = threading.current_thread() is threading.main_thread()
        self.proc = ctx.Process(target=_child, args=(recipe, self.requests, self.results, self.cancel_event,
                                                     threads, os.getpid(), main),
                                daemon=True, name="toho-generate")
        self.on_message = on_message
        self.proc.start()
        self._reader = threading.Thread(target=self._read, daemon=True, name="toho-generate-reader")
        self._reader.start()

    def _read(self) -> None:
        while True:
            try:
                msg = self.results.get(timeout=0.5)
            except Exception:  # noqa: BLE001 - queue.Empty, or the queue closed at shutdown
                if not self.proc.is_alive():
                    if self.proc.exitcode not in (0, None):
                        self.on_message(Fatal("other", f"the generation process exited (code {self.proc.exitcode})"))
                    return
                continue
            if msg is None:
                return
            self.on_message(msg)

    def submit(self, request: GenerateRequest) -> None:
        self.cancel_event.clear()  # only called while no job runs: no race with the child
        self.requests.put(request)

    def cancel(self) -> None:
        self.cancel_event.set()

    def shutdown(self, timeout_s: float = 3.0) -> None:
        self.cancel_event.set()
        try:
            self.requests.put(Quit())
        except Exception:  # noqa: BLE001
            pass
        self.proc.join(timeout_s)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(1.0)
        try:
            self.results.put(None)  # wake the reader
        except Exception:  # noqa: BLE001
            pass

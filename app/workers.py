"""Long work off the UI thread: loading the pipeline, generating variants, exporting, baking frames.

Jobs run on QThreadPools; results come back through Qt signals (queued onto the UI thread) and are
written into the document there. Every job can be cancelled (a ``threading.Event`` the core checks).
Headless (Qt-core): the generator is tested without a window.
"""

from __future__ import annotations

import copy
import sys
import threading
import time
import traceback
from typing import Any, Callable

from PySide6.QtCore import QObject, QRunnable, QThreadPool, QTimer, Signal

from toho_core.errors import InputError, user_message

from .model.document import Document


def _is_cancel(exc: BaseException, event: threading.Event) -> bool:
    return type(exc).__name__ in ("Cancelled", "CancelledError") or event.is_set()


def configure_torch_threads() -> int:
    """One intra-op thread (``TOHO_STUDIO_THREADS`` to change): on a few shared cores, OpenMP
    threads of the UI thread and the worker spin against each other and a 1 ms network call can
    take 80 ms; one thread each keeps the UI responsive."""
    import os

    import torch
    n = max(1, int(os.environ.get("TOHO_STUDIO_THREADS", "1")))
    torch.set_num_threads(n)
    return n


BACKGROUND_NICE = 10
ARRIVAL_GAP_MS = 30   # between two generated variants taken into the document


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


class _Task(QRunnable):
    """Background work on a pool thread, at a lower CPU priority than the UI thread."""

    def __init__(self, fn: Callable[[], None]) -> None:
        super().__init__()
        self.fn = fn
        self.setAutoDelete(True)

    def run(self) -> None:
        lower_priority()
        self.fn()


class PipelineHost(QObject):
    """Loads the pipeline once on a worker thread; ``when_ready`` runs callbacks after it loads."""

    ready = Signal()
    failed = Signal(str)
    reloaded = Signal()
    _done = Signal(object, str)

    def __init__(self, loader: Callable[[], Any] | None = None, parent: QObject | None = None) -> None:
        """``loader`` builds the pipeline; a ``genproc.Recipe`` (picklable) also lets the
        generator run the networks in a child process."""
        super().__init__(parent)
        self.loader = loader or default_loader()
        self.pipeline: Any = None
        self.error: str = ""
        self.loading = False
        self._waiting: list[Callable[[Any], None]] = []
        self._done.connect(self._on_done)
        self.pool = QThreadPool(self)
        self.pool.setMaxThreadCount(1)

    def start(self) -> None:
        if self.pipeline is not None or self.loading:
            return
        self.loading, self.error = True, ""

        def work() -> None:
            try:
                p = self.loader()
                self._done.emit(p, "")
            except BaseException as e:  # noqa: BLE001 - reported to the user
                self._done.emit(None, user_message(e))
        self.pool.start(_Task(work))

    def set_loader(self, loader: Callable[[], Any]) -> None:
        """Use another loader (e.g. a new SMPL-X directory); the next ``start`` reloads."""
        self.loader, self.pipeline = loader, None
        self.reloaded.emit()

    @property
    def recipe(self) -> Any:
        from .genproc import Recipe
        return self.loader if isinstance(self.loader, Recipe) else None

    def _on_done(self, pipe: Any, err: str) -> None:
        self.loading = False
        if pipe is None:
            self.error = err
            self._waiting.clear()
            self.failed.emit(err)
            return
        self.pipeline = pipe
        waiting, self._waiting = self._waiting, []
        self.ready.emit()
        for cb in waiting:
            cb(pipe)

    def when_ready(self, cb: Callable[[Any], None]) -> None:
        if self.pipeline is not None:
            cb(self.pipeline)
        else:
            self._waiting.append(cb)
            self.start()

    def wait(self, timeout_s: float = 120.0) -> bool:
        return self.pool.waitForDone(int(timeout_s * 1000))


def default_loader(weights_dir: str | None = None, smplx_dir: str | None = None) -> Callable[[], Any]:
    """The bundled pipeline, as a picklable recipe (so generation can run in a child process)."""
    from .genproc import Recipe
    return Recipe("app.genproc", "load_pipeline", (weights_dir, smplx_dir))


class Generator(QObject):
    """Samples variant specs and generates their motions one after another on a worker thread."""

    progress = Signal(float, str)       # overall fraction, text
    busyChanged = Signal(bool)
    variantDone = Signal(str)
    variantFailed = Signal(str, str)    # uid, message
    allDone = Signal()
    _progress = Signal(str, str, float, str)  # uid, key, fraction, stage (from the worker)
    _result = Signal(str, str, object, str)   # uid, key, interaction | None, error ("" = ok, "cancel")

    _proc_msg = Signal(object)                # a message from the generation process

    def __init__(self, doc: Document, host: PipelineHost, parent: QObject | None = None,
                 use_process: bool = True) -> None:
        """``use_process``: run the networks in a child process when the host has a recipe
        (else, or if the process fails, on a worker thread)."""
        super().__init__(parent)
        self.doc, self.host = doc, host
        self.use_process = use_process
        self.proc: Any = None
        self._proc_ready = False
        self._pqueue: list[tuple[int, dict, list, threading.Event]] = []
        self._prunning: tuple[int, list, threading.Event] | None = None
        self._job_ids = iter(range(1, 1 << 62))
        self.batches: list[int] = []          # sizes of the batches sent to the networks
        self._decode_turn = 0                 # bumps per scene edit (ghost decodes of older edits stop)
        self._proc_msg.connect(self._on_proc_msg)
        host.ready.connect(self._ensure_process)
        host.reloaded.connect(self._stop_process)
        self.pool = QThreadPool(self)
        self.pool.setMaxThreadCount(1)
        self._jobs: dict[str, tuple[str, threading.Event]] = {}  # uid -> (key, cancel)
        self._total = 0
        self._finished = 0
        self._fractions: dict[str, float] = {}
        self._last_emit = 0.0
        self._progress.connect(self._on_progress)
        self._result.connect(self._on_result)
        doc.sceneChanged.connect(self._scene_changed)

    # ---------------------------------------------------------------- public
    @property
    def busy(self) -> bool:
        return bool(self._jobs)

    def sample(self, k: int, seed: int | None = None, generate: bool = True) -> None:
        """Draw ``k`` variant specs (cheap) and generate them; runs once the pipeline is loaded."""
        if not 1 <= int(k) <= 16:
            raise InputError(f"sample 1..16 variants at once, not {k}")

        def go(pipe: Any) -> None:
            s = self.doc.sample_seed if seed is None else int(seed)
            try:
                specs = pipe.sample_variants(copy.deepcopy(self.doc.scene), int(k), s)
            except Exception as e:  # noqa: BLE001
                self.variantFailed.emit("", user_message(e))
                return
            self.doc.sample_seed = s + int(k)
            uids = self.doc.add_variants(list(specs))
            if generate:  # next turn: the new cards and ghosts get drawn before the job is sent
                QTimer.singleShot(1, lambda: self.generate(uids))
        self.host.when_ready(go)

    def reroll(self, uid: str) -> None:
        """Give a variant a new seed/latent (new final pose) and regenerate it."""
        def go(pipe: Any) -> None:
            s = self.doc.sample_seed
            self.doc.sample_seed += 1
            try:
                spec = pipe.sample_variants(copy.deepcopy(self.doc.scene), 1, s)[0]
            except Exception as e:  # noqa: BLE001
                self.variantFailed.emit(uid, user_message(e))
                return
            self.doc.reroll_variant(uid, spec)
            self.generate([uid])
        self.host.when_ready(go)

    def generate(self, uids: list[str] | None = None) -> None:
        """Queue generation of ``uids`` (default: every visible variant without a current motion)."""
        def go(_pipe: Any) -> None:
            todo = self.doc.needs_generation() if uids is None else list(uids)
            if uids is not None:  # asked for by name: an unusable saved plan is replaced on purpose
                for uid in todo:
                    if "plan_error" in self.doc.rt(uid).extra:
                        self.doc.clear_plan_error(uid)
            cur = self.doc.current_uid
            if uids is None and cur in todo and len(todo) > 1:
                todo.remove(cur)      # the variant on screen first (an opened file shows in ~0.1 s)
                self._submit([cur])
            self._submit(todo)
        self.host.when_ready(go)

    def cancel(self) -> None:
        """Cancel every queued and running job (the running one stops at its next check)."""
        for uid, (key, ev) in list(self._jobs.items()):
            ev.set()
        if self.proc is not None and self._prunning is not None:
            self.proc.cancel()
        queued, self._pqueue = self._pqueue, []
        self._end([batch for _job, _scene, batch, _ev in queued])

    def wait(self, timeout_s: float = 300.0) -> bool:
        return self.pool.waitForDone(int(timeout_s * 1000))

    def shutdown(self) -> None:
        self.cancel()
        self.wait(30)
        self._stop_process()

    # ---------------------------------------------------------------- child process
    @property
    def process_mode(self) -> bool:
        return self.proc is not None and self._proc_ready

    def _ensure_process(self) -> None:
        recipe = self.host.recipe
        if not self.use_process or recipe is None or self.proc is not None:
            return
        from .genproc import GenerationProcess
        try:
            self.proc = GenerationProcess(recipe, self._proc_msg.emit, threads=1)
        except Exception:  # noqa: BLE001 - e.g. no multiprocessing here: threads will do
            traceback.print_exc()
            self.proc = None

    def _stop_process(self) -> None:
        proc, self.proc, self._proc_ready = self.proc, None, False
        if proc is not None:
            proc.shutdown()
        running, self._prunning = self._prunning, None
        pending, self._pqueue = self._pqueue, []
        self._end(([running[1]] if running else []) + [b[2] for b in pending])

    def _end(self, batches: list[list], err: str = "cancel") -> None:
        """Every variant of ``batches`` ends without a motion: cancelled, or ``err``."""
        for batch in batches:
            for uid, key, _ in batch:
                self._on_result(uid, key, None, err)

    def _on_proc_msg(self, msg: tuple) -> None:
        kind = msg[0]
        if kind == "ready":
            self._proc_ready = True
            self._pump()
        elif kind == "fatal":
            # the process could not build the pipeline or died: finish the work on threads
            self.proc, self._proc_ready = None, False
            running, self._prunning = self._prunning, None
            pending, self._pqueue = self._pqueue, []
            for batch, ev in ([(running[1], running[2])] if running else []) + [(b[2], b[3]) for b in pending]:
                self._run_thread(batch, ev, copy.deepcopy(self.doc.scene))
        elif self._prunning is not None and msg[1] == self._prunning[0]:
            job, batch, ev = self._prunning
            if kind == "progress":
                for uid, key, _ in batch:
                    self._on_progress(uid, key, msg[2], msg[3])
                return
            self._prunning = None
            if kind == "done":
                # one variant per event-loop turn: the UI breathes between them
                items = list(zip(batch, msg[2]))

                def next_one() -> None:
                    from .genproc import rebuild
                    (uid, key, _), fields = items.pop(0)
                    try:
                        inter = rebuild(fields, self.host.pipeline)
                    except Exception as e:  # noqa: BLE001
                        self._on_result(uid, key, None, user_message(e))
                    else:
                        self._on_result(uid, key, None if ev.is_set() else inter,
                                        "cancel" if ev.is_set() else "")
                    if items:  # a pause between arrivals: input and timers get a turn
                        QTimer.singleShot(ARRIVAL_GAP_MS, next_one)
                    else:
                        self._pump()
                next_one()
                return
            elif kind == "error":
                self._end([batch], "cancel" if msg[3] else msg[2])
            self._pump()

    def _pump(self) -> None:
        if not self.process_mode or self._prunning is not None:
            return
        while self._pqueue:
            job, scene_d, batch, ev = self._pqueue.pop(0)
            if ev.is_set():
                self._end([batch])
                continue
            self._prunning = (job, batch, ev)
            self.proc.submit(job, scene_d, [variant.to_dict() for _, _, variant in batch])
            return

    # ---------------------------------------------------------------- internals
    DECODE_PER_TURN = 4   # ghost poses decoded per event-loop turn (~2 ms each on the UI thread)

    def _scene_changed(self, *_: Any) -> None:
        """Re-decode sampled variants' final poses for the edited scene (sampler only: cheap).
        The first few now, the rest a few per event-loop turn: a scene with many variants (an
        opened file) must not hold the UI for all of them at once."""
        pipe = self.host.pipeline
        if pipe is None or not hasattr(pipe, "decode_variant"):
            return
        scene = copy.deepcopy(self.doc.scene)
        todo = []
        for v in self.doc.variants:
            if v.pinned or v.latent is None or v.status == "discarded":
                continue
            if v.plan is not None and v.plan.fits(scene, v):
                # a plan made for this scene holds what the latent decodes to: no network call
                self.doc.set_decoded_pose(v.uid, list(v.plan.final_obj_pose))
            else:
                todo.append(v.uid)
        self._decode_turn += 1   # a newer edit supersedes the decodes still queued
        self._decode(pipe, scene, todo, self._decode_turn)

    def _decode(self, pipe: Any, scene: Any, uids: list[str], turn: int) -> None:
        if turn != self._decode_turn or not uids:
            return
        now, later = uids[:self.DECODE_PER_TURN], uids[self.DECODE_PER_TURN:]
        vs = [v for v in (self.doc.variant(u) for u in now) if v is not None and v.latent]
        try:  # one condition for all, each latent decoded on its own
            poses = pipe.decode_variants(scene, [v.latent for v in vs]) \
                if hasattr(pipe, "decode_variants") else [pipe.decode_variant(scene, v.latent) for v in vs]
        except Exception:  # noqa: BLE001 - an unreachable scene is reported when generating
            return
        for v, pose in zip(vs, poses):
            self.doc.set_decoded_pose(v.uid, pose)
        if later:
            # 1 ms: a zero timer would run in this same pass (see Viewport.schedule)
            QTimer.singleShot(1, lambda: self._decode(pipe, scene, later, turn))

    def _job_variant(self, uid: str, v: Any) -> Any:
        """The variant to hand the pipeline (``Document.job_variant``: its plan when it is still
        valid), or None when its plan was made with another body (the variant is marked failed
        with the reason; regenerating it on purpose clears that)."""
        from toho_core.variant import PlanError
        try:
            return self.doc.job_variant(v)
        except PlanError as e:
            self.doc.set_plan_error(uid, str(e))
            self.variantFailed.emit(uid, str(e))
            return None

    def _submit(self, uids: list[str]) -> None:
        """One job for ``uids`` through ``generate_variants``: each variant rebuilt from its plan or
        planned anew (a variant's result never depends on the others in its job)."""
        batch: list[tuple[str, str, Any]] = []
        ev = threading.Event()
        for uid in uids:
            v = self.doc.variant(uid)
            if v is None:
                continue
            key = self.doc.motion_key(v)
            if uid in self._jobs:
                old_key, old_ev = self._jobs[uid]
                if old_key == key:
                    continue
                old_ev.set()  # a job for an outdated scene: stop it, queue the new one
            cached = self.doc.cache.get(key)
            if cached is not None:
                self.doc.store_motion(uid, key, cached)
                continue
            jv = self._job_variant(uid, v)
            if jv is not None:
                batch.append((uid, key, jv))
        if not batch:
            return
        if self._total == self._finished:
            self._total = self._finished = 0
            self._fractions.clear()
        was_idle = not self._jobs
        for uid, key, _ in batch:
            self._jobs[uid] = (key, ev)
            self._total += 1
            self._fractions[uid] = 0.0
            self.doc.set_job_state(uid, key, "queued")
        if was_idle:
            self.busyChanged.emit(True)
        self.batches.append(len(batch))
        scene = copy.deepcopy(self.doc.scene)
        if self.proc is not None:  # the child process (queued until it has loaded)
            self._pqueue.append((next(self._job_ids), scene.to_dict(), batch, ev))
            self._pump()
            return
        self._run_thread(batch, ev, scene)

    def _run_thread(self, batch: list, ev: threading.Event, scene: Any) -> None:
        pipe = self.host.pipeline

        def fail_all(err: str) -> None:
            for uid, key, _ in batch:
                self._result.emit(uid, key, None, err)

        def work() -> None:
            if ev.is_set():
                return fail_all("cancel")
            try:
                def cb_all(fraction: float, stage: str = "") -> None:
                    for uid, key, _ in batch:
                        self._progress.emit(uid, key, float(fraction), str(stage))
                inters = pipe.generate_variants(scene, [b[2] for b in batch], progress=cb_all, cancel=ev)
                if ev.is_set():
                    return fail_all("cancel")
                for (uid, key, _), inter in zip(batch, inters):
                    self._result.emit(uid, key, inter, "")
            except BaseException as e:  # noqa: BLE001 - reported per variant
                if _is_cancel(e, ev):
                    return fail_all("cancel")
                traceback.print_exc()
                fail_all(user_message(e))
        self.pool.start(_Task(work))

    def _on_progress(self, uid: str, key: str, fraction: float, stage: str) -> None:
        job = self._jobs.get(uid)
        if job is None or job[0] != key:
            return
        self._fractions[uid] = fraction
        self.doc.set_job_state(uid, key, "generating", fraction, stage)
        now = time.monotonic()
        if now - self._last_emit > 0.05 or fraction >= 1.0:
            self._last_emit = now
            self._emit_overall(stage)

    def _emit_overall(self, stage: str) -> None:
        if self._total == 0:
            return
        running = sum(f for u, f in self._fractions.items() if u in self._jobs)
        frac = (self._finished + running) / self._total
        n = self._total
        self.progress.emit(min(frac, 1.0), f"Generating {n} variant{'s' if n > 1 else ''}: {stage}")

    def _on_result(self, uid: str, key: str, inter: Any, err: str) -> None:
        job = self._jobs.get(uid)
        mine = job is not None and job[0] == key
        if mine:
            del self._jobs[uid]
            self._finished += 1
        if inter is not None:
            self.doc.store_motion(uid, key, inter)
            if mine:
                self.variantDone.emit(uid)
        elif err == "cancel":
            v = self.doc.variant(uid)
            if mine and v is not None:
                self.doc.set_job_state(uid, key, "empty")
        else:
            self.doc.set_job_state(uid, key, "failed", error=err)
            self.variantFailed.emit(uid, err)
        self._emit_overall("")
        if not self._jobs:
            self._total = self._finished = 0
            self.busyChanged.emit(False)
            self.allDone.emit()


def _emit(signal, *args) -> None:
    """Emit from a worker thread; if the receiving object is gone (window closed), drop it."""
    try:
        signal.emit(*args)
    except RuntimeError:  # "Signal source has been deleted": nobody is left to tell
        pass


class Analyzer(QObject):
    """Contact flags, penetration and figures of the displayed takes, computed on a worker thread
    (a full render with the contact pass, ``Interaction.metrics`` and the quality suite's
    headline), newest request first; while a
    live edit runs, it waits for the edit to end."""

    _done = Signal(str, object, object, object, object)  # uid, key, contact, penetration, metrics

    def __init__(self, doc: Document, delay_ms: int = 150, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.pool = QThreadPool(self)
        self.pool.setMaxThreadCount(1)
        self._running: tuple[str, tuple] | None = None
        self.enabled = True
        self._held = False            # generation running: analysis waits (``hold``)
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(delay_ms)
        self._timer.timeout.connect(self._kick)
        self._done.connect(self._on_done)
        doc.takeChanged.connect(self._request)
        doc.variantStateChanged.connect(self._request)
        doc.liveEnded.connect(self._timer.start)

    def _request(self, uid: str) -> None:
        if self.enabled:
            self._timer.start()

    def hold(self, on: bool) -> None:
        """While generation runs (``Generator.busyChanged``), analysis waits: arriving motions are
        taken in on the UI thread, and a concurrent analysis (the quality suite's numpy work holds
        the GIL in slices) stretched the UI's worst gap past 100 ms in the soak."""
        self._held = bool(on)
        if not on:
            self._timer.start()

    def _kick(self) -> None:
        if self.doc.live or self._running is not None or self._held:
            return
        doc = self.doc
        order = [doc.current_uid] + [v.uid for v in doc.visible_variants()]
        for uid in order:
            if uid and doc.rt(uid).state == "ready" and doc.analysis_pending(uid):
                self._start(uid)
                return

    def _start(self, uid: str) -> None:
        doc = self.doc
        doc.take(uid)  # the displayed take exists at the current key
        rt = doc.rt(uid)
        key, inter = rt.take_key, rt.interaction
        n, fps = doc.n_frames, doc.fps
        timing = type(doc.timing).from_dict(doc.timing.to_dict())
        scene = copy.deepcopy(doc.scene)
        self._running = (uid, key)

        def work() -> None:
            try:
                full = inter.render(n_frames=n, timing=timing, fps=fps)
                m = dict(inter.metrics(full))
                if hasattr(inter, "body"):   # the quality suite's headline (what a viewer sees)
                    from toho_core.quality import QualityConfig, evaluate_take
                    m["quality"] = evaluate_take(full, inter.body, scene,
                                                 config=QualityConfig(per_frame=False))["headline"]
            except Exception as e:  # noqa: BLE001 - figures are informative; report in the panel
                traceback.print_exc()
                _emit(self._done, uid, key, None, None, {"error": user_message(e)})
                return
            _emit(self._done, uid, key, full.contact, full.penetration, m)
        self.pool.start(_Task(work))

    def _on_done(self, uid: str, key: Any, contact: Any, pen: Any, metrics: Any) -> None:
        self._running = None
        self.doc.set_analysis(uid, key, contact, pen, metrics)
        self._kick()

    def wait(self, timeout_s: float = 60.0) -> bool:
        return self.pool.waitForDone(int(timeout_s * 1000))


class ExportJob(QObject):
    """Runs ``toho_core.export.export_take`` on a worker thread with progress."""

    progress = Signal(float, str)
    finished = Signal(str)   # path
    failed = Signal(str)     # message

    def __init__(self, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.pool = QThreadPool(self)
        self.pool.setMaxThreadCount(1)
        self.running = False

    def start(self, takes: list[Any], path: str, fmt: str, options: dict, exporter: Callable | None = None) -> None:
        """Export on the worker; ``exporter`` (default ``export_take``) takes its arguments."""
        if exporter is None:
            from toho_core.export import export_take as exporter
        kwargs = dict(options, progress=lambda f, stage="": self.progress.emit(float(f), str(stage)))
        self.running = True

        def work() -> None:
            # ``running`` drops before the signal: a listener that starts the next export on
            # ``failed``/``finished`` must not find this job still marked running (it was ignored)
            try:
                self.progress.emit(0.0, "exporting")
                out = exporter(takes, path, format=fmt, **kwargs)
                self.progress.emit(1.0, "done")
                if isinstance(out, (list, tuple)):
                    out = ", ".join(str(p) for p in out)
            except BaseException as e:  # noqa: BLE001
                self.running = False
                self.failed.emit(user_message(e))
                return
            self.running = False
            self.finished.emit(str(out) if out else path)
        self.pool.start(_Task(work))


class FrameBaker(QObject):
    """Skins all frames of a FrameSource in the background (latest request wins)."""

    baked = Signal(object)

    def __init__(self, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.pool = QThreadPool(self)
        self.pool.setMaxThreadCount(1)
        self._current: Any = None

    def bake(self, source: Any) -> None:
        if self._current is not None and self._current is not source:
            self._current.cancelled = True
        self._current = source

        def work() -> None:
            try:
                if source.bake_all():
                    self.baked.emit(source)
            except Exception:  # noqa: BLE001 - display cache only; frames are skinned on demand
                traceback.print_exc()
        self.pool.start(_Task(work))

    def cancel(self) -> None:
        if self._current is not None:
            self._current.cancelled = True

"""Long work off the UI thread: loading the pipeline, generating variants, exporting, baking frames.

Jobs run on QThreadPools (generation: a worker thread or the generation process, ``app.backends``);
results come back through Qt signals (queued onto the UI thread) as typed messages
(``app.messages``) and are written into the document there. Every job can be cancelled (a
``threading.Event`` the core checks; a cancel ends with ``toho_core.errors.Cancelled``).
Headless (Qt-core): the generator is tested without a window.
"""

from __future__ import annotations

import copy
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

from PySide6.QtCore import QObject, QThreadPool, QTimer, Signal

from toho_core.errors import Cancelled, InputError, user_message

from .backends import GenerationBackend, ProcessBackend, ThreadBackend
from .messages import Done, Failed, Fatal, Job, JobItem, Message, Progress
from .pipeline_api import GenerationPipeline
from .qt.document import Document
from .threads import Task, emit_safely, wait_off_ui


def configure_torch_threads() -> int:
    """One intra-op thread (``TOHO_STUDIO_THREADS`` to change): on a few shared cores, OpenMP
    threads of the UI thread and the worker spin against each other and a 1 ms network call can
    take 80 ms; one thread each keeps the UI responsive."""
    import os

    import torch
    n = max(1, int(os.environ.get("TOHO_STUDIO_THREADS", "1")))
    torch.set_num_threads(n)
    return n


ARRIVAL_GAP_MS = 30   # between two generated variants taken into the document
SAVE_BAKE_MIN = 2     # stale takes a save bakes on a worker thread (one is quick on the UI thread)


def bake_stale_takes(doc: Document) -> int:
    """Bake, on a worker thread, the takes a save fingerprints that nobody displayed at the
    current timing (a re-timing re-bakes only the shown ones; at ~10 ms each, twelve of them
    on the UI thread would hold it over 100 ms). Returns how many takes were kept; anything it
    could not bake (an error, a motion that changed meanwhile) is left to the save itself."""
    jobs = doc.stale_takes()
    if len(jobs) < SAVE_BAKE_MIN:
        return 0
    key, args = doc.take_key(), doc.bake_args()
    baked: list[tuple[str, Any, Any]] = []

    def work() -> None:
        try:
            for uid, inter in jobs:
                baked.append((uid, inter, inter.render(**args)))
        except Exception:  # noqa: BLE001 - the save renders what is missing itself
            traceback.print_exc()

    wait_off_ui(work, "toho-save-bake")
    return sum(doc.put_take(uid, key, take, inter) for uid, inter, take in baked)


class PipelineHost(QObject):
    """Loads the pipeline once on a worker thread; ``when_ready`` runs callbacks after it loads."""

    ready = Signal()
    failed = Signal(str)      # the message to show; ``failure`` holds the error itself
    reloaded = Signal()
    _done = Signal(object, object)   # pipeline | None, error | None

    def __init__(self, loader: Callable[[], Any] | None = None, parent: QObject | None = None) -> None:
        """``loader`` builds the pipeline; a ``genproc.Recipe`` (picklable) also lets the
        generator run the networks in a child process."""
        super().__init__(parent)
        self.loader = loader or default_loader()
        self.pipeline: GenerationPipeline | None = None
        self.error: str = ""
        self.failure: BaseException | None = None   # why the last load failed (isinstance it)
        self.loading = False
        self._waiting: list[Callable[[GenerationPipeline], None]] = []
        self._done.connect(self._on_done)
        self.pool = QThreadPool(self)
        self.pool.setMaxThreadCount(1)

    def start(self) -> None:
        if self.pipeline is not None or self.loading:
            return
        self.loading, self.error, self.failure = True, "", None

        def work() -> None:
            try:
                p = self.loader()
                self._done.emit(p, None)
            except BaseException as e:  # noqa: BLE001 - reported to the user
                self._done.emit(None, e)
        self.pool.start(Task(work))

    def set_loader(self, loader: Callable[[], Any]) -> None:
        """Use another loader (e.g. a new SMPL-X directory); the next ``start`` reloads."""
        self.loader, self.pipeline = loader, None
        self.reloaded.emit()

    @property
    def recipe(self) -> Any:
        from .genproc import Recipe
        return self.loader if isinstance(self.loader, Recipe) else None

    def _on_done(self, pipe: Any, exc: BaseException | None) -> None:
        self.loading = False
        if pipe is None:
            self.failure = exc
            self.error = user_message(exc) if exc is not None else "the pipeline did not load"
            self._waiting.clear()
            self.failed.emit(self.error)
            return
        self.pipeline = pipe
        waiting, self._waiting = self._waiting, []
        self.ready.emit()
        for cb in waiting:
            cb(pipe)

    def when_ready(self, cb: Callable[[GenerationPipeline], None]) -> None:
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
    """Samples variant specs and generates their motions one job after another, on a backend:
    the generation process when the host has a recipe (``use_process``), else (or once the
    process fails) a worker thread. Keeps the books: which variant waits for which job, the
    overall progress, and the document's job states."""

    progress = Signal(float, str)       # overall fraction, text
    busyChanged = Signal(bool)
    variantDone = Signal(str)
    variantFailed = Signal(str, str)    # uid, message
    allDone = Signal()
    _proc_msg = Signal(object)          # each message of the generation process, once handled (bench waits on it)

    def __init__(self, doc: Document, host: PipelineHost, parent: QObject | None = None,
                 use_process: bool = True) -> None:
        """``use_process``: run the networks in a child process when the host has a recipe
        (else, or if the process fails, on a worker thread)."""
        super().__init__(parent)
        self.doc, self.host = doc, host
        self.use_process = use_process
        self.threads = ThreadBackend(lambda: self.host.pipeline, self._on_message, self)
        self.process: ProcessBackend | None = None
        self._job_ids = iter(range(1, 1 << 62))
        self._running: dict[int, Job] = {}     # job id -> job, until its last variant is taken in
        self.batches: list[int] = []          # sizes of the batches sent to the networks
        self._decode_turn = 0                 # bumps per scene edit (ghost decodes of older edits stop)
        host.ready.connect(self._ensure_process)
        host.reloaded.connect(self._stop_process)
        self._jobs: dict[str, tuple[str, threading.Event]] = {}  # uid -> (key, cancel)
        self._total = 0
        self._finished = 0
        self._fractions: dict[str, float] = {}
        self._last_emit = 0.0
        doc.sceneChanged.connect(self._scene_changed)

    # ---------------------------------------------------------------- public
    @property
    def busy(self) -> bool:
        return bool(self._jobs)

    @property
    def backend(self) -> GenerationBackend:
        return self.process if self.process is not None else self.threads

    @property
    def process_mode(self) -> bool:
        """True once the generation process has loaded and takes the jobs."""
        return self.process is not None and self.process.ready

    @property
    def proc(self) -> Any:
        """The generation process (``genproc.GenerationProcess``), or None."""
        return self.process.proc if self.process is not None else None

    def sample(self, k: int, seed: int | None = None, generate: bool = True) -> None:
        """Draw ``k`` variant specs (cheap) and generate them; runs once the pipeline is loaded."""
        if not 1 <= int(k) <= 16:
            raise InputError(f"sample 1..16 variants at once, not {k}")

        def go(pipe: GenerationPipeline) -> None:
            s = self.doc.sample_seed if seed is None else int(seed)
            try:
                specs = pipe.sample_variants(copy.deepcopy(self.doc.scene), int(k), s)
            except Exception as e:  # noqa: BLE001
                self.variantFailed.emit("", user_message(e))
                return
            for v in specs:     # the grasp temperature is the variant's own (saved with it)
                v.temperature = self.doc.grasp_temperature
            self.doc.sample_seed = s + int(k)
            uids = self.doc.add_variants(list(specs))
            if generate:  # next turn: the new cards and ghosts get drawn before the job is sent
                QTimer.singleShot(1, lambda: self.generate(uids))
        self.host.when_ready(go)

    def reroll(self, uid: str) -> None:
        """Give a variant a new seed/latent (new final pose) and regenerate it."""
        def go(pipe: GenerationPipeline) -> None:
            s = self.doc.sample_seed
            self.doc.sample_seed += 1
            try:
                spec = pipe.sample_variants(copy.deepcopy(self.doc.scene), 1, s)[0]
            except Exception as e:  # noqa: BLE001
                self.variantFailed.emit(uid, user_message(e))
                return
            spec.temperature = self.doc.grasp_temperature
            self.doc.reroll_variant(uid, spec)
            self.generate([uid])
        self.host.when_ready(go)

    def generate(self, uids: list[str] | None = None) -> None:
        """Queue generation of ``uids`` (default: every visible variant without a current motion)."""
        def go(_pipe: GenerationPipeline) -> None:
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
        for _key, ev in list(self._jobs.values()):
            ev.set()
        self.backend.cancel()

    def wait(self, timeout_s: float = 300.0) -> bool:
        return self.threads.wait(timeout_s)

    def shutdown(self) -> None:
        self.cancel()
        self.wait(30)
        self._stop_process()

    # ---------------------------------------------------------------- the generation process
    def _ensure_process(self) -> None:
        recipe = self.host.recipe
        if not self.use_process or recipe is None or self.process is not None:
            return
        try:
            self.process = ProcessBackend(recipe, self._on_message, self)
        except Exception:  # noqa: BLE001 - e.g. no multiprocessing here: threads will do
            traceback.print_exc()
            self.process = None
            return
        self.process.handled.connect(self._proc_msg)

    def _stop_process(self) -> None:
        process, self.process = self.process, None
        if process is not None:
            process.shutdown()   # its unfinished jobs end as cancelled

    # ---------------------------------------------------------------- messages from the backends
    def _on_message(self, msg: Message) -> None:
        if isinstance(msg, Fatal):
            # the process could not build the pipeline or died: finish its work on threads
            process, self.process = self.process, None
            if process is not None:
                process.closed = True
                for job in process.take_jobs():
                    self.threads.submit(job)
            return
        job = self._running.get(getattr(msg, "job", -1))
        if job is None:
            return
        if isinstance(msg, Progress):
            for it in job.items:
                self._on_progress(it.uid, it.key, msg.fraction, msg.stage)
        elif isinstance(msg, Failed):
            del self._running[job.id]
            err = msg.error()
            self._end(job, "cancel" if isinstance(err, Cancelled) else user_message(err))
        elif isinstance(msg, Done):   # from the backend now in use (a closed one drops its messages)
            self._take_in(job, list(zip(job.items, msg.results)), self.backend)

    def _take_in(self, job: Job, items: list, backend: GenerationBackend) -> None:
        """One variant per event-loop turn, a pause between arrivals: input and timers get a turn."""
        it, result = items.pop(0)
        if job.cancel.is_set():
            self._on_result(it.uid, it.key, None, "cancel")
        else:
            try:
                inter = backend.result(result, self.host.pipeline)
            except Exception as e:  # noqa: BLE001
                self._on_result(it.uid, it.key, None, user_message(e))
            else:
                self._on_result(it.uid, it.key, inter, "")
        if items:
            QTimer.singleShot(ARRIVAL_GAP_MS, lambda: self._take_in(job, items, backend))
        else:
            self._running.pop(job.id, None)
            backend.resume()

    def _end(self, job: Job, err: str) -> None:
        """Every variant of ``job`` ends without a motion: cancelled (``"cancel"``), or ``err``."""
        for it in job.items:
            self._on_result(it.uid, it.key, None, err)

    # ---------------------------------------------------------------- internals
    DECODE_PER_TURN = 4   # ghost poses decoded per event-loop turn (~2 ms each on the UI thread)

    def _scene_changed(self, *_: Any) -> None:
        """Re-decode sampled variants' final poses for the edited scene (sampler only: cheap).
        The first few now, the rest a few per event-loop turn: a scene with many variants (an
        opened file) must not hold the UI for all of them at once."""
        pipe = self.host.pipeline
        if pipe is None:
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

    def _decode(self, pipe: GenerationPipeline, scene: Any, uids: list[str], turn: int) -> None:
        if turn != self._decode_turn or not uids:
            return
        now, later = uids[:self.DECODE_PER_TURN], uids[self.DECODE_PER_TURN:]
        vs = [v for v in (self.doc.variant(u) for u in now) if v is not None and v.latent]
        try:  # one condition for all, each latent decoded on its own
            poses = pipe.decode_variants(scene, [v.latent for v in vs])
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
        items: list[JobItem] = []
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
                items.append(JobItem(uid, key, jv))
        if not items:
            return
        if self._total == self._finished:
            self._total = self._finished = 0
            self._fractions.clear()
        was_idle = not self._jobs
        for it in items:
            self._jobs[it.uid] = (it.key, ev)
            self._total += 1
            self._fractions[it.uid] = 0.0
            self.doc.set_job_state(it.uid, it.key, "queued")
        if was_idle:
            self.busyChanged.emit(True)
        self.batches.append(len(items))
        job = Job(next(self._job_ids), copy.deepcopy(self.doc.scene), items, ev)
        self._running[job.id] = job
        self.backend.submit(job)   # the process queues it until it has loaded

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
        n, fps, plant = doc.n_frames, doc.fps, doc.plant_feet
        timing = type(doc.timing).from_dict(doc.timing.to_dict())
        scene = copy.deepcopy(doc.scene)
        self._running = (uid, key)

        def work() -> None:
            try:
                full = inter.render(n_frames=n, timing=timing, fps=fps, plant_feet=plant)
                m = dict(inter.metrics(full))
                # the quality suite's headline (what a viewer sees)
                from toho_core.quality import QualityConfig, evaluate_take
                m["quality"] = evaluate_take(full, inter.body, scene,
                                             config=QualityConfig(per_frame=False))["headline"]
            except Exception as e:  # noqa: BLE001 - figures are informative; report in the panel
                traceback.print_exc()
                emit_safely(self._done, uid, key, None, None, {"error": user_message(e)})
                return
            emit_safely(self._done, uid, key, full.contact, full.penetration, m)
        self.pool.start(Task(work))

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
        self.pool.start(Task(work))


class VideoJob(QObject):
    """Renders preview videos (``app.video``) in a child process (``app.videoproc``) with
    progress and cancel; the signals arrive on the UI thread."""

    progress = Signal(float, str)
    finished = Signal(str)    # the files written, ", "-joined
    failed = Signal(str)      # message
    cancelled = Signal()
    _message = Signal(object)

    def __init__(self, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self._message.connect(self._on_message)
        self._render: Any = None
        self._jobs = 0

    @property
    def running(self) -> bool:
        return self._render is not None

    def start(self, takes: list[Any], path: str, body: Any, options: Any, table: Any = None,
              task: str | None = None) -> None:
        """Render ``takes`` to ``path`` (``app.video.render_video``'s arguments) unless one runs."""
        if self._render is not None:
            return
        from .videoproc import VideoRender, VideoRequest
        self._jobs += 1
        req = VideoRequest(self._jobs, list(takes), str(path), body, options, table, task)
        self.progress.emit(0.0, "starting the renderer")
        try:
            self._render = VideoRender(req, lambda m: emit_safely(self._message, m))
        except Exception as e:  # noqa: BLE001 - no process could be started: say so
            self._render = None
            self.failed.emit(user_message(e))

    def cancel(self) -> None:
        if self._render is not None:
            self._render.cancel()

    def shutdown(self) -> None:
        """Cancel and wait (the dialog or the studio is closing)."""
        r, self._render = self._render, None
        if r is not None:
            r.shutdown()

    def _on_message(self, msg: Message) -> None:
        r = self._render
        if r is None or getattr(msg, "job", None) != r.job:
            return   # a render that was shut down
        if isinstance(msg, Progress):
            self.progress.emit(msg.fraction, msg.stage)
        elif isinstance(msg, Done):
            self._render = None
            self.finished.emit(", ".join(msg.results))
        elif isinstance(msg, Failed):
            self._render = None
            if isinstance(msg.error(), Cancelled):
                self.cancelled.emit()
            else:
                self.failed.emit(msg.message)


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
        self.pool.start(Task(work))

    def cancel(self) -> None:
        if self._current is not None:
            self._current.cancelled = True

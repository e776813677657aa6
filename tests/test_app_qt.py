"""Tests of the studio's Qt layer without a window: the document's events re-emitted as Qt
signals, undo/redo actions, the playback clock, the autosave timers, and the generator running
jobs off the UI thread (worker thread and generation process) with progress, cancel and typed
errors. They need a QApplication, so they are GUI tests (run under pytest-xvfb)."""

from __future__ import annotations

import threading

import pytest
from test_app_fakes import FakePipeline
from test_app_model import state

from app.model import files
from app.qt.autosave import Autosaver
from app.qt.document import Document
from app.workers import Generator, PipelineHost
from toho_core.errors import BodyLoadError, InputError
from toho_core.variant import Variant

pytestmark = pytest.mark.gui


@pytest.fixture
def doc(qapp, fixture_body):
    d = Document()
    d.set_body(fixture_body)
    return d


def _spec(seed: int) -> Variant:
    return Variant(seed=seed, latent=[0.1 * seed] * 16, final_obj_pose=[0.1, 1.1, -0.2, 0, 0, 0])


# ---------------------------------------------------------------- the adapter
def test_model_events_arrive_as_qt_signals_in_order(doc, qtbot):
    seen = []
    for name in ("sceneChanged", "variantsChanged", "currentVariantChanged", "variantStateChanged",
                 "takeChanged", "timingChanged", "framesChanged", "currentFrameChanged", "changed",
                 "undoIndexChanged", "cleanChanged"):
        getattr(doc, name).connect(lambda *a, n=name: seen.append((n,) + a))
    doc.set_task("pour")
    assert ("sceneChanged", "task") in seen and ("cleanChanged", False) in seen
    assert seen.index(("undoIndexChanged", 1)) > seen.index(("sceneChanged", "task"))
    seen.clear()
    (uid,) = doc.add_variants([_spec(1)])
    assert ("variantsChanged",) in seen and ("currentVariantChanged", uid) in seen
    seen.clear()
    doc.set_frames(n_frames=60)
    assert ("framesChanged",) in seen and ("currentFrameChanged", 0) not in seen
    seen.clear()
    doc.reset()
    names = [s[0] for s in seen]
    assert names.index("sceneChanged") < names.index("variantsChanged") < names.index("timingChanged") \
        < names.index("framesChanged") < names.index("currentVariantChanged") < names.index("currentFrameChanged")
    assert ("cleanChanged", True) in seen


def test_undo_and_redo_actions_follow_the_stack(doc, qtbot):
    from PySide6.QtCore import QObject
    owner = QObject()
    undo, redo = doc.undo_action(owner), doc.redo_action(owner)
    assert not undo.isEnabled() and undo.text() == "&Undo"
    doc.set_task("pour")
    assert undo.isEnabled() and undo.text() == "&Undo Task: pour" and not redo.isEnabled()
    undo.trigger()
    assert doc.scene.task == "drink" and redo.isEnabled() and redo.text() == "&Redo Task: pour"
    redo.trigger()
    assert doc.scene.task == "pour" and not redo.isEnabled()


def test_autosave_writes_once_per_change_and_a_save_removes_it(doc, tmp_path, fixture_body):
    rec = tmp_path / "recovery" / "autosave.toho.json"
    rec.parent.mkdir()
    saver = Autosaver(doc, interval_s=0.05, path=rec)
    assert not saver.autosave()  # nothing to save yet
    doc.set_task("offhand")
    uids = doc.add_variants([_spec(7)])
    doc.rename_variant(uids[0], "Keeper")
    assert saver.autosave() and rec.exists()
    assert not saver.autosave()  # unchanged since
    found = files.pending_recovery(rec)
    assert found is not None
    doc2 = Document()
    doc2.set_body(fixture_body)
    files.restore_recovery(doc2, found)
    assert state(doc2) == state(doc) and doc2.dirty
    # saving (the doc becomes clean) removes the recovery file
    files.save_document(doc, tmp_path / "saved.toho.json")
    assert not rec.exists() and files.pending_recovery(rec) is None


def test_autosave_timer_fires(doc, tmp_path, qtbot):
    rec = tmp_path / "a.toho.json"
    saver = Autosaver(doc, interval_s=0.05, path=rec)
    saver.start()
    doc.set_task("lift")
    with qtbot.waitSignal(saver.saved, timeout=5000):
        pass
    assert files.read_document_file(rec)["scene"]["task"] == "lift"
    saver.stop()


def test_autosave_follows_each_change_debounced(doc, tmp_path, qtbot):
    """Every undoable change reaches the recovery file ~debounce_s after the last one (not after
    the 60 s backstop); a burst of changes is one write."""
    rec = tmp_path / "a.toho.json"
    saver = Autosaver(doc, interval_s=3600, path=rec, debounce_s=0.1)
    saver.start()
    writes = []
    saver.saved.connect(writes.append)
    doc.set_task("pour")
    doc.set_beta(0, 0.5)
    doc.set_beta(0, 0.75)
    with qtbot.waitSignal(saver.saved, timeout=3000):
        pass
    qtbot.wait(300)
    assert len(writes) == 1 and files.read_document_file(rec)["scene"]["human"]["betas"][0] == 0.75
    doc.undo_stack.undo()                               # undo is a change too
    with qtbot.waitSignal(saver.saved, timeout=3000):
        pass
    assert files.read_document_file(rec)["scene"]["human"]["betas"][0] == 0.5
    saver.stop()


# ---------------------------------------------------------------- the playback clock
def test_playback_advances_and_loops(doc, qtbot):
    doc.set_frames(n_frames=10, fps=100)
    seen = []
    doc.currentFrameChanged.connect(seen.append)
    doc.play()
    qtbot.waitUntil(lambda: len(seen) > 0 and seen[-1] < max(seen), timeout=5000)  # wrapped around
    doc.pause()
    assert not doc.playing
    doc.set_loop(False)
    doc.set_frame(7)
    doc.play()
    qtbot.waitUntil(lambda: not doc.playing, timeout=5000)
    assert doc.frame == 9


# ---------------------------------------------------------------- generation (fake pipeline)
@pytest.fixture
def gen(doc, fixture_body):
    pipe = FakePipeline(fixture_body, delay=0.02)
    host = PipelineHost(loader=lambda: pipe)
    g = Generator(doc, host)
    g.fake = pipe
    yield g
    g.cancel()
    g.wait(10)


def test_sample_generates_every_variant(doc, gen, qtbot):
    with qtbot.waitSignal(gen.allDone, timeout=20000):
        gen.sample(3, seed=11)
    assert len(doc.variants) == 3
    assert all(doc.rt(v.uid).state == "ready" for v in doc.variants)
    take = doc.take(doc.variants[0].uid)
    assert take.n_frames == doc.n_frames and take.name == doc.variants[0].name
    assert doc.metrics(doc.variants[0].uid) is None          # figures come from the analysis worker
    m = doc.metrics(doc.variants[0].uid, wait=True)
    assert set(m) >= {"contact_ratio", "penetration_mean_m", "penetration_max_m", "skating_ratio"}
    # undo of the sampling removes the variants; redo brings them back with motions (cache)
    doc.undo_stack.undo()
    assert doc.variants == []
    doc.undo_stack.redo()
    assert all(doc.rt(v.uid).state == "ready" for v in doc.variants)


def test_scene_edit_outdates_and_undo_restores_from_cache(doc, gen, qtbot):
    with qtbot.waitSignal(gen.allDone, timeout=20000):
        gen.sample(2, seed=0)
    n_gen = len(gen.fake.generated)
    doc.set_task("lift")
    assert all(doc.rt(v.uid).state == "outdated" for v in doc.variants)
    assert doc.take(doc.variants[0].uid) is None
    doc.undo_stack.undo()
    assert all(doc.rt(v.uid).state == "ready" for v in doc.variants)
    assert len(gen.fake.generated) == n_gen  # no network re-run
    doc.undo_stack.redo()
    with qtbot.waitSignal(gen.allDone, timeout=20000):
        gen.generate()
    assert all(doc.rt(v.uid).state == "ready" for v in doc.variants)
    assert len(gen.fake.generated) == n_gen + 2


def test_retiming_renders_without_regenerating(doc, gen, qtbot):
    with qtbot.waitSignal(gen.allDone, timeout=20000):
        gen.sample(1, seed=3)
    uid = doc.variants[0].uid
    inter = doc.rt(uid).interaction
    t0 = doc.take(uid)
    n = len(gen.fake.generated)
    with qtbot.waitSignal(doc.takeChanged, timeout=1000):
        doc.apply_preset("slow-to-fast")
    t1 = doc.take(uid)
    assert t1 is not t0 and not (t1.transl == t0.transl).all()
    assert len(gen.fake.generated) == n and doc.rt(uid).interaction is inter
    assert doc.take(uid) is t1  # cached until the timing changes again


def test_cancel_stops_jobs(doc, gen, qtbot):
    gen.fake.gate = threading.Event()  # generation blocks until cancelled
    gen.sample(3, seed=1)
    qtbot.waitUntil(lambda: len(doc.variants) == 3 and gen.busy, timeout=10000)
    qtbot.waitUntil(lambda: any(doc.rt(v.uid).state == "generating" for v in doc.variants), timeout=10000)
    with qtbot.waitSignal(gen.allDone, timeout=10000):
        gen.cancel()
    assert all(doc.rt(v.uid).state == "empty" for v in doc.variants)
    assert gen.fake.generated == []
    gen.fake.gate = None
    with qtbot.waitSignal(gen.allDone, timeout=20000):
        gen.generate()
    assert all(doc.rt(v.uid).state == "ready" for v in doc.variants)


def test_failing_pipeline_load_is_reported(doc, qtbot):
    def boom():
        raise InputError("SMPL-X folder '/nope' has no SMPLX_NEUTRAL.npz")
    host = PipelineHost(loader=boom)
    with qtbot.waitSignal(host.failed, timeout=5000) as blocker:
        host.start()
    assert "SMPLX_NEUTRAL" in blocker.args[0]
    assert isinstance(host.failure, InputError) and not isinstance(host.failure, BodyLoadError)


def test_a_bad_smplx_folder_fails_the_default_loader_as_a_body_error(doc, qtbot, tmp_path):
    """The studio's recipe tells a body problem by its type (the window then offers the default
    body), not by words in the message."""
    from app.workers import default_loader
    host = PipelineHost(loader=default_loader(None, str(tmp_path / "no-smplx-here")))
    with qtbot.waitSignal(host.failed, timeout=60000):
        host.start()
    assert isinstance(host.failure, BodyLoadError), host.failure


def test_contact_and_figures_arrive_from_the_analysis_worker(doc, gen, qtbot, fixture_body):
    from test_app_fakes import tiny_real_pipeline

    from app.workers import Analyzer
    gen.host.pipeline = tiny_real_pipeline(fixture_body)
    an = Analyzer(doc, delay_ms=10)
    with qtbot.waitSignal(gen.allDone, timeout=60000):
        gen.sample(1, seed=2)
    uid = doc.variants[0].uid
    qtbot.waitUntil(lambda: not doc.analysis_pending(uid), timeout=30000)
    take = doc.take(uid)
    assert take.contact is not None and take.contact.shape == (doc.n_frames,)
    m0 = doc.metrics(uid)
    assert m0["frames"] == doc.n_frames
    # a live drag: the displayed take is re-rendered without the contact pass; figures wait
    doc.begin_live()
    i = doc.add_timing_point(0.5, 0.5)
    tok = doc.begin_drag()
    doc.move_timing_point(i, 0.5, 0.7, tok)
    preview = doc.take(uid)
    assert preview.contact is None and doc.metrics(uid) is None
    an._kick()                                   # the analyzer does not start mid-drag
    assert an._running is None and doc.take(uid).contact is None
    with qtbot.waitSignal(doc.analysisChanged, timeout=30000):
        doc.end_live()
    assert doc.take(uid) is preview and preview.contact is not None
    assert doc.metrics(uid) is not None
    an.wait(10)


def torch_equal(a, b) -> bool:
    import torch
    return bool(torch.equal(a, b))


def test_scene_edit_re_decodes_the_ghost_pose(doc, gen, qtbot):
    with qtbot.waitSignal(gen.allDone, timeout=20000):
        gen.sample(2, seed=4)
    uid = doc.variants[0].uid
    before = doc.final_pose(uid)
    doc.move_object_on_surface(0.2, 0.1)
    after = doc.final_pose(uid)
    assert after[0] == pytest.approx(before[0] + 0.2, abs=1e-6)   # the fake decodes relative to the object
    doc.undo_stack.undo()
    assert doc.final_pose(uid) == pytest.approx(before)


def test_real_pipeline_batches_variants(doc, qtbot, fixture_body):
    from test_app_fakes import tiny_real_pipeline
    pipe = tiny_real_pipeline(fixture_body)
    calls = []
    orig = pipe.generate_variants
    pipe.generate_variants = lambda *a, **k: calls.append(len(a[1])) or orig(*a, **k)
    g = Generator(doc, PipelineHost(loader=lambda: pipe))
    with qtbot.waitSignal(g.allDone, timeout=120000):
        g.sample(3, seed=0)
    assert calls == [3]
    assert all(doc.rt(v.uid).state == "ready" for v in doc.variants)
    t = [doc.take(v.uid) for v in doc.variants]
    assert not torch_equal(t[0].transl, t[1].transl)
    # a re-roll regenerates only that variant, with a new seed
    old = doc.variants[1].seed
    with qtbot.waitSignal(g.allDone, timeout=120000):
        g.reroll(doc.variants[1].uid)
    assert doc.variants[1].seed != old and doc.rt(doc.variants[1].uid).state == "ready"


def test_generation_process_matches_in_process_and_cancels(qapp, qtbot):
    """The child-process backend gives the same motions as running the pipeline here."""
    import torch

    from app.genproc import Recipe
    recipe = Recipe("test_app_fakes", "tiny_fixture_pipeline")
    doc = Document()
    host = PipelineHost(loader=recipe)
    g = Generator(doc, host)
    with qtbot.waitSignal(host.ready, timeout=60000):
        host.start()
    doc.set_body(host.pipeline.body)
    qtbot.waitUntil(lambda: g.process_mode, timeout=120000)
    with qtbot.waitSignal(g.allDone, timeout=120000):
        g.sample(2, seed=7)
    assert g.batches == [2] and all(doc.rt(v.uid).state == "ready" for v in doc.variants)
    local = host.pipeline.generate_variants(doc.scene, [v.without_plan() for v in doc.variants])
    for v, inter in zip(doc.variants, local):
        a, b = doc.take(v.uid), inter.render(n_frames=doc.n_frames, timing=doc.timing, fps=doc.fps)
        assert torch.allclose(a.pose, b.pose, atol=1e-5) and torch.allclose(a.obj_transl, b.obj_transl, atol=1e-5)
    # cancel a running job in the child
    doc.set_task("lift")
    with qtbot.waitSignal(g.allDone, timeout=60000):
        g.generate()
        qtbot.waitUntil(lambda: g.process.running is not None, timeout=10000)
        g.cancel()
    assert all(doc.rt(v.uid).state in ("empty", "ready") for v in doc.variants)
    g.shutdown()
    assert g.proc is None


def test_a_saved_scene_exports_what_the_document_shows(doc, qtbot, fixture_body, tmp_path, monkeypatch):
    """``toho export`` (core, no Qt) of a studio-saved file regenerates the takes the studio shows."""
    import warnings

    import torch
    from test_app_fakes import tiny_real_pipeline

    from toho_core.export import SceneMismatchWarning, load_takes
    from toho_core.pipeline import Pipeline
    pipe = tiny_real_pipeline(fixture_body)
    g = Generator(doc, PipelineHost(loader=lambda: pipe))
    with qtbot.waitSignal(g.allDone, timeout=120000):
        g.sample(2, seed=3)
    uids = [v.uid for v in doc.variants]
    doc.rename_variant(uids[1], "Späte Tasse")
    doc.set_chosen(uids[1])
    doc.apply_preset("ease-in-out")
    doc.set_frames(n_frames=33, fps=25)
    path = files.save_document(doc, tmp_path / "saved.toho.json")
    monkeypatch.setattr(Pipeline, "load", classmethod(lambda cls, *a, **k: pipe))
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneMismatchWarning)  # the saved fingerprints must match
        takes = load_takes(path, body=fixture_body, variant="all")
        (chosen,) = load_takes(path, body=fixture_body)
    assert [t.name for t in takes] == ["Variant 1", "Späte Tasse"] and chosen.name == "Späte Tasse"
    for uid, t in zip(uids, takes):
        shown = doc.take(uid)
        assert (t.n_frames, t.fps) == (shown.n_frames, shown.fps) == (33, 25.0)
        for k in ("pose", "transl", "obj_transl", "obj_rot"):
            torch.testing.assert_close(getattr(t, k), getattr(shown, k), atol=1e-5, rtol=0)


@pytest.mark.parametrize("in_process", [True, False])
def test_a_refused_job_keeps_its_error_type_on_either_backend(qapp, qtbot, in_process):
    """An InputError raised by generate_variants reaches the variant as itself (its own message,
    no type prefix), from the generation process as from the worker thread."""
    from test_app_fakes import REFUSAL

    from app.genproc import Recipe
    doc = Document()
    host = PipelineHost(loader=Recipe("test_app_fakes", "refusing_fixture_pipeline"))
    g = Generator(doc, host, use_process=in_process)
    with qtbot.waitSignal(host.ready, timeout=60000):
        host.start()
    doc.set_body(host.pipeline.body)
    if in_process:
        qtbot.waitUntil(lambda: g.process_mode, timeout=120000)
    failures = []
    g.variantFailed.connect(lambda uid, m: failures.append((uid, m)))
    with qtbot.waitSignal(g.allDone, timeout=60000):
        g.sample(2, seed=0)
    uids = [v.uid for v in doc.variants]
    assert sorted(failures) == sorted((u, REFUSAL) for u in uids)
    assert all(doc.rt(u).state == "failed" and doc.rt(u).error == REFUSAL for u in uids)
    assert (g.proc is not None) == in_process
    g.shutdown()


def test_cyclic_gc_runs_on_the_ui_thread_only(qapp):
    """While a collector is started, Python's automatic collector is off (a worker thread never
    collects: it could free viewport VTK objects mid-render and deadlock) and the timer collects
    what Python would have; on again once the last collector stops or is deleted."""
    import gc

    from app.qt.gc import MainThreadCollector
    assert gc.isenabled()
    a, b = MainThreadCollector(), MainThreadCollector()
    a.start()
    b.start()
    assert not gc.isenabled()
    junk = []
    for _ in range(gc.get_threshold()[0] + 50):
        x: list = []
        x.append(x)                  # a cycle: only the collector frees it
        junk.append(x)
    del junk
    assert gc.get_count()[0] > gc.get_threshold()[0]
    assert a.check() >= 0 and gc.get_count()[0] < gc.get_threshold()[0]
    a.stop()
    assert not gc.isenabled()        # b still runs
    b.deleteLater()
    from PySide6.QtCore import QCoreApplication, QEvent
    QCoreApplication.sendPostedEvents(None, QEvent.Type.DeferredDelete)
    assert gc.isenabled()

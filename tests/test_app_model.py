"""Headless tests of the studio's document model: every command undoes and redoes, drags merge,
scene files round-trip (and bad ones are refused with a clear message), autosave recovers a crash,
and the generator runs jobs off the UI thread with progress and cancel. No window is created."""

from __future__ import annotations

import json
import math
import os
import stat
import threading

import pytest

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")  # the model needs no window

from test_app_fakes import FakePipeline

from app.model import Document, files
from app.workers import Generator, PipelineHost
from toho_core.errors import InputError
from toho_core.motion.timing import TimingCurve
from toho_core.scene import Scene
from toho_core.variant import Variant


def state(doc: Document) -> dict:
    d = files.document_to_dict(doc, with_fingerprints=False)
    d.pop("current")
    d.pop("sample_seed")
    return d


@pytest.fixture
def doc(qapp, fixture_body):
    d = Document()
    d.set_body(fixture_body)
    return d


def _spec(seed: int) -> Variant:
    return Variant(seed=seed, latent=[0.1 * seed] * 16, final_obj_pose=[0.1, 1.1, -0.2, 0, 0, 0])


EDITS = {
    "task": lambda d: d.set_task("pour"),
    "object_pose": lambda d: d.set_object_pose(position=(0.1, 0.8, 0.05), rotation=(0, 0.3, 0)),
    "slide_on_table": lambda d: d.move_object_on_surface(0.2, 0.1),
    "slide_to_floor": lambda d: d.move_object_on_surface(1.5, 1.5),
    "yaw": lambda d: d.rotate_object_yaw(1.0),
    "object_source": lambda d: d.set_object_source("mug", seed=3),
    "table": lambda d: d.set_table(height=0.9, size=(1.0, 0.7)),
    "human_position": lambda d: d.set_human(position=(0.5, -1.5)),
    "human_heading": lambda d: d.set_human(heading=0.7),
    "beta": lambda d: d.set_beta(3, 1.5),
    "add_variants": lambda d: d.add_variants([_spec(5), _spec(6)]),
    "pin_new": lambda d: d.pin_final_pose(None, (0.0, 1.2, -0.3, 0.0, 0.5, 0.0)),
    "timing_preset": lambda d: d.apply_preset("ease-in-out"),
    "timing_add": lambda d: d.add_timing_point(0.3, 0.5),
    "frames": lambda d: d.set_frames(n_frames=64),
    "fps": lambda d: d.set_frames(fps=24),
    "scene": lambda d: d.set_scene(Scene(task="lift")),
}

VARIANT_EDITS = {
    "rename": lambda d, u: d.rename_variant(u, "Best grab"),
    "keep": lambda d, u: d.keep_variant(u),
    "discard": lambda d, u: d.discard_variant(u),
    "reroll": lambda d, u: d.reroll_variant(u, _spec(42)),
    "pin_existing": lambda d, u: d.pin_final_pose(u, (0.2, 1.0, -0.1, 0, 0, 0)),
    "choose": lambda d, u: d.set_chosen(u),
    "clear": lambda d, u: d.clear_variants(),
}


def _check_undo_redo(doc: Document, edit) -> None:
    before = state(doc)
    n = doc.undo_stack.count()
    edit()
    after = state(doc)
    assert after != before, "the edit changed nothing"
    assert doc.undo_stack.count() == n + 1
    doc.undo_stack.undo()
    assert state(doc) == before
    doc.undo_stack.redo()
    assert state(doc) == after


@pytest.mark.parametrize("name", sorted(EDITS))
def test_every_scene_edit_undoes_and_redoes(doc, name):
    _check_undo_redo(doc, lambda: EDITS[name](doc))


@pytest.mark.parametrize("name", sorted(VARIANT_EDITS))
def test_every_variant_edit_undoes_and_redoes(doc, name):
    uid = doc.add_variants([_spec(1), _spec(2)])[0]
    _check_undo_redo(doc, lambda: VARIANT_EDITS[name](doc, uid))


def test_timing_point_drag_and_remove_undo(doc):
    doc.add_timing_point(0.5, 0.5)
    i = next(k for k, p in enumerate(doc.timing.points) if abs(p[0] - 0.5) < 1e-6)
    _check_undo_redo(doc, lambda: doc.move_timing_point(i, 0.5, 0.8))
    _check_undo_redo(doc, lambda: doc.remove_timing_point(i))


def test_timing_drag_stays_monotone(doc):
    i = doc.add_timing_point(0.5, 0.5)
    tok = doc.begin_drag()
    doc.move_timing_point(i, 0.5, 1.7, tok)   # above the end point: clamped
    doc.move_timing_point(i, -0.4, 0.9, tok)  # left of the start: clamped
    us = [p[0] for p in doc.timing.points]
    taus = [p[1] for p in doc.timing.points]
    assert us == sorted(us) and taus == sorted(taus)
    import numpy as np
    v = np.asarray(doc.timing.evaluate(np.linspace(0, 1, 200)))
    assert (np.diff(v) >= -1e-9).all() and v.min() >= 0 and v.max() <= 1


def test_drag_merges_into_one_undo_step(doc):
    n = doc.undo_stack.count()
    x0 = doc.scene.object.position
    tok = doc.begin_drag()
    for k in range(10):
        doc.move_object_on_surface(0.01 * k, 0.02 * k, tok)
    assert doc.undo_stack.count() == n + 1
    tok2 = doc.begin_drag()
    doc.move_object_on_surface(-0.1, 0.0, tok2)
    assert doc.undo_stack.count() == n + 2
    doc.undo_stack.undo()
    assert doc.scene.object.position[0] == pytest.approx(0.09)
    doc.undo_stack.undo()
    assert doc.scene.object.position == pytest.approx(x0)


def test_a_drag_back_to_the_start_leaves_no_undo_step(doc):
    n = doc.undo_stack.count()
    tok = doc.begin_drag()
    for b in (0.5, 1.0, 0.0):
        doc.set_beta(0, b, tok)
    assert doc.undo_stack.count() == n


def test_object_rests_on_the_table_or_the_floor(doc):
    mesh = doc.object_mesh()
    doc.move_object_on_surface(0.1, 0.1)
    bottom = doc.scene.object.position[1] + mesh.vertices[:, 1].min()
    assert bottom == pytest.approx(doc.scene.table.height, abs=1e-6)
    doc.move_object_on_surface(2.0, 2.0)
    assert doc.scene.object.position[1] + mesh.vertices[:, 1].min() == pytest.approx(0.0, abs=1e-6)


def test_bad_values_are_refused_without_touching_the_doc(doc):
    before = state(doc)
    with pytest.raises(InputError):
        doc.set_task("juggle")
    with pytest.raises(InputError):
        doc.set_object_pose(position=(math.nan, 0, 0))
    with pytest.raises(InputError):
        doc.set_frames(n_frames=1)
    with pytest.raises(InputError):
        doc.set_object_source("/nonexistent/file.obj")
    assert state(doc) == before


def test_save_load_round_trip(doc, tmp_path, fixture_body):
    doc.set_task("pour")
    doc.move_object_on_surface(0.15, -0.05)
    doc.set_beta(2, -1.0)
    uids = doc.add_variants([_spec(1), _spec(2), _spec(3)])
    doc.rename_variant(uids[1], "Tall pour")
    doc.set_chosen(uids[1])
    doc.discard_variant(uids[2])
    doc.pin_final_pose(None, (0.1, 1.3, -0.2, 0.0, 0.2, 0.0))
    doc.add_timing_point(0.4, 0.6)
    doc.set_frames(n_frames=90, fps=25)
    p = files.save_document(doc, tmp_path / "s.toho.json")
    assert not doc.dirty and doc.path == str(p)
    raw = json.loads(p.read_text())
    assert raw["format"] == files.FORMAT and raw["version"] == files.FILE_VERSION
    doc2 = Document()
    doc2.set_body(fixture_body)
    files.open_document(doc2, p)
    assert state(doc2) == state(doc)
    assert doc2.chosen_uid == uids[1] and doc2.variant(uids[1]).name == "Tall pour"
    assert not doc2.dirty and doc2.undo_stack.count() == 0


def test_save_appends_the_suffix(doc, tmp_path):
    p = files.save_document(doc, tmp_path / "plain")
    assert p.name == "plain.toho.json" and p.exists()


@pytest.mark.parametrize("content,needle", [
    ("{\"format\": \"toho-studio-scene\", \"version\": 1, \"scene\": {", "not valid JSON"),
    ("[1, 2]", "not a TOHO scene"),
    ("{\"format\": \"toho-studio-scene\", \"version\": 99, \"scene\": {}}", "newer TOHO Studio"),
    ("{\"format\": \"toho-studio-scene\", \"version\": 1, \"scene\": {\"task\": \"juggle\"}}", "damaged"),
    ("{\"format\": \"toho-studio-scene\", \"version\": 1, \"scene\": {}, \"variants\": [{\"uid\": 1}]}",
     "damaged"),
    ("\xff\xfe garbage", "JSON"),
])
def test_corrupt_files_are_refused_and_the_doc_is_kept(doc, tmp_path, content, needle):
    doc.set_task("lift")
    before = state(doc)
    p = tmp_path / "bad.toho.json"
    p.write_text(content, encoding="utf-8", errors="surrogateescape")
    with pytest.raises(InputError, match=needle):
        files.open_document(doc, p)
    assert state(doc) == before


def test_bare_core_scene_opens(doc, tmp_path):
    p = tmp_path / "core.json"
    p.write_text(json.dumps(Scene(task="inspect").to_dict()))
    files.open_document(doc, p)
    assert doc.scene.task == "inspect" and doc.variants == []


def test_save_into_read_only_folder_fails_cleanly(doc, tmp_path):
    good = files.save_document(doc, tmp_path / "good.toho.json")
    if os.geteuid() == 0:   # root writes into chmod-ed folders; not into sysfs
        target = "/sys/x.toho.json"
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
        target = str(ro / "x.toho.json")
    doc.set_task("lift")
    try:
        with pytest.raises((InputError, OSError)):
            files.save_document(doc, target)
        assert doc.dirty and doc.path == str(good)          # still unsaved, still the old file
        assert files.read_document_file(good)["scene"]["task"] == "drink"
    finally:
        if os.geteuid() != 0:
            (tmp_path / "ro").chmod(0o755)


def test_autosave_and_crash_recovery(doc, tmp_path, fixture_body):
    rec = tmp_path / "recovery" / "autosave.toho.json"
    rec.parent.mkdir()
    saver = files.Autosaver(doc, interval_s=0.05, path=rec)
    assert not saver.autosave()  # nothing to save yet
    doc.set_task("offhand")
    uids = doc.add_variants([_spec(7)])
    doc.rename_variant(uids[0], "Keeper")
    assert saver.autosave() and rec.exists()
    assert not saver.autosave()  # unchanged since
    # "crash": a new session finds the recovery file and restores it
    found = files.pending_recovery(rec)
    assert found is not None
    doc2 = Document()
    doc2.set_body(fixture_body)
    files.restore_recovery(doc2, found)
    assert state(doc2) == state(doc)
    assert doc2.dirty  # restored work is not saved yet
    # saving (the doc becomes clean) removes the recovery file
    files.save_document(doc, tmp_path / "saved.toho.json")
    assert not rec.exists() and files.pending_recovery(rec) is None


def test_autosave_timer_fires(doc, tmp_path, qtbot):
    rec = tmp_path / "a.toho.json"
    saver = files.Autosaver(doc, interval_s=0.05, path=rec)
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
    saver = files.Autosaver(doc, interval_s=3600, path=rec, debounce_s=0.1)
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


def test_corrupt_recovery_file_is_ignored(tmp_path):
    rec = tmp_path / "autosave.toho.json"
    rec.write_text("{ truncated")
    assert files.pending_recovery(rec) is None


# ---------------------------------------------------------------- playback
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


def test_step_and_scrub_clamp(doc):
    doc.set_frames(n_frames=10)
    doc.set_frame(50)
    assert doc.frame == 9
    doc.set_loop(False)
    doc.step(1)
    assert doc.frame == 9
    doc.set_loop(True)
    doc.step(1)
    assert doc.frame == 0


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


def test_timing_curve_serialises(doc):
    c = TimingCurve.preset("fast-to-slow")
    assert TimingCurve.from_dict(json.loads(json.dumps(c.to_dict()))).to_dict() == c.to_dict()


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
        qtbot.waitUntil(lambda: g._prunning is not None, timeout=10000)
        g.cancel()
    assert all(doc.rt(v.uid).state in ("empty", "ready") for v in doc.variants)
    g.shutdown()
    assert g.proc is None


def test_recovery_picks_the_autosave_of_a_dead_session(doc, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    doc.set_task("pass")
    for pid, task in ((1, "lift"), (999_999_999, "pass")):   # pid 1 is alive (another studio)
        d = files.document_to_dict(doc, with_fingerprints=False)
        d["scene"]["task"] = task
        d["recovery"] = {"source_path": None, "saved_at": 0, "pid": pid}
        (files.recovery_dir() / f"autosave-{pid}.toho.json").write_text(json.dumps(d))
    found = files.pending_recovery()
    assert found is not None and found["scene"]["task"] == "pass"
    files.drop_recovery(found)
    assert files.pending_recovery() is None                  # the live session's file stays
    assert (files.recovery_dir() / "autosave-1.toho.json").exists()
    assert files.recovery_path().name == f"autosave-{os.getpid()}.toho.json"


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


def test_frame_source_bakes_vertices_and_normals(fixture_body):
    """Playback reads baked frames; their normals equal what the viewer would compute per frame."""
    import numpy as np
    from test_app_fakes import tiny_real_pipeline

    from app.model.frames import FrameSource, normals_op
    pipe = tiny_real_pipeline(fixture_body)
    s = Scene()
    take = pipe.generate_variant(s, pipe.sample_variants(s, 1, 3)[0]).render(n_frames=20, with_contact=False)
    src = FrameSource(take, fixture_body)
    v5, _ = src.frame(5)
    assert src.normals(5) is None and not src.complete
    assert src.bake_all(chunk=7) and src.complete
    n = src.normals(5)
    assert n.shape == v5.shape
    assert np.allclose(n, normals_op(fixture_body)(v5), atol=1e-6)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-4)
    out = fixture_body(take.betas[None].expand(20, -1), take.pose, take.transl).vertices.numpy()
    assert np.allclose(src.frame(13)[0], out[13], atol=1e-5)

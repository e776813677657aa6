"""Tests of the studio's document model without Qt: every command undoes and redoes, drags merge,
scene files round-trip (and bad ones are refused with a clear message), recovery files restore a
crashed session, motions outdate on an edit and come back from the cache on undo, playback steps
and loops. Nothing here imports Qt (``test_document_parts.py`` checks that in a subprocess); the
Qt adapter, the autosave timers and the generator are tested in ``test_app_qt.py``."""

from __future__ import annotations

import json
import math
import os
import stat

import pytest
from test_app_fakes import FakeInteraction, FakePipeline

from app.model import DocumentModel, files
from toho_core.errors import InputError
from toho_core.motion.timing import TimingCurve
from toho_core.scene import Scene
from toho_core.variant import Variant


def state(doc: DocumentModel) -> dict:
    d = files.document_to_dict(doc, with_fingerprints=False)
    d.pop("current")
    d.pop("sample_seed")
    return d


@pytest.fixture
def doc(fixture_body):
    d = DocumentModel()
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
    "walking_pace": lambda d: d.set_human(pace=1.3, text="Walking pace"),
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


def _check_undo_redo(doc: DocumentModel, edit) -> None:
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
    doc2 = DocumentModel()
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


def test_a_recovery_file_restores_the_crashed_session(doc, tmp_path, fixture_body):
    """What the autosave timer writes (``files.write_recovery``) restores the session unsaved,
    with its source path; the Qt timers around it are tested in test_app_qt.py."""
    good = files.save_document(doc, tmp_path / "saved.toho.json")
    rec = tmp_path / "recovery" / "autosave.toho.json"
    rec.parent.mkdir()
    doc.set_task("offhand")
    uids = doc.add_variants([_spec(7)])
    doc.rename_variant(uids[0], "Keeper")
    assert files.write_recovery(doc, rec) == rec and rec.exists()
    # "crash": a new session finds the recovery file and restores it
    found = files.pending_recovery(rec)
    assert found is not None and found["recovery"]["source_path"] == str(good)
    doc2 = DocumentModel()
    doc2.set_body(fixture_body)
    files.restore_recovery(doc2, found)
    assert state(doc2) == state(doc)
    assert doc2.dirty and doc2.path == str(good)   # restored work is not saved yet
    assert doc2.variant(uids[0]).name == "Keeper"


def test_corrupt_recovery_file_is_ignored(tmp_path):
    rec = tmp_path / "autosave.toho.json"
    rec.write_text("{ truncated")
    assert files.pending_recovery(rec) is None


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


def test_timing_curve_serialises(doc):
    c = TimingCurve.preset("fast-to-slow")
    assert TimingCurve.from_dict(json.loads(json.dumps(c.to_dict()))).to_dict() == c.to_dict()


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


# ---------------------------------------------------------------- playback (the model's part)
def test_playback_advances_by_elapsed_time_and_loops(doc):
    """The model turns elapsed time into frames (the Qt clock only keeps time)."""
    pb = doc.playback
    restarts = []
    pb.events.restarted.connect(lambda: restarts.append(pb.origin))
    doc.set_frames(n_frames=10, fps=100)
    doc.play()
    assert doc.playing and restarts == [0]
    pb.advance(35)                      # 3.5 frames at 100 fps
    assert doc.frame == 3
    pb.advance(120)                     # past the end: wraps and counts again from there
    assert doc.frame == 2 and restarts[-1] == 2
    doc.set_frame(5)                    # a scrub while playing restarts the count
    assert restarts[-1] == 5
    doc.pause()
    pb.advance(1000)                    # a tick after the pause does nothing
    assert doc.frame == 5 and not doc.playing
    doc.set_loop(False)
    doc.set_frame(7)
    doc.play()
    pb.advance(500)                     # without looping it stops on the last frame
    assert doc.frame == 9 and not doc.playing
    doc.play()                          # played again from the end: starts over
    assert doc.frame == 0


def test_frames_change_keeps_the_place_in_the_take(doc):
    doc.set_frames(n_frames=101)
    doc.set_frame(50)
    doc.set_frames(n_frames=201)
    assert doc.frame == 100
    doc.undo_stack.undo()
    assert (doc.n_frames, doc.frame) == (101, 50)


# ---------------------------------------------------------------- motions without Qt
def _attach_fake(doc, fixture_body, uid: str) -> FakeInteraction:
    v = doc.variant(uid)
    inter = FakeInteraction(doc.scene, v, fixture_body)
    doc.store_motion(uid, doc.motion_key(v), inter)
    return inter


def test_an_edit_outdates_motions_and_undo_brings_them_back_from_the_cache(doc, fixture_body):
    uids = doc.add_variants([_spec(1), _spec(2)])
    inters = [_attach_fake(doc, fixture_body, u) for u in uids]
    assert [doc.rt(u).state for u in uids] == ["ready", "ready"]
    take = doc.take(uids[0])
    assert take.n_frames == doc.n_frames and take.name == "Variant 1"
    assert doc.take(uids[0]) is take                            # cached until the timing changes
    doc.apply_preset("ease-in-out")
    assert doc.take(uids[0]) is not take and doc.rt(uids[0]).interaction is inters[0]
    doc.set_task("lift")
    assert [doc.rt(u).state for u in uids] == ["outdated", "outdated"]
    assert doc.take(uids[0]) is None and doc.needs_generation() == uids
    doc.undo_stack.undo()
    assert [doc.rt(u).interaction for u in uids] == inters      # no generation needed
    assert doc.needs_generation() == []


def test_listeners_hear_of_an_edit_after_the_runtime_followed_it(doc, fixture_body):
    """The runtime sub-model listens first: a view told of a scene edit already finds the
    motions it made stale outdated (it never draws a take of the old scene)."""
    (uid,) = doc.add_variants([_spec(1)])
    _attach_fake(doc, fixture_body, uid)
    seen = []
    doc.scene_model.events.changed.connect(lambda part: seen.append((part, doc.rt(uid).state, doc.take(uid))))
    doc.set_task("pour")
    assert seen == [("task", "outdated", None)]


def test_job_states_for_an_outdated_key_are_ignored(doc, fixture_body):
    (uid,) = doc.add_variants([_spec(1)])
    key = doc.motion_key(doc.variant(uid))
    states = []
    doc.runtime_model.events.state.connect(states.append)
    doc.set_job_state(uid, key, "generating", 0.5, "grasp")
    assert doc.rt(uid).state == "generating" and states == [uid]
    doc.set_task("pour")                          # the job's key is stale now
    doc.set_job_state(uid, key, "failed", error="late")
    assert doc.rt(uid).state != "failed"


def test_a_ghost_pose_belongs_to_the_scene_it_was_decoded_for(doc, fixture_body):
    pipe = FakePipeline(fixture_body)
    (spec,) = pipe.sample_variants(doc.scene, 1, 3)
    (uid,) = doc.add_variants([spec])
    assert doc.final_pose(uid) == pytest.approx(spec.final_obj_pose)
    doc.move_object_on_surface(0.2, 0.1)
    assert doc.final_pose(uid) == pytest.approx(spec.final_obj_pose)   # not decoded for this scene yet
    (pose,) = pipe.decode_variants(doc.scene, [spec.latent])
    doc.set_decoded_pose(uid, pose)
    assert doc.final_pose(uid) == pytest.approx(pose) and pose != pytest.approx(spec.final_obj_pose)


def test_a_walking_pace_out_of_range_is_refused_and_changes_nothing(doc):
    from toho_core.errors import InputError
    before = doc.scene.to_dict()
    with pytest.raises(InputError, match="walking pace"):
        doc.set_human(pace=2.5)
    assert doc.scene.to_dict() == before
    doc.set_human(pace=0.8)
    assert doc.scene.human.pace == 0.8 and doc.scene.to_dict()["human"]["pace"] == 0.8

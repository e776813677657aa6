"""Key-pose edits through the studio's document model, without a window: a drag is one undo step,
an edited final grasp shows at once as the hypernetwork's re-inbetweened preview until the edited
plan is realised, undo brings the old take back bit for
bit (from the motion cache), a refused edit changes nothing, and save/reopen realise the edit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from app.model import DocumentModel, files
from toho_core.keypose import KeyPoseError
from toho_core.paths import asset
from toho_core.regenerate import regenerate

pytestmark = pytest.mark.skipif(
    not all((asset("weights") / f).is_file() for f in ("sampler.pt", "goalnet.pt", "inbetween.pt")),
    reason="no trained weights in assets/weights")


@pytest.fixture(scope="module")
def pipe():
    from toho_core.pipeline import Pipeline
    return Pipeline.load()


def _realise(doc: DocumentModel, pipe, uid: str):
    """What the studio's generator does for a variant: its job variant through ``regenerate``."""
    v = doc.variant(uid)
    key = doc.motion_key(v)
    inter = regenerate(pipe, doc.scene, [doc.job_variant(v)])[0]
    doc.store_motion(uid, key, inter)
    return inter


def _same_take(a, b) -> bool:
    return all(torch.equal(getattr(a, k), getattr(b, k)) for k in ("pose", "transl", "obj_transl", "obj_rot"))


@pytest.fixture
def doc(pipe):
    d = DocumentModel()
    d.set_body(pipe.body)
    d.set_frames(n_frames=60)
    (uid,) = d.add_variants(pipe.sample_variants(d.scene, 1, 0))
    _realise(d, pipe, uid)
    d.undo_stack.clear()
    return d


def test_a_handle_drag_is_one_undo_step_and_undo_restores_the_take(doc, pipe):
    uid = doc.current_uid
    old_inter, old_take = doc.rt(uid).interaction, doc.take(uid)
    old_plan = doc.variant(uid).plan.to_dict()
    h0 = doc.key_pose_handles(uid, 1)["hand_r"]
    token, base = doc.begin_drag(), doc.editable_plan(uid)
    for s in np.linspace(0.02, 0.1, 5):                     # the moves of one mouse drag
        doc.edit_key_pose(uid, {"key": 1, "kind": "hand_r", "target": (h0 + [0, 0, s]).tolist()}, token, base)
    assert doc.undo_stack.count() == 1
    assert len(doc.variant(uid).plan.keypose.edits) == 1    # the drag's last position, once
    assert np.linalg.norm(doc.key_pose_handles(uid, 1)["hand_r"] - (h0 + [0, 0, 0.1])) < 0.01
    # at once, a preview: the hypernetwork re-inbetweens the old motion to the edited final grasp
    # (the approach is the old one's), until the edited plan's motion arrives
    rt = doc.rt(uid)
    assert rt.state == "ready" and doc.needs_generation() == [uid]
    preview = rt.interaction
    assert preview is not old_inter and preview.meta.get("preview") and preview.approach is old_inter.approach
    moved = (doc.take(uid).obj_transl[-1] - old_take.obj_transl[-1]).numpy()
    np.testing.assert_allclose(moved, [0, 0, 0.1], atol=0.015)   # the object goes with the hand already
    new_inter = _realise(doc, pipe, uid)
    assert doc.rt(uid).interaction is new_inter and doc.needs_generation() == []
    new_take = doc.take(uid)
    assert not _same_take(new_take, old_take)
    d = (new_take.obj_transl[-1] - old_take.obj_transl[-1]).numpy()
    np.testing.assert_allclose(d, [0, 0, 0.1], atol=0.01)   # the object went with the hand
    assert doc.final_pose(uid)[2] == pytest.approx(old_inter.final_obj_pose[2] + 0.1, abs=1e-4)
    doc.undo_stack.undo()
    assert doc.variant(uid).plan.to_dict() == old_plan
    assert doc.rt(uid).interaction is old_inter and _same_take(doc.take(uid), old_take)
    assert doc.needs_generation() == []
    doc.undo_stack.redo()
    assert doc.rt(uid).interaction is new_inter                # from the cache, no realise


def test_a_refused_edit_changes_nothing(doc):
    uid = doc.current_uid
    before = doc.variant(uid).plan.to_dict()
    h = doc.key_pose_handles(uid, 0)["hand_r"]
    with pytest.raises(KeyPoseError, match="holds the object"):
        doc.edit_key_pose(uid, {"key": 0, "kind": "hand_r", "target": (h + [0.1, 0, 0]).tolist()})
    with pytest.raises(KeyPoseError, match="cannot reach"):
        doc.edit_key_pose(uid, {"key": 1, "kind": "hand_l", "target": [5.0, 1.0, 5.0]})
    assert doc.undo_stack.count() == 0 and doc.variant(uid).plan.to_dict() == before


def test_save_and_reopen_realise_the_edit(doc, pipe, tmp_path):
    uid = doc.current_uid
    h = doc.key_pose_handles(uid, 1)
    doc.edit_key_pose(uid, {"key": 1, "kind": "hand_r", "target": (h["hand_r"] + [0.05, 0.05, 0]).tolist()})
    doc.edit_key_pose(uid, {"key": 1, "kind": "rotate", "joint": "spine3", "angles_deg": [5, 0, 0]})
    _realise(doc, pipe, uid)
    take = doc.take(uid)
    path = files.save_document(doc, tmp_path / "edited.toho.json")
    other = DocumentModel()
    other.set_body(pipe.body)
    files.open_document(other, path)
    v = other.variant(uid)
    assert [e["kind"] for e in v.plan.keypose.edits] == ["hand_r", "rotate"]
    assert other.needs_generation() == [uid]
    _realise(other, pipe, uid)
    assert _same_take(other.take(uid), take)                   # the same bits on this machine
    other.reset_key_poses(uid)
    assert other.variant(uid).plan.keypose is None


def test_start_pose_handles_edit_the_chosen_start_pose(doc):
    from toho_core.body.pose_library import POSE_NAMES
    uid = doc.current_uid
    with pytest.raises(KeyPoseError, match="choose a start pose first"):
        doc.edit_start_pose({"key": 0, "kind": "hand_l", "target": [0.0, 1.0, 0.0]})
    doc.set_start_pose({"library": POSE_NAMES[0]})
    chosen = doc.scene.human.start_pose
    h0 = doc.start_pose_handles()
    n = doc.undo_stack.count()
    token, base = doc.begin_drag(), doc.start_pose_base()
    for s in (0.03, 0.06):
        doc.edit_start_pose({"key": 0, "kind": "hand_l", "target": (h0["hand_l"] + [0, s, 0.02]).tolist()},
                            token, base)
    assert doc.undo_stack.count() == n + 1
    h1 = doc.start_pose_handles()
    assert np.linalg.norm(h1["hand_l"] - (h0["hand_l"] + [0, 0.06, 0.02])) < 0.01
    for k in ("foot_l", "foot_r", "pelvis"):
        assert np.linalg.norm(h1[k] - h0[k]) < 1e-3, k
    assert "pose" in doc.scene.human.start_pose                  # now an inline start pose
    assert doc.editable_plan(uid) is not None                    # the plan still fits: only realised
    doc.undo_stack.undo()
    assert doc.scene.human.start_pose == chosen

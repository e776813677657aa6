"""Key-pose editing in the core (``toho_core.keypose``), without a window: IK targets are
reached, joints stay within the anatomy suite's ranges, bad targets are refused with a clear error
and change nothing, the grasp stays on the object when the right hand moves, the edits are saved
in the plan (old plans load as before) and a realise of the edited plan gives the edited take."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import torch

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.geometry.rotations import rot6d_to_matrix
from toho_core.keypose import KeyPoseEditor, KeyPoseError, _excess, reset
from toho_core.paths import asset
from toho_core.quality.anatomy import TOLERANCE_DEG
from toho_core.scene import Scene
from toho_core.variant import PlanError, Variant, VariantPlan

pytestmark = pytest.mark.skipif(
    not all((asset("weights") / f).is_file() for f in ("sampler.pt", "goalnet.pt", "inbetween.pt")),
    reason="no trained weights in assets/weights")


@pytest.fixture(scope="module")
def made():
    """(pipeline, scene, variant with its plan, its Interaction, the IK) of one drink."""
    from toho_core.pipeline import Pipeline
    pipe = Pipeline.load()
    scene = Scene(task="drink")
    (v,) = pipe.sample_variants(scene, 1, 0)
    inter = pipe.generate_variants(scene, [v])[0]
    v.plan = inter.plan
    return pipe, scene, v, inter, KeyPoseEditor(pipe.body, scene.human.betas)


def _move(ed, plan, key, kind, d):
    return {"key": key, "kind": kind, "target": (ed.handles(plan, key)[kind] + np.asarray(d)).tolist()}


def _within_anatomy(ed, plan_before, plan_after, key) -> None:
    was = _excess(rot6d_to_matrix(plan_before.grasp_pose[key].double()).numpy(), ed.rest)
    now = _excess(rot6d_to_matrix(plan_after.grasp_pose[key].double()).numpy(), ed.rest)
    for joint, ex in now.items():
        assert ex <= TOLERANCE_DEG or ex <= was.get(joint, 0.0) + 0.5, (joint, ex, was.get(joint))


# the final drink grasp holds the cup at the mouth: 5 cm nearer the body is what the forearm has
# left (20 cm is refused, below); the first grasp stands straight-legged and leans (since the
# corpus leans before it squats), so its right foot moves back, not forward out of the leg's reach
@pytest.mark.parametrize("key,kind,d", [
    (1, "hand_r", [0.1, 0, 0]), (1, "hand_r", [0, 0.1, 0]), (1, "hand_r", [0, 0, -0.05]),
    (0, "hand_l", [0, 0.1, 0.05]), (1, "hand_l", [-0.05, 0.1, 0]),
    (0, "foot_r", [0.05, 0, -0.1]), (1, "foot_l", [0, 0.05, 0]),
    (1, "pelvis", [0, -0.05, 0.03]), (0, "pelvis", [-0.03, 0, 0])])
def test_targets_are_reached_and_joints_stay_in_range(made, key, kind, d):
    _, scene, v, _, ed = made
    before = ed.handles(v.plan, key)
    edit = _move(ed, v.plan, key, kind, d)
    out = ed.apply(v.plan, edit, scene)
    after = ed.handles(out, key)
    assert np.linalg.norm(after[kind] - np.asarray(edit["target"])) < 0.01
    # the planted feet and the right hand (it holds the object) stay where they were
    for other in ("foot_l", "foot_r", "hand_r"):
        if other != kind:
            assert np.linalg.norm(after[other] - before[other]) < 0.002, other
    _within_anatomy(ed, v.plan, out, key)
    assert out.key == v.plan.key and out.fits(scene, v)            # the plan key stays valid
    assert out.keypose is not None and out.keypose.edits[-1]["kind"] == kind
    assert torch.equal(out.keypose.original_pose, v.plan.grasp_pose)
    other_key = 1 - key
    assert torch.equal(out.grasp_pose[other_key], v.plan.grasp_pose[other_key])   # untouched


def test_the_right_hand_carries_the_object_at_the_final_grasp(made):
    _, scene, v, _, ed = made
    d = np.array([0.0, 0.0, 0.1])
    out = ed.apply(v.plan, _move(ed, v.plan, 1, "hand_r", d), scene)
    moved = np.asarray(out.final_obj_pose[:3]) - np.asarray(v.plan.final_obj_pose[:3])
    np.testing.assert_allclose(moved, d, atol=1e-5)
    np.testing.assert_allclose(out.final_obj_pose[3:], v.plan.final_obj_pose[3:], atol=1e-6)
    # the hand's world orientation is kept (a translation of the grasp, the object with it)
    g0 = ed.keyframe(v.plan, 1).fk()[0][J["right_wrist"]]
    g1 = ed.keyframe(out, 1).fk()[0][J["right_wrist"]]
    np.testing.assert_allclose(g1, g0, atol=1e-5)


def test_the_initial_grasp_is_locked_to_the_object(made):
    _, scene, v, _, ed = made
    snap = copy.deepcopy(v.plan)
    with pytest.raises(KeyPoseError, match="holds the object at its placement"):
        ed.apply(v.plan, _move(ed, v.plan, 0, "hand_r", [0.1, 0, 0]), scene)
    with pytest.raises(KeyPoseError, match="moves the right hand"):
        ed.apply(v.plan, {"key": 0, "kind": "rotate", "joint": "right_elbow", "angles_deg": [0, 30, 0]})
    assert torch.equal(v.plan.grasp_pose, snap.grasp_pose) and v.plan.keypose is None
    # a pelvis move there keeps the right hand on the object (IK), as the feet on the floor
    out = ed.apply(v.plan, _move(ed, v.plan, 0, "pelvis", [-0.03, 0.0, 0.0]), scene)
    assert np.linalg.norm(ed.handles(out, 0)["hand_r"] - ed.handles(v.plan, 0)["hand_r"]) < 1e-3


@pytest.mark.parametrize("kind,d,needle", [
    ("hand_l", [0, 2.0, 0], "left arm cannot reach"),
    ("foot_r", [0, 0, 1.2], "right leg cannot reach"),
    ("foot_r", [0, 1.5, 0], "right hip .* past its range of motion"),
    ("hand_r", [0, 0, 2.5], "cannot reach"),
    ("hand_r", [0, 0, -0.2], "right forearm .* past its range of motion"),   # the cup into the face
])
def test_targets_out_of_reach_are_refused_and_change_nothing(made, kind, d, needle):
    _, scene, v, _, ed = made
    snap = copy.deepcopy(v.plan.to_dict())
    with pytest.raises(KeyPoseError, match=needle):
        ed.apply(v.plan, _move(ed, v.plan, 1, kind, d), scene)
    assert v.plan.to_dict() == snap


def test_a_rotation_past_the_range_of_motion_is_refused(made):
    _, _, v, _, ed = made
    with pytest.raises(KeyPoseError, match="past its range of motion"):
        ed.apply(v.plan, {"key": 1, "kind": "rotate", "joint": "left_knee", "angles_deg": [-60, 0, 0]})
    with pytest.raises(KeyPoseError, match="not a joint that can be rotated"):
        ed.apply(v.plan, {"key": 1, "kind": "rotate", "joint": "right_index1", "angles_deg": [0, 0, 0]})


def test_a_joint_rotation_is_set_and_the_feet_stay(made):
    _, scene, v, _, ed = made
    before = ed.handles(v.plan, 1)
    out = ed.apply(v.plan, {"key": 1, "kind": "rotate", "joint": "spine2", "angles_deg": [10, 5, 0]}, scene)
    np.testing.assert_allclose(ed.local_angles(out, 1, "spine2"), [10, 5, 0], atol=1e-3)
    after = ed.handles(out, 1)
    for k in ("foot_l", "foot_r", "hand_r"):     # spine2 moves neither foot; the hand is held
        assert np.linalg.norm(after[k] - before[k]) < 0.002, k
    assert np.linalg.norm(after["look"] - before["look"]) > 0.01


def test_look_at_turns_the_head_to_the_target(made):
    _, scene, v, _, ed = made
    g, p = ed.keyframe(v.plan, 1).fk()
    target = p[J["head"]] + np.array([0.3, -0.1, 0.6])
    out = ed.apply(v.plan, {"key": 1, "kind": "look", "target": target.tolist()}, scene)
    g, p = ed.keyframe(out, 1).fk()
    fwd = g[J["head"]] @ np.array([0.0, 0.0, 1.0])
    aim = (target - p[J["head"]]) / np.linalg.norm(target - p[J["head"]])
    assert np.degrees(np.arccos(np.clip(fwd @ aim, -1, 1))) < 2.0
    _within_anatomy(ed, v.plan, out, 1)


def test_edits_are_saved_replayed_and_reset(made):
    _, scene, v, _, ed = made
    out = ed.apply(v.plan, _move(ed, v.plan, 1, "hand_r", [0.05, 0.05, 0]), scene)
    out = ed.apply(out, _move(ed, out, 0, "hand_l", [0, 0.1, 0]), scene)
    d = json.loads(json.dumps(out.to_dict()))
    back = VariantPlan.from_dict(d)
    assert torch.equal(back.grasp_pose, out.grasp_pose) and back.final_obj_pose == out.final_obj_pose
    assert [e["kind"] for e in back.keypose.edits] == ["hand_r", "hand_l"]
    again = ed.replay(back, scene)                    # the recorded edits give the same bits
    assert torch.equal(again.grasp_pose, back.grasp_pose) and torch.equal(again.grasp_transl, back.grasp_transl)
    r = reset(back)
    assert r.keypose is None and r.to_dict() == v.plan.to_dict()   # the unedited plan's file
    # a plan without edits is written as before (no keypose field) and old files load
    assert "keypose" not in v.plan.to_dict()
    assert VariantPlan.from_dict(v.plan.to_dict()).keypose is None


@pytest.mark.parametrize("change,needle", [
    (lambda k: k.update(version=2), "keypose.version 2 was written by a newer"),
    (lambda k: k["edits"].append({"key": 2, "kind": "hand_r", "target": [0, 0, 0]}), "key must be 0"),
    (lambda k: k["edits"].append({"key": 1, "kind": "wave", "target": [0, 0, 0]}), "kind must be one of"),
    (lambda k: k["edits"].append({"key": 1, "kind": "hand_r", "target": [0, "x", 0]}), "3 finite numbers"),
    (lambda k: k.update(original_pose=[[0.0] * 6]), "original_pose has shape"),
])
def test_damaged_edits_are_refused_by_field(made, change, needle):
    _, scene, v, _, ed = made
    d = ed.apply(v.plan, _move(ed, v.plan, 1, "hand_l", [0, 0.05, 0]), scene).to_dict()
    change(d["keypose"])
    with pytest.raises(PlanError, match=needle):
        Variant.from_dict({"seed": 0, "name": "x", "plan": d})


def test_the_edited_plan_realises_with_the_grasp_kept(made):
    pipe, scene, v, inter, ed = made
    out = ed.apply(v.plan, _move(ed, v.plan, 1, "hand_r", [0.0, 0.0, 0.1]), scene)
    w = copy.deepcopy(v)
    w.plan = out
    edited = pipe.realize(scene, w, out)
    a, b = inter.render(n_frames=60), edited.render(n_frames=60)

    def hand_object(it, take):
        hv = it.hand_vertices(take.pose[-1:], take.transl[-1:])
        return float(it.obj_sdf.query_posed(hv, take.obj_rot[-1:], take.obj_transl[-1:]).min())
    assert abs(hand_object(inter, a) - hand_object(edited, b)) < 0.005
    np.testing.assert_allclose((b.obj_transl[-1] - a.obj_transl[-1]).numpy(), [0, 0, 0.1], atol=0.01)
    assert torch.equal(a.pose[0], b.pose[0])          # the walk's start is the same
    assert not torch.equal(a.pose[-1], b.pose[-1])

"""The object stays put in the hand (#15 item 2): the final grasp keyframe carries the first (same
fingers, same wrist-to-object transform) where an arm within its anatomical ranges can, and the
held fingers do not bend between the keys (motion/grip.py). Stage 4 stays the paper's closed form:
with both, the object it reads off the fingertips keeps its pose in the wrist frame and ends on
the pose stage 1 sampled; with the paper's two independent grasps it did neither (1-5 cm of slip,
ends up to 17 cm off)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.evaluation.quality import LAYOUTS, make_scene
from toho_core.geometry.rotations import axis_angle_to_matrix, rot6d_to_matrix
from toho_core.motion.grip import RIGHT_FINGERS


@pytest.fixture(scope="module")
def pipe():
    from toho_core.pipeline import Pipeline
    return Pipeline.load()


def _object_in_wrist(pipe, take) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3), (M, 3, 3): the object's position and rotation in the right wrist's frame over the
    manipulation frames."""
    g = take.meta["grasp_frame"]
    b = take.betas.reshape(1, -1).expand(take.n_frames - g, -1)
    joints, rel, _ = pipe.body.skeleton(b, rot6d_to_matrix(take.pose[g:]), take.transl[g:])
    rw, pw = rel[:, J["right_wrist"], :3, :3].double(), joints[:, J["right_wrist"]].double()
    p = torch.einsum("tji,tj->ti", rw, take.obj_transl[g:].double() - pw)
    r = rw.transpose(-1, -2) @ take.obj_rot[g:].double()
    return p.numpy(), r.numpy()


def test_a_carried_grasp_holds_the_object_still_and_ends_on_the_sampled_pose(pipe):
    scene = make_scene("lift", "mug", LAYOUTS[0])
    inter = pipe.generate(scene, 1, seed=0)[0]
    gp = inter.plan.grasp_pose
    assert torch.equal(gp[0, RIGHT_FINGERS], gp[1, RIGHT_FINGERS])          # carried: same fingers
    take = inter.render(hold_contact=False)                                   # stage 4 alone
    p, r = _object_in_wrist(pipe, take)
    assert np.abs(p - p[0]).max() < 2e-4 and np.abs(r - r[0]).max() < 2e-3   # no slip (float32)
    fp = torch.tensor(inter.final_obj_pose, dtype=torch.float64)
    assert float((take.obj_transl[-1].double() - fp[:3]).norm()) < 1e-4
    assert float((take.obj_rot[-1].double() - axis_angle_to_matrix(fp[3:])).abs().max()) < 1e-3

    own = inter.render(hold_contact=False, hold_grip=False)                  # the INR's own fingers
    po, _ = _object_in_wrist(pipe, own)
    assert np.abs(po - po[0]).max() > 1e-3      # they bend between the keys: the object slides


def test_the_paper_grasps_slide_and_the_switch_brings_them_back(pipe):
    scene = make_scene("lift", "mug", LAYOUTS[0])
    pipe.carry_grasp = False
    try:
        inter = pipe.generate(scene, 1, seed=0)[0]
    finally:
        pipe.carry_grasp = True
    gp = inter.plan.grasp_pose
    assert not torch.equal(gp[0, RIGHT_FINGERS], gp[1, RIGHT_FINGERS])      # two independent grasps
    p, _ = _object_in_wrist(pipe, inter.render(hold_contact=False))
    assert np.abs(p - p[0]).max() > 0.01


def test_held_fingers_follow_the_keys(pipe):
    """With hold_grip the right fingers are the keys' eased path at every manipulation frame."""
    scene = make_scene("pass", "bottle", LAYOUTS[2])
    inter = pipe.generate(scene, 1, seed=1)[0]
    take = inter.render(n_frames=90)
    g = take.meta["grasp_frame"]
    w = inter.manipulation.weights
    a, z = w.theta_1[0, RIGHT_FINGERS], w.theta_T[0, RIGHT_FINGERS]
    fingers = take.pose[g:, RIGHT_FINGERS]
    lo = torch.minimum(a, z) - 1e-6
    hi = torch.maximum(a, z) + 1e-6
    assert bool(((fingers >= lo) & (fingers <= hi)).all())                  # between the keys, never past


def test_the_final_grasp_falls_back_where_no_arm_carries_it(pipe, monkeypatch):
    """A carry the arm cannot make within its ranges keeps the paper's final grasp (no new
    anatomical defect is made to hold the object still): with the bound at -1 deg nothing is
    carried and the plan is the paper's, with no bound everything is."""
    import toho_core.pipeline as pl
    scene = make_scene("pour", "bottle", LAYOUTS[5])

    def plan():
        return pipe.plan_variants(scene, pipe.sample_variants(scene, 1, 0, None))[0]
    pipe.carry_grasp = False
    try:
        paper = plan()
    finally:
        pipe.carry_grasp = True
    monkeypatch.setattr(pl, "CARRY_MAX_EXCESS_DEG", -1.0)
    assert torch.equal(plan().grasp_pose, paper.grasp_pose)
    monkeypatch.setattr(pl, "CARRY_MAX_EXCESS_DEG", float("inf"))
    arm = {J["right_shoulder"], J["right_elbow"], J["right_wrist"]}
    legs = {J[f"{s}_{n}"] for s in ("left", "right") for n in ("hip", "knee", "ankle")}
    for stance, allowed in ((False, arm), (True, arm | legs)):   # with the stance the legs move too
        monkeypatch.setattr(pipe, "same_stance", stance)
        carried = plan().grasp_pose
        assert torch.equal(carried[0], paper.grasp_pose[0])                   # the first grasp is kept
        assert torch.equal(carried[1, RIGHT_FINGERS], carried[0, RIGHT_FINGERS])
        moved = [j for j in range(55) if not torch.equal(carried[1, j], paper.grasp_pose[1, j])]
        assert set(moved) - set(RIGHT_FINGERS) - {0} <= allowed, (stance, moved)

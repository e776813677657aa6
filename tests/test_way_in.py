"""The hand's way into a grasp (motion/way_in.py): a hand whose path passes through the object in
the last second before the grasp is moved out, along the object-to-wrist direction, by what keeps
its points outside; the grasp keyframe and the start stay exact; a path that never enters the
object is left alone; and the quality suite flags the unmended path (hand_object.way_in)."""

import torch
import trimesh

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.geometry.rotations import rot6d_to_matrix
from toho_core.geometry.sdf import ObjectSDF
from toho_core.motion.clearance import ArmLift, apply_lift
from toho_core.motion.footplant import N_SAMPLES
from toho_core.motion.way_in import GRAZE_M, WINDOW_S, add_back, hand_points, plan_way_in
from toho_core.pipeline import standing_pose

DURATION_S = 2.0


def _reach_through(body, depth: float):
    """A standing body whose right hand ends 3 cm beside a 6 cm box (the grasp) after passing
    ``depth`` m into it half a second earlier (the box on the hand's outer side, world -x)."""
    betas = torch.zeros(1, 10)
    joints = body.rest_joints(betas)[0]
    tau = torch.linspace(0, 1, N_SAMPLES)
    rot = rot6d_to_matrix(standing_pose(0.0).expand(N_SAMPLES, 55, 6).clone())
    t = tau * DURATION_S
    push = depth * torch.exp(-((t - (DURATION_S - 0.5)) / 0.15) ** 2)           # (S,) into the box
    transl = torch.stack([-push, torch.zeros_like(tau), torch.zeros_like(tau)], -1)
    pts, _ = hand_points(rot[-1:], transl[-1:], joints)
    box = trimesh.creation.box((0.06, 0.06, 0.06))
    centre = torch.tensor([float(pts[0, :, 0].min()) - 0.03 - 0.03, float(pts[0, :, 1].mean()),
                           float(pts[0, :, 2].mean())])
    return joints, tau, rot, transl, ObjectSDF(box), centre


def test_a_hand_through_the_object_is_moved_out_and_the_ends_stay(fixture_body):
    joints, tau, rot, transl, sdf, centre = _reach_through(fixture_body, 0.06)
    back = plan_way_in(rot, transl, joints, sdf, torch.eye(3), centre, DURATION_S)
    assert back is not None
    assert float(back[0].abs().max()) == 0 and float(back[-1].abs().max()) == 0   # start and grasp exact
    early = tau * DURATION_S < DURATION_S - WINDOW_S - 0.35                     # beyond the window and its ease
    assert float(back[early].abs().max()) == 0
    deep = int(torch.argmin(((tau * DURATION_S) - (DURATION_S - 0.5)).abs()))
    assert float(back[deep, 0]) > max(0.02, 4 * abs(float(back[deep, 1])))   # out along +x, away from the box
    # the wrist moved by the plan (the arm's IK): the hand's points are outside at the deepest sample
    lift = add_back(None, back)
    pose6 = torch.zeros(N_SAMPLES, 55, 6)
    from toho_core.geometry.rotations import matrix_to_rot6d
    pose6[:] = matrix_to_rot6d(rot)
    moved = rot6d_to_matrix(apply_lift(lift, tau, pose6, transl, joints))
    pts, radius = hand_points(moved[deep:deep + 1], transl[deep:deep + 1], joints)
    d = sdf.query_posed(pts.float(), torch.eye(3)[None], centre[None])[0]
    before = sdf.query_posed(hand_points(rot[deep:deep + 1], transl[deep:deep + 1], joints)[0].float(),
                             torch.eye(3)[None], centre[None])[0]
    assert float(before.min()) < -0.01
    assert float((d - radius + GRAZE_M).min()) > -0.003, d - radius + GRAZE_M
    assert isinstance(lift, ArmLift) and lift.back is not None and float(lift.back[:, 1].abs().max()) == 0


def test_a_path_that_stays_outside_is_left_alone(fixture_body):
    joints, tau, rot, transl, sdf, centre = _reach_through(fixture_body, 0.0)
    assert plan_way_in(rot, transl, joints, sdf, torch.eye(3), centre, DURATION_S) is None
    assert J["right_wrist"] > 0


def test_the_quality_suite_flags_a_hand_through_the_object_before_the_grasp():
    """hand_object.way_in: the right hand's deepest vertex inside the (still) object over the
    last second before the grasp; 2 cm in fails, 5 mm (a closing hand grazing it) passes."""
    from types import SimpleNamespace

    import numpy as np

    from toho_core.quality.hand_object import THROUGH_M, way_in
    sdf = ObjectSDF(trimesh.creation.box((0.06, 0.06, 0.06)))
    r = np.arange(10, 40)
    eye, zero = np.repeat(np.eye(3)[None], 50, 0), np.zeros((50, 3))
    for depth, ok in ((0.02, False), (0.005, True)):
        hand = np.zeros((len(r), 4, 3)) + np.array([0.2, 0.0, 0.0])             # far outside
        hand[20, 0] = [0.03 - depth, 0.0, 0.0]                                  # one vertex in, one frame
        k = SimpleNamespace(reach_frames=r, reach_hand=hand, obj_rot=eye, obj_transl=zero)
        res = way_in(k, sdf)
        assert res["pass"] is ok and abs(res["depth_max_m"] - depth) < 0.003 and res["frame"] == 30
        assert res["limit_m"] == THROUGH_M


def test_a_generated_bottle_grasp_is_entered_from_outside():
    """The quality grid's pass of a bottle (scene s016, variant seed 16): without the way-in the
    fingers go ~3 cm into the bottle 0.3 s before the grasp; with it they stay within the
    measure's 1 cm, and the grasp frame's pose is the same (the keyframe is exact)."""
    from toho_core.evaluation.quality import grid, make_scene
    from toho_core.pipeline import Pipeline
    from toho_core.quality import evaluate_take
    pipe = Pipeline.load()
    task, obj, lay = grid()[16]
    scene = make_scene(task, obj, lay)
    depth, grasp = {}, {}
    for on in (False, True):
        pipe.way_in = on
        take = pipe.generate(scene, 1, seed=16)[0].render()
        depth[on] = evaluate_take(take, pipe.body, scene)["hand_object"]["way_in"]["depth_max_m"]
        grasp[on] = take.pose[int(take.meta["grasp_frame"])]
    assert depth[False] > 0.025 and depth[True] < 0.0115, depth
    assert torch.allclose(grasp[False], grasp[True], atol=1e-6)

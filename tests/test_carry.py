"""Placing a carried grasp at a new object pose (put-down): the wrist holds the object exactly as
before, only the right arm turns, and a target beyond the straight arm moves the body in."""

import math

import torch

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.geometry.rotations import axis_angle_to_matrix, matrix_to_rot6d, rot6d_to_matrix
from toho_core.optim.carry import place_carried_hand
from toho_core.pipeline import arm_excess


def _wrist(body, betas, pose, transl):
    joints, rel, _ = body.skeleton(betas[None], rot6d_to_matrix(pose[None]), transl[None])
    return joints[0, J["right_wrist"]], rel[0, J["right_wrist"], :3, :3]


def _bent_arm(body):
    pose = matrix_to_rot6d(torch.eye(3).expand(55, 3, 3).clone())
    pose[J["right_shoulder"]] = matrix_to_rot6d(axis_angle_to_matrix(torch.tensor([0.0, 0.0, 1.0])))
    pose[J["right_elbow"]] = matrix_to_rot6d(axis_angle_to_matrix(torch.tensor([0.0, -1.2, 0.0])))
    return pose


def test_the_wrist_holds_the_object_as_before(fixture_body):
    body, betas = fixture_body, torch.zeros(10)
    pose, transl = _bent_arm(body), torch.zeros(3)
    w0, r0w = _wrist(body, betas, pose, transl)
    obj0 = (torch.eye(3), w0 + torch.tensor([0.0, -0.05, 0.08]))
    turn = axis_angle_to_matrix(torch.tensor([0.0, 0.0, math.radians(25)]))
    obj1 = (turn, obj0[1] + torch.tensor([0.06, -0.08, 0.05]))
    new, t_new, short, _ = place_carried_hand(body, betas, pose, transl, pose, transl, obj0, obj1, arm_excess)
    w1, r1w = _wrist(body, betas, new, t_new)
    assert short == 0.0 and torch.equal(t_new, transl)
    rel0 = (obj0[0].T @ (w0 - obj0[1]), obj0[0].T @ r0w)
    rel1 = (obj1[0].T @ (w1 - obj1[1]), obj1[0].T @ r1w)
    assert float((rel0[0] - rel1[0]).norm()) < 1e-4                        # same grip position
    assert float((rel0[1] - rel1[1]).abs().max()) < 1e-4                   # and orientation
    moved = [j for j in range(55) if float((new[j] - pose[j]).abs().max()) > 1e-6]
    assert moved and set(moved) <= {J["right_shoulder"], J["right_elbow"], J["right_wrist"]}, moved


def test_a_tilted_object_turns_the_forearm_within_its_range(fixture_body):
    """Tilting the held object 60 deg about the forearm is a pronation a person makes: the carried
    arm stays within its anatomical ranges (a wrist-only solution bent it 70-100 deg)."""
    from toho_core.optim.carry import ARM
    from toho_core.quality.anatomy import pose_excess
    body, betas = fixture_body, torch.zeros(10)
    pose = matrix_to_rot6d(torch.eye(3).expand(55, 3, 3).clone())
    pose[J["right_shoulder"]] = matrix_to_rot6d(axis_angle_to_matrix(torch.tensor([0.0, 0.0, 1.0])))
    pose[J["right_elbow"]] = matrix_to_rot6d(axis_angle_to_matrix(torch.tensor([0.0, 1.2, 0.0])))  # flexed
    transl = torch.zeros(3)
    rest = body.rest_joints(betas[None])[0].double().numpy()
    assert pose_excess(rot6d_to_matrix(pose.double())[None].numpy(), rest, ARM)[0] == 0
    joints, rel, _ = body.skeleton(betas[None], rot6d_to_matrix(pose[None]), transl[None])
    w0 = joints[0, J["right_wrist"]]
    axis = (w0 - joints[0, J["right_elbow"]]) / (w0 - joints[0, J["right_elbow"]]).norm()
    obj0 = (torch.eye(3), w0.clone())
    obj1 = (axis_angle_to_matrix(axis * math.radians(60)), w0.clone())
    new, t_new, short, excess = place_carried_hand(body, betas, pose, transl, pose, transl, obj0, obj1, arm_excess)
    assert short == 0.0 and excess <= 1.0, excess
    got = pose_excess(rot6d_to_matrix(new.double())[None].numpy(), rest, ARM)[0]
    assert got <= 1.0, got
    w1, r1w = _wrist(body, betas, new, t_new)
    assert float((w1 - w0).norm()) < 1e-4
    assert float((r1w - obj1[0] @ rel[0, J["right_wrist"], :3, :3]).abs().max()) < 1e-4


def test_beyond_the_arm_the_body_steps_in(fixture_body):
    body, betas = fixture_body, torch.zeros(10)
    pose, transl = _bent_arm(body), torch.zeros(3)
    w0, _ = _wrist(body, betas, pose, transl)
    obj0 = (torch.eye(3), w0.clone())
    obj1 = (torch.eye(3), w0 + torch.tensor([0.0, 0.0, 1.0]))               # a metre away
    new, t_new, short, _ = place_carried_hand(body, betas, pose, transl, pose, transl, obj0, obj1, arm_excess)
    w1, _ = _wrist(body, betas, new, t_new)
    # stepped in along the floor, at least by what the arm lacked (a step is not along the arm)
    assert short > 0.2 and float(t_new[1]) == 0.0 and float(t_new.norm()) >= short - 1e-5
    assert float((w1 - obj1[1]).norm()) < 0.01
    # a target far and low (a pour): the body steps, it does not sink into the floor
    obj_low = (torch.eye(3), w0 + torch.tensor([0.0, -0.1, 0.8]))
    new, t_new, short, _ = place_carried_hand(body, betas, pose, transl, pose, transl, obj0, obj_low, arm_excess)
    assert short > 0.1 and float(t_new[1]) == 0.0
    assert float((_wrist(body, betas, new, t_new)[0] - obj_low[1]).norm()) < 0.01
    # out of reach from any spot on the floor: still no sinking (the shortfall is reported)
    obj_deep = (torch.eye(3), w0 + torch.tensor([0.0, -1.5, 0.8]))
    _, t_new, short, _ = place_carried_hand(body, betas, pose, transl, pose, transl, obj0, obj_deep, arm_excess)
    assert short > 0.1 and float(t_new[1]) == 0.0

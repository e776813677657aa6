"""Placing a carried grasp at a new object pose (put-down): the wrist holds the object exactly as
before, only the right arm turns, and a target beyond the straight arm moves the body in."""

import math

import torch

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.geometry.rotations import axis_angle_to_matrix, matrix_to_rot6d, rot6d_to_matrix
from toho_core.optim.carry import place_carried_hand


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
    new, t_new, short = place_carried_hand(body, betas, pose, transl, pose, transl, obj0, obj1)
    w1, r1w = _wrist(body, betas, new, t_new)
    assert short == 0.0 and torch.equal(t_new, transl)
    rel0 = (obj0[0].T @ (w0 - obj0[1]), obj0[0].T @ r0w)
    rel1 = (obj1[0].T @ (w1 - obj1[1]), obj1[0].T @ r1w)
    assert float((rel0[0] - rel1[0]).norm()) < 1e-4                        # same grip position
    assert float((rel0[1] - rel1[1]).abs().max()) < 1e-4                   # and orientation
    moved = [j for j in range(55) if float((new[j] - pose[j]).abs().max()) > 1e-6]
    assert moved and set(moved) <= {J["right_shoulder"], J["right_elbow"], J["right_wrist"]}, moved


def test_beyond_the_arm_the_body_steps_in(fixture_body):
    body, betas = fixture_body, torch.zeros(10)
    pose, transl = _bent_arm(body), torch.zeros(3)
    w0, _ = _wrist(body, betas, pose, transl)
    obj0 = (torch.eye(3), w0.clone())
    obj1 = (torch.eye(3), w0 + torch.tensor([0.0, 0.0, 1.0]))               # a metre away
    new, t_new, short = place_carried_hand(body, betas, pose, transl, pose, transl, obj0, obj1)
    w1, _ = _wrist(body, betas, new, t_new)
    assert short > 0.3 and float(t_new.norm()) > 0.3
    assert float((w1 - obj1[1]).norm()) < 0.01

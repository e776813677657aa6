"""Which way is flexion? Pose one joint of the bundled body, watch the child joint move, and check
the anatomical decomposition names the same motion (toho_core/quality/anatomy.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.geometry.rotations import axis_angle_to_matrix
from toho_core.quality.anatomy import humerus_angles, joint_angles

FWD, UP, LEFT = np.array([0, 0, 1.0]), np.array([0, 1.0, 0]), np.array([1.0, 0, 0])


@pytest.fixture(scope="module")
def body():
    from toho_core.body import BodyModel
    return BodyModel.load()


class _K:
    """The two fields of TakeKinematics the angle functions read."""

    def __init__(self, rot: torch.Tensor):
        self.local_rot = rot.double().numpy()


def _pose(joint: str, axis, deg: float) -> torch.Tensor:
    aa = torch.zeros(1, 55, 3)
    aa[0, J[joint]] = torch.tensor(axis, dtype=torch.float32) * math.radians(deg)
    return axis_angle_to_matrix(aa)


def _moves(body, joint: str, child: str, axis, deg: float = 30.0) -> np.ndarray:
    z, t = torch.zeros(1, 10), torch.zeros(1, 3)
    p0 = body.joints(z, _pose(joint, axis, 0), t)[0, J[child]]
    p1 = body.joints(z, _pose(joint, axis, deg), t)[0, J[child]]
    return (p1 - p0).numpy()


# (joint, child, axis, direction the child moves, table joint, channel key, sign of the angle)
CASES = [
    ("left_hip", "left_knee", (-1, 0, 0), FWD, "left_hip", "flexion|extension", 1),
    ("right_hip", "right_knee", (-1, 0, 0), FWD, "right_hip", "flexion|extension", 1),
    ("left_hip", "left_knee", (0, 0, 1), LEFT, "left_hip", "abduction|adduction", 1),
    ("right_hip", "right_knee", (0, 0, -1), -LEFT, "right_hip", "abduction|adduction", 1),
    ("left_knee", "left_ankle", (1, 0, 0), -FWD, "left_knee", "flexion|hyperextension", 1),
    ("left_ankle", "left_foot", (1, 0, 0), -UP, "left_ankle", "plantarflexion|dorsiflexion", 1),
    ("spine1", "neck", (1, 0, 0), FWD, "trunk", "flexion|extension", 1),
    ("neck", "head", (1, 0, 0), FWD, "neck", "flexion|extension", 1),
    ("left_elbow", "left_wrist", (0, -1, 0), FWD, "left_elbow", "flexion|hyperextension", 1),
    ("right_elbow", "right_wrist", (0, 1, 0), FWD, "right_elbow", "flexion|hyperextension", 1),
    ("left_wrist", "left_middle2", (0, 0, -1), -UP, "left_wrist", "flexion|extension", 1),   # palm down
    ("right_wrist", "right_middle2", (0, 0, 1), -UP, "right_wrist", "flexion|extension", 1),
    ("right_wrist", "right_middle2", (0, 1, 0), FWD, "right_wrist", "radial deviation|ulnar deviation", 1),
    ("right_index1", "right_index3", (0, 0, 1), -UP, "right_index1", "flexion|hyperextension", 1),
    ("left_index1", "left_index3", (0, 0, -1), -UP, "left_index1", "flexion|hyperextension", 1),
]


@pytest.mark.parametrize("joint,child,axis,direction,table,key,sign", CASES)
def test_flexion_axes_on_the_bundled_body(body, joint, child, axis, direction, table, key, sign):
    d = _moves(body, joint, child, axis)
    assert d @ direction > 0.6 * np.linalg.norm(d), (joint, d)          # the child goes that way
    ang = joint_angles(_K(_pose(joint, axis, 30.0)), body.rest_joints(torch.zeros(1, 10))[0].double().numpy())
    assert sign * ang[table][key][0] == pytest.approx(30.0, abs=0.5)


def test_shoulder_elevation_and_rotation(body):
    down = _pose("right_shoulder", (0, 0, 1), 72)          # the pipeline's standing arm
    h = humerus_angles(_K(down), "right")
    assert h["elevation"][0] == pytest.approx(18, abs=0.5) and abs(h["internal rotation"][0]) < 0.5
    # the forearm of a 90/90 arm (elbow bent forward) turning down is internal rotation
    r = _pose("right_shoulder", (1, 0, 0), 40)
    assert humerus_angles(_K(r), "right")["internal rotation"][0] == pytest.approx(40, abs=0.5)
    back = _pose("right_shoulder", (0, 1, 0), -70)          # arm swung back from the T-pose
    assert _moves(body, "right_shoulder", "right_elbow", (0, 1, 0), -70) @ -FWD > 0
    assert humerus_angles(_K(back), "right")["extension"][0] == pytest.approx(70, abs=0.5)

"""The SMPL-X skeleton: 55 joint names in SMPL-X order and the kinematic tree (parent of each joint)."""

from __future__ import annotations

_FINGERS = ("index", "middle", "pinky", "ring", "thumb")

JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
    "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist", "jaw", "left_eye_smplhf", "right_eye_smplhf",
) + tuple(f"left_{f}{i}" for f in _FINGERS for i in (1, 2, 3)) \
  + tuple(f"right_{f}{i}" for f in _FINGERS for i in (1, 2, 3))

NUM_JOINTS = 55
assert len(JOINT_NAMES) == NUM_JOINTS


def _parents() -> tuple[int, ...]:
    body = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15]
    for wrist, start in ((20, 25), (21, 40)):
        for f in range(5):
            j = start + 3 * f
            body += [wrist, j, j + 1]
    return tuple(body)


PARENTS: tuple[int, ...] = _parents()
JOINT_INDEX = {n: i for i, n in enumerate(JOINT_NAMES)}
NUM_BODY_JOINTS = JOINT_INDEX["right_wrist"] + 1   # 22: pelvis .. wrists, without face and fingers
RIGHT_HAND_JOINTS = (JOINT_INDEX["right_wrist"],) + tuple(
    i for i, n in enumerate(JOINT_NAMES) if n.startswith("right_") and n[6:-1] in _FINGERS)
LEFT_HAND_JOINTS = (JOINT_INDEX["left_wrist"],) + tuple(
    i for i, n in enumerate(JOINT_NAMES) if n.startswith("left_") and n[5:-1] in _FINGERS)
LEFT_FOOT_JOINTS = (JOINT_INDEX["left_ankle"], JOINT_INDEX["left_foot"])
RIGHT_FOOT_JOINTS = (JOINT_INDEX["right_ankle"], JOINT_INDEX["right_foot"])

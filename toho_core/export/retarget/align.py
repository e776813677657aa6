"""Rest-pose alignment of a rig to our skeleton: which way it faces, how big it is, where its
floor is, and one rest-offset rotation per mapped bone.

Why per-bone offsets: our rest pose is a T-pose with every joint frame the world frame; a rig's
rest may be an A-pose (arms 30-45 degrees down) and its bone frames point anywhere (Mixamo's +Y
along the bone, Unreal's +X). For a mapped bone b driven by our joint j, the offset ``A_b`` is the
smallest rotation taking the rig's rest bone direction onto ours (from the joint to the next
mapped joint down the limb), so ``world_b(t) = G_j(t) A_b rest_b``: the bone points where our bone
points, every frame, and at our rest pose the rig stands in our T-pose. The pelvis uses two
directions (up the spine and across the hips); joints with no mapped joint below them (head,
toes, finger tips) take their nearest mapped parent's offset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...body.skeleton import JOINT_INDEX, PARENTS
from ...data.synth.kinematics import look_rotation
from ...errors import InputError
from ...geometry.rotations import np_rotation_about_y

MAX_TILT_DEG = 45.0   # a rig whose spine leans further from +Y is lying down (a wrong up axis)


def _next_joint() -> dict[str, str]:
    """Joint -> the joint its bone points to (the direction used for the rest offset)."""
    nxt = {"pelvis": "spine1", "spine1": "spine2", "spine2": "spine3", "spine3": "neck", "neck": "head"}
    for s in ("left", "right"):
        nxt.update({f"{s}_collar": f"{s}_shoulder", f"{s}_shoulder": f"{s}_elbow",
                    f"{s}_elbow": f"{s}_wrist", f"{s}_wrist": f"{s}_middle1", f"{s}_hip": f"{s}_knee",
                    f"{s}_knee": f"{s}_ankle", f"{s}_ankle": f"{s}_foot"})
        for f in ("index", "middle", "pinky", "ring", "thumb"):
            nxt.update({f"{s}_{f}1": f"{s}_{f}2", f"{s}_{f}2": f"{s}_{f}3"})
    return nxt


NEXT_JOINT = _next_joint()


def between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking direction ``u`` onto direction ``v``."""
    u = u / np.linalg.norm(u)
    v = v / np.linalg.norm(v)
    axis = np.cross(u, v)
    s, c = float(np.linalg.norm(axis)), float(u @ v)
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        perp = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.9 else [0, 1.0, 0])
        axis, s, c = perp / np.linalg.norm(perp), 0.0, -1.0
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        return np.eye(3) + 2 * k @ k
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]) / s
    return np.eye(3) + s * k + (1 - c) * k @ k


def facing(rest_pos: np.ndarray, bone: dict[str, int], where: str) -> np.ndarray:
    """(3, 3) turn about +Y that makes the rig face +Z with its left at +X, like our body."""
    lat = rest_pos[bone["left_hip"]] - rest_pos[bone["right_hip"]]
    lat[1] = 0.0
    if np.linalg.norm(lat) < 1e-6:
        raise InputError(f"{where}: the left and right hip bones are at the same place; cannot "
                         "tell which way the rig faces")
    turn = np_rotation_about_y(np.arctan2(lat[2], lat[0]))   # takes lat onto +X
    top = next((bone[j] for j in ("neck", "spine3", "spine2", "head", "spine1") if j in bone), None)
    if top is not None:
        up = turn @ (rest_pos[top] - rest_pos[bone["pelvis"]])
        tilt = np.degrees(np.arccos(np.clip(up[1] / max(np.linalg.norm(up), 1e-12), -1, 1)))
        if tilt > MAX_TILT_DEG:
            raise InputError(f"{where}: the rig's spine leans {tilt:.0f} degrees from the up axis "
                             "(+Y); it is lying down or was exported with another up axis than "
                             "its file says: re-export it standing, Y or Z up as the file states")
    return turn


def leg_length(pos: np.ndarray, idx: dict[str, int]) -> float:
    """Mean hip-knee-ankle length of the two legs (m)."""
    total = 0.0
    for s in ("left", "right"):
        h, k, a = (pos[idx[f"{s}_{n}"]] for n in ("hip", "knee", "ankle"))
        total += np.linalg.norm(k - h) + np.linalg.norm(a - k)
    return total / 2


@dataclass
class Alignment:
    """How a rig's rest lines up with our rest for one body shape."""

    turn: np.ndarray          # (3, 3) the rig's facing turn (applied to the whole rig)
    scale: float              # rig leg length / our leg length
    floor: float              # the rig's floor height (after the turn), from its ankles
    offsets: np.ndarray       # (B, 3, 3) A_b per bone (identity for unmapped bones)
    joint_of: np.ndarray      # (B,) our joint driving bone b, -1 if none


def rest_offsets(src_rest: np.ndarray, rest_pos: np.ndarray, bone: dict[str, int], n_bones: int
                 ) -> np.ndarray:
    """A_b for every bone (module doc); ``bone``: our joint -> bone index, rig rest after the turn."""
    off = np.tile(np.eye(3), (n_bones, 1, 1))
    done: dict[str, np.ndarray] = {}
    for j in sorted(bone, key=lambda n: JOINT_INDEX[n]):          # parents first
        b = bone[j]
        if j == "pelvis":
            up_j = next((n for n in ("spine1", "spine2", "spine3", "neck") if n in bone), None)
            if up_j is not None:
                src_up = src_rest[JOINT_INDEX[up_j]] - src_rest[JOINT_INDEX[j]]
                src_lat = src_rest[JOINT_INDEX["left_hip"]] - src_rest[JOINT_INDEX["right_hip"]]
                tgt_up = rest_pos[bone[up_j]] - rest_pos[b]
                tgt_lat = rest_pos[bone["left_hip"]] - rest_pos[bone["right_hip"]]
                done[j] = look_rotation(tgt_up, tgt_lat, src_up, src_lat)
            else:
                done[j] = np.eye(3)
        else:
            c = NEXT_JOINT.get(j)
            while c is not None and c not in bone:
                c = NEXT_JOINT.get(c)
            if c is not None:
                d_src = src_rest[JOINT_INDEX[c]] - src_rest[JOINT_INDEX[j]]
                d_tgt = rest_pos[bone[c]] - rest_pos[b]
                if np.linalg.norm(d_tgt) < 1e-6 or np.linalg.norm(d_src) < 1e-6:
                    c = None
            if c is not None:
                done[j] = between(d_tgt, d_src)
            else:                                   # the nearest mapped parent's offset
                p = PARENTS[JOINT_INDEX[j]]
                while p >= 0 and list(JOINT_INDEX)[p] not in done:
                    p = PARENTS[p]
                done[j] = done[list(JOINT_INDEX)[p]] if p >= 0 else np.eye(3)
        off[b] = done[j]
    return off

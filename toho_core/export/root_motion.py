"""Root-motion export: a ``root`` bone on the floor under the pelvis that carries the body's
horizontal travel and heading, with the pelvis as its child.

Why: game engines (Unreal's root motion, Unity's Mecanim "root transform") drive the character's
capsule from the top bone of the skeleton. Our takes key the pelvis in world space (SMPL-X), which
engines play "in place" or not at all. The split is done once, here, for every exporter that
writes a skeleton (glTF, FBX):

- root translation = (pelvis x, 0, pelvis z): on the floor (y = 0), under the pelvis;
- root rotation = the pelvis's heading, a rotation about +Y only (see :func:`heading`), unwrapped
  so it is continuous over time (a take that turns 200 degrees keys 200 degrees, not a jump);
- the pelvis, now the root's child, keeps the rest: local translation ``Ry^T (p - r)`` and local
  rotation ``Ry^T R0``, so ``root @ pelvis`` is the pelvis's world transform and every world joint
  position is unchanged.

At rest the root sits at the origin with no rotation, so the rest pose and the skin's bind matrices
of the other 55 joints are those of the in-place export. The name is ``root`` (Unreal's mannequin and
Unity's humanoid rigs expect a bone of that name at the top of the hierarchy); SMPL-X has no joint of
that name. The object is a separate node in world space in every file and is not affected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..geometry.rotations import matrix_to_quaternion
from .common import continuous_quaternions

ROOT_BONE = "root"
_DEGENERATE = 1e-6  # |(sin, cos)| of the heading below this: no heading (tilted ~180 deg), hold the last


@dataclass
class RootMotion:
    """One take's root-bone track and the pelvis's local track under it (float64, world +Y up)."""

    yaw: np.ndarray          # (T,) heading about +Y in radians, unwrapped (continuous)
    root_pos: np.ndarray     # (T, 3) (pelvis x, 0, pelvis z)
    root_rot: np.ndarray     # (T, 3, 3) Ry(yaw)
    root_quat: np.ndarray    # (T, 4) (0, sin(yaw/2), 0, cos(yaw/2)) (x, y, z, w), continuous
    pelvis_pos: np.ndarray   # (T, 3) pelvis translation in the root's frame
    pelvis_rot: np.ndarray   # (T, 3, 3) pelvis rotation in the root's frame
    pelvis_quat: np.ndarray  # (T, 4) the same as unit quaternions (x, y, z, w), sign-continuous


def heading(rot: np.ndarray) -> np.ndarray:
    """(T, 3, 3) world rotations -> (T,) their heading about +Y in radians, unwrapped.

    The heading is the rotation about +Y closest to ``R`` (it maximises trace(Ry(a)^T R)):
    ``a = atan2(R[0,2] - R[2,0], R[0,0] + R[2,2])``. It is exact for a yaw followed by one tilt
    (a lean forward or sideways), unlike the twist of a swing-twist split, and needs no "forward"
    axis that can point straight up. It is undefined only when the body is turned upside down
    about a horizontal axis (both terms vanish); such frames keep the previous frame's heading (the
    next defined one at the start; 0 if none is), so the track never jumps there.
    """
    r = np.asarray(rot, dtype=np.float64)
    s = r[:, 0, 2] - r[:, 2, 0]
    c = r[:, 0, 0] + r[:, 2, 2]
    ok = np.hypot(s, c) > _DEGENERATE
    a = np.arctan2(s, c)
    if not ok.all():
        if not ok.any():
            return np.zeros(len(r))
        idx = np.where(ok, np.arange(len(r)), -1)
        idx = np.maximum.accumulate(idx)                 # last defined frame at or before t
        idx[idx < 0] = int(np.argmax(ok))                # leading frames: the first defined one
        a = a[idx]
    return np.unwrap(a)


def yaw_matrices(yaw: np.ndarray) -> np.ndarray:
    """(T,) angles -> (T, 3, 3) rotations about +Y (right-handed: +Z turns towards +X)."""
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros((len(yaw), 3, 3))
    out[:, 0, 0], out[:, 0, 2] = c, s
    out[:, 1, 1] = 1.0
    out[:, 2, 0], out[:, 2, 2] = -s, c
    return out


def split_root_motion(pelvis_pos: np.ndarray, pelvis_rot: np.ndarray) -> RootMotion:
    """Split the pelvis's world track into a floor root bone and the pelvis's local track under it.

    pelvis_pos: (T, 3) world pelvis positions (``Tracks.root_pos``: J_rest[0] + transl).
    pelvis_rot: (T, 3, 3) world pelvis rotations (the SMPL-X global orientation, ``Tracks.rot[:, 0]``).
    """
    p = np.asarray(pelvis_pos, dtype=np.float64)
    r0 = np.asarray(pelvis_rot, dtype=np.float64)
    yaw = heading(r0)                                                  # (T,)
    ry = yaw_matrices(yaw)                                             # (T, 3, 3)
    root = p.copy()
    root[:, 1] = 0.0
    ryt = np.swapaxes(ry, 1, 2)
    local_rot = ryt @ r0                                               # (T, 3, 3)
    local_pos = np.einsum("tij,tj->ti", ryt, p - root)                 # (T, 3)
    zero = np.zeros_like(yaw)
    root_quat = np.stack([zero, np.sin(yaw / 2), zero, np.cos(yaw / 2)], -1)  # continuous: yaw is
    pq = matrix_to_quaternion(torch.as_tensor(local_rot)).numpy()      # (T, 4) x, y, z, w
    return RootMotion(yaw=yaw, root_pos=root, root_rot=ry, root_quat=root_quat, pelvis_pos=local_pos,
                      pelvis_rot=local_rot, pelvis_quat=continuous_quaternions(pq))

"""A user's skeleton (bone names, hierarchy, rest transforms) and one take animated on it.

Everything is float64 numpy in our world convention (+Y up, metres, right-handed). A bone's rest
transform is rigid (rotation + translation): a rig file's scale (a centimetre rig, an armature
node scaled by 0.01) is folded into the translations when it is read, so local rotations stay the
rig's own and only lengths change unit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class TargetSkeleton:
    """Bones in parent-before-child order."""

    names: tuple[str, ...]        # (B,)
    parents: np.ndarray           # (B,) int, -1 for a top bone
    rest_world: np.ndarray        # (B, 4, 4) rigid rest (bind) transforms in our world frame
    source: str = ""              # the file it was read from (for messages)

    def __post_init__(self) -> None:
        self.parents = np.asarray(self.parents, dtype=np.int64)
        for b, p in enumerate(self.parents):
            if p >= b:
                raise ValueError("bones must come parent first")

    @property
    def n_bones(self) -> int:
        return len(self.names)

    def index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.names)}

    def rest_local(self) -> tuple[np.ndarray, np.ndarray]:
        """Local rest rotations (B, 3, 3) and translations (B, 3) (top bones: their world)."""
        r, t = local_from_world(self.rest_world[None, :, :3, :3], self.rest_world[None, :, :3, 3],
                                self.parents)
        return r[0], t[0]

    def with_rest(self, rest_world: np.ndarray) -> TargetSkeleton:
        return TargetSkeleton(self.names, self.parents.copy(), rest_world, self.source)


@dataclass
class SkeletonAnimation:
    """One take on a target skeleton, as the writers key it."""

    name: str
    fps: float
    times: np.ndarray             # (T,) seconds from 0
    rot: np.ndarray               # (T, B, 3, 3) local rotations
    pos: np.ndarray               # (T, B, 3) local translations (rest where not keyed)
    keyed_translation: tuple[int, ...]   # bones whose translation is animated (the hips)


def local_from_world(rot: np.ndarray, pos: np.ndarray, parents: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """World (T, B, 3, 3) rotations and (T, B, 3) positions -> local ones (parent's frame)."""
    top = parents < 0
    par = np.where(top, 0, parents)
    pt = np.swapaxes(rot[:, par], -1, -2)                      # every bone's parent, at once
    lr = np.where(top[None, :, None, None], rot, pt @ rot)
    lp = np.where(top[None, :, None], pos, np.einsum("tbij,tbj->tbi", pt, pos - pos[:, par]))
    return lr, lp


def world_from_local(rot: np.ndarray, pos: np.ndarray, parents: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics: local (T, B, 3, 3), (T, B, 3) -> world rotations and positions."""
    wr, wp = rot.copy(), pos.copy()
    for b, p in enumerate(parents):
        if p < 0:
            continue
        wr[:, b] = wr[:, p] @ rot[:, b]
        wp[:, b] = wp[:, p] + np.einsum("tij,tj->ti", wr[:, p], pos[:, b])
    return wr, wp


def rigid(m: np.ndarray) -> np.ndarray:
    """(..., 4, 4) affine -> the nearest rigid transform (rotation by SVD, scale dropped)."""
    m = np.asarray(m, dtype=np.float64)
    u, _, vt = np.linalg.svd(m[..., :3, :3])
    r = u @ vt
    flip = np.linalg.det(r) < 0
    if np.any(flip):
        u[flip, :, -1] *= -1
        r = u @ vt
    out = np.zeros(m.shape[:-2] + (4, 4))
    out[..., :3, :3] = r
    out[..., :3, 3] = m[..., :3, 3]
    out[..., 3, 3] = 1.0
    return out

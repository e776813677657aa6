"""Numpy kinematics for the synthesizer: frames, forward kinematics and analytic two-bone IK
(rotations themselves: ``toho_core.geometry.rotations``, its numpy section).

Everything is vectorised over frames (leading T axis). The FK is the same as smplx's rigid
transform: a joint's world rotation is ``G_parent @ R_local`` and its position is
``p_parent + G_parent @ (J_j - J_parent)``; the root sits at ``J_0 + transl``.
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray


# ----------------------------------------------------------------------------- frames and profiles

def frame_from(primary: Array, secondary: Array) -> Array:
    """Orthonormal frame (..., 3, 3) with columns [primary, secondary (made orthogonal), cross]."""
    x = primary / np.linalg.norm(primary, axis=-1, keepdims=True)
    y = secondary - (secondary * x).sum(-1, keepdims=True) * x
    y = y / np.maximum(np.linalg.norm(y, axis=-1, keepdims=True), 1e-12)
    z = np.cross(x, y)
    return np.stack([x, y, z], -1)


def look_rotation(rest_a: Array, rest_b: Array, new_a: Array, new_b: Array) -> Array:
    """Rotation taking the rest frame (a, b) to the new frame (a', b'): a exactly, b as close as possible."""
    return frame_from(new_a, new_b) @ np.swapaxes(frame_from(rest_a, rest_b), -1, -2)


def min_jerk(s: Array) -> Array:
    """Minimum-jerk time profile on [0, 1] (zero velocity and acceleration at both ends)."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s ** 2)


def smoothstep(s: Array) -> Array:
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3 - 2 * s)


# ----------------------------------------------------------------------------- skeleton

class Skeleton:
    """Rest joints (55, 3) of one body shape + parents; FK over frames."""

    def __init__(self, rest_joints: Array, parents: Array):
        self.rest = np.asarray(rest_joints, dtype=np.float64)
        self.parents = np.asarray(parents, dtype=np.int64)
        off = self.rest.copy()
        off[1:] = self.rest[1:] - self.rest[self.parents[1:]]
        self.offsets = off  # (55, 3), offsets[0] = rest pelvis position

    def fk(self, rot: Array, transl: Array, upto: int | None = None) -> tuple[Array, Array]:
        """rot (T, 55, 3, 3) local rotations, transl (T, 3) -> world rotations and positions.

        ``upto``: only joints with index < upto are computed (parents always precede children).
        """
        t = rot.shape[0]
        n = rot.shape[1] if upto is None else upto
        g = np.zeros((t, n, 3, 3))
        p = np.zeros((t, n, 3))
        g[:, 0] = rot[:, 0]
        p[:, 0] = self.rest[0] + transl
        for j in range(1, n):
            par = self.parents[j]
            g[:, j] = g[:, par] @ rot[:, j]
            p[:, j] = p[:, par] + np.einsum("tij,j->ti", g[:, par], self.offsets[j])
        return g, p

    def bone_length(self, j: int) -> float:
        return float(np.linalg.norm(self.offsets[j]))


def two_bone_ik(root: Array, target: Array, pole: Array, len_a: float, len_b: float,
                max_reach: float = 0.999, max_bend_deg: float = 179.0) -> tuple[Array, Array, Array]:
    """Analytic two-bone IK over frames.

    root, target, pole: (T, 3) (pole = direction the middle joint should point to).
    max_bend_deg: the most the middle joint may bend (an elbow: about 150).
    Returns mid-joint positions (T, 3), the end position actually reached (T, 3; equals the
    target unless it was out of reach or too close) and the reach ratio (T,) before clamping.
    """
    d = target - root
    dist = np.linalg.norm(d, axis=-1)
    ratio = dist / (len_a + len_b)
    inner = np.deg2rad(180.0 - max_bend_deg)
    lo = max(abs(len_a - len_b) * 1.001 + 1e-6,
             float(np.sqrt(len_a ** 2 + len_b ** 2 - 2 * len_a * len_b * np.cos(inner))))
    dist_c = np.clip(dist, lo, max_reach * (len_a + len_b))
    u = d / np.maximum(dist, 1e-9)[:, None]
    end = root + u * dist_c[:, None]
    cos_a = (len_a ** 2 + dist_c ** 2 - len_b ** 2) / (2 * len_a * dist_c)
    ang = np.arccos(np.clip(cos_a, -1, 1))
    v = pole - (pole * u).sum(-1, keepdims=True) * u
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)
    mid = root + len_a * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
    return mid, end, ratio


def chain_rotations(rest_root: Array, rest_mid: Array, rest_end: Array, rest_pole: Array,
                    root: Array, mid: Array, end: Array, pole: Array) -> tuple[Array, Array]:
    """World rotations (T,3,3) of the two bones mapping the rest chain onto (root, mid, end).

    Each bone's rest direction goes exactly onto its new direction; the rest pole goes as close as
    possible onto ``pole`` (that fixes the twist), so the middle joint is a hinge.
    """
    # use the pole's part orthogonal to root->end: a pole with a large component along the limb
    # would otherwise flip sides of a bent bone from one frame to the next (a 180 deg twist)
    u = end - root
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    pole = pole - (pole * u).sum(-1, keepdims=True) * u
    ga = look_rotation((rest_mid - rest_root)[None], rest_pole[None], mid - root, pole)
    gb = look_rotation((rest_end - rest_mid)[None], rest_pole[None], end - mid, pole)
    return ga, gb

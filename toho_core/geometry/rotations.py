"""Rotation representations: 6D (Zhou et al. 2019), 3x3 matrices, axis-angle and quaternions.

6D is the first two *columns* of the rotation matrix, stored as ``[R[:,0], R[:,1]]`` -> ``(..., 6)``.
Quaternions are ``(x, y, z, w)`` (glTF order). Every function broadcasts over leading dimensions.

The one rotation module: torch functions for the networks and the pipeline, and at the end thin
float64 numpy wrappers (scipy does the maths) for the data readers and the synthesizer.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

Tensor = torch.Tensor
Array = np.ndarray


def rot6d_to_matrix(d6: Tensor) -> Tensor:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt on the two stored columns."""
    a1, a2 = d6[..., :3], d6[..., 3:6]
    b1 = F.normalize(a1, dim=-1, eps=1e-8)
    b2 = F.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1, eps=1e-8)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack((b1, b2, b3), dim=-1)  # columns


def matrix_to_rot6d(m: Tensor) -> Tensor:
    """(..., 3, 3) -> (..., 6): the first two columns."""
    return torch.cat((m[..., :, 0], m[..., :, 1]), dim=-1)


def axis_angle_to_matrix(aa: Tensor) -> Tensor:
    """(..., 3) -> (..., 3, 3), Rodrigues; below 1e-8 rad on the unnormalised axis with the series
    sin(t) ~ t, 1 - cos(t) ~ t^2 / 2 (exact in float64 there, and at zero)."""
    angle = aa.norm(dim=-1, keepdim=True)  # (..., 1)
    small = angle < 1e-8
    axis = aa / torch.where(small, torch.ones_like(angle), angle)   # small: aa itself (= t * axis)
    x, y, z = axis.unbind(-1)
    zero = torch.zeros_like(x)
    k = torch.stack((zero, -z, y, z, zero, -x, -y, x, zero), dim=-1).reshape(aa.shape[:-1] + (3, 3))
    s = torch.where(small, torch.ones_like(angle), torch.sin(angle))[..., None]
    c = torch.where(small, torch.full_like(angle, 0.5), 1 - torch.cos(angle))[..., None]
    eye = torch.eye(3, dtype=aa.dtype, device=aa.device).expand(k.shape)
    return eye + s * k + c * (k @ k)


def matrix_to_quaternion(m: Tensor) -> Tensor:
    """(..., 3, 3) -> (..., 4) unit quaternion (x, y, z, w) with w >= 0 (Shepperd's method)."""
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    tr = m00 + m11 + m22
    # four candidate (unnormalised) quaternions; pick the best-conditioned one per element
    q_w = torch.stack((m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                       m[..., 1, 0] - m[..., 0, 1], 1 + tr), -1)
    q_x = torch.stack((1 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0],
                       m[..., 0, 2] + m[..., 2, 0], m[..., 2, 1] - m[..., 1, 2]), -1)
    q_y = torch.stack((m[..., 0, 1] + m[..., 1, 0], 1 - m00 + m11 - m22,
                       m[..., 1, 2] + m[..., 2, 1], m[..., 0, 2] - m[..., 2, 0]), -1)
    q_z = torch.stack((m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                       1 - m00 - m11 + m22, m[..., 1, 0] - m[..., 0, 1]), -1)
    cands = torch.stack((q_w, q_x, q_y, q_z), -2)  # (..., 4, 4)
    score = torch.stack((tr, m00, m11, m22), -1)
    best = score.argmax(-1)
    q = torch.gather(cands, -2, best[..., None, None].expand(best.shape + (1, 4))).squeeze(-2)
    q = F.normalize(q, dim=-1)
    return torch.where(q[..., 3:4] < 0, -q, q)


def quaternion_to_matrix(q: Tensor) -> Tensor:
    """(..., 4) (x, y, z, w) -> (..., 3, 3); normalises first."""
    q = F.normalize(q, dim=-1)
    x, y, z, w = q.unbind(-1)
    m = torch.stack((
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ), -1)
    return m.reshape(q.shape[:-1] + (3, 3))


def quaternion_to_axis_angle(q: Tensor) -> Tensor:
    """(..., 4) (x, y, z, w) -> (..., 3), angle in [0, pi]."""
    q = F.normalize(q, dim=-1)
    q = torch.where(q[..., 3:4] < 0, -q, q)
    xyz, w = q[..., :3], q[..., 3:4]
    s = xyz.norm(dim=-1, keepdim=True)
    angle = 2 * torch.atan2(s, w)
    # angle / sin(angle/2), with its limit 2 at s -> 0
    factor = torch.where(s > 1e-8, angle / s.clamp_min(1e-12), torch.full_like(s, 2.0))
    return xyz * factor


def axis_angle_to_quaternion(aa: Tensor) -> Tensor:
    """(..., 3) -> (..., 4) (x, y, z, w)."""
    angle = aa.norm(dim=-1, keepdim=True)
    half = 0.5 * angle
    k = torch.where(angle > 1e-8, torch.sin(half) / angle.clamp_min(1e-12), 0.5 - angle ** 2 / 48)
    return torch.cat((aa * k, torch.cos(half)), -1)


def matrix_to_axis_angle(m: Tensor) -> Tensor:
    """(..., 3, 3) -> (..., 3)."""
    return quaternion_to_axis_angle(matrix_to_quaternion(m))


def rot6d_to_axis_angle(d6: Tensor) -> Tensor:
    return matrix_to_axis_angle(rot6d_to_matrix(d6))


def axis_angle_to_rot6d(aa: Tensor) -> Tensor:
    return matrix_to_rot6d(axis_angle_to_matrix(aa))


def identity_rot6d(*shape: int, dtype=torch.float32, device=None) -> Tensor:
    """Identity rotations in 6D, shape ``(*shape, 6)``."""
    e = torch.tensor([1.0, 0, 0, 0, 1.0, 0], dtype=dtype, device=device)
    return e.expand(*shape, 6).clone()


def rotation_about_y(angle: Tensor) -> Tensor:
    """(...,) heading angles (rad) -> (..., 3, 3) rotations about +Y (our up axis)."""
    c, s = torch.cos(angle), torch.sin(angle)
    o, z = torch.ones_like(angle), torch.zeros_like(angle)
    return torch.stack((c, z, s, z, o, z, -s, z, c), -1).reshape(angle.shape + (3, 3))


def slerp_quaternion(q0: Tensor, q1: Tensor, t: Tensor) -> Tensor:
    """Spherical interpolation of (..., 4) quaternions; t (...,) broadcasts against q0[..., 0]."""
    dot = (q0 * q1).sum(-1, keepdim=True)
    q1 = torch.where(dot < 0, -q1, q1)
    dot = dot.abs().clamp(max=1.0)
    t = t[..., None]
    theta = torch.acos(dot)
    sin_t = torch.sin(theta)
    lin = sin_t < 1e-6
    w0 = torch.where(lin, 1 - t, torch.sin((1 - t) * theta) / sin_t.clamp_min(1e-12))
    w1 = torch.where(lin, t, torch.sin(t * theta) / sin_t.clamp_min(1e-12))
    return F.normalize(w0 * q0 + w1 * q1, dim=-1)


# ----------------------------------------------------------------------------- numpy (float64)
def rot_axis(axis: Array, angle: Array | float) -> Array:
    """Rotation(s) about a fixed ``axis`` (3,) (normalised here) by ``angle`` (...,) -> (..., 3, 3)."""
    angle = np.asarray(angle, dtype=np.float64)
    axis = np.asarray(axis, dtype=np.float64)
    return np_axis_angle_to_matrix(angle[..., None] * (axis / np.linalg.norm(axis)))


def rot_x(a: Array | float) -> Array:
    """(...,) angles -> (..., 3, 3) rotations about +X."""
    return rot_axis(np.array([1.0, 0, 0]), a)


def rot_y(a: Array | float) -> Array:
    """(...,) angles -> (..., 3, 3) rotations about +Y (through scipy; see also np_rotation_about_y)."""
    return rot_axis(np.array([0, 1.0, 0]), a)


def np_rotation_about_y(angle: Array | float) -> Array:
    """:func:`rotation_about_y` in numpy: (...,) -> (..., 3, 3) ``[[c, 0, s], [0, 1, 0], [-s, 0, c]]``."""
    a = np.asarray(angle, dtype=np.float64)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack((c, z, s, z, o, z, -s, z, c), -1).reshape(a.shape + (3, 3))


def np_axis_angle_to_matrix(aa: Array) -> Array:
    """(..., 3) axis-angle -> (..., 3, 3)."""
    from scipy.spatial.transform import Rotation
    aa = np.asarray(aa, dtype=np.float64)
    return Rotation.from_rotvec(aa.reshape(-1, 3)).as_matrix().reshape(aa.shape[:-1] + (3, 3))


def np_matrix_to_axis_angle(m: Array) -> Array:
    """(..., 3, 3) -> (..., 3) axis-angle."""
    from scipy.spatial.transform import Rotation
    m = np.asarray(m, dtype=np.float64)
    return Rotation.from_matrix(m.reshape(-1, 3, 3)).as_rotvec().reshape(m.shape[:-2] + (3,))


def np_matrix_to_rot6d(m: Array) -> Array:
    """(..., 3, 3) -> (..., 6): the first two columns (as :func:`matrix_to_rot6d`)."""
    return np.concatenate([m[..., :, 0], m[..., :, 1]], -1)

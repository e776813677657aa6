"""One frame of an AMASS-style motion ``.npz`` as a start pose (issue #18): the body only.

The files are the ones ``toho export --format npz`` writes (``up_axis`` 'y') and AMASS's SMPL-X or
SMPL-H files (Z-up when they say nothing): ``poses`` (T, 165) or (T, 156) axis-angle in SMPL-X joint
order, ``trans`` (T, 3), optional ``betas``. Read without unpickling (body/data.py). Only what a
start pose needs is read and checked here (the whole take, object and all, is
``export.load_amass_npz``'s job; this one sits below the pipeline, which cannot import the exporters).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from .. import limits
from ..errors import InputError
from ..geometry.rotations import np_axis_angle_to_matrix

Array = np.ndarray
_Z_TO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])   # (x, y, z) -> (x, z, -y)


def _entry(a: dict, key: str, path: Path) -> Array:
    if key not in a:
        raise InputError(f"{path}: missing '{key}' (an AMASS-style npz has poses and trans)")
    x = a[key]
    if not isinstance(x, np.ndarray) or x.dtype.kind not in "biuf":
        raise InputError(f"{path}: '{key}' must be numbers, got {getattr(x, 'dtype', type(x).__name__)}")
    return x.astype(np.float64)


def frame_index(frame: int, n: int, path: str | os.PathLike) -> int:
    """``frame`` of a motion of ``n`` frames as an index (negative: from the end); InputError
    naming the file when it is out of range."""
    if not -n <= frame < n:
        raise InputError(f"{path}: frame {frame} is out of range: it has {n} frames (0..{n - 1}, or "
                         f"-{n}..-1 from the end)")
    return frame % n


def npz_frame(path: str | os.PathLike, frame: int, body) -> tuple[Array, Array, int]:
    """Frame ``frame`` (negative: from the end) of the motion file -> local rotations (55, 3, 3),
    the world pelvis position (3,) (Y-up, metres) and the frame's index. InputError naming the file
    and what is wrong (not an npz, missing or ill-shaped entries, frame out of range)."""
    from ..body.data import load_npz_safely
    p = Path(path)
    a = load_npz_safely(p)
    poses, trans = _entry(a, "poses", p), _entry(a, "trans", p)
    if poses.ndim != 2 or poses.shape[1] not in (165, 156) or trans.shape != (len(poses), 3):
        raise InputError(f"{p}: poses must be (T, 165) SMPL-X or (T, 156) SMPL-H axis-angle and trans "
                         f"(T, 3), got {poses.shape} and {trans.shape}")
    f = frame_index(frame, len(poses), p)
    q, t = poses[f], trans[f]
    if q.shape[0] == 156:                        # SMPL-H: no jaw and eyes
        q = np.concatenate([q[:66], np.zeros(9), q[66:]])
    if not (np.isfinite(q).all() and np.isfinite(t).all()):
        raise InputError(f"{p}: frame {f} holds NaN or infinite values")
    if np.abs(q).max() > limits.MAX_ANGLE_RAD or np.abs(t).max() > limits.WORLD_EXTENT_M:
        raise InputError(f"{p}: frame {f} holds angles beyond {limits.MAX_ANGLE_RAD:g} rad or a "
                         f"translation beyond {limits.WORLD_EXTENT_M:g} m")
    betas = np.zeros(10)
    if "betas" in a:
        b = _entry(a, "betas", p).reshape(-1)[:10]
        betas[:len(b)] = b
        limits.check_betas(betas.tolist(), str(p), "'betas'")
    rot = np_axis_angle_to_matrix(q.reshape(55, 3))
    with torch.no_grad():
        j0 = body.rest_joints(torch.as_tensor(betas, dtype=torch.float32)[None])[0, 0].double().numpy()
    pelvis = j0 + t
    raw = a.get("up_axis")
    up = str(raw.reshape(-1)[0]).lower() if isinstance(raw, np.ndarray) and raw.size == 1 else "z"
    if up not in ("y", "z"):
        raise InputError(f"{p}: up axis must be 'y' or 'z', got {up!r}")
    if up == "z":
        rot = rot.copy()
        rot[0] = _Z_TO_Y @ rot[0]
        pelvis = _Z_TO_Y @ pelvis
    return rot, pelvis, f

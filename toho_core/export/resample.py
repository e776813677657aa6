"""Resample a Take to another frame count and/or frame rate (slerp for rotations, lerp otherwise).

Why: ``toho export --frames/--fps`` must re-bake a stored motion at the user's timing without the
pipeline. Rules:
- ``fps`` only: the same motion sampled at the new rate, at exactly k / fps for k = 0, 1, ... up to
  the end (n = floor(duration * fps) + 1; the end pose is kept when duration * fps is whole);
- ``n_frames`` only: the same duration in ``n_frames`` frames (fps = (n - 1) / duration);
- both: ``n_frames`` frames spanning the whole motion, played at ``fps`` (i.e. retimed: slower or
  faster than the source), which is how a re-timed interaction is baked.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from .. import limits
from ..errors import InputError
from ..geometry.rotations import (
    matrix_to_quaternion,
    matrix_to_rot6d,
    quaternion_to_matrix,
    rot6d_to_matrix,
    slerp_quaternion,
)
from ..motion.take import Take


def _slerp_track(q: torch.Tensor, i0: torch.Tensor, i1: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
    """q (T, ..., 4); i0, i1, a (N,) -> (N, ..., 4)."""
    q0, q1 = q[i0], q[i1]
    w = a.reshape((-1,) + (1,) * (q.dim() - 2)).expand(q0.shape[:-1])
    return slerp_quaternion(q0, q1, w)


def target_frames(n_src: int, fps_src: float, n_frames: int | None, fps: float | None
                  ) -> tuple[int, float]:
    """Frame count and rate of a motion of ``n_src`` frames at ``fps_src`` re-baked at
    ``n_frames`` and/or ``fps`` (the module's rules; None for both: unchanged)."""
    if n_frames is None and fps is None:
        return int(n_src), float(fps_src)
    dur = (n_src - 1) / fps_src if n_src > 1 else 0.0
    if n_frames is None:
        assert fps is not None  # both None returned above
        return int(np.floor(dur * fps + 1e-6)) + 1, float(fps)
    n = int(n_frames)
    if fps is not None:
        return n, float(fps)
    return n, (n - 1) / dur if dur > 0 and n > 1 else float(fps_src)


def resample_take(take: Take, n_frames: int | None = None, fps: float | None = None) -> Take:
    """A new Take at ``n_frames`` and/or ``fps`` (see module doc); the input is not modified."""
    if n_frames is None and fps is None:
        return take
    take.validate()
    if fps is not None:
        limits.check_fps(fps, "fps")
    if n_frames is not None:
        limits.check_int(n_frames, "frame count", 1, limits.MAX_FRAMES, unit="frames")
    src_t = take.n_frames
    n, new_fps = target_frames(src_t, take.fps, n_frames, fps)
    if n > limits.MAX_FRAMES:  # before the arrays are allocated
        raise InputError(f"take '{take.name}' at {new_fps:g} fps would have {n} frames; at most "
                         f"{limits.MAX_FRAMES}: lower --fps or give --frames")
    if n_frames is None:   # the new rate over the same duration: source frames at k / fps
        src_pos = np.minimum(np.arange(n) * take.fps / new_fps, src_t - 1)
    else:                  # n frames spanning the whole motion
        src_pos = np.linspace(0.0, src_t - 1, n) if n > 1 else np.zeros(1)
    pos = torch.as_tensor(src_pos, dtype=torch.float64)
    i0 = pos.floor().long().clamp(0, src_t - 1)
    i1 = (i0 + 1).clamp(max=src_t - 1)
    a = (pos - i0.double()).clamp(0.0, 1.0)

    def lerp(x: torch.Tensor) -> torch.Tensor:
        x = x.double()
        w = a.reshape((-1,) + (1,) * (x.dim() - 1))
        return (1 - w) * x[i0] + w * x[i1]

    q = matrix_to_quaternion(rot6d_to_matrix(take.pose.double()))         # (T, 55, 4)
    pose = matrix_to_rot6d(quaternion_to_matrix(_slerp_track(q, i0, i1, a)))
    oq = matrix_to_quaternion(take.obj_rot.double())                        # (T, 4)
    obj_rot = quaternion_to_matrix(_slerp_track(oq, i0, i1, a))
    near = torch.where(a < 0.5, i0, i1)
    dt = take.pose.dtype
    return dataclasses.replace(
        take, fps=new_fps, pose=pose.to(dt), transl=lerp(take.transl).to(dt),
        obj_transl=lerp(take.obj_transl).to(dt), obj_rot=obj_rot.to(take.obj_rot.dtype),
        contact=take.contact[near] if take.contact is not None else None,
        penetration=lerp(take.penetration).to(take.penetration.dtype)
        if take.penetration is not None else None,
        meta={**take.meta, "resampled_from": {"frames": src_t, "fps": take.fps}})

"""A Take: one interaction baked at a chosen frame count and timing. What viewers and exporters eat."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
import trimesh

from ..errors import InputError


@dataclass
class Take:
    """Per-frame body and object tracks (world frame, +Y up, metres).

    pose (T,55,6) 6D local joint rotations, transl (T,3) SMPL-X root translation,
    obj_transl (T,3) and obj_rot (T,3,3) place the object mesh (object frame) in the world.
    """

    name: str
    fps: float
    betas: torch.Tensor        # (10,)
    pose: torch.Tensor         # (T, 55, 6)
    transl: torch.Tensor       # (T, 3)
    obj_transl: torch.Tensor   # (T, 3)
    obj_rot: torch.Tensor      # (T, 3, 3)
    obj_mesh: trimesh.Trimesh
    obj_name: str = "object"
    contact: torch.Tensor | None = None      # (T,) bool: right hand touches the object
    penetration: torch.Tensor | None = None  # (T,) m: deepest hand vertex inside the object (>= 0)
    meta: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.pose.shape[0])

    @property
    def duration(self) -> float:
        return (self.n_frames - 1) / self.fps if self.n_frames > 1 else 0.0

    def validate(self) -> None:
        """Raise InputError if the take cannot be exported or shown (empty, NaN, bad shapes)."""
        t = self.n_frames
        if t == 0:
            raise InputError(f"take '{self.name}' is empty (0 frames)")
        shapes = {"pose": (t, 55, 6), "transl": (t, 3), "obj_transl": (t, 3), "obj_rot": (t, 3, 3),
                  "betas": (10,)}
        for k, s in shapes.items():
            v = getattr(self, k)
            if tuple(v.shape) != s:
                raise InputError(f"take '{self.name}': {k} has shape {tuple(v.shape)}, expected {s}")
            bad = ~torch.isfinite(v)
            if bad.any():
                frames = torch.nonzero(bad.reshape(bad.shape[0], -1).any(1)).flatten().tolist() \
                    if v.dim() > 1 else []
                raise InputError(f"take '{self.name}': {k} has NaN/inf values"
                                 + (f" at frames {frames[:10]}" if frames else ""))
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise InputError(f"take '{self.name}': fps must be a positive finite number, got {self.fps}")
        if len(self.obj_mesh.faces) == 0:
            raise InputError(f"take '{self.name}': the object mesh has no faces")

    def object_matrices(self) -> np.ndarray:
        """(T, 4, 4) world transforms of the object."""
        m = np.tile(np.eye(4, dtype=np.float64), (self.n_frames, 1, 1))
        m[:, :3, :3] = self.obj_rot.detach().cpu().numpy()
        m[:, :3, 3] = self.obj_transl.detach().cpu().numpy()
        return m

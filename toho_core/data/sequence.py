"""The canonical interaction sequence both GRAB and the synthesizer load into."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh


@dataclass
class Sequence:
    """One recording at ``fps``, Y-up metres. Poses are 6D local rotations in SMPL-X joint order."""

    name: str
    task: str
    object_name: str
    subject: str
    fps: float
    betas: np.ndarray        # (10,)
    pose: np.ndarray         # (T, 55, 6)
    transl: np.ndarray       # (T, 3)
    obj_transl: np.ndarray   # (T, 3)
    obj_rot6d: np.ndarray    # (T, 6)
    obj_mesh: trimesh.Trimesh
    grasp_frame: int = 0     # first frame the right hand holds the object
    release_frame: int | None = None
    table: dict | None = None  # {'height', 'centre' (3,), 'size' (2,)} or None
    gender: str = "neutral"
    meta: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.pose.shape[0])

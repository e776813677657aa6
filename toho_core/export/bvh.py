"""BVH (Biovision hierarchy) writer: the 55-joint SMPL-X skeleton and one take's motion.

Conventions:
- Axes: +Y up, the body faces +Z, its left is +X (our world frame; SMPL-X is Y-up, so no axis swap).
- Units: metres by default (``unit="m"``); ``unit="cm"`` scales every offset and position by 100
  for tools that expect centimetres (MotionBuilder, many mocap libraries).
- Hierarchy: ``ROOT pelvis`` with OFFSET 0 0 0; every other joint's OFFSET is its shaped rest
  position minus its parent's. Leaf joints end with an ``End Site`` (cosmetic bone tip).
- Channels: the root has ``Xposition Yposition Zposition Zrotation Yrotation Xrotation``; every
  other joint ``Zrotation Yrotation Xrotation``. A joint's local rotation is Rz @ Ry @ Rx (the
  channel order, applied to column vectors), angles in degrees, made continuous frame to frame.
- Root position channels hold the world pelvis position J_rest[0] + transl[t] (SMPL-X semantics),
  absolute, so readers that add or ignore the root OFFSET agree (it is 0).
- One take per file (BVH has one motion); several takes -> several files.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import InputError
from ..motion.take import Take
from .common import Rig, build_rig, build_tracks, euler_filter

UNITS = {"m": 1.0, "cm": 100.0}


def _children(parents: np.ndarray) -> list[list[int]]:
    kids: list[list[int]] = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            kids[p].append(j)
    return kids


def joint_order(rig: Rig) -> list[int]:
    """Depth-first order of the joints as they appear in the HIERARCHY (= MOTION column order)."""
    kids = _children(rig.parents)
    order: list[int] = []

    def visit(j: int) -> None:
        order.append(j)
        for c in kids[j]:
            visit(c)
    visit(0)
    return order


def _hierarchy(rig: Rig, scale: float) -> str:
    kids = _children(rig.parents)
    lines: list[str] = ["HIERARCHY"]

    def fmt(v) -> str:
        return " ".join(f"{x * scale:.6f}" for x in v)

    def visit(j: int, depth: int) -> None:
        ind = "\t" * depth
        name = rig.joint_names[j]
        if j == 0:
            lines.append(f"ROOT {name}")
            lines.append("{")
            lines.append(f"\tOFFSET {fmt((0.0, 0.0, 0.0))}")
            lines.append("\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation")
        else:
            lines.append(f"{ind}JOINT {name}")
            lines.append(f"{ind}{{")
            lines.append(f"{ind}\tOFFSET {fmt(rig.local_offsets[j])}")
            lines.append(f"{ind}\tCHANNELS 3 Zrotation Yrotation Xrotation")
        for c in kids[j]:
            visit(c, depth + 1)
        if not kids[j]:
            off = rig.local_offsets[j]
            n = float(np.linalg.norm(off))
            tip = off * (0.5 if n > 1e-6 else 0.0) + (np.array([0.0, 0.05, 0.0]) if n <= 1e-6 else 0)
            lines.append(f"{ind}\tEnd Site")
            lines.append(f"{ind}\t{{")
            lines.append(f"{ind}\t\tOFFSET {fmt(tip)}")
            lines.append(f"{ind}\t}}")
        lines.append(f"{ind}}}")
    visit(0, 0)
    return "\n".join(lines) + "\n"


def encode(takes: Sequence[Take], body, bake_shape: bool = True, unit: str = "m") -> bytes:
    """The bytes of one .bvh file for exactly one take."""
    takes = list(takes)
    if len(takes) != 1:
        raise InputError(f"a BVH file holds one take, got {len(takes)}: export several files")
    if unit not in UNITS:
        raise InputError(f"BVH unit must be one of {sorted(UNITS)}, got {unit!r}")
    scale = UNITS[unit]
    take = takes[0]
    rig = build_rig(body, take.betas, bake_shape)
    tr = build_tracks(take, rig)
    order = joint_order(rig)
    t = tr.rot.shape[0]
    xyz = Rotation.from_matrix(tr.rot.reshape(-1, 3, 3)).as_euler("xyz").reshape(t, -1, 3)
    deg = np.degrees(euler_filter(xyz))                  # (T, 55, 3) as (x, y, z)
    zyx = deg[:, order][..., ::-1].reshape(t, -1)        # (T, 55*3) channel order Z Y X
    motion = np.concatenate([tr.root_pos * scale, zyx], 1)  # (T, 3 + 165)
    buf = io.StringIO()
    buf.write(_hierarchy(rig, scale))
    buf.write("MOTION\n")
    buf.write(f"Frames: {t}\n")
    buf.write(f"Frame Time: {1.0 / tr.fps:.8f}\n")
    np.savetxt(buf, motion, fmt="%.6f", delimiter=" ")
    return buf.getvalue().encode("ascii")

"""Object keyframes of the six tasks, placed from the person's own proportions.

Every target is measured on the body standing at its spot (shoulder, chest, mouth and eye heights,
arm length), so a taller person lifts higher and holds things out further: the final object offset
depends on body size, as the sampler's ablation needs. Keyframes are (time, position, rotation)
of the object in the world; ``ObjectTrack`` interpolates them smoothly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.spatial.transform import Rotation, Slerp

from ...geometry.rotations import rot_axis, rot_y
from .kinematics import min_jerk

Array = np.ndarray


@dataclass
class BodyFrame:
    """The person standing at the table (world frame, upright rest proportions)."""

    origin: Array      # (3,) floor point under the pelvis
    yaw: float
    fwd: Array         # (3,)
    left: Array        # (3,)
    pelvis: Array      # (3,)
    shoulder_r: Array  # (3,)
    chest: Array       # (3,)
    mouth: Array       # (3,)
    eyes: Array        # (3,)
    arm_len: float     # shoulder to wrist (m)
    height: float      # standing height (m)


@dataclass
class Keys:
    times: list[float]
    pos: list[Array]
    rot: list[Array]


def _lowest_y(mesh_vertices: Array, rot: Array, pos: Array) -> float:
    return float((mesh_vertices @ rot.T + pos)[:, 1].min())


def task_keys(task: str, rng: np.random.Generator, bf: BodyFrame, verts: Array, r0: Array,
              t0: Array, table_h: float, t_g: float) -> Keys:
    """Keyframes of the object from the grasp (time t_g, pose (r0, t0)) to the end of the task.

    verts: (N, 3) object mesh vertices in the object frame (for clearance above the table).
    """
    up = np.array([0.0, 1.0, 0.0])
    half_h = float(-verts[:, 1].min())
    radius = float(np.abs(verts[:, [0, 2]]).max())
    d1 = rng.uniform(0.3, 0.45)
    k = Keys([t_g, t_g + d1], [t0, t0 + up * rng.uniform(0.04, 0.07)], [r0, r0])
    t = t_g + d1

    def add(dt: float, p: Array, r: Array) -> None:
        nonlocal t
        t += dt
        k.times.append(t)
        k.pos.append(p)
        k.rot.append(r)

    sh_y = bf.shoulder_r[1]
    if task == "lift":
        dy = rng.uniform(0.35, 0.7) * (sh_y - table_h)
        p = t0 + up * max(dy, 0.1) - bf.fwd * rng.uniform(0.03, 0.12) + bf.left * rng.uniform(-0.03, 0.05)
        add(rng.uniform(0.8, 1.3), p, rot_y(rng.uniform(-0.2, 0.2)) @ r0)
    elif task == "pass":
        base = bf.shoulder_r.copy()
        p = base + bf.fwd * rng.uniform(0.85, 1.0) * bf.arm_len + bf.left * rng.uniform(0.08, 0.2)
        p[1] = bf.chest[1] + rng.uniform(-0.06, 0.06)
        add(rng.uniform(1.0, 1.5), p, rot_y(rng.uniform(-0.25, 0.25)) @ r0)
    elif task == "offhand":
        p = bf.origin + bf.fwd * rng.uniform(0.27, 0.36) + bf.left * rng.uniform(0.12, 0.24)
        p[1] = rng.uniform(bf.pelvis[1] + 0.12, bf.chest[1] - 0.05)
        add(rng.uniform(1.0, 1.5), p, rot_y(rng.uniform(0.2, 0.6)) @ r0)
    elif task == "drink":
        theta = np.deg2rad(rng.uniform(35, 65))
        r_mid = rot_axis(bf.left, -0.3 * theta) @ r0
        p_mid = bf.chest + bf.fwd * rng.uniform(0.22, 0.3) - bf.left * 0.05
        add(rng.uniform(0.6, 0.9), p_mid, r_mid)
        r_f = rot_axis(bf.left, -theta) @ r0
        top = bf.mouth + bf.fwd * (radius + rng.uniform(0.01, 0.025))
        add(rng.uniform(0.5, 0.8), top - r_f @ np.array([0.0, half_h, 0.0]), r_f)
    elif task == "pour":
        spot = t0 + bf.left * rng.uniform(0.12, 0.25) + bf.fwd * rng.uniform(-0.02, 0.1)
        theta = np.deg2rad(rng.uniform(60, 100))
        r_f = rot_axis(bf.fwd, -theta) @ r0
        top = spot.copy()
        top[1] = table_h + rng.uniform(0.14, 0.22) + half_h
        p_f = top - r_f @ np.array([0.0, half_h, 0.0])
        low = _lowest_y(verts, r_f, p_f)
        if low < table_h + 0.04:
            p_f = p_f + up * (table_h + 0.04 - low)
        p_mid = p_f + r_f @ np.array([0.0, half_h, 0.0]) - r0 @ np.array([0.0, half_h, 0.0]) + up * 0.03
        add(rng.uniform(0.7, 1.0), p_mid, r0)
        add(rng.uniform(0.6, 0.9), p_f, r_f)
    elif task == "inspect":
        p = bf.eyes + bf.fwd * rng.uniform(0.28, 0.38) + up * rng.uniform(-0.16, -0.06) \
            + bf.left * rng.uniform(-0.08, 0.02)
        b = np.deg2rad(rng.uniform(10, 30))
        r1 = rot_y(np.deg2rad(rng.uniform(25, 50))) @ rot_axis(bf.left, -b) @ r0
        add(rng.uniform(0.9, 1.3), p, r1)
        r2 = rot_y(-np.deg2rad(rng.uniform(25, 50))) @ rot_axis(bf.left, b) @ r0
        add(rng.uniform(0.8, 1.1), p + up * rng.uniform(-0.02, 0.02), r2)
        r3 = rot_y(np.deg2rad(rng.uniform(-20, 30))) @ rot_axis(bf.left, -0.5 * b) @ r0
        add(rng.uniform(0.6, 0.9), p + bf.fwd * rng.uniform(-0.03, 0.03), r3)
    else:
        raise ValueError(f"unknown task {task!r}")
    return k


class ObjectTrack:
    """Smooth object trajectory through keys: PCHIP positions, piecewise min-jerk slerp rotations."""

    def __init__(self, keys: Keys, hold_before: float = 0.3, hold_after: float = 0.3):
        t = np.array(keys.times)
        p = np.array(keys.pos)
        # repeated keys at both ends give zero velocity at the first and last key
        tt = np.concatenate([[t[0] - hold_before], t, [t[-1] + hold_after]])
        pp = np.concatenate([p[:1], p, p[-1:]])
        self.pos_f = PchipInterpolator(tt, pp, axis=0, extrapolate=True)
        self.t = t
        self.rots = Rotation.from_matrix(np.array(keys.rot))

    def __call__(self, times: Array) -> tuple[Array, Array]:
        tc = np.clip(times, self.t[0], self.t[-1])
        pos = self.pos_f(tc)
        rot = np.empty((len(times), 3, 3))
        seg = np.clip(np.searchsorted(self.t, tc, side="right") - 1, 0, len(self.t) - 2)
        for i in range(len(self.t) - 1):
            sel = seg == i
            if not sel.any():
                continue
            s = min_jerk((tc[sel] - self.t[i]) / max(self.t[i + 1] - self.t[i], 1e-9))
            sl = Slerp([0.0, 1.0], self.rots[[i, i + 1]])
            rot[sel] = sl(s).as_matrix()
        return pos, rot

"""Two-bone IK on a retargeted limb: move its end (ankle, wrist) onto a target where a weight says
so, keeping the end bone's world rotation (the foot and the hand keep their orientation).

The chain is (upper, lower, end) bones, e.g. thigh, calf, foot. The knee/elbow stays in the plane
it bends in (its pole is its own offset from the hip-ankle line; a straight limb bends about the
rest pole carried by the upper bone). Frames with weight 0 are left exactly as they are.
"""

from __future__ import annotations

import numpy as np

from ...data.synth.kinematics import look_rotation, two_bone_ik
from ...geometry.rotations import np_axis_angle_to_matrix


def solve_chain(world_rot: np.ndarray, world_pos: np.ndarray, chain: tuple[int, int, int],
                target: np.ndarray, weight: np.ndarray, rest_pole: np.ndarray) -> np.ndarray:
    """New world rotations (T, B, 3, 3) of the chain's two upper bones (the rest unchanged).

    world_rot (T, B, 3, 3) / world_pos (T, B, 3): the pose before IK; target (T, 3) world end
    positions; weight (T,) in [0, 1] blends the end from where it is (0) onto the target (1);
    rest_pole (3,) the bend direction in the upper bone's frame (used when the limb is straight).
    """
    up, lo, end = chain
    out = world_rot.copy()
    on = weight > 1e-6
    if not on.any():
        return out
    a, b, c = world_pos[on, up], world_pos[on, lo], world_pos[on, end]
    goal = c + weight[on, None] * (target[on] - c)
    len_a = float(np.median(np.linalg.norm(b - a, axis=-1)))
    len_b = float(np.median(np.linalg.norm(c - b, axis=-1)))
    u = (c - a) / np.maximum(np.linalg.norm(c - a, axis=-1, keepdims=True), 1e-12)
    pole = (b - a) - ((b - a) * u).sum(-1, keepdims=True) * u
    carried = np.einsum("tij,j->ti", world_rot[on, up], rest_pole)
    straight = np.linalg.norm(pole, axis=-1) < 1e-3 * len_a
    pole[straight] = carried[straight]
    mid, reach, _ = two_bone_ik(a, goal, pole, len_a, len_b)
    d_up = look_rotation(b - a, pole, mid - a, pole)                 # (N, 3, 3) world deltas
    d_lo = look_rotation(c - b, pole, reach - mid, pole)
    out[on, up] = d_up @ world_rot[on, up]
    out[on, lo] = d_lo @ world_rot[on, lo]
    return out


def collar_assist(world_rot: np.ndarray, world_pos: np.ndarray, collar: int, chain: tuple[int, int, int],
                  target: np.ndarray, weight: np.ndarray, reach: float = 0.999,
                  max_deg: float = 25.0) -> tuple[np.ndarray, np.ndarray]:
    """Turn the collar (clavicle) towards a hand target the arm cannot reach (a rig with a
    shorter arm than ours): the shoulder moves along its sphere about the collar joint until the
    target is within ``reach`` x the straight arm, at most ``max_deg``; a person reaching far
    protracts and lifts the shoulder girdle the same way. Returns new world rotations (the
    collar's only; the arm keeps its world rotations) and positions (the arm's three joints
    moved with the shoulder) for :func:`solve_chain`. Frames in reach are left as they are."""
    up, lo, end = chain
    rot, pos = world_rot.copy(), world_pos.copy()
    c, s = world_pos[:, collar], world_pos[:, up]
    len_arm = float(np.median(np.linalg.norm(world_pos[:, lo] - s, axis=-1)
                            + np.linalg.norm(world_pos[:, end] - world_pos[:, lo], axis=-1)))
    goal = world_pos[:, end] + weight[:, None] * (target - world_pos[:, end])
    short = np.linalg.norm(goal - s, axis=-1) - reach * len_arm
    on = (short > 0) & (weight > 1e-6)
    if not on.any():
        return rot, pos
    v = s[on] - c[on]                                                # (N, 3) the collar bone
    r = np.linalg.norm(v, axis=-1)
    to_g = goal[on] - c[on]
    dist = np.linalg.norm(to_g, axis=-1)
    phi0 = np.arccos(np.clip((v * to_g).sum(-1) / np.maximum(r * dist, 1e-12), -1, 1))
    # the angle between the collar and the goal at which the shoulder is reach x arm from it
    L = reach * len_arm
    phi = np.arccos(np.clip((r ** 2 + dist ** 2 - L ** 2) / np.maximum(2 * r * dist, 1e-12), -1, 1))
    turn = np.clip(phi0 - phi, 0.0, np.deg2rad(max_deg))             # (N,) rad
    axis = np.cross(v, to_g)
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    d = np_axis_angle_to_matrix(axis * turn[:, None])                # (N, 3, 3) world delta
    rot[on, collar] = d @ world_rot[on, collar]
    s_new = c[on] + np.einsum("nij,nj->ni", d, v)
    for b in chain:
        pos[on, b] = world_pos[on, b] + (s_new - s[on])
    return rot, pos


def contact_weights(contact: np.ndarray, ramp: int) -> np.ndarray:
    """(T,) bool contact frames -> (T,) weights: 1 on contact, easing to 0 over ``ramp`` frames."""
    t = len(contact)
    idx = np.flatnonzero(contact)
    if len(idx) == 0:
        return np.zeros(t)
    dist = np.abs(np.arange(t)[:, None] - idx[None]).min(1)          # frames to the nearest contact
    s = np.clip(1 - dist / max(ramp + 1, 1), 0, 1)
    return s * s * (3 - 2 * s)


def contact_runs(contact: np.ndarray) -> list[tuple[int, int]]:
    """(T,) bool -> [(start, stop)] of each run of True (stop exclusive)."""
    c = np.concatenate([[False], np.asarray(contact, bool), [False]])
    edges = np.flatnonzero(np.diff(c.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))

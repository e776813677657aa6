"""Placing a carried grasp at a new object pose: the right arm turned so the wrist holds the object
as the carried keyframe holds it (put-down, #18; every manipulation's final keyframe, #15).

A carried grasp keeps the hand-to-object transform. The goal net and the refinement give the
keyframe's body; the hand is then placed exactly where the carried wrist-to-object transform puts it
at the new object pose, so the paper's closed-form object motion (fingertips relative to the palm)
ends with the object there. Only the right shoulder, elbow and wrist turn, solved in closed form
for any elbow swivel (the free turn of the elbow about the shoulder-wrist line): the elbow as a
hinge (flexion about its rest +Y, as the quality suite measures it) with half the forearm's twist,
the wrist the rest of the hand's turn; the swivel is the one among :data:`SWIVEL_STEPS` whose arm
passes its anatomical ranges (quality/anatomy.py) the least, nearest the goal net's arm. A wrist
that must turn 60 deg with a tilted mug turns the forearm and the shoulder with it, as a person does,
instead of bending the wrist 100 deg.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from ..body.skeleton import JOINT_INDEX as J
from ..geometry.rotations import matrix_to_rot6d, rot6d_to_matrix

Tensor = torch.Tensor
REACH = 0.999          # fraction of the straight arm the IK may use
SWIVEL_STEPS = 48      # elbow swivel candidates (7.5 deg apart)
SWIVEL_PREF = 2.0      # deg^2 of anatomical excess one radian of swivel from the goal net's arm costs
ARM = ("right_shoulder", "right_elbow", "right_forearm", "right_wrist")   # the joints a carry turns
# (K, 55, 3, 3) local rotations, (55, 3) rest joints -> (K,) squared range excess (deg^2): the
# quality suite's ``anatomy.pose_excess`` over :data:`ARM`, handed in by the pipeline (a stage
# module does not import the quality suite's)
ExcessFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _rot(axis: np.ndarray, ang: np.ndarray) -> np.ndarray:
    """(3,) or (K, 3) unit axes, (K,) angles -> (K, 3, 3) Rodrigues rotations."""
    a = np.broadcast_to(axis, (len(ang), 3))
    k = np.zeros((len(ang), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -a[:, 2], a[:, 1], -a[:, 0]
    k = k - np.swapaxes(k, 1, 2)
    c, s = np.cos(ang)[:, None, None], np.sin(ang)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def _align_many(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(K, 3) unit vectors, (3,) unit v -> (K, 3, 3) the smallest rotations taking each u to v."""
    ax = np.cross(u, v)
    n = np.linalg.norm(ax, axis=-1)
    ang = np.arctan2(n, u @ v)
    safe = np.where(n[:, None] > 1e-12, ax / np.maximum(n, 1e-12)[:, None], _perp(v)[None])
    return _rot(safe, np.where(n > 1e-12, ang, np.where(u @ v > 0, 0.0, np.pi)))


def _perp(u: np.ndarray) -> np.ndarray:
    p = np.cross(u, [0.0, 1.0, 0.0] if abs(u[1]) < 0.9 else [1.0, 0.0, 0.0])
    return p / np.linalg.norm(p)


def _twist_x(r: np.ndarray) -> np.ndarray:
    """(K, 3, 3) -> (K,) twist (rad) about +X of the swing-twist split: 2 atan2(q_x, q_w), from
    4 q_w q_x = r21 - r12 and 4 q_w^2 = 1 + trace."""
    return 2.0 * np.arctan2(r[:, 2, 1] - r[:, 1, 2], 1.0 + np.trace(r, axis1=-2, axis2=-1))


def _elbow(a0: np.ndarray, b0: np.ndarray, dist: float, psi: np.ndarray) -> np.ndarray:
    """(K,) forearm twists -> (K,) elbow flexions theta (about +Y, the right arm's flexion
    direction) that put the wrist ``dist`` from the shoulder: |a0 + Ry(theta) Rx(psi) b0| = dist."""
    c = np.einsum("kij,j->ki", _rot(np.array([1.0, 0, 0]), psi), b0)            # (K, 3)
    a_ = a0[0] * c[:, 0] + a0[2] * c[:, 2]
    b_ = a0[0] * c[:, 2] - a0[2] * c[:, 0]
    rhs = 0.5 * (dist ** 2 - a0 @ a0 - (c * c).sum(-1)) - a0[1] * c[:, 1]
    r = np.sqrt(a_ ** 2 + b_ ** 2)
    base = np.arctan2(b_, a_)
    off = np.arccos(np.clip(rhs / np.maximum(r, 1e-12), -1.0, 1.0))
    cand = np.stack([base + off, base - off], -1)
    cand = (cand + np.pi) % (2 * np.pi) - np.pi
    return np.where(cand[:, 0] >= cand[:, 1], cand[:, 0], cand[:, 1]).clip(0.0, None)   # flexed, not hyperextended


def _arm_solve(excess_fn: ExcessFn | None, rest: np.ndarray, g_collar: np.ndarray, g_sh0: np.ndarray,
               local0: np.ndarray, s: np.ndarray, w_pos: np.ndarray, w_rot: np.ndarray) -> tuple[Any, ...]:
    """Local rotations (3, 3) of the right shoulder, elbow and wrist putting the wrist at w_pos with
    global rotation w_rot, and the root of the arm's summed squared range excess (deg); rest (55, 3)
    rest joints, g_collar / g_sh0 the collar's and the current shoulder's global rotations, local0
    (55, 3, 3) the keyframe's local rotations (for the cost)."""
    jsh, jel, jwr = J["right_shoulder"], J["right_elbow"], J["right_wrist"]
    a0, b0 = rest[jel] - rest[jsh], rest[jwr] - rest[jel]
    d = w_pos - s
    dist = float(np.linalg.norm(d))
    dh = d / max(dist, 1e-12)
    phi = np.linspace(-np.pi, np.pi, SWIVEL_STEPS, endpoint=False)
    k = len(phi)
    psi = np.zeros(k)
    for _ in range(3):    # the twist moves the wrist a little off the forearm's rest line: re-solve
        theta = _elbow(a0, b0, dist, psi)
        l_el = _rot(np.array([0.0, 1, 0]), theta) @ _rot(np.array([1.0, 0, 0]), psi)   # (K, 3, 3)
        q = a0 + np.einsum("kij,j->ki", l_el, b0)                                     # shoulder frame
        # shoulder: the current arm turned the least onto the target line, then swivelled about it
        qw = np.einsum("ij,kj->ki", g_sh0, q / np.linalg.norm(q, axis=-1, keepdims=True))   # (K, 3)
        g_sh = _rot(dh, phi) @ _align_many(qw, dh) @ g_sh0
        l_wr = np.swapaxes(g_sh @ l_el, 1, 2) @ w_rot                                  # (K, 3, 3)
        total = psi + _twist_x(l_wr)   # the forearm's whole turn
        psi = 0.5 * total              # half of it at the elbow, half at the wrist
    local = np.repeat(local0[None], k, 0)
    local[:, jsh] = np.swapaxes(g_collar, 0, 1) @ g_sh
    local[:, jel], local[:, jwr] = l_el, l_wr
    excess = excess_fn(local, rest) if excess_fn is not None else np.zeros(k)
    i = int(np.argmin(excess + SWIVEL_PREF * phi ** 2))
    return local[i, jsh], local[i, jel], local[i, jwr], float(np.sqrt(excess[i]))


def _step_in(d: Tensor, reach: float) -> Tensor:
    """(3,) shoulder -> target wrist, farther than ``reach`` -> (3,) the body's move that brings
    the target within reach: along the floor (a step), the shortest such; where no step can (the
    target too far above or below the shoulder), the step under it, and the arm stays short (the
    caller sees the shortfall). Moving along d itself lowered the whole body 2-7 cm into the floor
    for a low target (a pour)."""
    h = d * d.new_tensor([1.0, 0.0, 1.0])
    a = float(h.norm())
    if a <= 1e-9:
        return torch.zeros_like(d)
    disc = a * a - (float(d @ d) - reach * reach)      # |d - s h/|h|| = reach, solved for s
    return h / a * (a - max(disc, 0.0) ** 0.5)


def place_carried_hand(body, betas: Tensor, pose: Tensor, transl: Tensor, carried_pose: Tensor,
                       carried_transl: Tensor, obj0: tuple[Tensor, Tensor],
                       obj1: tuple[Tensor, Tensor], excess_fn: ExcessFn | None = None
                       ) -> tuple[Tensor, Tensor, float, float]:
    """The keyframe ``pose`` (55, 6), ``transl`` (3,) with its right arm turned so the wrist holds
    the object at ``obj1`` = (R (3, 3), t (3,)) as the carried keyframe (``carried_pose``,
    ``carried_transl``) holds it at ``obj0``; betas (10,). Same frame throughout. Returns the new
    pose, the translation (moved by what the straight arm still lacks, if anything), that
    shortfall (m) and how far the arm passes its anatomical ranges (deg, root of ``excess_fn``'s
    summed squared excess: 0 within every range). Without ``excess_fn`` the swivel is the goal
    net's own (nothing to weigh it against) and the excess is 0."""
    dt = torch.float32
    b = betas[None].to(dt)

    def fk(p: Tensor, t: Tensor) -> tuple[Tensor, Tensor]:
        joints, rel, _ = body.skeleton(b, rot6d_to_matrix(p[None].to(dt)), t[None].to(dt))
        return joints[0], rel[0, :, :3, :3]                                  # (55, 3), (55, 3, 3)

    (r0, t0), (r1, t1) = (tuple(x.to(dt) for x in obj0), tuple(x.to(dt) for x in obj1))
    cj, cr = fk(carried_pose, carried_transl)
    w_rot = r1 @ r0.T @ cr[J["right_wrist"]]                                  # target wrist (3, 3)
    w_pos = r1 @ (r0.T @ (cj[J["right_wrist"]] - t0)) + t1                   # target wrist (3,)
    transl = transl.to(dt).clone()
    joints, rots = fk(pose, transl)
    sh, el, wr = (joints[J[f"right_{n}"]] for n in ("shoulder", "elbow", "wrist"))
    la, lb = float((el - sh).norm()), float((wr - el).norm())
    d = w_pos - sh
    short = max(float(d.norm()) - REACH * (la + lb), 0.0)
    if short > 0:                      # out of the straight arm's reach: the body steps in
        transl = transl + _step_in(d, REACH * (la + lb))
        joints, rots = fk(pose, transl)
        sh = joints[J["right_shoulder"]]
    rest = body.rest_joints(b)[0].double().numpy()
    f64 = [x.double().numpy() for x in (rots[J["right_collar"]], rots[J["right_shoulder"]],
                                         rot6d_to_matrix(pose.to(dt)), sh, w_pos, w_rot)]
    l_sh, l_el, l_wr, excess = _arm_solve(excess_fn, rest, *f64)
    out = pose.to(dt).clone()
    for name, m in (("right_shoulder", l_sh), ("right_elbow", l_el), ("right_wrist", l_wr)):
        out[J[name]] = matrix_to_rot6d(torch.as_tensor(m, dtype=dt))
    return out.to(pose.dtype), transl.to(pose.dtype), short, excess

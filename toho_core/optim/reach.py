"""The grasping hand brought to the object before the refinement: a closed-form reach (#15).

The goal net's hand can stop 10-20 cm short of an object far in on a tall table (1.0 m, 35 cm in
from the edge, where the corpus's tables end: the palm 15-18 cm from the object in 15 of the
quality grid's 33 takes there), the more so after the refinement's step back out of the top.
The refinement's Adam steps on the arm close a few centimetres, not that; its redraws miss the
same way, the variant falls back to the mean grasp, which misses too, and the object then moves
untouched. A person leans in and stretches the arm. So, where the hand is far:

1. the move the goal net's own hand offsets ask for (the refinement's offset weights: mostly the
   hand points it puts on the object): the weighted mean of current minus predicted offsets;
2. the trunk leans towards the wrist's target (spine1-3 share the lean, about the horizontal axis
   across the reach) by the least angle that brings it within the arm's reach, up to
   :data:`LEAN_MAX_DEG`; a target still out of reach is taken as far as the straight arm goes;
3. shoulder and elbow put the wrist there by two-bone IK in the arm's own plane, the wrist's bend
   kept: the hand turns with the forearm by the reach's few degrees. (Keeping the hand's world
   rotation, with ``carry._arm_solve``'s swivel, twisted the forearm 150 deg at the keyframe, and
   the approach into it passed the elbow 80-120 deg past straight.)

The refinement then runs from this keyframe (its priors too), so it only closes the last
centimetres, as it does for a grasp the goal net put near the object. The pipeline does this only
for a grasp the plain refinement left without contact (``Pipeline.plan_variants``): applied to
every far hand, it changed half the grid's grasps, and their approaches popped more (pop-free takes
86 -> 72 %) with arms past their ranges.
"""

from __future__ import annotations

import math

import torch

from ..body.skeleton import JOINT_INDEX as J
from ..geometry.limb_ik import two_bone
from ..geometry.rotations import matrix_to_rot6d, rot6d_to_matrix
from .carry import REACH

Tensor = torch.Tensor
REACH_MIN_M = 0.04      # a hand nearer than this is left to the refinement
LEAN_MAX_DEG = 30.0     # the most the trunk leans in for a reach
LEAN_STEP_DEG = 2.0
PLACE_ITERS = 30        # projection steps of placement_move
SPINE = (J["spine1"], J["spine2"], J["spine3"])


def hand_move(cur: Tensor, pred: Tensor, w: Tensor) -> Tensor:
    """(B, H, 3) current and predicted hand-to-object offsets, (B, H) weights (summing to 1) ->
    (B, 3) the hand's translation that brings the current offsets nearest the predicted ones."""
    return (w[..., None] * (cur - pred)).sum(1)


def placement_move(h: Tensor, pred: Tensor, w: Tensor, sdf, rot: Tensor, t: Tensor,
                   iters: int = PLACE_ITERS) -> Tensor:
    """(B, H, 3) hand points, their predicted offsets to the object, (B, H) weights (summing to 1),
    the object's SDF at pose (rot (B, 3, 3), t (B, 3)) -> (B, 3) the hand's rigid translation
    that puts each point plus its predicted offset on the object's surface (weighted least
    squares, projected along the SDF's gradient, starting from no move).

    Why not :func:`hand_move`: it pairs each point with its *current* nearest surface point, so a
    hand over a mug's rim (the goal net's pose head keeps the hand at a middle height whatever the
    table's) reads as nearly in place. The offsets head is object-relative and says where the hand
    belongs (docs/goalnet_height.md): its points, put on the surface, lie 10-17 cm lower there."""
    move = torch.zeros_like(t)
    target = (h + pred).detach()
    for _ in range(iters):
        with torch.enable_grad():
            p = (target + move[:, None]).requires_grad_(True)
            d = sdf.query_posed(p, rot, t)                                   # (B, H)
            (g,) = torch.autograd.grad(d.sum(), p)
        n = torch.nn.functional.normalize(g, dim=-1)
        move = move - (w[..., None] * d.detach()[..., None] * n).sum(1)
    return move


def _axis_angle(axis: Tensor, ang: float) -> Tensor:
    """(3,) unit axis, angle (rad) -> (3, 3) rotation (Rodrigues)."""
    k = torch.zeros(3, 3, dtype=axis.dtype)
    k[0, 1], k[0, 2], k[1, 2] = -axis[2], axis[1], -axis[0]
    k = k - k.T
    return torch.eye(3, dtype=axis.dtype) + math.sin(ang) * k + (1 - math.cos(ang)) * (k @ k)


def leaned(pose: Tensor, fk, axis: Tensor, ang: float) -> Tensor:
    """(55, 6) ``pose`` with the trunk turned by ``ang`` (rad) about the world ``axis`` (3,),
    shared by spine1-3 (each local rotation pre-turned about the axis in its parent's frame)."""
    out = pose.clone()
    for j in SPINE:
        _, rots = fk(out)
        g_parent = rots[j] @ rot6d_to_matrix(out[j]).T
        out[j] = matrix_to_rot6d(_axis_angle(g_parent.T @ axis, ang / len(SPINE)) @ rot6d_to_matrix(out[j]))
    return out


def reach_object(body, betas: Tensor, pose: Tensor, transl: Tensor, move: Tensor
                 ) -> tuple[Tensor, float, float]:
    """The keyframe ``pose`` (55, 6) at ``transl`` (3,) (betas (10,)) with its right wrist moved by
    ``move`` (3,) (same frame; module docstring). Returns the new pose, the trunk's lean (deg)
    and what the straight arm still lacks (m)."""
    dt = torch.float32
    b = betas.reshape(1, -1).to(dt)
    t = transl.to(dt)[None]

    def fk(p: Tensor) -> tuple[Tensor, Tensor]:
        joints, rel, _ = body.skeleton(b, rot6d_to_matrix(p[None].to(dt)), t)
        return joints[0], rel[0, :, :3, :3]                                  # (55, 3), (55, 3, 3)

    pose = pose.to(dt)
    joints, rots = fk(pose)
    sh, el, wr = (joints[J[f"right_{n}"]] for n in ("shoulder", "elbow", "wrist"))
    reach = REACH * float((el - sh).norm() + (wr - el).norm())
    target = wr + move.to(dt)
    d = target - sh
    across = torch.linalg.cross(torch.tensor([0.0, 1.0, 0.0]), d * torch.tensor([1.0, 0.0, 1.0]))
    lean = 0.0
    if float(d.norm()) > reach and float(across.norm()) > 1e-6:
        axis = across / across.norm()
        best = (float(d.norm()), 0.0, pose)
        for deg in torch.arange(LEAN_STEP_DEG, LEAN_MAX_DEG + 1e-6, LEAN_STEP_DEG).tolist():
            p = leaned(pose, fk, axis, math.radians(deg))
            dist = float((target - fk(p)[0][J["right_shoulder"]]).norm())
            if dist < best[0]:
                best = (dist, deg, p)
            if dist <= reach:
                break
        _, lean, pose = best
        joints, rots = fk(pose)
        sh = joints[J["right_shoulder"]]
    d = target - sh
    short = max(float(d.norm()) - reach, 0.0)
    if short > 0:                      # as far as the straight arm goes
        target = sh + d / d.norm() * reach
    g_s, g_e = rots[J["right_shoulder"]], rots[J["right_elbow"]]
    p_e, p_w = joints[J["right_elbow"]], joints[J["right_wrist"]]
    g_s2, g_e2 = two_bone(sh[None], p_e[None], p_w[None], target[None], g_s[None], g_e[None])
    g_collar = rots[J["right_collar"]]
    out = pose.clone()
    out[J["right_shoulder"]] = matrix_to_rot6d(g_collar.T @ g_s2[0])
    out[J["right_elbow"]] = matrix_to_rot6d(g_s2[0].T @ g_e2[0])
    return out, lean, short

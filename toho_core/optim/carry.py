"""Placing a carried grasp at a new object pose: the right arm by two-bone IK (put-down, #18).

A put-down keeps the grasp the hand already holds. The goal net and the refinement give the final
keyframe's body; the hand is then placed exactly where the carried wrist-to-object transform puts it
at the pinned object pose, so the paper's closed-form object motion (fingertips relative to the
palm) ends with the object on the spot. Only the right shoulder, elbow and wrist turn (the
two-bone IK of geometry/limb_ik.py); the elbow stays in the plane it bent in.
"""

from __future__ import annotations

import torch

from ..body.skeleton import JOINT_INDEX as J
from ..geometry.limb_ik import two_bone
from ..geometry.rotations import matrix_to_rot6d, rot6d_to_matrix

Tensor = torch.Tensor
REACH = 0.999          # fraction of the straight arm the IK may use


def place_carried_hand(body, betas: Tensor, pose: Tensor, transl: Tensor, carried_pose: Tensor,
                       carried_transl: Tensor, obj0: tuple[Tensor, Tensor],
                       obj1: tuple[Tensor, Tensor]) -> tuple[Tensor, Tensor, float]:
    """The keyframe ``pose`` (55, 6), ``transl`` (3,) with its right arm turned so the wrist holds
    the object at ``obj1`` = (R (3, 3), t (3,)) as the carried keyframe (``carried_pose``,
    ``carried_transl``) holds it at ``obj0``; betas (10,). Same frame throughout. Returns the new
    pose, the translation (moved by what the straight arm still lacks, if anything) and that
    shortfall (m)."""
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
        transl = transl + d / d.norm() * short
        joints, rots = fk(pose, transl)
        sh, el, wr = (joints[J[f"right_{n}"]] for n in ("shoulder", "elbow", "wrist"))
    g_sh, g_el = two_bone(sh[None], el[None], wr[None], w_pos[None], rots[J["right_shoulder"]][None],
                          rots[J["right_elbow"]][None], straight_pole=rots[J["right_shoulder"]][None, :, 1])
    r_sh, r_el = g_sh[0], g_el[0]
    out = pose.to(dt).clone()
    parent = rots[J["right_collar"]]
    for name, g, up in (("right_shoulder", r_sh, parent), ("right_elbow", r_el, r_sh),
                        ("right_wrist", w_rot, r_el)):
        out[J[name]] = matrix_to_rot6d(up.T @ g)
    return out.to(pose.dtype), transl.to(pose.dtype), short

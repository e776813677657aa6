"""The hand's way into a grasp: around the object, not through it (a clean-up of the arm, #15).

The INR in-betweens the walk into the grasp keyframe by its own path. When the grasp holds an
object by its side (a mug at its middle, `docs/goalnet_height.md`), the hand's path often comes
down through the object's top in the last half second, the palm inside a mug (the quality suite's
"hand through the object on the way in"). A person brings the hand in from the side it grasps.

``plan_way_in`` (once per take, at generation): over the approach's dense samples of the last
:data:`WINDOW_S` before the grasp, how far the right wrist must move out horizontally, along the
direction from the object's centre to the wrist at the grasp, for every hand point (wrist, finger
joints, fingertip ends) to be outside the object by its skin's radius less :data:`GRAZE_M`. That
need is held and eased like the table lift's (``clearance._smooth_moves``) and faded to zero over
the last :data:`END_EASE_S` before the grasp, so the grasp keyframe stays exact and the hand comes
the last centimetres straight in.
The move rides in the segment's ``ArmLift.back`` (the same two-bone IK as the table clean-up:
``clearance.apply_lift``), so ``render(clear_table=False)`` shows the network's own arm.
"""

from __future__ import annotations

import torch

from ..body.skeleton import JOINT_INDEX as J
from .clearance import ARMS, ArmLift, _envelope, _finger_tips, _smooth_moves, joint_frame

Tensor = torch.Tensor

WINDOW_S = 1.0        # the last second before the grasp (the quality suite's way-in window)
GRAZE_M = 0.005       # a closing hand may graze the surface by this much
MAX_OUT_M = 0.20      # the farthest the wrist is moved out (m)
STEP_M = 0.005        # the search step along the way out (m)
END_EASE_S = 0.15     # the hand comes the last of the way straight in over this long (s): the
                      # table lift's 0.3 s left the fingers 1-1.5 cm inside a bottle 4-6 frames
                      # before the grasp
SKIN_M = 0.010        # a finger joint's skin radius; the fingertip points are on the skin
_FINGER_JOINTS = tuple(J[f"right_{f}{i}"] for f in ("thumb", "index", "middle", "ring", "pinky") for i in (1, 2, 3))


def hand_points(rot: Tensor, transl: Tensor, joints: Tensor) -> tuple[Tensor, Tensor]:
    """(S, 21, 3) the right wrist, its 15 finger joints and 5 fingertip ends, and (21,) each
    point's skin radius. rot (S, 55, 3, 3) local, transl (S, 3), joints (55, 3) rest."""
    pts = [joint_frame(rot, transl, joints, ARMS[0][3])[1]]
    pts += [joint_frame(rot, transl, joints, j)[1] for j in _FINGER_JOINTS]
    tips = _finger_tips(rot, transl, joints, 0)
    radius = torch.cat([rot.new_full((1 + len(_FINGER_JOINTS),), SKIN_M), rot.new_zeros(5)])
    return torch.cat([torch.stack(pts, 1), tips], 1), radius


def plan_way_in(rot: Tensor, transl: Tensor, joints: Tensor, sdf, obj_rot: Tensor, obj_t: Tensor,
                duration_s: float) -> Tensor | None:
    """rot (S, 55, 3, 3) local rotations, transl (S, 3): the approach at S uniform taus (the
    grasp at the last), lasting ``duration_s``; the object's SDF at its start
    pose (obj_rot (3, 3), obj_t (3,), world) -> (S, 2) the right wrist's horizontal move (world
    x, z) out of the object, or None where the hand never enters it."""
    s = rot.shape[0]
    t = torch.linspace(0, duration_s, s, dtype=rot.dtype)
    late = t >= duration_s - WINDOW_S
    if not bool(late.any()):
        return None
    pts, radius = hand_points(rot, transl, joints)                             # (S, 21, 3), (21,)
    wrist = pts[-1, 0]
    u = (wrist - obj_t.to(rot))[[0, 2]]
    if float(u.norm()) < 1e-6:
        return None
    u = u / u.norm()
    way = rot.new_zeros(3)
    way[0], way[2] = u[0], u[1]
    rows = torch.nonzero(late)[:, 0]
    steps = torch.arange(0.0, MAX_OUT_M + 1e-9, STEP_M, dtype=rot.dtype)      # (K,)
    moved = pts[rows][:, None] + steps[None, :, None, None] * way             # (R, K, 21, 3)
    d = sdf.query_posed(moved.float().reshape(1, -1, 3), obj_rot.float()[None], obj_t.float()[None])
    clear = (d.reshape(len(rows), len(steps), -1).to(rot) >= radius - GRAZE_M).all(-1)   # (R, K)
    # the first clear step (the last one where none is), 0 where the hand is already outside
    first = torch.where(clear.any(-1), clear.float().argmax(-1), torch.full_like(rows, len(steps) - 1))
    need = rot.new_zeros(s)
    need[rows] = steps[first]
    if not bool((need > 0).any()):
        return None
    bump, _ = _envelope(s, duration_s, rot.dtype)
    end = ((duration_s - t) / END_EASE_S).clamp(0, 1)                           # 0 at the grasp
    return _smooth_moves(need[:, None] * u[None], bump, 0.5 * (1 - torch.cos(torch.pi * end)))   # (S, 2)


def add_back(lift: ArmLift | None, back: Tensor, side: int = 0) -> ArmLift:
    """``lift`` (or none) with ``back`` (S, 2) m more horizontal move of one wrist."""
    s = back.shape[0]
    if lift is None:
        lift = ArmLift(back.new_zeros(s, 2))
    out = lift.back.clone() if lift.back is not None else back.new_zeros(s, 2, 2)
    out[:, side] = out[:, side] + back.to(out)
    return ArmLift(lift.lift, out)

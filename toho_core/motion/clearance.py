"""Hands over the table top, not through it: a clean-up of the arms (not the paper's method).

The INR in-betweens a walking pose and a grasp of an object on the table. On a tall table the
hand's path from the hip to the object passes through the top's near edge from below, and during
the task a hand can dip into the top: the quality suite found a wrist inside the top in most takes
at 0.9-1.0 m tables (docs/benchmarks.md, "Hands over the table"). A person lifts the hand over
the edge first. This pass does that, as a planted-feet-like clean-up reported beside the method's
own figures (``Interaction.render(clear_table=False)`` shows the network's own arms):

1. ``plan_lift`` (once per segment, at generation): over the segment's dense samples, how far each
   wrist must rise so that, once any point of the hand is in the top (or just under it), every
   point of it over the footprint is ``MARGIN_M`` above the surface (fingers hanging under the
   wrist come up with it; a hand wholly under the top is under the table, and is left alone). The
   need is widened into a smooth envelope, held for ``HOLD_S`` around every sample that needs it
   (the fingers lead the wrist into the top) and eased out over ``EASE_S`` (a raised cosine), and
   faded to zero at both ends of the segment, so the start pose, the grasp and the final keyframe
   are exact and the motion gains no pop.
   A hand that hangs by the body (not one that reaches over the table) is not lifted onto the top:
   where its fingers meet the top's edge from the side (a free left hand beside the thigh as the
   body leans over a 0.75 m table: the thumb 1-2 cm into the top in 25 of the grid's 33 takes at
   that table), it is moved back out across that edge, ``OUT_M`` clear, by the same envelope.
2. ``apply_lift`` (every render, a re-time included): a two-bone IK of shoulder and elbow puts the
   wrist that far higher (or back), keeping the elbow's swivel plane; the hand rides with the forearm (the
   wrist's own bend is kept, ``HAND_FOLLOW``: keeping the hand's world orientation instead bent
   wrists past their range in 2 of 14 probe scenes), and an object the right hand holds follows
   the fingertips as always (stage 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ..body.skeleton import JOINT_INDEX as J
from ..body.skeleton import PARENTS
from ..geometry.limb_ik import two_bone
from ..geometry.rotations import (
    matrix_to_quaternion,
    matrix_to_rot6d,
    quaternion_to_matrix,
    rot6d_to_matrix,
    slerp_quaternion,
)
from .timing import sample_at

Tensor = torch.Tensor

MARGIN_M = 0.005      # the hand's skin stays this far above the top surface (the quality suite's
                      # penetration tolerance: a grasp of an object on the table may come that near)
TIP_M = 0.008         # a finger's skin reaches this far beyond its last joint (a fingertip pad)
WRIST_M = 0.02        # and the wrist's this far below the joint
HAND_FOLLOW = 1.0     # how much of the forearm's new turn the hand takes (0: it keeps its world
                      # orientation, and the wrist bends by all of it; 1: it rides with the forearm)
EDGE_M = 0.03         # the footprint grown by this much: a hand brushing the edge is over it
BELOW_M = 0.06        # points deeper under the top's underside are under the table, not in it
HOLD_S = 0.2          # a needed lift is held this long before and after it is needed (s): the
                      # fingers lead the wrist into the top by 10-20 cm on a reach
EASE_S = 0.3          # and then eases out over this long (s)
LIFT_SPEED = 0.5      # m/s: a larger lift is held need / LIFT_SPEED either side (a hand raised
                      # 20 cm is up 0.4 s before it reaches the edge)
OUT_M = 0.012         # a hanging hand's skin ends this far outside the top's edge
FINGER_TIP_M = 0.022  # a finger's skin reaches this far past its last joint along the finger
PUSH_MAX_M = 0.10     # a hanging hand further in over the top than this rests on it: left alone
ARMS = tuple(tuple(J[f"{side}_{n}"] for n in ("collar", "shoulder", "elbow", "wrist"))
             for side in ("right", "left"))
_FINGER_ENDS = tuple(tuple(J[f"{side}_{f}3"] for f in ("thumb", "index", "middle", "ring", "pinky"))
                     for side in ("right", "left"))


@dataclass(frozen=True)
class TableTop:
    """The top the hands keep above (world, +Y up): centre x z, half extents along x z, surface
    height and thickness (``scene.TableSpec``'s)."""

    centre: tuple[float, float]
    half: tuple[float, float]
    height: float
    thickness: float

    @classmethod
    def from_scene(cls, scene) -> TableTop | None:
        t = scene.table
        if not t.enabled:
            return None
        return cls((float(t.centre[0]), float(t.centre[1])), (t.size[0] / 2, t.size[1] / 2),
                   float(t.height), float(t.TOP_M))

    def over(self, p: Tensor) -> Tensor:
        """(..., 3) points -> (...,) bool: over the footprint grown by EDGE_M."""
        dx = (p[..., 0] - self.centre[0]).abs() - self.half[0]
        dz = (p[..., 2] - self.centre[1]).abs() - self.half[1]
        return (dx <= EDGE_M) & (dz <= EDGE_M)

    def need(self, hand: Tensor) -> Tensor:
        """(..., P, 3) the lowest skin points of a hand -> (...,) how far the hand must rise (>= 0).

        A hand that has a point in the top (or just under it, ``BELOW_M``) must rise until every
        one of its points over the footprint is ``MARGIN_M`` above the surface: fingers that hang
        under the wrist come up with it. A hand wholly under the top is under the table: 0."""
        over = self.over(hand)
        y = hand[..., 1]
        touching = (over & (y > self.height - self.thickness - BELOW_M) & (y < self.height + MARGIN_M)).any(-1)
        rise = torch.where(over, self.height + MARGIN_M - y, y.new_zeros(())).amax(-1).clamp_min(0)
        return torch.where(touching, rise, y.new_zeros(()))

    def near(self, p: Tensor, within: float) -> Tensor:
        """(..., 3) points -> (...,) bool: within ``within`` of the footprint along the floor."""
        dx = ((p[..., 0] - self.centre[0]).abs() - self.half[0]).clamp_min(0)
        dz = ((p[..., 2] - self.centre[1]).abs() - self.half[1]).clamp_min(0)
        return dx * dx + dz * dz <= within * within

    def push_out(self, hand: Tensor, wrist: Tensor) -> Tensor:
        """(..., P, 3) skin points of a hanging hand, (..., 3) its wrist -> (..., 2) the horizontal
        (x, z) move that takes every point at the top's height ``OUT_M`` outside its edge: across the
        edge nearest the wrist, by the deepest point's depth (0 when no point is in the top's band,
        or when the move would exceed ``PUSH_MAX_M``: that hand is on the table, not at its edge)."""
        lx, lz = hand[..., 0] - self.centre[0], hand[..., 2] - self.centre[1]
        dx = self.half[0] + OUT_M - lx.abs()                                 # (..., P) > 0: inside
        dz = self.half[1] + OUT_M - lz.abs()
        y = hand[..., 1]
        band = (y < self.height + MARGIN_M) & (y > self.height - self.thickness - MARGIN_M)
        inside = band & (dx > 0) & (dz > 0)
        wx, wz = wrist[..., 0] - self.centre[0], wrist[..., 2] - self.centre[1]
        along_x = (wx.abs() / self.half[0]) > (wz.abs() / self.half[1])     # (...,) leave along x
        need = torch.where(along_x[..., None], dx, dz).clamp_min(0) * inside
        amount = need.amax(-1)
        amount = torch.where(amount <= PUSH_MAX_M, amount, amount.new_zeros(()))
        sx = torch.where(wx >= 0, 1.0, -1.0).to(hand.dtype)
        sz = torch.where(wz >= 0, 1.0, -1.0).to(hand.dtype)
        zero = amount.new_zeros(())
        return torch.stack([torch.where(along_x, amount * sx, zero), torch.where(along_x, zero, amount * sz)], -1)


@dataclass
class ArmLift:
    """How far to raise the right and left wrist at S uniform taus of a segment: lift (S, 2) m;
    and how far to move a hanging wrist back out of the top's edge: back (S, 2, 2) m along world
    x and z (zeros for a reaching hand)."""

    lift: Tensor
    back: Tensor | None = None


def joint_frame(rot: Tensor, transl: Tensor, joints: Tensor, upto: int) -> tuple[Tensor, Tensor]:
    """Global rotation (N, 3, 3) and world position (N, 3) of joint ``upto`` (forward kinematics
    along its path from the pelvis). rot (N, 55, 3, 3) local, transl (N, 3), joints (55, 3) rest."""
    path = [upto]
    while PARENTS[path[-1]] >= 0:
        path.append(PARENTS[path[-1]])
    path.reverse()
    g = rot[:, 0]
    pos = transl + joints[0]
    for parent, j in zip(path[:-1], path[1:]):
        pos = pos + (g @ (joints[j] - joints[parent])[:, None])[..., 0]
        g = g @ rot[:, j]
    return g, pos


def _hand_points(rot: Tensor, transl: Tensor, joints: Tensor, side: int) -> Tensor:
    """(N, 6, 3) world wrist and five finger ends of one hand (their last joints)."""
    pts = [joint_frame(rot, transl, joints, ARMS[side][3])[1]]
    pts += [joint_frame(rot, transl, joints, f)[1] for f in _FINGER_ENDS[side]]
    return torch.stack(pts, 1)


def _finger_tips(rot: Tensor, transl: Tensor, joints: Tensor, side: int) -> Tensor:
    """(N, 5, 3) world points ``FINGER_TIP_M`` past each finger's last joint, along its last bone:
    where the fingertips' skin ends (a hanging hand meets an edge with its fingertips' sides)."""
    tips = []
    for f in _FINGER_ENDS[side]:
        g, p = joint_frame(rot, transl, joints, f)
        bone = joints[f] - joints[PARENTS[f]]
        d = (g @ (bone / bone.norm())[:, None])[..., 0]
        tips.append(p + FINGER_TIP_M * d)
    return torch.stack(tips, 1)


def _bump(t: Tensor, hold: float | Tensor) -> Tensor:
    """(S,) sample times, the hold (s; or (S,), one per source sample) -> (S, S) weights of each
    source sample's need at each sample: 1 within the hold, eased out over ``EASE_S``."""
    dt = ((t[:, None] - t[None]).abs() - hold).clamp_min(0) / max(EASE_S, 1e-6)
    return 0.5 * (1 + torch.cos(math.pi * dt.clamp(max=1)))


def _envelope(s: int, duration_s: float, dtype: torch.dtype, keep_end: bool = True) -> tuple[Tensor, Tensor]:
    """(S, S) the hold-and-ease bump between the S uniform samples of a segment lasting
    ``duration_s``, and (S,) the fade to 0 at both of its ends (its keyframes stay exact; with
    ``keep_end=False`` only at its start)."""
    t = torch.linspace(0, duration_s, s, dtype=dtype)
    ends = (torch.minimum(t, duration_s - t) if keep_end else t) / max(EASE_S, 1e-6)   # 0 at the ends
    fade = torch.where(ends >= 1, torch.ones_like(ends), 0.5 * (1 - torch.cos(math.pi * ends.clamp(0, 1))))
    return _bump(t, HOLD_S), fade


def kept_at(lift: ArmLift | None, taus: list[float], duration_s: float) -> ArmLift | None:
    """``lift`` faded to 0 at the segment's ``taus`` too (as at its ends): a key inside a segment
    (the handover keyframe between the offhand's two manipulation windows, where both hands hold
    the object) stays exact."""
    if lift is None:
        return None
    t = torch.linspace(0, duration_s, lift.lift.shape[0], dtype=lift.lift.dtype)
    fade = torch.ones_like(t)
    for tau in taus:
        d = (t - tau * duration_s).abs() / max(EASE_S, 1e-6)
        fade = fade * torch.where(d >= 1, torch.ones_like(d), 0.5 * (1 - torch.cos(math.pi * d.clamp(0, 1))))
    back = None if lift.back is None else lift.back * fade[:, None, None]
    return ArmLift(lift.lift * fade[:, None], back)


def _lift_bump(need: Tensor, duration_s: float) -> Tensor:
    """(S,) lift needed per sample -> (S, S) ``_envelope``'s bump with each need held longer the
    larger it is (``need / LIFT_SPEED``, at least ``HOLD_S``): a hand that comes up from below a
    tall top's level into its edge must rise 15-20 cm, which in 0.2 s it did not (the offhand's
    left hand at 0.9-1.0 m tables)."""
    t = torch.linspace(0, duration_s, need.shape[0], dtype=need.dtype)
    return _bump(t, torch.clamp(need / LIFT_SPEED, min=HOLD_S)[None])


def _smooth_moves(move: Tensor, bump: Tensor, fade: Tensor) -> Tensor:
    """(S, 2) horizontal moves needed per sample -> (S, 2) held and eased (``_envelope``): the
    nearest strong need sets each sample's direction, the bump its size; faded at the ends."""
    size = move.norm(dim=-1)                                                    # (S,)
    w = bump * size[None]                                                       # (S, S)
    src = w.argmax(-1)
    scale = torch.where(size[src] > 0, w.amax(-1) / size[src].clamp_min(1e-9), move.new_zeros(()))
    return move[src] * (scale * fade)[:, None]


def plan_hips_back(points: Tensor, pelvis: Tensor, top: TableTop, duration_s: float) -> Tensor | None:
    """(S, P, 3) trunk and leg skin points of a segment's S uniform samples (feet planted), (S, 3)
    its pelvis -> (S, 2) how far to move the pelvis back along the floor (x, z) so that no point
    at the top's height is within ``OUT_M`` of the inside of its edge, or None where none is. With
    the feet planted on the final keyframe's stance, the INR still moves the hips 2-4 cm past both
    keyframes towards the table in the middle of a task (the thighs 1-2 cm into a 0.60-0.75 m top
    in 47 of the grid's 165 takes with a table); a person keeps the hips back. The legs are then
    re-solved onto the same feet (footplant.plan_feet's ``back``)."""
    bump, fade = _envelope(points.shape[0], duration_s, points.dtype)
    back = _smooth_moves(top.push_out(points, pelvis), bump, fade)
    return back if bool((back != 0).any()) else None


def plan_lift(pose: Tensor, transl: Tensor, joints: Tensor, top: TableTop, duration_s: float,
              sides: tuple[int, ...] = (0, 1), let_go: float | None = None) -> ArmLift | None:
    """pose (S, 55, 6), transl (S, 3) at S uniform taus of a segment lasting ``duration_s`` ->
    the wrists' lift envelope, or None when no hand goes into the top. ``sides``: the hands that
    reach over the table (0 right, 1 left); a hand hanging by the body that meets the top's edge
    is not lifted onto the table (that would be another defect): it is moved back out across the
    edge (``TableTop.push_out``). ``let_go``: a handover's tau after which the right hand lets go:
    from there it is a hanging hand (moved back out, not lifted), and the segment's last key
    need not stay exact for it (the release ends the take with a hanging arm)."""
    rot = rot6d_to_matrix(pose)
    s = pose.shape[0]
    bump, fade = _envelope(s, duration_s, pose.dtype)
    after = torch.linspace(0, 1, s, dtype=pose.dtype) >= (2.0 if let_go is None else let_go)   # (S,)
    radius = pose.new_tensor([WRIST_M] + [TIP_M] * 5)                           # (6,)
    lifts, backs = [], []
    for side in (0, 1):
        pts = _hand_points(rot, transl, joints, side)                           # (S, 6, 3)
        # with the fingertips' ends: the last joints stop 2 cm short of the skin (a reaching left
        # hand's fingers went 1.5 cm into a 0.9-1.0 m top's edge)
        skin = torch.cat([pts, _finger_tips(rot, transl, joints, side)], 1)       # (S, 11, 3)
        if side not in sides:
            lifts.append(pose.new_zeros(s))
            backs.append(_smooth_moves(top.push_out(skin, pts[:, 0]), bump, fade))
            continue
        backs.append(pose.new_zeros(s, 2))
        low = skin.clone()
        low[..., 1] -= torch.cat([radius, radius[1:]])                          # each point's lowest skin
        need = top.need(low)                                                    # (S,)
        lifts.append((_lift_bump(need, duration_s) * need[None]).amax(-1) * fade)
        if side == 0 and bool(after.any()):   # the letting-go right hand: out across the edge
            lifts[-1] = lifts[-1] * ~after
            open_end = _envelope(s, duration_s, pose.dtype, keep_end=False)[1]
            backs[-1] = _smooth_moves(top.push_out(skin, pts[:, 0]), bump, open_end) * after[:, None]
    lift = torch.stack(lifts, -1)
    back = torch.stack(backs, 1)                                                # (S, 2, 2)
    if not bool((lift > 0).any()) and not bool((back != 0).any()):
        return None
    return ArmLift(lift, back if bool((back != 0).any()) else None)


def plan_object_lift(points: Tensor, top: TableTop, duration_s: float, until: float | None = None
                     ) -> Tensor | None:
    """(S, P, 3) the held object's points at S uniform taus of the manipulation -> (S,) how far the
    right wrist must rise so that the object over the top goes no deeper below its surface than at
    the grasp (tau 0; the object follows the fingertips, stage 4), or None where none is. After the grasp the INR's hand
    can press on for a few frames as if the object were not there: the object then sinks 1-2 cm into
    the top (lift takes at 0.75-1.0 m tables). A person's hand stops on a supported object.

    The lift is the need held and eased as ``plan_lift``'s, but never more than the largest need
    so far (the object rests on the top at the grasp, so the lift starts at 0 there without a fade,
    and the hand stops where it would have pushed the object in), and faded out before the
    segment's end (the final keyframe stays exact). ``until``: the tau after which the right hand
    no longer holds the object (a handover): its needs from there are not counted (the caller
    keeps that key exact, ``kept_at``)."""
    s = points.shape[0]
    y = points[..., 1]
    inside = top.near(points, 0.0) & (y > top.height - top.thickness - BELOW_M)      # (S, P)
    need = torch.where(inside, top.height - y, y.new_zeros(())).amax(-1).clamp_min(0)   # (S,)
    need = (need - need[0]).clamp_min(0)   # only what sinks after the grasp: a scene may set an
    # object into the top, and the grasp (tau 0, the object fit's reference) stays exact
    if until is not None:
        need = need * (torch.linspace(0, 1, s, dtype=need.dtype) < until)
    if not bool((need > 0).any()):
        return None
    held = (_lift_bump(need, duration_s) * need[None]).amax(-1)                 # (S,)
    so_far = torch.cummax(need, 0).values
    t = torch.linspace(0, duration_s, s, dtype=need.dtype)
    end = ((duration_s - t) / max(EASE_S, 1e-6)).clamp(0, 1)
    return torch.minimum(held, so_far) * 0.5 * (1 - torch.cos(math.pi * end))


def add_lift(lift: ArmLift | None, extra: Tensor, side: int = 0) -> ArmLift:
    """``lift`` (or none) with ``extra`` (S,) m more lift of one wrist."""
    if lift is None:
        lift = ArmLift(extra.new_zeros(extra.shape[0], 2))
    out = lift.lift.clone()
    out[:, side] = out[:, side] + extra.to(out)
    return ArmLift(out, lift.back)


def apply_lift(plan: ArmLift, tau: Tensor, pose: Tensor, transl: Tensor, joints: Tensor) -> Tensor:
    """Frames at ``tau`` (N,) with their wrists raised by the plan: pose (N, 55, 6) -> new pose
    (shoulders, elbows and wrists changed where the lift is above zero)."""
    lift = sample_at(plan.lift.to(pose.dtype), tau)                             # (N, 2)
    back = (sample_at(plan.back.to(pose.dtype), tau) if plan.back is not None
            else lift.new_zeros(lift.shape[0], 2, 2))                           # (N, 2, 2)
    moving = (lift > 0) | (back != 0).any(-1)                                   # (N, 2)
    if not bool(moving.any()):
        return pose
    pose = pose.clone()
    rot = rot6d_to_matrix(pose)
    for side, (_, sh, el, wr) in enumerate(ARMS):
        on = moving[:, side]
        if not bool(on.any()):
            continue
        r, tr = rot[on], transl[on]
        g_c, p_s = joint_frame(r, tr, joints, sh)
        g_c = g_c @ r[:, sh].transpose(-1, -2)                 # the collar's global rotation
        g_s = g_c @ r[:, sh]
        p_e = p_s + (g_s @ (joints[el] - joints[sh])[:, None])[..., 0]
        g_e = g_s @ r[:, el]
        p_w = p_e + (g_e @ (joints[wr] - joints[el])[:, None])[..., 0]
        g_w = g_e @ r[:, wr]
        target = p_w.clone()
        target[:, 1] += lift[on, side]
        target[:, 0] += back[on, side, 0]
        target[:, 2] += back[on, side, 1]
        g_s2, g_e2 = two_bone(p_s, p_e, p_w, target, g_s, g_e)
        if HAND_FOLLOW >= 1.0:   # the wrist's own bend as it is (no quaternion round trip: a
            hand = r[:, wr]      # re-time spent a fifth of its time there)
        else:
            keep_world = matrix_to_quaternion(g_e2.transpose(-1, -2) @ g_w)
            hand = quaternion_to_matrix(slerp_quaternion(keep_world, matrix_to_quaternion(r[:, wr]),
                                                         keep_world.new_full(keep_world.shape[:1], HAND_FOLLOW)))
        local = torch.stack([g_c.transpose(-1, -2) @ g_s2, g_s2.transpose(-1, -2) @ g_e2, hand], 1)
        rows = on.nonzero()[:, 0]
        pose[rows[:, None], torch.tensor([sh, el, wr])] = matrix_to_rot6d(local)
    return pose

"""Planted feet: footsteps on the INR's own root path, and the leg IK that stands on them.

A regressed walk drifts towards the average of its phases: both feet glide while the root moves
(foot skating). We keep everything the INR decides (root path, its speed, torso, arms, the endpoint
poses) and re-plant only the legs. Once per variant, the approach is sampled densely in tau; the
footsteps go on the root path (alternating feet, each landing when the root is half-way past it),
the first stance is the start pose's feet and the last two are the grasp keyframe's feet. Each foot
is fixed while it stands and swings on an arc that clears the floor before it moves horizontally.
A two-bone IK per leg (hip -> knee -> ankle) reaches the planned ankles and foot orientations at
the plan's samples; the pelvis drops only where a leg could not reach its planted foot. A render
interpolates the solved leg rotations at its taus: the plan is a function of tau, so every timing
curve and frame count renders the same footsteps, and a re-timing runs no IK. A segment whose root
hardly travels (a manipulation) gets no walk: its feet hold their places and settle into the end
pose's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from ..body.skeleton import JOINT_INDEX as J
from ..geometry.rotations import axis_angle_to_matrix, matrix_to_rot6d, rot6d_to_matrix, rotation_about_y
from .timing import sample_at

Tensor = torch.Tensor
HIP, KNEE, ANKLE = ((J[f"left_{n}"], J[f"right_{n}"]) for n in ("hip", "knee", "ankle"))  # [left, right]
N_SAMPLES = 257          # tau samples of the plan
# m of root travel per procedural step, for a 1.7 m body at 1.3 m/s: 0.425 x height (Perry &
# Burnfield), growing with the square root of the speed (Grieve & Gear 1966; the corpus's walkers,
# data/synth/gait.walking_steps), kept inside 0.45-0.8 m
STEP_LEN = 0.425 * 1.7
STEP_LEN_RANGE = (0.45, 0.8)
SWING_S = 0.5            # longest swing (s)
# a swing is 40 % of the stride, 0.8 of a step (Perry & Burnfield): a shorter one whips the foot
# through its 2-step-length arc (the quality suite's fast swing feet and knee pops)
SWING_OF_STEP = 0.8
MIN_STEP_S = 0.08        # shortest time between two landings (s): keeps them in order
LIFT = 0.06              # swing apex of the ankle above its stance height (m, 1.7 m body)
REACH = 0.995            # fraction of the straight leg a planted foot may need
DORSIFLEXION_DEG = 20.0  # AAOS ankle dorsiflexion range (the quality suite's limit)
DROP_HOLD_S = 0.1        # a pelvis drop (a planted foot out of reach) is held this long either side
DROP_SIGMA_S = 0.08      # and eased in and out over this (s, a Gaussian's sigma)
HEEL_OFF_PASSES = 3      # heel-off re-solves of the leg IK (each lifted heel moves the knee)
SOFT_IK = 0.98           # a leg's reach is eased from this fraction of its length (soft IK)
PIVOT_DEG = 20.0         # a planted foot turns with the leg once its yaw is this far from the INR's
                         # own foot's: a person turning on the spot pivots; a foot held at its
                         # footfall yaw while the body turns twists the ankle past its 30 deg
                         # toe-in/out range (the quality suite saw 85-150 deg on turns on the spot)


@dataclass
class FootPlan:
    """Planned feet over a segment, sampled at S uniform taus: ankle (S, 2, 3) world, ankle_rot
    (S, 2, 6) world 6D, drop (S,) pelvis lowering (m) where a leg could not reach, legs (S, 6, 6)
    the solved local 6D rotations of LEGS (hips, knees, ankles); steps: number of steps."""

    ankle: Tensor
    ankle_rot: Tensor
    drop: Tensor
    legs: Tensor
    steps: int
    back: Tensor | None = None  # (S, 2) the pelvis moved along the floor (x, z; clearance.plan_hips_back)
    mode: str = "procedural"   # "own": the INR's own footfalls pinned; "procedural": steps made on its
                               # root path (its feet glide too much to find them); "standing"

    def at(self, tau: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """The planned targets at tau (N,) -> ankle (N,2,3), rotation (N,2,3,3), drop (N,)."""
        return (sample_at(self.ankle, tau), rot6d_to_matrix(sample_at(self.ankle_rot, tau)),
                sample_at(self.drop, tau))


def _smoothstep(s: Tensor) -> Tensor:
    s = s.clamp(0, 1)
    return s * s * (3 - 2 * s)


def _yaw_rot(yaw: float) -> Tensor:
    """(3, 3) float32 rotation about +Y, computed in float64 (as the plan's yaws are)."""
    return rotation_about_y(torch.tensor(yaw, dtype=torch.float64)).float()


TOES = (J["left_foot"], J["right_foot"])   # the toe joints (SMPL-X's "foot": the ball of the foot)
LEGS = HIP + KNEE + ANKLE + TOES         # the joints the plan re-poses
# toe bends tried, smallest first (deg; the sign that lifts the tip, about the foot's +X): AAOS
# allows 70 deg of toe extension
TOE_BENDS = tuple(-0.5 * i for i in range(121))
TOE_FLOOR_M = 0.001   # toes this far under the floor are on it (float rounding, not a defect)


def _bone_lengths(joints: Tensor) -> tuple[Tensor, Tensor]:
    """(2,) thigh and (2,) shin lengths, [left, right], of rest joints (55, 3)."""
    return ((joints[list(KNEE)] - joints[list(HIP)]).norm(dim=-1),
            (joints[list(ANKLE)] - joints[list(KNEE)]).norm(dim=-1))


def leg_chain(rot: Tensor, transl: Tensor, joints: Tensor) -> dict[str, Tensor]:
    """World hip/knee/ankle positions (T, 2, 3) and global rotations (T, 2, 3, 3) of both legs.

    rot (T, 55, 3, 3) local rotations, transl (T, 3), joints (55, 3) rest joints of the body shape.
    """
    r0 = rot[:, 0]
    pelvis = transl + joints[0]
    out: dict[str, list] = {k: [] for k in ("hip", "knee", "ankle", "g_hip", "g_knee", "g_ankle")}
    for h, k, a in zip(HIP, KNEE, ANKLE):
        g_h = r0 @ rot[:, h]
        g_k = g_h @ rot[:, k]
        hip = pelvis + (r0 @ (joints[h] - joints[0]))
        knee = hip + g_h @ (joints[k] - joints[h])
        out["hip"].append(hip)
        out["knee"].append(knee)
        out["ankle"].append(knee + g_k @ (joints[a] - joints[k]))
        out["g_hip"].append(g_h)
        out["g_knee"].append(g_k)
        out["g_ankle"].append(g_k @ rot[:, a])
    return {k: torch.stack(v, 1) for k, v in out.items()}


def _own_steps(ch: dict, u: Tensor, xz: Tensor, scale: float, length: float
               ) -> list[tuple[int, float, float, Tensor, Tensor, float]] | None:
    """The INR's own footfalls as footsteps, or None when its feet glide too much to find them.

    A foot is down where its ankle moves at under half the pelvis's speed (or under 0.15 m/s)
    within 5 cm of its lowest height; each run of down samples (>= 0.12 s) pins the ankle where
    it moved least, kept only as long as the INR's own ankle stays within 6 cm of that spot (a
    glide is not a stance). The steps land at the runs' starts and swing from the previous one's
    end: the walk's timing, lengths and placement stay the network's.
    """
    s_n = u.shape[0]
    dt = float(u[1] - u[0])
    a = ch["ankle"]                                                  # (S, 2, 3)
    sp = (a[1:, :, [0, 2]] - a[:-1, :, [0, 2]]).norm(dim=-1) / dt    # (S-1, 2)
    sp = torch.cat([sp[:1], sp])
    pel = (xz[1:] - xz[:-1]).norm(dim=-1) / dt
    pel = torch.cat([pel[:1], pel])                                  # (S,)
    low = a[..., 1] - a[..., 1].amin(0) < 0.05 * scale
    down = ((sp < 0.5 * pel[:, None]) | (sp < 0.15)) & low           # (S, 2)
    min_run = max(2, int(round(0.12 / dt)))
    plants: list[tuple[int, int, int, int]] = []                     # (foot, start, end, anchor)
    for f in (0, 1):
        i = 0
        while i < s_n:
            if not bool(down[i, f]):
                i += 1
                continue
            j = i
            while j + 1 < s_n and bool(down[j + 1, f]):
                j += 1
            if j - i + 1 >= min_run or i == 0 or j == s_n - 1:
                k = 0 if i == 0 else s_n - 1 if j == s_n - 1 else i + int(sp[i:j + 1, f].argmin())
                # keep the run only where the INR's ankle stays near the pinned spot
                near = (a[i:j + 1, f, [0, 2]] - a[k, f, [0, 2]]).norm(dim=-1) <= 0.06 * scale
                lo = k - i
                while lo > 0 and bool(near[lo - 1]):
                    lo -= 1
                hi = k - i
                while hi < j - i and bool(near[hi + 1]):
                    hi += 1
                if hi - lo + 1 >= min_run or i == 0 or j == s_n - 1:
                    plants.append((f, i + lo, i + hi, k))
            i = j + 1
    # alternate feet in time order; the walk must have been found (a step per ~1.2 m at most)
    plants.sort(key=lambda p: p[1])
    moving = [p for p in plants if p[1] > 0 and p[2] < s_n - 1]
    if length > 0.5 * scale and len(moving) < length / (1.2 * scale):
        return None
    # a walk, not a glide: feet alternate, and the pelvis passes a standing foot by at most a step
    # and a half (0.65 m for 1.7 m) while it stands (Perry: step 0.41-0.45 x height)
    seg = torch.cat([xz.new_zeros(1), (xz[1:] - xz[:-1]).norm(dim=-1).cumsum(0)])
    for (f0, *_), (f1, *_) in zip(moving, moving[1:]):
        if f0 == f1:
            return None
    if any(float(seg[j] - seg[i]) > 0.65 * scale for _, i, j, _ in moving):
        return None
    steps = []
    last_end = {0: 0, 1: 0}
    last_k = {0: 0, 1: 0}                                            # each foot's last pinned sample
    for f, i, j, k in plants:
        if i == 0:
            last_end[f], last_k[f] = j, k
            continue
        t_land = float(u[i])
        t_sw = max(float(u[i] - u[last_end[f]]), 2 * dt)
        lift = float((a[last_end[f]:i + 1, f, 1] - a[k, f, 1]).amax().clamp_min(0.0))
        steps.append((f, t_land, t_sw, a[k, f].clone(), ch["g_ankle"][k, f].clone(), max(lift, LIFT * scale)))
        last_end[f] = j
        last_k[f] = k
    # the segment ends on its keyframe's feet (the next segment starts there): a foot whose last
    # stance is not the end (the INR glides it into the keyframe) steps there; the one that stood
    # longer first, the other once it is down (no hop). Without this the plan held the last
    # footfall, 20-80 cm from the keyframe's foot, and the legs jumped at the grasp frame.
    closing = sorted((f for f in (0, 1) if last_k[f] != s_n - 1
                      and float((a[last_k[f], f, [0, 2]] - a[-1, f, [0, 2]]).norm()) > 0.01),
                     key=lambda f: last_end[f])
    t_end = float(u[-1])
    for n, f in enumerate(closing):
        t0 = float(u[last_end[f]])
        t_land = t_end if n == len(closing) - 1 else max(min(t0 + SWING_S, t_end - 0.3), t0 + 2 * dt)
        if n == 1:
            t0 = max(t0, steps[-1][1])                                # after the first has landed
        lift = float((a[last_end[f]:, f, 1] - a[-1, f, 1]).amax().clamp_min(0.0))
        steps.append((f, t_land, max(t_land - t0, 2 * dt), a[-1, f].clone(), ch["g_ankle"][-1, f].clone(),
                      max(lift, LIFT * scale)))
    steps.sort(key=lambda st: st[1])
    return steps


def plan_feet(pose: Tensor, transl: Tensor, joints: Tensor, duration_s: float,
              scale: float = 1.0, heels: Tensor | None = None, soles: Tensor | None = None,
              back: Tensor | None = None) -> FootPlan:
    """Plan the footsteps of an approach sampled at N_SAMPLES uniform taus.

    pose (S, 55, 6), transl (S, 3) world; joints (55, 3) rest joints; scale = body height / 1.7;
    heels (2, 3) the rest heel markers [left, right] (a pivoting foot turns about its heel; without
    them, about the ankle); soles (2, F, 3) rest sole vertices [left, right] (the INR's own
    footfalls are laid flat on the floor with them; without them they stay as the INR made them);
    back (S, 2): the pelvis moved along the floor at the samples (x, z) with the same footsteps,
    the legs solved for it (the hips kept out of a table's edge: clearance.plan_hips_back).
    A root that hardly travels (a manipulation) gets no walk: each foot holds its place and
    settles into the end pose's (a step when that is more than 3 cm away).
    """
    s_n = pose.shape[0]
    rot = rot6d_to_matrix(pose)
    ch = leg_chain(rot, transl, joints)
    xz = (transl + joints[0])[:, [0, 2]]
    seg = (xz[1:] - xz[:-1]).norm(dim=-1)
    arc = torch.cat([seg.new_zeros(1), seg.cumsum(0)])            # (S,) root travel
    length = float(arc[-1])
    u = torch.linspace(0, duration_s, s_n)                        # seconds at uniform timing

    def at_arc(s: float) -> tuple[Tensor, float]:
        """Root point (2,) and travel direction (yaw) at arc length s."""
        s = min(max(s, 0.0), length)
        i = int(torch.searchsorted(arc, torch.tensor(s)).clamp(1, s_n - 1))
        w = (s - float(arc[i - 1])) / max(float(arc[i] - arc[i - 1]), 1e-9)
        p = xz[i - 1] * (1 - w) + xz[i] * w
        lo = int(torch.searchsorted(arc, torch.tensor(max(s - 0.15, 0.0))).clamp(0, s_n - 1))
        hi = int(torch.searchsorted(arc, torch.tensor(min(s + 0.15, length))).clamp(0, s_n - 1))
        d = xz[hi] - xz[lo]
        return p, math.atan2(float(d[0]), float(d[1]))

    def time_at_arc(s: float) -> float:
        i = int(torch.searchsorted(arc, torch.tensor(s)).clamp(1, s_n - 1))
        w = (s - float(arc[i - 1])) / max(float(arc[i] - arc[i - 1]), 1e-9)
        return float(u[i - 1] * (1 - w) + u[i] * w)

    start_a, end_a = ch["ankle"][0], ch["ankle"][-1]             # (2, 3)
    start_r, end_r = ch["g_ankle"][0], ch["g_ankle"][-1]         # (2, 3, 3)
    lift_h = LIFT * scale
    mode = "procedural"
    # footsteps: (foot, land time, swing time, ankle target (3,), ankle rotation (3, 3), lift)
    steps: list[tuple[int, float, float, Tensor, Tensor, float]] = []
    if length < 0.2 * scale:
        mode = "standing"
        # standing (a manipulation, a short approach): each foot keeps its place and settles into
        # the end pose's; a step if that is more than 3 cm away, else a slow slide over the 2nd half
        t = 0.35 * duration_s
        for f in (0, 1):
            d = float((end_a[f] - start_a[f])[[0, 2]].norm())
            if d > 0.03:
                t = min(t + SWING_S, duration_s - 0.02)
                steps.append((f, t, SWING_S, end_a[f].clone(), end_r[f].clone(), lift_h))
            else:
                steps.append((f, duration_s, 0.5 * duration_s, end_a[f].clone(), end_r[f].clone(), 0.0))
    elif (own := _own_steps(ch, u, xz, scale, length)) is not None:
        steps = own
        mode = "own"
        if soles is not None:   # a footfall stands flat on the floor, not 1-3 cm through it
            # (the last ones, on the keyframe's feet, stay exact)
            steps = [_on_floor(st, soles[st[0]] - joints[ANKLE[st[0]]]) if st[1] < float(u[-1]) else st
                     for st in steps]
    else:
        sp = seg / max(duration_s / (s_n - 1), 1e-9)              # (S-1,) root speed m/s
        v = float(sp[sp > 0.3].mean()) if bool((sp > 0.3).any()) else length / duration_s
        step = STEP_LEN * math.sqrt(v / (1.3 * math.sqrt(scale)))
        step = min(max(step, STEP_LEN_RANGE[0]), STEP_LEN_RANGE[1]) * scale
        n = max(1, math.ceil(length / step))
        ln = length / n
        width = 0.5 * float((start_a[0] - start_a[1])[[0, 2]].norm())
        stance_y = float(start_a[:, 1].mean())
        lands = [time_at_arc(min((k - 0.5) * ln, 0.999 * length)) for k in range(1, n + 1)]
        # the closing step must land inside the segment: the root slows down at its end, so the
        # last landings are pulled earlier where they would come later than that leaves room for
        latest = duration_s - 0.4
        for k in range(n - 1, -1, -1):
            lands[k] = min(lands[k], latest - 0.3 * (n - 1 - k))
        for k in range(n):                                        # a short segment: keep them
            lands[k] = max(lands[k], (lands[k - 1] if k else 0.0) + MIN_STEP_S)   # in order
        first, prev_land = 1, 0.0
        for k, t_land in enumerate(lands, start=1):
            f = first if k % 2 else 1 - first
            t_sw = min(SWING_S, SWING_OF_STEP * (t_land - prev_land))
            if k < n:
                p, yaw = at_arc(k * ln)
                side = 1.0 if f == 0 else -1.0                    # left foot on the body's left
                q = p + side * width * torch.tensor([math.cos(yaw), -math.sin(yaw)])
                steps.append((f, t_land, t_sw, torch.tensor([float(q[0]), stance_y, float(q[1])]),
                              _yaw_rot(yaw), lift_h))
            else:
                steps.append((f, t_land, t_sw, end_a[f].clone(), end_r[f].clone(), lift_h))
            prev_land = t_land
        t_close = max(min(prev_land + 0.5, duration_s - 0.05), prev_land + MIN_STEP_S)
        f = 1 - steps[-1][0]                                      # the trailing foot closes up
        steps.append((f, t_close, min(SWING_S, SWING_OF_STEP * (t_close - prev_land)), end_a[f].clone(),
                      end_r[f].clone(), lift_h))

    ankle = torch.empty(s_n, 2, 3)
    arot = torch.empty(s_n, 2, 3, 3)
    ankle[:] = start_a
    arot[:] = start_r
    cur = [(start_a[f], start_r[f]) for f in (0, 1)]
    swinging = torch.zeros(s_n, 2, dtype=torch.bool)
    for f, t_land, t_sw, a_new, r_new, lift in steps:
        t_lift = t_land - t_sw
        a_old, r_old = cur[f]
        ph = ((u - t_lift) / max(t_sw, 1e-6)).clamp(0, 1)         # (S,)
        # horizontal motion once the foot is off the floor (a lifted step), over 0.8 of the swing
        # (squeezed into less, a long fast step's swing foot passes 6 m/s)
        sig = (_smoothstep((ph - 0.1) / 0.8) if lift > 0 else _smoothstep(ph))[:, None]
        pos = a_old + (a_new - a_old) * sig
        # the foot leaves and meets the floor at rest: a lift profile with a steep start (the
        # old sin^0.4) kicks the knee at every toe-off and heel strike (the quality suite's pops);
        # a flatter one (sin^1) leaves the heel low while it moves, which the skating measures count
        arc_h = torch.sin(math.pi * _smoothstep(ph)).clamp_min(0) ** 0.7
        pos[:, 1] = a_old[1] + (a_new[1] - a_old[1]) * _smoothstep(ph) + lift * arc_h
        r6 = matrix_to_rot6d(r_old)[None] * (1 - sig) + matrix_to_rot6d(r_new)[None] * sig
        live = u > t_lift
        ankle[live, f] = pos[live]
        arot[live, f] = rot6d_to_matrix(r6[live])
        swinging[:, f] |= live & (u < t_land)
        cur[f] = (a_new, r_new)

    heel = None if heels is None else heels - joints[list(ANKLE)]           # (2, 3) in the foot's frame
    arot, ankle = _pivot(arot, ankle, ch["g_ankle"], heel)
    # lower the pelvis where a planted foot is out of the leg's reach (smoothly, never above it)
    thigh, shin = _bone_lengths(joints)
    lmax = REACH * (thigh + shin)                                  # (2,)
    d = ch["hip"] - ankle                                          # (S, 2, 3)
    dxz2 = (d[..., [0, 2]] ** 2).sum(-1)
    need = d[..., 1] - (lmax ** 2 - dxz2).clamp_min(0).sqrt()      # (S, 2) drop needed per leg
    drop = need.masked_fill(swinging, 0.0).amax(-1).clamp_min(0)   # a swinging foot may fall short
    if bool((drop > 0).any()):
        # held over DROP_HOLD_S either side, then eased over DROP_SIGMA_S (seconds, not samples: a
        # plan's samples span 1-8 s, and a drop taken up in a frame or two kicks the knees)
        per_s = (s_n - 1) / max(duration_s, 1e-6)
        hw = max(1, int(round(DROP_HOLD_S * per_s)))
        drop = F.max_pool1d(drop[None, None], 2 * hw + 1, 1, hw)[0, 0]
        sd = max(DROP_SIGMA_S * per_s, 1.0)
        r = int(math.ceil(3 * sd))
        k = torch.exp(-0.5 * (torch.arange(-r, r + 1) / sd) ** 2)
        drop = F.conv1d(F.pad(drop[None, None], (r, r), mode="replicate"), (k / k.sum())[None, None])[0, 0]
        # the end poses are the keyframes themselves (their feet are reachable): never move them
        tau = torch.linspace(0, 1, s_n)
        drop = drop * _smoothstep(tau / 0.05) * _smoothstep((1 - tau) / 0.05)
    # the IK is solved here, at the plan's samples; a render interpolates its result
    legs = _legs(ankle, arot, drop, pose, rot, transl, joints, heels, soles, back)
    return FootPlan(ankle, matrix_to_rot6d(arot), drop, legs, len(steps), back, mode)


def _legs(ankle: Tensor, arot: Tensor, drop: Tensor, pose: Tensor, rot: Tensor, transl: Tensor,
          joints: Tensor, heels: Tensor | None, soles: Tensor | None, back: Tensor | None) -> Tensor:
    """The plan's leg rotations (S, len(LEGS), 6): the leg IK onto the ankle targets (the pelvis
    lowered by ``drop`` and moved by ``back``), then the toes kept over the floor."""
    ball_h = None if heels is None else joints[list(TOES), 1] - heels[:, 1]
    moved = transl.clone()
    if back is not None:
        moved[:, [0, 2]] += back
    solved = _solve_legs(ankle, arot, drop, pose, rot, moved, joints, ball_h)
    if soles is not None:
        t2 = moved.clone()
        t2[:, 1] -= drop
        tips = [soles[f][soles[f][:, 2] > joints[TOES[f], 2]] for f in (0, 1)]   # the toes' sole, rest
        solved = _toes_over_floor(solved, t2, joints, tips)
    return solved[:, list(LEGS)].clone()


def with_back(plan: FootPlan, pose: Tensor, transl: Tensor, joints: Tensor, back: Tensor,
              heels: Tensor | None = None, soles: Tensor | None = None) -> FootPlan:
    """``plan`` (made by :func:`plan_feet` from the same pose (S, 55, 6), transl (S, 3)) with the
    pelvis moved along the floor by back (S, 2): the same footsteps, the legs solved again."""
    legs = _legs(plan.ankle, rot6d_to_matrix(plan.ankle_rot), plan.drop, pose, rot6d_to_matrix(pose), transl,
                 joints, heels, soles, back)
    return dataclasses.replace(plan, legs=legs, back=back)


def _on_floor(step: tuple[int, float, float, Tensor, Tensor, float], sole: Tensor
              ) -> tuple[int, float, float, Tensor, Tensor, float]:
    """A footstep (foot, land time, swing time, ankle (3,), ankle rotation (3, 3), lift) laid flat
    on the floor: the rotation its heading alone, the ankle at the height that puts the sole
    (``sole``: its rest points' offsets from the ankle (F, 3)) on y = 0. The INR's own footfalls
    stood pitched 5-15 deg and 1-3 cm through the floor on some strides (a heel through the floor
    in the retargeting test's drink; the quality suite's floor figure, 16 mm median)."""
    f, t_land, t_sw, ank, r, lift = step
    flat = rotation_about_y(_yaw(r).double()).to(r.dtype)
    y = -float((sole.to(r.dtype) @ flat.T)[:, 1].min())
    return f, t_land, t_sw, torch.tensor([float(ank[0]), y, float(ank[2])], dtype=ank.dtype), flat, lift


def _toes_over_floor(pose: Tensor, transl: Tensor, joints: Tensor, tips: list[Tensor]) -> Tensor:
    """Frames (pose (S, 55, 6), transl (S, 3)) with each toe joint bent up just enough that the
    toes' sole (``tips``: its rest points (P, 3) per foot [left, right]) is not below the floor. In a
    heel-off, and as a foot rolls off its toes, the foot pitches 20-40 deg while the INR's toes
    stay in line with it: the forefoot went 0.5-2.5 cm into the floor (the quality suite's floor
    figure). A toe bends about the foot's lateral axis, by the smallest of ``TOE_BENDS``."""
    rot = rot6d_to_matrix(pose)
    ch = leg_chain(rot, transl, joints)
    pose = pose.clone()
    bends = torch.deg2rad(torch.tensor(TOE_BENDS, dtype=pose.dtype))                   # (K,)
    tau = torch.linspace(0, 1, pose.shape[0], dtype=pose.dtype)
    ends = _smoothstep(tau / 0.05) * _smoothstep((1 - tau) / 0.05)                     # (S,)
    for s, (a, t) in enumerate(zip(ANKLE, TOES)):
        g_a = ch["g_ankle"][:, s]                                        # (S, 3, 3)
        ball = ch["ankle"][:, s] + (g_a @ (joints[t] - joints[a]))        # (S, 3)
        g_t = g_a @ rot[:, t]                                             # (S, 3, 3) toe, world
        d = torch.einsum("sij,pj->spi", g_t, tips[s] - joints[t])         # (S, P, 3) ball -> toes
        rows = torch.nonzero((ball[:, None, 1] + d[..., 1] < -TOE_FLOOR_M).any(-1))[:, 0]
        if len(rows) == 0:                # no toe under the floor (most samples): nothing to bend
            continue
        g_a, ball, g_t, d = g_a[rows], ball[rows], g_t[rows], d[rows]
        lat = g_a[:, :, 0]                                                # (R, 3) the foot's +X
        # the toes turned about the lateral axis by each bend (Rodrigues): their heights
        cos, sin = torch.cos(bends)[None, :, None], torch.sin(bends)[None, :, None]   # (1, K, 1)
        par = (d * lat[:, None]).sum(-1)                                  # (S, P) along the axis
        cr = torch.cross(lat[:, None].expand_as(d), d, dim=-1)            # (S, P, 3)
        lat_y = lat[:, None, None, 1]
        y = par[:, None] * lat_y + cos * (d[:, None, :, 1] - par[:, None] * lat_y) \
            + sin * cr[:, None, :, 1]                                     # (S, K, P) heights off the ball
        ok = (ball[:, None, None, 1] + y >= -TOE_FLOOR_M).all(-1)         # (S, K)
        last = torch.full_like(ok[:, 0], len(TOE_BENDS) - 1, dtype=torch.long)
        k = torch.where(ok.any(-1), ok.float().argmax(-1), last)          # (S,) the smallest bend
        phi = bends[k] * ends[rows]       # the segment's end poses are the keyframes: kept
        turn = axis_angle_to_matrix(lat * phi[:, None])                   # (R, 3, 3) world
        pose[rows, t] = matrix_to_rot6d(g_a.transpose(-1, -2) @ turn @ g_t)
    return pose


def _soft_reach(d: Tensor, full: Tensor) -> Tensor:
    """Hip-to-ankle distance (N, 2) the leg is solved for: ``d`` up to SOFT_IK of the straight leg
    ``full`` (2,), then eased towards ``full`` (an exponential with slope 1 where it starts): a
    hard clamp makes the knee's angle, and so the knee, snap as the leg nears straight (the
    quality suite's knee pops on planted steps); the foot then falls short by a few millimetres."""
    start = SOFT_IK * full
    span = full - start
    eased = start + span * (1 - torch.exp(-(d - start).clamp_min(0) / span))
    return torch.where(d > start, eased, d)


def _yaw(r: Tensor) -> Tensor:
    """(..., 3, 3) foot rotations -> (...,) heading of the foot's forward axis (its rest +Z) about +Y."""
    return torch.atan2(r[..., 0, 2], r[..., 2, 2])


def _pivot(arot: Tensor, ankle: Tensor, own: Tensor, heel: Tensor | None) -> tuple[Tensor, Tensor]:
    """Planned foot rotations (S, 2, 3, 3) turned about +Y so their heading stays within PIVOT_DEG
    of the INR's own feet's ``own`` (S, 2, 3, 3), and the ankles (S, 2, 3) moved so the foot turns
    about its heel (``heel`` (2, 3): the heel in the foot's frame; None: about the ankle). The
    difference is unwrapped over the samples, so the turn is continuous (a foot may pivot through
    180 deg on a turn on the spot), and the heel, which the skating measures watch, stays put."""
    d = _yaw(arot) - _yaw(own)                                          # (S, 2)
    d = torch.remainder(d + math.pi, 2 * math.pi) - math.pi
    jump = torch.remainder(d.diff(dim=0) + math.pi, 2 * math.pi) - math.pi
    d = torch.cat([d[:1], d[:1] + jump.cumsum(0)])                      # unwrapped
    lim = math.radians(PIVOT_DEG)
    turn = d.clamp(-lim, lim) - d                                       # (S, 2) about +Y
    if not bool((turn.abs() > 0).any()):
        return arot, ankle
    new = rotation_about_y(turn) @ arot
    if heel is None:
        return new, ankle
    h = heel[None, :, :, None]
    return new, ankle + ((arot - new) @ h)[..., 0]                      # heel = ankle + R h, kept


def _angle(a: Tensor, b: Tensor) -> Tensor:
    """Angle (rad) between vectors a and b (..., 3)."""
    c = (F.normalize(a, dim=-1) * F.normalize(b, dim=-1)).sum(-1)
    return torch.arccos(c.clamp(-1.0, 1.0))


def _frame(a: Tensor, b: Tensor) -> Tensor:
    """(..., 3, 3) orthonormal frame with columns [a, b made orthogonal to a, a x b]."""
    x = F.normalize(a, dim=-1)
    y = F.normalize(b - (b * x).sum(-1, keepdim=True) * x, dim=-1, eps=1e-12)
    return torch.stack([x, y, torch.linalg.cross(x, y)], -1)


def apply_plan(plan: FootPlan, tau: Tensor, pose: Tensor, transl: Tensor) -> tuple[Tensor, Tensor]:
    """Re-pose the legs (hips, knees, ankles) of frames at ``tau`` (N,) onto the plan: the leg
    rotations solved at the plan's samples, interpolated (a re-timing costs no IK).

    pose (N, 55, 6), transl (N, 3) -> new pose and transl (pelvis lowered where needed).
    """
    pose = pose.clone()
    pose[:, list(LEGS)] = sample_at(plan.legs, tau)
    transl = transl.clone()
    transl[:, 1] -= sample_at(plan.drop, tau)
    if plan.back is not None:
        transl[:, [0, 2]] += sample_at(plan.back, tau)
    return pose, transl


def _solve_legs(ank: Tensor, rot_a: Tensor, drop: Tensor, pose: Tensor, rot: Tensor, transl: Tensor,
                joints: Tensor, ball_h: Tensor | None = None) -> Tensor:
    """Two-bone IK of both legs onto ankle targets ank (N, 2, 3) with world rotations rot_a
    (N, 2, 3, 3), the pelvis lowered by drop (N,). pose (N, 55, 6) and its matrices rot
    (N, 55, 3, 3), transl (N, 3) -> the new pose (legs changed). ball_h (2,): how far the ball
    joint sits above the sole at rest; a heel-off turns the foot about the sole under the ball
    (where it meets the floor), not about the joint 2.7 cm above it, which pushed the forefoot's
    sole 0.5-1 cm into the floor."""
    transl = transl.clone()
    transl[:, 1] -= drop
    ch = leg_chain(rot, transl, joints)
    hip = ch["hip"]                                                # (N, 2, 3)
    j = joints
    la, lb = _bone_lengths(joints)                                 # (2,) thigh, shin
    rest_pole = torch.tensor([0.0, 0.0, 1.0])
    r_rest_a = _frame(j[list(KNEE)] - j[list(HIP)], rest_pole.expand(2, 3))
    r_rest_b = _frame(j[list(ANKLE)] - j[list(KNEE)], rest_pole.expand(2, 3))

    def solve(ank: Tensor, rot_a: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Knee, ankle (N, 2, 3) and the hip, knee world rotations (N, 2, 3, 3) reaching ank."""
        d = ank - hip
        dist = d.norm(dim=-1)
        dist_c = _soft_reach(dist.clamp_min(1e-6), 0.999 * (la + lb))
        dist_c = torch.maximum(dist_c, (la - lb).abs() * 1.001 + 1e-4)
        ud = d / dist.clamp_min(1e-9)[..., None]
        end = hip + ud * dist_c[..., None]
        cos_a = (la ** 2 + dist_c ** 2 - lb ** 2) / (2 * la * dist_c)
        ang = torch.arccos(cos_a.clamp(-1, 1))
        # the knee points where the INR's knee pointed (exact at the keyframes, where the plan
        # keeps the legs), and where the foot points when the INR's leg is straight
        fwd = rot_a[..., :, 2]                                     # foot forward (rest +Z)
        mid = 0.5 * (hip + ch["ankle"])
        pole = (ch["knee"] - mid) / (la + lb)[..., None] + 0.02 * fwd
        v2 = pole - (pole * ud).sum(-1, keepdim=True) * ud         # the pole across the leg
        v = F.normalize(v2, dim=-1, eps=1e-12)
        knee = hip + la[..., None] * (torch.cos(ang)[..., None] * ud + torch.sin(ang)[..., None] * v)
        # bone rotations: rest bone direction exactly onto the new one, rest pole as close as possible
        g_hip = _frame(knee - hip, v2) @ r_rest_a.transpose(-1, -2)
        g_knee = _frame(end - knee, v2) @ r_rest_b.transpose(-1, -2)
        return knee, end, g_hip, g_knee

    knee, end, g_hip, g_knee = solve(ank, rot_a)
    # a cleanup never bends a joint past its range: where the planted foot would dorsiflex the
    # ankle past AAOS's 20 deg (or past what the INR's own leg does), the heel rises about the
    # ball of the foot instead, as in a person's terminal stance (heel-off, Perry & Burnfield)
    foot = torch.stack([j[J["left_foot"]] - j[ANKLE[0]], j[J["right_foot"]] - j[ANKLE[1]]])  # (2, 3) rest
    neutral = _angle(j[list(KNEE)] - j[list(ANKLE)], foot)         # (2,) rest shin-foot angle
    df_own = neutral - _angle(ch["knee"] - ch["ankle"], (ch["g_ankle"] @ foot[..., None])[..., 0])
    allowed = torch.maximum(torch.full_like(df_own, math.radians(DORSIFLEXION_DEG)), df_own)
    for _ in range(HEEL_OFF_PASSES):   # a lifted heel moves the knee: check again
        over = (neutral - _angle(knee - end, (rot_a @ foot[..., None])[..., 0]) - allowed).clamp(0, 0.8)
        if not bool((over > 0).any()):
            break
        pivot = foot if ball_h is None else foot - torch.stack([torch.zeros_like(ball_h), ball_h,
                                                                 torch.zeros_like(ball_h)], -1)
        ball = ank + (rot_a @ pivot[..., None])[..., 0]
        lateral = rot_a[..., :, 0]                                 # the foot's rest +X in the world
        best = None
        for sign in (1.0, -1.0):                                   # whichever way lifts the heel
            r = axis_angle_to_matrix(lateral * (sign * over)[..., None]) @ rot_a
            a2 = ball - (r @ pivot[..., None])[..., 0]
            df2 = neutral - _angle(knee - a2, (r @ foot[..., None])[..., 0])
            if best is None:
                best = (r, a2, df2)
            else:
                better = (df2 < best[2])[..., None]
                best = (torch.where(better[..., None], r, best[0]), torch.where(better, a2, best[1]),
                        torch.minimum(df2, best[2]))
        rot_a, ank = best[0], best[1]
        knee, end, g_hip, g_knee = solve(ank, rot_a)
    r0 = rot[:, 0]
    # where the INR's own leg already stands on the plan (the keyframes, most of a manipulation)
    # keep it as it is, blending to the IK over the first 2 mm of difference
    off = (ank - ch["ankle"]).norm(dim=-1) + (rot_a - ch["g_ankle"]).flatten(-2).norm(dim=-1) * 0.05
    w = _smoothstep(off / 0.002)                                   # (N, 2)
    pose = pose.clone()
    for s, (h, k, a) in enumerate(zip(HIP, KNEE, ANKLE)):
        ik = torch.stack([r0.transpose(-1, -2) @ g_hip[:, s],
                          g_hip[:, s].transpose(-1, -2) @ g_knee[:, s],
                          g_knee[:, s].transpose(-1, -2) @ rot_a[:, s]], 1)  # (N, 3, 3, 3)
        ws = w[:, s, None, None]
        mixed = pose[:, [h, k, a]] * (1 - ws) + matrix_to_rot6d(ik) * ws
        pose[:, [h, k, a]] = mixed          # 6D: any blend is a rotation after Gram-Schmidt
    return pose


def legs_onto(pose: Tensor, transl: Tensor, joints: Tensor, ank: Tensor, rot_a: Tensor) -> Tensor:
    """Frames (pose (N, 55, 6), transl (N, 3)) with both legs re-posed by the plan's leg IK onto
    ankle targets ank (N, 2, 3) with world rotations rot_a (N, 2, 3, 3) [left, right] (heel-off
    where the ankle would pass its range; the pelvis stays). joints (55, 3) rest joints."""
    return _solve_legs(ank, rot_a, pose.new_zeros(pose.shape[0]), pose, rot6d_to_matrix(pose), transl, joints)

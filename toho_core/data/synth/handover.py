"""Offhand: the right hand brings the object across, the left hand takes it, the right lets go.

A bimanual handover as people do it (the object comes to rest, the receiving hand closes on it,
then the giving hand opens and withdraws: Chan et al. 2012 on handover grip forces, where the giver
releases only once the receiver holds). Timeline, t_end = the task's last object key (the object
is still from there on):

- the left hand starts its reach while the object is on its way (0.6 of the way from the first
  task key), pre-shapes open, comes in along its palm normal from 7 cm and closes its fingers on the
  object over the last 0.2 s, at ``t_h`` = t_end + 0.05-0.15 s;
- the right hand's fingers open over 0.03-0.3 s after t_h, the wrist backs off 7 cm along the palm
  normal by t_h + 0.35 s and comes down to the hanging arm by the end of the take;
- the object is welded to the right wrist until t_h and to the left wrist from t_h on (the same
  pose at t_h: the object is still and the left grasp was solved at that pose).

The left grasp is the right hand's solver (grasp.py) with the body's left hand, on the object at its
final pose, palm towards the body's midline and forward, at least ``HAND_GAP_M`` from the right hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ...body.skeleton import JOINT_INDEX as J
from ...geometry.rotations import rot_y
from ...geometry.sdf import ObjectSDF
from ...metrics import HAND_CONTACT_M
from .grasp import Grasp, GraspSolver, HandModel
from .kinematics import min_jerk, smoothstep

Array = np.ndarray
UP = np.array([0.0, 1.0, 0.0])
HAND_GAP_M = 0.012      # the left hand's vertices keep this far from the right hand's at the handover
PRE_GRASP_M = 0.07      # the left hand comes in along its palm normal from this far
BACK_OFF_M = 0.07       # the right hand backs off this far along its palm normal after letting go
MAX_TRIES = 24
SHIFTS_M = (0.0, 0.05, -0.05, 0.09, -0.09)   # along a grasp region's axis, from its centre
OPPOSITE_COS = 0.2      # the left palm's normal at most ~78 deg towards the right palm's


class HandoverFailed(RuntimeError):
    pass


@dataclass
class Handover:
    """The left hand's grasp (object frame) and the handover time (s, on a frame)."""

    grasp: Grasp
    t_h: float


def handover_time(t_end: float, fps: float, rng: np.random.Generator) -> float:
    """The frame time at which the left hand holds the (still) object."""
    return float(np.ceil((t_end + rng.uniform(0.05, 0.15)) * fps - 1e-9) / fps)


def left_grasp(hand: HandModel, sdf: ObjectSDF, regions, r_f: Array, stand_yaw: float,
               right_pts: Array, right_normal: Array, shoulder: Array, reach: float,
               rng: np.random.Generator) -> Grasp:
    """A left-hand grasp on the object at its final rotation ``r_f`` (3, 3): palm 40-75 deg from
    straight ahead towards the body's right (the right hand's rule, mirrored), clear of the right
    hand's vertices ``right_pts`` (R, 3, object frame) and on the other side of the object from its
    palm normal ``right_normal`` (3,), its wrist within ``reach`` of ``shoulder`` ((3,) object
    frame)."""
    phi = np.deg2rad(rng.uniform(40, 75))
    n_d = rot_y(stand_yaw) @ np.array([-np.sin(phi), 0.0, np.cos(phi)])
    f_d = np.cross(UP, n_d)
    cands = []
    for ri, region in enumerate(regions):
        lo, hi = region.sym_range
        n = 24 if hi - lo > 1.0 else 8
        for a in np.linspace(lo, hi, n, endpoint=(hi - lo) < 2 * np.pi - 1e-6) + rng.uniform(-0.05, 0.05):
            c, ax, nm = region.at(float(a))
            # the left hand's rest thumb side is -t of the right's rule: the thumb goes along the axis
            r = hand.orientation(nm, -ax)
            fw = r_f @ r @ hand.f_rest
            cost = np.arccos(np.clip((r_f @ nm) @ n_d, -1, 1)) + np.arccos(np.clip(fw @ f_d, -1, 1)) + 0.4 * ri
            # on the side the right hand holds only above or below it (a glass is taken higher up)
            for shift in SHIFTS_M:
                if shift == 0.0 and nm @ right_normal > OPPOSITE_COS:
                    continue
                cands.append((cost + 0.5 * max(0.0, float(nm @ right_normal)) + 8.0 * abs(shift)
                              + rng.uniform(0, 0.05), (region, c + ax * shift, -ax, nm)))
    cands.sort(key=lambda x: x[0])
    solver = GraspSolver(hand, sdf)
    why = {"unclean": 0, "reach": 0, "gap": 0}
    for _, cand in cands[:MAX_TRIES]:
        g = solver.solve([cand], max_tries=1)
        if g is None or g.penetration > 0.004 or g.tips_in_contact < 2 or g.min_distance > HAND_CONTACT_M:
            why["unclean"] += 1
            continue
        if np.linalg.norm(g.pos - shoulder) > reach:
            why["reach"] += 1
            continue
        pts = hand.vertices(g.angles[None])[0] @ g.rot.T + g.pos
        gap = np.sqrt(((pts[:, None] - right_pts[None]) ** 2).sum(-1)).min()
        if gap >= HAND_GAP_M:
            return g
        why["gap"] += 1
    raise HandoverFailed(f"no left-hand grasp clear of the right hand within reach ({why})")


def left_reach(times: Array, t_start: float, t_h: float, wrist: Array, wrist_rot: Array,
               target: Array, target_rot: Array, normal: Array, nlerp) -> tuple[Array, Array, Array]:
    """Left wrist positions (T, 3) and rotations (T, 3, 3) from the hanging arm (``wrist``,
    ``wrist_rot``) to the grasp (``target`` (3,), ``target_rot`` (3, 3), palm ``normal`` (3,)
    world), and the reach's weight (T,) (0 hanging, 1 at the pre-grasp)."""
    t_pre = t_h - 0.25
    w1 = min_jerk((times - t_start) / max(t_pre - t_start, 1e-3))
    w2 = min_jerk((times - t_pre) / 0.25)
    pre = target - normal * PRE_GRASP_M
    pos = (1 - w1)[:, None] * wrist + w1[:, None] * pre
    pos = (1 - w2)[:, None] * pos + w2[:, None] * target
    rot = nlerp(wrist_rot, np.repeat(target_rot[None], len(times), 0), smoothstep(w1 / 0.8))
    return pos, rot, w1


def right_release(times: Array, t_h: float, t_stop: float, pos: Array, rot: Array, palm_n: Array,
                  hang_pos: Array, hang_rot: Array, nlerp) -> tuple[Array, Array, Array]:
    """The right wrist letting go after ``t_h``: it backs off along its palm normal ``palm_n`` (3,)
    and comes down to the hanging arm (``hang_pos`` (T, 3), ``hang_rot`` (T, 3, 3)). Returns
    positions, rotations and the weight (T,) of the way down (for the elbow's pole)."""
    wa = min_jerk((times - t_h - 0.05) / 0.3)
    wb = min_jerk((times - t_h - 0.3) / max(t_stop - t_h - 0.35, 0.2))
    out = (1 - wa)[:, None] * pos + wa[:, None] * (pos - palm_n * BACK_OFF_M - UP * 0.02)
    out = (1 - wb)[:, None] * out + wb[:, None] * hang_pos
    r = nlerp(rot, hang_rot, smoothstep((times - t_h - 0.1) / max(t_stop - t_h - 0.15, 0.2)))
    return out, r, wb


def finger_release(times: Array, t_h: float, held: Array, relaxed: Array) -> Array:
    """Right fingers (T, 15) opening from the grip to relaxed just after ``t_h``."""
    o = smoothstep((times - t_h - 0.03) / 0.27)
    return (1 - o)[:, None] * held + o[:, None] * relaxed[None]


def finger_take(times: Array, t_h: float, reach_w: Array, relaxed: Array, opened: Array,
                grip: Array) -> Array:
    """Left fingers (T, 15): relaxed, opening with the reach, closing on the grip by ``t_h``."""
    c = smoothstep((times - t_h + 0.2) / 0.2)
    a = (1 - reach_w)[:, None] * relaxed[None] + reach_w[:, None] * opened[None]
    return (1 - c)[:, None] * a + c[:, None] * grip[None]


def hand_penetration(body, betas: Array, ids: torch.Tensor, rot: Array, transl: Array,
                     obj_rot: Array, obj_pos: Array, sdf: ObjectSDF, frames: Array) -> float:
    """Deepest vertex of ``ids`` inside the (moving) object over ``frames`` (m, >= 0)."""
    if len(frames) == 0:
        return 0.0
    b = torch.as_tensor(betas)[None].expand(len(frames), -1)
    with torch.no_grad():
        v = body.vertices_at(ids, b, torch.as_tensor(rot[frames], dtype=torch.float32),
                             torch.as_tensor(transl[frames], dtype=torch.float32)).double().numpy()
    local = np.einsum("tvi,tij->tvj", v - obj_pos[frames][:, None], obj_rot[frames])
    d = sdf.query(torch.as_tensor(local, dtype=torch.float32)).numpy()
    return float(max(0.0, -d.min()))


def wrist_of(name: str) -> int:
    return J[f"{name}_wrist"]

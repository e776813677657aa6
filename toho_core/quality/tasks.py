"""Task semantics: one measurable check per task, over the manipulation frames.

Points on the object (object frame): its *up* axis is the one that points up at the first frame
(u = R_o(0)^T +Y: library objects stand on their local +Y, and so do imported meshes placed upright);
the *rim* is every mesh vertex within :data:`RIM_BAND_M` of the top along u (a cup's lip, a bottle's
cap), the *opening* their mean; *tilt* = the angle between u carried by the object's rotation and
+Y. Points on the body: the mouth and eyes of ``kinematics`` (lip and eyelid markers), the head's
forward axis, the pelvis with its forward axis.

Checks (issue #13; drinking: the rim meets the lower lip and the cup tilts ~30-90 deg):
- drink: in some frame the rim is within 5 cm of the mouth, the object is tilted >= 30 deg and its
  opening faces the mouth (the up axis within :data:`TaskChecks.drink_facing_deg` of the line from
  the opening to the mouth: a cup is tipped towards the lip it pours onto; tipped away, its bottom
  comes at the face and nothing could be drunk), in a frame without the hand in the face
  (face.py: fingers over the rim at the lips are no drink; before 2026-12-25 both kinds passed);
- pour: in some frame tilted >= 60 deg with the opening over the table top (no table: tilt only);
- pass: in some frame held >= 0.35 m in front of the pelvis at 0.9-1.5 m height;
- inspect: in some frame within 0.45 m of the eyes and within :data:`VIEW_CONE_DEG` of the head's
  forward axis (in front of the eyes);
- lift: raised >= 0.15 m above where it started;
- offhand: handed to the left hand: at the last frame a left-hand vertex is within 5 mm of the
  surface and no right-hand vertex is (the right one let go), and a hand held the object in at
  least :data:`HELD_SHARE` of the manipulation frames (``hand_object``'s contact ratio, the holding
  hand's per frame): an object that floats to the left palm untouched is not handed over.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.skeleton import JOINT_INDEX as J
from .kinematics import TakeKinematics

Array = np.ndarray
RIM_BAND_M = 0.005
# the eyes turn up to ~45 deg in the head before the head follows (the oculomotor range), so an
# object further off the head's axis is not being looked at
VIEW_CONE_DEG = 45.0
HELD_SHARE = 0.5


@dataclass(frozen=True)
class TaskChecks:
    drink_mouth_m: float = 0.05
    drink_tilt_deg: float = 30.0
    drink_facing_deg: float = 75.0
    pour_tilt_deg: float = 60.0
    pass_forward_m: float = 0.35
    pass_height_m: tuple[float, float] = (0.9, 1.5)
    inspect_eyes_m: float = 0.45
    lift_m: float = 0.15


def object_points(k: TakeKinematics) -> tuple[Array, Array, Array]:
    """Up axis u (3,), rim vertices (R, 3) and opening (3,), all in the object frame."""
    u = k.obj_rot[0].T @ np.array([0.0, 1.0, 0.0])
    h = k.obj_vertices @ u
    rim = k.obj_vertices[h >= h.max() - RIM_BAND_M]
    return u, rim, rim.mean(0)


def task_check(k: TakeKinematics, table=None, cfg: TaskChecks = TaskChecks(),
               hand: dict | None = None) -> dict:
    """The task's check (module docstring) with the figures it rests on; ``hand``: the take's
    ``hand_object`` report (offhand reads it)."""
    task = k.task
    f = np.flatnonzero(k.manip)
    if len(f) == 0:
        return {"task": task, "pass": False, "reason": "no manipulation frames"}
    u, rim, opening = object_points(k)
    up_w = np.einsum("tij,j->ti", k.obj_rot[f], u)
    tilt = np.rad2deg(np.arccos(np.clip(up_w[:, 1], -1, 1)))                   # (M,)
    c_l = 0.5 * (k.obj_vertices.min(0) + k.obj_vertices.max(0))
    centre = np.einsum("tij,j->ti", k.obj_rot[f], c_l) + k.obj_transl[f]       # (M, 3)
    out: dict = {"task": task, "tilt_max_deg": round(float(tilt.max()), 1)}
    if task == "drink":
        mouth = k.point(k.index.mouth)[f]
        rim_w = k.obj_world(rim)[f]                                            # (M, R, 3)
        d = np.linalg.norm(rim_w - mouth[:, None], axis=-1).min(-1)           # (M,)
        op_w = np.einsum("tij,j->ti", k.obj_rot[f], opening) + k.obj_transl[f]
        to_mouth = mouth - op_w
        cos = (up_w * to_mouth).sum(-1) / np.maximum(np.linalg.norm(to_mouth, axis=-1), 1e-9)
        facing = np.rad2deg(np.arccos(np.clip(cos, -1, 1)))                   # (M,)
        # the rim at the lip, not the fingers over it: frames with the hand in the face (face.py) fail
        in_face = np.isin(f, (hand or {}).get("hand_in_face", {}).get("frames", []))
        ok = (d <= cfg.drink_mouth_m) & (tilt >= cfg.drink_tilt_deg) & (facing <= cfg.drink_facing_deg) & ~in_face
        i = int(np.argmin(d))
        out.update(rim_mouth_min_m=round(float(d.min()), 3), frame=int(f[i]),
                   tilt_at_closest_deg=round(float(tilt[i]), 1),
                   facing_at_closest_deg=round(float(facing[i]), 1), hand_in_face_frames=int(in_face.sum()))
    elif task == "pour":
        op_w = np.einsum("tij,j->ti", k.obj_rot[f], opening) + k.obj_transl[f]
        over = table.over_top(op_w) if table is not None else np.ones(len(f), bool)
        ok = (tilt >= cfg.pour_tilt_deg) & over
        out.update(over_table_frames=int(over.sum()), table=table is not None)
    elif task == "pass":
        pel = k.joints[f, J["pelvis"]]
        fwd = k.global_rot[f, J["pelvis"]][:, :, 2] * np.array([1.0, 0.0, 1.0])
        fwd /= np.maximum(np.linalg.norm(fwd, axis=-1, keepdims=True), 1e-9)
        ahead = ((centre - pel) * fwd).sum(-1)
        lo, hi = cfg.pass_height_m
        ok = (ahead >= cfg.pass_forward_m) & (centre[:, 1] >= lo) & (centre[:, 1] <= hi)
        i = int(np.argmax(ahead))
        out.update(forward_max_m=round(float(ahead.max()), 3),
                   height_at_forward_max_m=round(float(centre[i, 1]), 3))
    elif task == "inspect":
        eyes = k.point(k.index.eyes)[f]
        look = k.global_rot[f, J["head"]][:, :, 2]
        v = centre - eyes
        dist = np.linalg.norm(v, axis=-1)
        ang = np.rad2deg(np.arccos(np.clip((v * look).sum(-1) / np.maximum(dist, 1e-9), -1, 1)))
        ok = (dist <= cfg.inspect_eyes_m) & (ang <= VIEW_CONE_DEG)
        i = int(np.argmin(np.where(ang <= VIEW_CONE_DEG, dist, np.inf))) if (ang <= VIEW_CONE_DEG).any() \
            else int(np.argmin(dist))
        out.update(eyes_min_m=round(float(dist.min()), 3), eyes_at_best_m=round(float(dist[i]), 3),
                   angle_at_best_deg=round(float(ang[i]), 1))
    elif task == "lift":
        rise = centre[:, 1] - (k.obj_transl[0, 1] + (k.obj_rot[0] @ c_l)[1])
        ok = rise >= cfg.lift_m
        out.update(raised_max_m=round(float(rise.max()), 3))
    elif task == "offhand":
        hand = hand or {}
        left, right = bool(hand.get("left_touch_end")), bool(hand.get("right_touch_end"))
        held = float(hand.get("contact_ratio") or 0.0)
        ok = np.array([left and not right and held >= HELD_SHARE])
        palm = k.markers[f[-1], k.index.palms["left"]]
        out.update(left_hand_at_end=left, right_hand_at_end=right, held_share=round(held, 3),
                   left_palm_to_object_end_m=round(float(np.linalg.norm(palm - centre[-1])), 3))
    else:
        return {"task": task, "pass": None, "reason": "unknown task"}
    out["frames_ok"] = int(ok.sum())
    out["pass"] = bool(ok.any())
    return out


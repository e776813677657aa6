"""Hand-object: contact and penetration (``toho_core.metrics``), which hand holds, slip, thumb opposition.

Over the manipulation frames (the object in the hand), with the object's signed-distance grid:
- contact ratio and penetration depth per frame are ``toho_core.metrics.contact_ratio`` /
  ``penetration_per_frame`` (some right-hand vertex within 5 mm, deepest vertex inside); a sequence's
  figure is the mean (and the max) over its frames, and the paper's statistics over sequences are in
  ``paper.py``;
- holder: the hand in contact in more manipulation frames (both hands are measured); in a
  handover (offhand, ``take.meta['left_holds']``) the right hand holds until the left takes it, and
  every figure below is the holding hand's in each frame (holder ``"right>left"``);
- slip: the object's pose in the holder's wrist frame, R_w^T (c_o - p_w) and R_w^T R_o, against the
  same at the first manipulation frame (the grasp): the largest translation (mm) of the object's
  centre and rotation (deg). A held object does not move in the hand: :data:`SLIP_MM` allows for the
  finger pads (soft tissue gives a few mm under a grip) and :data:`SLIP_DEG` is the rotation that
  moves a point 6 cm from the grip (a mug's rim across from its handle) by that much;
- thumb opposition (Napier 1956, "The prehensile movements of the human hand": in a precision grip
  the thumb presses against the fingertips, in a power grip against the fingers and palm round the
  object): the thumb's distal segment touches (within 5 mm) and so does another segment of the hand
  (any finger segment or the palm; the closest point of each) at a surface point whose outward
  normal (SDF gradient) points away from the thumb's (negative dot product: opposite sides);
  required in at least half of the held frames (most of the hold);
- gaps at the grasp frame: how far the thumb tip and the palm are from the surface (mm);
- an object that moves more than :data:`MOVED_M` over the hold while neither hand touches it in
  most (half) of the held frames is carried by nothing;
- the way in: over the last second before the grasp (``kinematics.REACH_S``) the right hand's
  deepest vertex inside the object, still at its start pose; deeper than :data:`THROUGH_M` is a
  hand that passes through the object on its way to the grasp (a hand that comes down through a
  mug's top to hold its side).
"""

from __future__ import annotations

import numpy as np
import torch

from ..body.skeleton import JOINT_INDEX as J
from ..metrics import HAND_CONTACT_M, contact_ratio, penetration_per_frame
from .kinematics import FINGERS, TakeKinematics

Array = np.ndarray
SLIP_MM = 10.0
SLIP_DEG = float(np.rad2deg(np.arctan2(0.010, 0.06)))   # 10 mm at 6 cm: ~9.5 deg
MOVED_M = 0.05      # more than the contact tolerance and the slip limit together: really moved
THROUGH_M = 0.01    # a closing hand may graze the surface just before the grasp; 1 cm is through it


def _sd(sdf, pts: Array, rot: Array, transl: Array) -> Array:
    """(M, P, 3) world points vs the object posed per frame -> (M, P) signed distance (m)."""
    p = torch.as_tensor(pts, dtype=torch.float32)
    return sdf.query_posed(p, torch.as_tensor(rot, dtype=torch.float32),
                           torch.as_tensor(transl, dtype=torch.float32)).double().numpy()


def _normals(sdf, pts: Array, rot: Array, transl: Array) -> Array:
    """(M, P, 3) world points -> (M, P, 3) unit outward normals (world) from the SDF gradient."""
    h = 0.5 * float(sdf.cell)
    local = np.einsum("mpj,mjk->mpk", pts - transl[:, None], rot)             # R^T (p - t)
    loc = torch.as_tensor(local, dtype=torch.float32)
    grad = torch.stack([sdf.query(loc + h * e) - sdf.query(loc - h * e)
                        for e in torch.eye(3)], -1).double().numpy()
    n = np.einsum("mij,mpj->mpi", rot, grad)
    return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)


def slip(k: TakeKinematics, hand: str, sel: Array | None = None) -> dict:
    """Object pose in the ``hand``'s wrist frame over the manipulation (``sel`` (M,) bool: the
    frames that hand holds), vs the first held frame."""
    f = k.hand_frames if sel is None else k.hand_frames[sel]
    if len(f) < 2:
        return {"max_mm": 0.0, "max_deg": 0.0, "end_mm": 0.0, "end_deg": 0.0,
                "frame": int(f[0]) if len(f) else 0}
    w = J[f"{hand}_wrist"]
    r_w, p_w = k.global_rot[f, w], k.joints[f, w]
    c_l = 0.5 * (k.obj_vertices.min(0) + k.obj_vertices.max(0))
    c = np.einsum("tij,j->ti", k.obj_rot[f], c_l) + k.obj_transl[f]
    rel_p = np.einsum("tji,tj->ti", r_w, c - p_w)                                # R_w^T (c - p_w)
    rel_r = np.swapaxes(r_w, -1, -2) @ k.obj_rot[f]
    d_mm = 1000 * np.linalg.norm(rel_p - rel_p[0], axis=-1)
    dr = rel_r @ np.swapaxes(rel_r[0], -1, -2)
    d_deg = np.rad2deg(np.arccos(np.clip((np.trace(dr, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))
    i = int(np.argmax(np.maximum(d_mm / SLIP_MM, d_deg / SLIP_DEG)))
    return {"max_mm": round(float(d_mm.max()), 1), "max_deg": round(float(d_deg.max()), 1),
            "end_mm": round(float(d_mm[-1]), 1), "end_deg": round(float(d_deg[-1]), 1),
            "frame": int(f[i])}


def way_in(k: TakeKinematics, sdf) -> dict:
    """The right hand inside the object before the grasp (module docstring)."""
    r = k.reach_frames
    if r is None or len(r) == 0 or k.reach_hand is None:
        return {"frames": 0, "depth_max_m": 0.0, "frame": None, "pass": True}
    depth = np.maximum(-_sd(sdf, k.reach_hand, k.obj_rot[r], k.obj_transl[r]).min(-1), 0.0)   # (R,)
    i = int(depth.argmax())
    return {"frames": int(len(r)), "depth_max_m": round(float(depth[i]), 4), "frame": int(r[i]),
            "limit_m": THROUGH_M, "pass": bool(depth[i] <= THROUGH_M)}


def hand_object(k: TakeKinematics, sdf) -> dict:
    """Contact, penetration, holder, slip, opposition, gaps and the way in (module docstring)."""
    f = k.hand_frames
    m = len(f)
    out: dict = {"manipulation_frames": m}
    if m == 0 or sdf is None:
        out.update(holder=None, flags=[], **{"pass": True})
        return out
    out["way_in"] = way_in(k, sdf)
    rot, tr = k.obj_rot[f], k.obj_transl[f]
    sd = {h: _sd(sdf, k.hands[h], rot, tr) for h in ("right", "left")}        # (M, H)
    touch = {h: sd[h].min(-1) < HAND_CONTACT_M for h in sd}                   # (M,)
    ratio = {h: float(contact_ratio(torch.as_tensor(sd[h]))) for h in sd}
    left = k.left_holds if k.left_holds is not None and k.left_holds.any() else None
    if left is not None:      # a handover: each frame's holding hand
        held = np.where(left, sd["left"].min(-1), sd["right"].min(-1))         # (M,)
        pen = np.where(left, penetration_per_frame(torch.as_tensor(sd["left"])).numpy(),
                       penetration_per_frame(torch.as_tensor(sd["right"])).numpy())
        out.update({"contact_ratio": round(float((held < HAND_CONTACT_M).mean()), 4),
                    "contact_ratio_left": round(ratio["left"], 4), "holder": "right>left",
                    "handover_frame": int(f[int(np.argmax(left))])})
        spans = [("right", ~left), ("left", left)]
    else:
        holder = max(ratio, key=lambda h: ratio[h]) if max(ratio.values()) > 0 else "right"
        pen = penetration_per_frame(torch.as_tensor(sd["right"])).numpy()        # (M,)
        out.update({"contact_ratio": round(ratio["right"], 4), "contact_ratio_left": round(ratio["left"], 4),
                    "holder": holder if max(ratio.values()) > 0 else None})
        spans = [(holder, np.ones(m, bool))]
    out.update({
        "penetration_mean_m": round(float(pen.mean()), 5), "penetration_max_m": round(float(pen.max()), 5),
        "penetration_frame": int(f[int(pen.argmax())]),
        "left_touch_end": bool(touch["left"][-1]), "right_touch_end": bool(touch["right"][-1])})

    grips = [g for g in (_grip(k, sdf, sd[h], h, sel, rot, tr) for h, sel in spans if sel.any())
             if g is not None]
    if not grips:                      # a coarse body may lack the thumb's tip
        out.update(flags=[], **{"pass": True})
        return out
    first = grips[0]
    opposed = np.concatenate([g["opposed"] for g in grips])
    out.update({
        "opposition_ratio": round(float(opposed.mean()), 3), "opposition_at_grasp": bool(first["opposed"][0]),
        "touching_at_grasp": first["touching"],
        "thumb_gap_at_grasp_mm": round(1000 * max(0.0, float(first["thumb"][0])), 1),
        "thumb_gap_median_mm": round(1000 * max(0.0, float(np.median(np.concatenate(
            [g["thumb"] for g in grips])))), 1),
        "palm_gap_at_grasp_mm": round(1000 * max(0.0, float(first["palm"])), 1)})
    slips = [slip(k, h, sel) for h, sel in spans if sel.any()]
    s = max(slips, key=lambda x: max(x["max_mm"] / SLIP_MM, x["max_deg"] / SLIP_DEG))
    out["slip"] = {**s, "limit_mm": SLIP_MM, "limit_deg": round(SLIP_DEG, 1),
                   "pass": s["max_mm"] <= SLIP_MM and s["max_deg"] <= SLIP_DEG}
    flags = []
    moved = float(np.linalg.norm(k.obj_transl[f] - k.obj_transl[f[0]], axis=-1).max())
    out["object_moved_m"] = round(moved, 3)
    if out["contact_ratio"] < 0.5 and max(ratio.values()) < 0.5 and moved > MOVED_M:
        flags.append("object moves untouched")
    if not out["slip"]["pass"]:
        flags.append("object slides in the hand")
    if out["opposition_ratio"] < 0.5:
        flags.append("no thumb opposition")
    if not out["way_in"]["pass"]:
        flags.append("hand through the object on the way in")
    out["flags"] = flags
    out["pass"] = not flags
    return out


def _grip(k: TakeKinematics, sdf, sd_h: Array, hand: str, sel: Array, rot: Array, tr: Array) -> dict | None:
    """Thumb opposition over the frames ``sel`` (M,) that ``hand`` holds (its signed distances
    ``sd_h`` (M, H)): per frame opposed (M',), the thumb tip's distance (M',), and at the first
    of them the touching parts and the palm's distance. None without a thumb tip."""
    tips = k.index.tips[hand]
    hv = k.hands[hand][sel]
    sd_h, rot, tr = sd_h[sel], rot[sel], tr[sel]
    m = len(sd_h)
    parts = [n for n in FINGERS + ("palm",) if len(tips[n])]   # a coarse body may lack some
    if "thumb" not in parts:
        return None
    tip_sd = np.stack([sd_h[:, tips[n]].min(-1) for n in parts], -1)         # (M, P)
    groups = [tips["thumb"]] + [g for g in k.index.segments[hand]
                                if not np.isin(g, tips["thumb"]).all()]   # thumb tip + segments
    seg_sd = np.stack([sd_h[:, g].min(-1) for g in groups], -1)              # (M, S)
    arg = [g[sd_h[:, g].argmin(-1)] for g in groups]                         # S x (M,)
    pts = np.stack([hv[np.arange(m), a] for a in arg], 1)                    # (M, S, 3)
    nrm = _normals(sdf, pts, rot, tr)                                         # (M, S, 3)
    on = seg_sd < HAND_CONTACT_M                                             # (M, S)
    facing = np.einsum("mk,mfk->mf", nrm[:, 0], nrm[:, 1:]) < 0              # opposite sides
    opposed = on[:, 0] & (on[:, 1:] & facing).any(-1)
    on = tip_sd[0] < HAND_CONTACT_M                                          # (P,) tips, palm
    palm = k.markers[k.hand_frames[sel][:1], k.index.palms[hand]][:, None]
    return {"opposed": opposed, "thumb": seg_sd[:, 0], "touching": [n for n, o in zip(parts, on) if o],
            "palm": _sd(sdf, palm, rot[:1], tr[:1])[0, 0]}

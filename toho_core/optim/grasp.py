"""Post-optimisation of grasp keyframes (GOAL-style), batched over variants.

Starting from the goal net's raw output, Adam adjusts the global orientation, root translation, body
pose and right-hand pose for a fixed number of steps so that
  * the right-hand-to-object offsets match the predicted ones (weights exp(-5 |d_pred|): the
    vertices predicted to touch count most),
  * no right-hand vertex is inside the object (signed distance grid ``ObjectSDF``),
  * some right-hand vertex touches the surface (within ``contact_dist``),
  * each foot's lowest point stays on the floor (y = 0),
  * the head faces the object (hinge on the gaze angle),
  * the pose stays near the network output (L2 priors).
Only the vertices the losses need are skinned (``PartialSkinner``). A last, optional rigid "snap"
moves a grasp that still does not touch by at most ``snap_max`` so that the nearest hand vertex
reaches the surface (the final contact).

Offsets convention (as in the data): ``offset = nearest object surface point - hand vertex`` (m).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
import trimesh

from ..body.data import farthest_point_ids
from ..body.skeleton import JOINT_INDEX as J
from ..body.skeleton import (
    LEFT_FOOT_JOINTS,
    LEFT_HAND_JOINTS,
    NUM_BODY_JOINTS,
    RIGHT_FOOT_JOINTS,
    RIGHT_HAND_JOINTS,
)
from ..geometry.rotations import rot6d_to_matrix
from ..geometry.sdf import ObjectSDF
from ..metrics import HAND_CONTACT_M
from ..threads import intra_op_threads
from .adam import Adam
from .skinning import PartialSkinner

Tensor = torch.Tensor
BODY_JOINTS = tuple(range(NUM_BODY_JOINTS))  # global orient + 21 body joints
HAND_JOINTS = RIGHT_HAND_JOINTS[1:]         # right-hand finger joints (without the wrist)
OPT_JOINTS = BODY_JOINTS + HAND_JOINTS
LEFT_FINGER_JOINTS = LEFT_HAND_JOINTS[1:]     # optimised too where the left hand holds (a handover)


@dataclass
class RefineConfig:
    steps: int = 60
    # Adam steps for the 6D deltas, per joint group: Adam moves every parameter by ~lr per step
    # whatever its gradient, so joints high in the chain (which swing the whole arm) get small steps
    lr_core: float = 0.0005        # global orient, spine, legs, left arm
    lr_head: float = 0.002         # neck, head (gaze)
    lr_arm: float = 0.008          # right collar, shoulder, elbow, wrist
    lr_hand: float = 0.01          # right-hand finger joints
    lr_transl: float = 0.002       # Adam step for the translation delta (m)
    w_offset: float = 20.0         # weighted L1 between current and predicted hand offsets (m)
    offset_decay: float = 5.0      # weights exp(-decay |d_pred|)
    w_pen: float = 300.0           # sum of penetration depths of right-hand vertices (m)
    w_contact: float = 50.0        # nearest right-hand vertex pulled to the surface (m)
    contact_dist: float = HAND_CONTACT_M  # a grasp touches when some hand vertex is within this (m)
    w_feet: float = 2000.0         # squared height of each foot's lowest point (m^2)
    w_gaze: float = 1.0            # hinge on cos(gaze angle)
    gaze_max_deg: float = 35.0
    w_prior_body: float = 2.0      # L2 on 6D deltas of global orient + body joints
    w_prior_hand: float = 0.2      # L2 on 6D deltas of the finger joints
    w_prior_transl: float = 20.0   # L2 on the translation delta (m^2)
    snap: bool = True              # final rigid snap into contact
    snap_max: float = 0.03         # largest snap (m)
    snap_target: float = 0.001     # distance left after a snap (m)
    lr_final: float = 0.1          # lr multiplier reached at the last step (cosine decay)
    adam_betas: tuple[float, float] = (0.3, 0.8)  # short memory: little overshoot in few steps
    feet_init: bool = True         # first shift the body vertically: the lower foot on the floor
    threads: int | None = 1        # intra-op threads while refining (restored after): the tensors
                                   # are small, and on a busy 2-core machine 2 threads ran ~10x
                                   # slower than 1 (OpenMP waits); None leaves torch's setting
    n_hand_verts: int = 400        # right-hand vertices in the penetration/contact losses (subset)
    w_table: float = 5000.0        # squared depth of body points past the table top's edge, and of
                                   # the grasping hand's points below the top (m^2)
    table_margin: float = 0.02     # the body keeps this far from the table top's edge (m)
    leg_margin: float = 0.01       # and this far from its legs (m)
    n_body_verts: int = 300        # body points (all but the right hand) in the table loss (subset)
    n_lhand_verts: int = 96        # and the free left hand's, denser: 300 points over the body put
                                   # ~5 on a hand, and a left finger 1.5 cm into the top went unseen
    nn_every: int = 5              # re-assign nearest surface points every n steps (cdist is costly)
    n_lhold_verts: int = 200       # a holding left hand's points (handover rows; every row skins them)
    reach: bool = False            # a hand far from the object is first brought to it (optim/reach.py;
                                   # the pipeline's retry of a grasp that missed)
    place: bool = False            # first lower the right arm to where the goal net's offsets put the hand
                                   # on the object (reach.placement_move, its downward part), where
                                   # that is > place_min
    place_min: float = 0.02        # (m)


@dataclass
class GraspObject:
    """One object for refinement and metrics: its SDF grid and surface samples (object frame)."""

    sdf: ObjectSDF
    surface: Tensor  # (M, 3)

    @classmethod
    def from_mesh(cls, mesh: trimesh.Trimesh, resolution: int = 48, n_surface: int = 1024,
                  seed: int = 0, n_sdf_samples: int = 20000) -> GraspObject:
        """Build once per object (the SDF grid costs ~0.1-0.5 s); reuse for every variant."""
        sdf = ObjectSDF(mesh, resolution=resolution, n_samples=n_sdf_samples, seed=seed)
        pts, _ = trimesh.sample.sample_surface(mesh, n_surface, seed=seed)
        return cls(sdf, torch.as_tensor(np.asarray(pts), dtype=torch.float32))


@dataclass(frozen=True)
class TableSlab:
    """A table top in the grasps' frame: p_table = rot @ (p - centre); half (x, z) extents of the
    top (m), its surface at centre's height, ``thickness`` below it. The refinement keeps the body
    out of the slab (people lean over a table; they do not stand in it)."""

    centre: Tensor      # (3,) top surface centre (its height above the floor: centre[1])
    rot: Tensor         # (3, 3) grasp frame -> table frame
    half: tuple[float, float]
    thickness: float
    leg: float = 0.0    # side of the four square legs, each centred ``leg`` in from its corner (0: none)

    def depth(self, v: Tensor, margin: float) -> Tensor:
        """(B, N, 3) points -> (B, N) horizontal depth (m, >= 0) past the top's edge of the points
        at the slab's height (grown by ``margin``; 5 mm under the surface: a hand on the top is not in it)."""
        local = (v - self.centre) @ self.rot.T
        inside = torch.minimum(self.half[0] + margin - local[..., 0].abs(), self.half[1] + margin - local[..., 2].abs())
        band = (local[..., 1] < -0.005) & (local[..., 1] > -self.thickness - margin)
        return inside.clamp_min(0) * band

    def leg_depth(self, v: Tensor, margin: float) -> Tensor:
        """(B, N, 3) points -> (B, N) horizontal depth (m, >= 0) inside a leg grown by ``margin``,
        between the floor and the top's underside: shins and knees at a table's corner."""
        if self.leg <= 0:
            return v.new_zeros(v.shape[:-1])
        local = (v - self.centre) @ self.rot.T
        cx, cz = self.half[0] - self.leg, self.half[1] - self.leg
        r = self.leg / 2 + margin
        inside = torch.minimum(r - (local[..., 0].abs() - cx).abs(), r - (local[..., 2].abs() - cz).abs())
        band = (local[..., 1] < -self.thickness) & (local[..., 1] > -float(self.centre[1]))
        return inside.clamp_min(0) * band

    def below_top(self, v: Tensor) -> Tensor:
        """(B, N, 3) points -> (B, N) how far (m, >= 0) points over the top lie below its surface,
        within the slab's thickness: the grasping hand's measure (it may rest on the top, and it
        leaves the slab upwards, not past the edge as the body does)."""
        local = (v - self.centre) @ self.rot.T
        over = (local[..., 0].abs() < self.half[0]) & (local[..., 2].abs() < self.half[1])
        below = (-local[..., 1]).clamp_min(0)
        return below * (over & (local[..., 1] > -self.thickness))

    def exit_shift(self, v: Tensor, margin: float) -> Tensor:
        """(B, N, 3) body points -> (B, 3) the horizontal shift that takes them out of the slab:
        across the edge nearest the body's centre, by the deepest point's depth plus ``margin``."""
        local = (v - self.centre) @ self.rot.T                               # (B, N, 3)
        c = local.mean(1)                                                     # (B, 3)
        across_x = c[:, 0].abs() / self.half[0] > c[:, 2].abs() / self.half[1]  # (B,) leave along x
        band = (local[..., 1] < -0.005) & (local[..., 1] > -self.thickness - margin)
        dx = (self.half[0] + margin - local[..., 0].abs()).clamp_min(0)
        dz = (self.half[1] + margin - local[..., 2].abs()).clamp_min(0)
        inside = (dx > 0) & (dz > 0) & band
        need = torch.where(across_x[:, None], dx, dz) * inside                # (B, N)
        amount = need.amax(-1)
        e = torch.zeros_like(c)
        e[:, 0] = torch.where(across_x, torch.sign(c[:, 0]), 0.0)
        e[:, 2] = torch.where(across_x, 0.0, torch.sign(c[:, 2]))
        return (amount[:, None] * e) @ self.rot                               # table -> grasp frame


@dataclass
class BodyParts:
    """Vertex/marker index sets of one body that refinement and the grasp metrics need."""

    rhand99: Tensor    # (99,) the goal net's offset vertices
    rhand: Tensor      # (H,) every right-hand vertex (penetration, contact: the metrics)
    rhand_sub: Tensor  # (<= 400,) farthest-point subset of ``rhand`` (the refinement's losses)
    foot_l: Tensor     # (F,) sole vertices of the left foot
    foot_r: Tensor     # (F,)
    head_front: Tensor  # (2,) LFHD, RFHD vertex ids
    head_back: Tensor   # (2,) LBHD, RBHD
    body_sub: Tensor | None = None  # (<= 300,) farthest-point subset of every other vertex (table loss)
    lhand_sub: Tensor | None = None  # (<= 96,) farthest-point subset of the left hand's (table loss)

    def all_ids(self, full: bool = True, with_body: bool = False) -> tuple[Tensor, dict[str, slice]]:
        """Concatenated ids and the slice of each set; ``full=False`` uses the hand subset,
        ``with_body`` adds the body subset (the table loss)."""
        parts = [("rhand99", self.rhand99), ("rhand", self.rhand if full else self.rhand_sub),
                 ("foot_l", self.foot_l),
                 ("foot_r", self.foot_r), ("head_front", self.head_front), ("head_back", self.head_back)]
        if with_body and self.body_sub is not None:
            parts.append(("body", self.body_sub))
        if with_body and self.lhand_sub is not None:
            parts.append(("lhand", self.lhand_sub))
        sl, i = {}, 0
        for n, t in parts:
            sl[n] = slice(i, i + len(t))
            i += len(t)
        return torch.cat([t for _, t in parts]), sl


def sole_vertex_ids(body, joints: tuple[int, ...], n: int = 24, band: float = 0.015) -> Tensor:
    """Vertices of one foot within ``band`` of its lowest rest point, farthest-point subsampled."""
    w = body.smplx.lbs_weights.detach().numpy()
    v = body.smplx.v_template.detach().numpy()
    ids = np.flatnonzero(np.isin(w.argmax(1), joints))
    y = v[ids, 1]
    sole = ids[y <= y.min() + band]
    if len(sole) > n:
        sole = sole[farthest_point_ids(v[sole], n)]
    return torch.as_tensor(np.sort(sole), dtype=torch.long)


def fps_subset(body, ids: Tensor, n: int) -> Tensor:
    if len(ids) <= n:
        return ids
    v = body.smplx.v_template.detach().numpy()[ids.numpy()]
    return ids[torch.as_tensor(np.sort(farthest_point_ids(v, n)))]


def dominant_joints(body) -> np.ndarray:
    """(V,) the joint that moves each vertex most (its largest skinning weight); cached."""
    cache = body.__dict__.setdefault("_toho_grasp_parts", {})
    if "dominant" not in cache:
        cache["dominant"] = np.asarray(body.data.weights).argmax(1)
    return cache["dominant"]


def left_hand_ids(body) -> Tensor:
    """(L,) the left hand's vertices: those a left-hand joint (wrist, fingers) moves most."""
    return torch.as_tensor(np.flatnonzero(np.isin(dominant_joints(body), LEFT_HAND_JOINTS)), dtype=torch.long)


HIP_POINTS = 600   # trunk and thigh points checked against a table's edge (hip_ids)


def hip_ids(body) -> Tensor:
    """(P,) farthest-point samples of the trunk's and thighs' vertices, ~1.5 cm apart: what passes
    a table's edge when the hips come forward (the table loss's 300 points over the whole body are
    ~3 cm apart, and a thigh 1.5 cm into the top passed between them); cached."""
    cache = body.__dict__.setdefault("_toho_grasp_parts", {})
    if "hips" not in cache:
        keep = [J[n] for n in ("pelvis", "left_hip", "right_hip", "left_knee", "right_knee",
                               "spine1", "spine2", "spine3")]
        ids = torch.as_tensor(np.flatnonzero(np.isin(dominant_joints(body), keep)), dtype=torch.long)
        cache["hips"] = fps_subset(body, ids, HIP_POINTS)
    return cache["hips"]


def floor_sole_ids(body) -> tuple[Tensor, Tensor]:
    """(F,), (F,) the left and right foot's points that meet the floor: the sole samples
    (:func:`sole_vertex_ids`) and the toes' lowest vertices (within 3 mm of the lowest: the
    samples miss them by 3-13 mm, and a foot pitched over its toes puts them lowest); cached."""
    cache = body.__dict__.setdefault("_toho_grasp_parts", {})
    if "soles" not in cache:
        dominant = dominant_joints(body)
        y = body.smplx.v_template.detach().numpy()[:, 1]
        ids = []
        for joints in (LEFT_FOOT_JOINTS, RIGHT_FOOT_JOINTS):
            toe = np.flatnonzero(dominant == joints[1])
            low = toe[y[toe] <= y[toe].min() + 0.003]
            ids.append(torch.as_tensor(np.union1d(sole_vertex_ids(body, joints).numpy(), low)))
        cache["soles"] = (ids[0], ids[1])
    return cache["soles"]


def body_parts(body, rhand99: Tensor | None = None, n_sub: int = 400, n_body: int = 300,
               n_lhand: int = 96) -> BodyParts:
    """Index sets of ``body``; ``rhand99`` defaults to :func:`default_rhand99`."""
    cache = body.__dict__.setdefault("_toho_grasp_parts", {})
    key = (None if rhand99 is None else tuple(int(i) for i in rhand99), n_sub, n_body, n_lhand)
    if key in cache:
        return cache[key]
    mi = body.marker_index
    mids = body.marker_ids
    lhand = left_hand_ids(body)
    # the table loss's body points: all but the right hand (it has its own losses) and, where it
    # has its own set, the left hand
    rest = np.setdiff1d(np.arange(body.num_vertices), body.rhand_ids.numpy())
    if n_lhand > 0:
        rest = np.setdiff1d(rest, lhand.numpy())
    parts = BodyParts(
        rhand99=default_rhand99(body) if rhand99 is None else torch.as_tensor(rhand99).long(),
        rhand=body.rhand_ids.long(), rhand_sub=fps_subset(body, body.rhand_ids.long(), n_sub),
        foot_l=sole_vertex_ids(body, LEFT_FOOT_JOINTS), foot_r=sole_vertex_ids(body, RIGHT_FOOT_JOINTS),
        head_front=mids[[mi["LFHD"], mi["RFHD"]]], head_back=mids[[mi["LBHD"], mi["RBHD"]]],
        body_sub=fps_subset(body, torch.as_tensor(rest), n_body),
        lhand_sub=fps_subset(body, lhand, n_lhand) if n_lhand > 0 else None)
    cache[key] = parts
    return parts


def default_rhand99(body, n: int = 99) -> Tensor:
    """99 right-hand vertex ids: farthest-point samples of ``body.rhand_ids`` (fewer: repeated)."""
    ids = body.rhand_ids.numpy()
    v = body.smplx.v_template.detach().numpy()[ids]
    sel = ids[farthest_point_ids(v, min(n, len(ids)))]
    if len(sel) < n:
        sel = np.resize(sel, n)
    return torch.as_tensor(sel, dtype=torch.long)


# ----------------------------------------------------------------------------- losses and metrics

def _world_surface(obj: GraspObject, rot: Tensor, t: Tensor) -> Tensor:
    return obj.surface.to(rot) @ rot.transpose(1, 2) + t[:, None]     # (B, M, 3)


def nearest_index(h: Tensor, surf: Tensor) -> Tensor:
    """(B, N, 3), (B, M, 3) -> (B, N) index of the nearest surface sample (no grad)."""
    with torch.no_grad():
        return torch.cdist(h.detach(), surf).argmin(-1)


def current_offsets(h: Tensor, surf: Tensor, idx: Tensor | None = None) -> Tensor:
    """(B, N, 3) vertices, (B, M, 3) surface -> (B, N, 3) nearest surface point minus vertex.

    ``idx`` (B, N): a nearest-point assignment to reuse (differentiable in ``h`` either way)."""
    if idx is None:
        idx = nearest_index(h, surf)
    near = torch.gather(surf, 1, idx[..., None].expand(-1, -1, 3))
    return near - h


@dataclass
class GraspEval:
    """Per-grasp figures (B,) of a posed body against its object."""

    min_dist: Tensor      # signed distance of the nearest right-hand vertex (m; < 0 inside)
    penetration: Tensor   # depth of the deepest right-hand vertex inside the object (m, >= 0)
    contact: Tensor       # bool: min_dist <= contact_dist (touching or inside)
    foot_l: Tensor        # height of the left foot's lowest point (m)
    foot_r: Tensor
    feet_ok: Tensor       # bool: both |foot height| <= feet_tol
    offset_err: Tensor    # mean |current - predicted| over the 99 offsets (m), nan if no target
    gaze_deg: Tensor      # angle between head forward and the direction to the object

    def as_numpy(self) -> dict[str, np.ndarray]:
        return {k: v.detach().cpu().numpy() for k, v in self.__dict__.items()}


def _terms(parts_sl: dict, verts: Tensor, obj: GraspObject, rot: Tensor, t: Tensor) -> dict[str, Tensor]:
    h_all = verts[:, parts_sl["rhand"]]
    sd = obj.sdf.query_posed(h_all, rot, t)                              # (B, H)
    fl = verts[:, parts_sl["foot_l"], 1].min(-1).values
    fr = verts[:, parts_sl["foot_r"], 1].min(-1).values
    front = verts[:, parts_sl["head_front"]].mean(1)
    back = verts[:, parts_sl["head_back"]].mean(1)
    fwd = F.normalize(front - back, dim=-1)
    to_obj = F.normalize(t - front, dim=-1)
    cos = (fwd * to_obj).sum(-1)
    return {"sd": sd, "foot_l": fl, "foot_r": fr, "gaze_cos": cos}


def evaluate_grasps(body, betas: Tensor, pose: Tensor, transl: Tensor, obj: GraspObject,
                    obj_rot: Tensor, obj_t: Tensor, rhand99: Tensor | None = None,
                    pred_offsets: Tensor | None = None, contact_dist: float = HAND_CONTACT_M,
                    feet_tol: float = 0.02, left: Tensor | None = None) -> GraspEval:
    """Contact, penetration, foot heights, offset error and gaze angle of B grasps (no grad).

    pose (B,55,6) or (B,55,3,3); obj_rot (B,3,3); obj_t (B,3); the same object for the batch.
    ``left`` (B,) bool: rows the left hand holds (a handover's final keyframe): their contact,
    distance and penetration are the left hand's.
    """
    parts = body_parts(body, rhand99)
    ids, sl = parts.all_ids()
    with torch.no_grad():
        verts = body.vertices_at(ids, betas, pose, transl)
        tm = _terms(sl, verts, obj, obj_rot, obj_t)
        md = tm["sd"].min(-1).values
        if pred_offsets is not None:
            cur = current_offsets(verts[:, sl["rhand99"]], _world_surface(obj, obj_rot, obj_t))
            oe = (cur - pred_offsets).norm(dim=-1).mean(-1)
        else:
            oe = torch.full_like(md, float("nan"))
    pen = (-tm["sd"]).clamp_min(0).max(-1).values
    if left is not None and bool(left.any()):
        with torch.no_grad():
            sd_l = obj.sdf.query_posed(body.vertices_at(left_hand_ids(body), betas, pose, transl), obj_rot, obj_t)
        md = torch.where(left, sd_l.min(-1).values, md)
        pen = torch.where(left, (-sd_l).clamp_min(0).max(-1).values, pen)
    return GraspEval(min_dist=md, penetration=pen,
                     contact=md <= contact_dist, foot_l=tm["foot_l"], foot_r=tm["foot_r"],
                     feet_ok=(tm["foot_l"].abs() <= feet_tol) & (tm["foot_r"].abs() <= feet_tol),
                     offset_err=oe, gaze_deg=torch.rad2deg(torch.acos(tm["gaze_cos"].clamp(-1, 1))))


# ----------------------------------------------------------------------------- refinement

_RIGHT_ARM = tuple(J[n] for n in ("right_collar", "right_shoulder", "right_elbow", "right_wrist"))
_HEAD = (J["neck"], J["head"])


def _joint_lr(cfg: RefineConfig, j: int) -> float:
    if j in HAND_JOINTS:
        return cfg.lr_hand
    if j in _RIGHT_ARM:
        return cfg.lr_arm
    if j in _HEAD:
        return cfg.lr_head
    return cfg.lr_core


@dataclass
class RefineResult:
    pose: Tensor            # (B, 55, 6) refined
    transl: Tensor          # (B, 3)
    loss_history: list[float] = field(default_factory=list)
    snapped: Tensor | None = None  # (B,) bool: the final snap moved this grasp
    terms: dict[str, float] = field(default_factory=dict)  # weighted loss terms at the last step


def refine_grasps(body, betas: Tensor, pose: Tensor, transl: Tensor, pred_offsets: Tensor,
                  obj: GraspObject, obj_rot: Tensor, obj_t: Tensor, rhand99: Tensor | None = None,
                  cfg: RefineConfig | None = None, table: TableSlab | None = None,
                  left: Tensor | None = None) -> RefineResult:
    """Refine B raw grasps of one object (batched; deterministic: no random steps).

    betas (B,10); pose (B,55,6) raw net pose; transl (B,3); pred_offsets (B,99,3) the net's
    hand-to-object offsets; obj_rot (B,3,3) and obj_t (B,3) the object pose of each grasp; table:
    the top the body must stay out of (same frame), or None; ``left`` (B,) bool: rows whose
    keyframe the left hand holds (offhand's handover): there the left arm and fingers are refined
    into contact (the right hand's contact term and snap are off: it has let go; its offsets stay
    the net's), the other rows as before.
    Works inside ``torch.no_grad()`` too (it enables grad for its own variables only).
    """
    cfg = cfg or RefineConfig()
    if left is not None and not bool(left.any()):
        left = None
    with intra_op_threads(cfg.threads), torch.enable_grad():
        return _refine(body, betas, pose, transl, pred_offsets, obj, obj_rot, obj_t, rhand99, cfg, table, left)


_LEFT_ARM = tuple(J[n] for n in ("left_collar", "left_shoulder", "left_elbow", "left_wrist"))


def _reached(body, betas: Tensor, pose: Tensor, transl: Tensor, sk, sl: dict, surf: Tensor, pred: Tensor,
             w_off: Tensor, left: Tensor | None) -> Tensor:
    """(B, 55, 6) ``pose`` with each right hand that is farther than ``reach.REACH_MIN_M`` from
    where its predicted offsets put it brought there (optim/reach.py); rows the left hand holds
    (a handover: the right hand has let go) are left alone."""
    from .reach import REACH_MIN_M, hand_move
    with torch.no_grad():
        v0, _, _ = sk(rot6d_to_matrix(pose), transl)
        h = v0[:, sl["rhand99"]]
        move = hand_move(current_offsets(h, surf, nearest_index(h, surf)), pred, w_off)   # (B, 3)
    return _wrists_moved(body, betas, pose, transl, move, REACH_MIN_M, left)


def _placed(body, betas: Tensor, pose: Tensor, transl: Tensor, sk, sl: dict, obj, obj_rot: Tensor,
            obj_t: Tensor, pred: Tensor, w_off: Tensor, left: Tensor | None, least: float) -> Tensor:
    """(B, 55, 6) ``pose`` with each right hand whose predicted offsets put it more than ``least``
    lower than it is moved down there by the arm (optim/reach.py); left-holding rows are left alone."""
    from .reach import placement_move
    with torch.no_grad():
        v0, _, _ = sk(rot6d_to_matrix(pose), transl)
    move = placement_move(v0[:, sl["rhand99"]], pred, w_off, obj.sdf, obj_rot, obj_t)   # (B, 3)
    # only down: the pose head's error is the height (docs/goalnet_height.md); the full move also
    # swung arms round the object, and the approaches into them popped more (pop-free 72 -> 66 %)
    move = move * torch.tensor([0.0, 1.0, 0.0])
    move[:, 1] = move[:, 1].clamp(max=0.0)
    return _wrists_moved(body, betas, pose, transl, move, least, left)


def _wrists_moved(body, betas: Tensor, pose: Tensor, transl: Tensor, move: Tensor, least: float,
                  left: Tensor | None) -> Tensor:
    """(B, 55, 6) ``pose`` with each right wrist whose ``move`` (B, 3) is longer than ``least``
    moved by it (``reach.reach_object``: trunk lean, two-bone IK); rows the left hand holds (a
    handover: the right hand has let go) are left alone."""
    from .reach import reach_object
    far = move.norm(dim=-1) > least
    if left is not None:
        far = far & ~left
    if not bool(far.any()):
        return pose
    pose = pose.clone()
    for i in far.nonzero()[:, 0].tolist():
        pose[i] = reach_object(body, betas[i], pose[i], transl[i], move[i])[0]
    return pose


def _refine(body, betas, pose, transl, pred_offsets, obj, obj_rot, obj_t, rhand99, cfg, table,
            left: Tensor | None = None) -> RefineResult:
    parts = body_parts(body, rhand99, cfg.n_hand_verts, cfg.n_body_verts, cfg.n_lhand_verts)
    ids, sl = parts.all_ids(full=False, with_body=table is not None)
    if left is not None:   # the holding left hand's points, as dense as the right's
        hold = fps_subset(body, left_hand_ids(body), cfg.n_lhold_verts)
        sl["lhold"] = slice(len(ids), len(ids) + len(hold))
        ids = torch.cat([ids, hold])
    b = pose.shape[0]
    betas, pose0, t0 = betas.float(), pose.detach().float(), transl.detach().float()
    obj_rot, obj_t, pred = obj_rot.float(), obj_t.float(), pred_offsets.detach().float()
    sk = PartialSkinner(body, ids, betas)
    if cfg.feet_init:  # closed form: the lower foot's lowest point to y = 0 (priors from there)
        with torch.no_grad():
            v0, _, _ = sk(rot6d_to_matrix(pose0), t0)
            low = torch.minimum(v0[:, sl["foot_l"], 1].min(-1).values, v0[:, sl["foot_r"], 1].min(-1).values)
            t0 = t0 - low[:, None] * torch.tensor([0.0, 1.0, 0.0])
    if table is not None:  # closed form: step back out of the table top (the arm re-reaches below)
        with torch.no_grad():
            v0, _, _ = sk(rot6d_to_matrix(pose0), t0)
            t0 = t0 + table.exit_shift(v0[:, sl["body"]], cfg.table_margin)
    surf = _world_surface(obj, obj_rot, obj_t).contiguous()               # (B, M, 3)
    w_off = torch.exp(-cfg.offset_decay * pred.norm(dim=-1))             # (B, 99)
    w_off = w_off / w_off.sum(-1, keepdim=True)
    if cfg.reach:   # closed form: a hand far from the object is brought to it (the trunk leans in)
        pose0 = _reached(body, betas, pose0, t0, sk, sl, surf, pred, w_off, left)
    elif cfg.place:  # closed form: the hand put where the offsets head says it belongs
        pose0 = _placed(body, betas, pose0, t0, sk, sl, obj, obj_rot, obj_t, pred, w_off, left, cfg.place_min)
    joints = OPT_JOINTS if left is None else OPT_JOINTS + LEFT_FINGER_JOINTS
    opt_j = torch.tensor(joints)
    scale = torch.tensor([_joint_lr(cfg, j) for j in joints])[None, :, None]  # (1, J, 1)
    hand = torch.tensor([j in HAND_JOINTS or j in LEFT_FINGER_JOINTS for j in joints])
    if left is not None:   # holding rows move the left arm and fingers as the right ones move
        lr_l = torch.tensor([cfg.lr_arm if j in _LEFT_ARM else cfg.lr_hand if j in LEFT_FINGER_JOINTS
                             else _joint_lr(cfg, j) for j in joints])[None, :, None]
        other = torch.where(torch.tensor([j in LEFT_FINGER_JOINTS for j in joints])[None, :, None], 0.0, scale)
        scale = torch.where(left[:, None, None], lr_l, other)                       # (B, J, 1)
    u = torch.zeros(b, len(joints), 6, requires_grad=True)   # 6D delta = scale * u
    d_t = torch.zeros(b, 3, requires_grad=True)
    groups = [(u, 1.0), (d_t, cfg.lr_transl)]
    adam = Adam([([p], lr) for p, lr in groups], betas=(cfg.adam_betas[0], cfg.adam_betas[1]))
    cos_max = float(np.cos(np.deg2rad(cfg.gaze_max_deg)))
    history: list[float] = []

    def pose_of() -> Tensor:
        return pose0.index_add(1, opt_j, scale * u)

    nn_idx = None
    for step in range(cfg.steps):
        f = cfg.lr_final + (1 - cfg.lr_final) * 0.5 * (1 + np.cos(np.pi * step / max(cfg.steps - 1, 1)))
        for group, (_, lr) in zip(adam.param_groups, groups):
            group["lr"] = lr * f
        p6 = pose_of()
        t = t0 + d_t
        verts, _, _ = sk(rot6d_to_matrix(p6), t)
        tm = _terms(sl, verts, obj, obj_rot, obj_t)
        h = verts[:, sl["rhand99"]]
        if nn_idx is None or step % max(cfg.nn_every, 1) == 0:
            nn_idx = nearest_index(h, surf)
        cur = current_offsets(h, surf, nn_idx)
        l_off = (w_off * (cur - pred).abs().sum(-1)).sum(-1)              # (B,)
        sd = tm["sd"]
        l_pen = (-sd).clamp_min(0).sum(-1)
        l_con = (sd.min(-1).values - 0.5 * cfg.contact_dist).clamp_min(0)
        l_feet = tm["foot_l"].pow(2) + tm["foot_r"].pow(2)
        l_gaze = (cos_max - tm["gaze_cos"]).clamp_min(0)
        d2 = (scale * u).pow(2).sum(-1)                                   # (B, J)
        l_prior = (cfg.w_prior_body * d2[:, ~hand].sum(-1) + cfg.w_prior_hand * d2[:, hand].sum(-1)
                   + cfg.w_prior_transl * d_t.pow(2).sum(-1))
        if left is not None:   # the holding left hand: in contact, not inside; the right has let go
            sd_l = obj.sdf.query_posed(verts[:, sl["lhold"]], obj_rot, obj_t)
            l_pen = l_pen + (-sd_l).clamp_min(0).sum(-1) * left
            l_con = torch.where(left, (sd_l.min(-1).values - 0.5 * cfg.contact_dist).clamp_min(0), l_con)
        loss = (cfg.w_offset * l_off + cfg.w_pen * l_pen + cfg.w_contact * l_con + cfg.w_feet * l_feet
                + cfg.w_gaze * l_gaze + l_prior)
        if table is not None:
            # the body stays out of the top's edge; the grasping hand stays on or above the top
            # (a low grasp on a bottle put the fingers 1-3 cm into the top, 30 cm in from its edge)
            l_table = table.depth(verts[:, sl["body"]], cfg.table_margin).pow(2).sum(-1) \
                + table.leg_depth(verts[:, sl["body"]], cfg.leg_margin).pow(2).sum(-1) \
                + table.below_top(verts[:, sl["rhand"]]).pow(2).sum(-1)
            if "lhand" in sl:
                l_table = l_table + table.depth(verts[:, sl["lhand"]], cfg.table_margin).pow(2).sum(-1)
            loss = loss + cfg.w_table * l_table
        loss = loss.sum()
        adam.zero_grad()
        loss.backward()
        adam.step()
        history.append(float(loss.detach()) / b)
    terms = {"offset": cfg.w_offset * l_off, "pen": cfg.w_pen * l_pen, "contact": cfg.w_contact * l_con,
             "feet": cfg.w_feet * l_feet, "gaze": cfg.w_gaze * l_gaze, "prior": l_prior,
             **({"table": cfg.w_table * l_table} if table is not None else {})} if cfg.steps else {}
    terms = {k: float(v.detach().mean()) for k, v in terms.items()}

    with torch.no_grad():
        p6 = pose_of()
        t = t0 + d_t
        snapped = torch.zeros(b, dtype=torch.bool)
        if cfg.snap:
            verts, _, _ = sk(rot6d_to_matrix(p6), t)
            h_all = verts[:, sl["rhand"]]
            sd = obj.sdf.query_posed(h_all, obj_rot, obj_t)
            md, arg = sd.min(-1)
            v = torch.gather(h_all, 1, arg[:, None, None].expand(-1, 1, 3))       # (B, 1, 3)
            if left is not None:   # the holding hand snaps: the left one on handover rows
                h_l = verts[:, sl["lhold"]]
                md_l, arg_l = obj.sdf.query_posed(h_l, obj_rot, obj_t).min(-1)
                md = torch.where(left, md_l, md)
                v = torch.where(left[:, None, None], torch.gather(h_l, 1, arg_l[:, None, None].expand(-1, 1, 3)), v)
            need = (md > cfg.contact_dist) & (md <= cfg.snap_max)
            if need.any():
                near = v + current_offsets(v, surf)
                direction = F.normalize((near - v)[:, 0], dim=-1)
                move = direction * (md - cfg.snap_target).clamp_min(0)[:, None]
                t = torch.where(need[:, None], t + move, t)
                snapped = need
    return RefineResult(pose=p6.detach(), transl=t.detach(), loss_history=history, snapped=snapped,
                        terms=terms)

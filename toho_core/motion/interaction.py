"""Interaction: one variant's continuous human-object motion, rendered at any frame count and timing.

It holds what the networks produced once (two INR weight bundles: approach = start pose -> grasp at
the object's initial pose, manipulation = that grasp -> grasp at the final pose) and the object. A
render queries the INRs at the taus of a timing curve, then runs the closed-form object motion
(stage 4) and the hand-object contact measures; no network is re-run, so re-timing is cheap.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import trimesh

from .. import limits
from ..geometry.rotations import rot6d_to_matrix
from ..geometry.sdf import ObjectSDF
from ..metrics import HAND_CONTACT_M  # a frame is in contact when a right-hand vertex is this near
from ..optim.skinning import PartialSkinner
from ..threads import intra_op_threads
from .approach import query_chain
from .clearance import ArmLift, apply_lift
from .footplant import FootPlan, apply_plan
from .grip import RIGHT_FINGERS, held_fingers
from .handover import OPEN_S, follow_wrist, released, wrist_frames
from .object_motion import object_motion
from .take import Take
from .timing import TimingCurve, sample_at, taus

Tensor = torch.Tensor


@dataclass
class Segment:
    """One INR-generated piece of the motion (batch of one variant)."""

    name: str
    weights: Any             # models.inbetween.InrWeights (or a baseline's equivalent)
    duration_s: float
    foot_plan: FootPlan | None = None   # planted feet over the segment (footplant.py)
    bounds: Tensor | None = None        # (K+1,) tau boundaries of K chained windows (approach.py)
    arm_lift: ArmLift | None = None     # hands kept over the table top (clearance.py)


@dataclass
class Interaction:
    """A generated variant. ``render`` turns it into a :class:`Take`."""

    name: str
    task: str
    body: Any                # BodyModel
    betas: Tensor            # (10,)
    approach: Segment
    manipulation: Segment
    inbetweener: Any         # has ``query(weights, tau) -> (pose (1,N,55,6), transl (1,N,3), ...)``
    obj_mesh: trimesh.Trimesh
    obj_sdf: ObjectSDF
    obj_rot0: Tensor         # (3, 3) initial object pose
    obj_t0: Tensor           # (3,)
    obj_name: str = "object"
    seed: int = 0
    latent: list[float] | None = None
    final_obj_pose: list[float] | None = None   # sampled/pinned x y z rx ry rz
    stage_s: dict = field(default_factory=dict)  # time of each pipeline stage (s)
    meta: dict = field(default_factory=dict)
    use_object_rotation: bool = True           # False: the paper's ablation without R_n
    contact_hold: Tensor | None = None         # (S, 3) object shifts over the manipulation (contact_hold.py)
    plan: object = None                        # the VariantPlan it was realised from (variant.py)
    hands_over: bool = False                   # offhand: the left hand takes the object (handover.py)
    handover_tau: float | None = None          # manipulation tau from which the left hand holds it

    def __post_init__(self) -> None:
        b = self.betas.reshape(1, -1).to(self.obj_t0)
        six = list(self.body.fingertip_marker_idx) + [self.body.palm_marker_idx]
        # the object motion needs only the five fingertips and the palm: a re-timing skins these six
        six_ids = self.body.marker_ids[torch.as_tensor(six)]
        self._six_skin = PartialSkinner(self.body, six_ids, b)
        self._hand_skin: dict[str, PartialSkinner] = {}   # every vertex of a hand, built on first use
        v = torch.as_tensor(np.asarray(self.obj_mesh.vertices), dtype=self.obj_t0.dtype)
        self._obj_centre = (v.amax(0) + v.amin(0)) / 2                # (3,) object frame
        # palm -> any hand vertex, with fingers spread (rest pose) plus a margin for bent poses,
        # plus the object's bounding radius around its centre
        rest = self.body.shaped_vertices(b, torch.cat([self.body.rhand_ids, six_ids[5:]]))[0]
        hand_r = float((rest[:-1] - rest[-1]).norm(dim=-1).max())
        self._reach = 1.25 * hand_r + float((v - self._obj_centre).norm(dim=-1).max())
        self._rest_joints = self.body.rest_joints(b)[0]                  # (55, 3) for the arms' IK

    # ------------------------------------------------------------------ timing
    @property
    def duration_s(self) -> float:
        return self.approach.duration_s + self.manipulation.duration_s

    @property
    def grasp_tau(self) -> float:
        """Global tau at which the approach ends and the hand takes the object."""
        return self.approach.duration_s / self.duration_s

    def default_frames(self, fps: float = 30.0) -> int:
        return int(round(self.duration_s * fps)) + 1

    # ------------------------------------------------------------------ render
    @torch.no_grad()
    def render(self, n_frames: int | None = None, timing: TimingCurve | None = None,
               fps: float = 30.0, with_contact: bool = True, plant_feet: bool = True,
               hold_contact: bool = True, clear_table: bool = True, hold_grip: bool = True) -> Take:
        """Bake the motion at ``n_frames`` output frames spaced by ``timing`` (default uniform).

        The four clean-ups, each off for the paper's pipeline as it is: ``plant_feet=False`` gives
        the INR's own legs (no foot planting), ``hold_contact=False`` the plain fingertip fit of the
        object (no contact hold), ``clear_table=False`` the INR's own arms (hands not lifted over
        the table top, clearance.py), ``hold_grip=False`` the INR's own fingers while the object is
        held (grip.py)."""
        limits.check_fps(fps)
        if n_frames is None:
            n_frames = self.default_frames(fps)
        limits.check_frames(n_frames, "frames")   # before anything the size of a take is allocated
        tau = taus(timing, n_frames, dtype=self.obj_t0.dtype)            # (N,) global, non-decreasing
        a = self.grasp_tau
        g = int((tau < a).sum())              # frames [0, g) approach, [g, N) manipulation
        pose = torch.empty(n_frames, 55, 6, dtype=tau.dtype)
        transl = torch.empty(n_frames, 3, dtype=tau.dtype)
        if g:
            pose[:g], transl[:g] = self._segment(self.approach, (tau[:g] / a).clamp(0, 1), plant_feet,
                                                 clear_table)
        # the manipulation segment also gets its tau = 0 (the grasp frame, the object reference)
        tau_man = torch.cat([tau.new_zeros(1), ((tau[g:] - a) / (1 - a)).clamp(0, 1)])
        obj_rot = self.obj_rot0.expand(n_frames, 3, 3).clone()
        obj_t = self.obj_t0.expand(n_frames, 3).clone()
        left = torch.zeros(n_frames, dtype=torch.bool)      # frames the left hand holds the object
        if self.handover_tau is None:
            man_pose, man_transl, rot_m, t_m = self.manipulation_at(tau_man, plant_feet, clear_table, hold_grip)
            pose[g:], transl[g:] = man_pose[1:], man_transl[1:]
            obj_rot[g:], obj_t[g:] = rot_m[1:], t_m[1:]
            if hold_contact and self.contact_hold is not None:
                obj_t[g:] += sample_at(self.contact_hold, tau_man[1:])
        else:
            pose[g:], transl[g:], obj_rot[g:], obj_t[g:], left[g:] = self._handed_over(
                tau_man, plant_feet, clear_table, hold_grip, hold_contact)
        manipulation = torch.zeros(n_frames, dtype=torch.bool)
        manipulation[g:] = True

        contact = penetration = None
        if with_contact:
            contact, penetration = self._contact(pose, transl, obj_rot, obj_t, left)
        meta = {"task": self.task, "grasp_frame": g, "seed": self.seed, "manipulation": manipulation}
        if self.hands_over:
            meta["left_holds"] = left
        return Take(name=self.name, fps=float(fps), betas=self.betas.clone(), pose=pose,
                    transl=transl, obj_transl=obj_t, obj_rot=obj_rot, obj_mesh=self.obj_mesh,
                    obj_name=self.obj_name, contact=contact, penetration=penetration, meta=meta)

    def _handed_over(self, tau_man: Tensor, plant_feet: bool, clear_table: bool, hold_grip: bool,
                     hold_contact: bool) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """The manipulation frames (tau_man[1:]) of a handover (handover.py): the right hand's
        fingertip fit (and its contact hold) until ``handover_tau``, the left wrist's frame from
        there. Returns pose, transl, object rot and position, and the left-held flags (N,)."""
        tau_h = float(self.handover_tau)  # type: ignore[arg-type]  # only called with a handover
        # the handover tau itself goes along: the anchor of the left hand's hold
        q = torch.cat([tau_man, tau_man.new_full((1,), tau_h)])
        man_pose, man_transl, rot_m, t_m = self.manipulation_at(q, plant_feet, clear_table, hold_grip)
        if hold_contact and self.contact_hold is not None:
            t_m = t_m + sample_at(self.contact_hold, q)
        left = q >= tau_h                                     # the anchor (last) included
        w_rot, w_pos = wrist_frames(rot6d_to_matrix(man_pose[left]), man_transl[left], self._rest_joints)
        r_l, t_l = follow_wrist(w_rot, w_pos, (w_rot[-1], w_pos[-1], rot_m[-1], t_m[-1]))
        rot_m[left], t_m[left] = r_l, t_l
        return man_pose[1:-1], man_transl[1:-1], rot_m[1:-1], t_m[1:-1], left[1:-1]

    def _segment(self, seg: Segment, tau: Tensor, plant_feet: bool, clear_table: bool = True
                 ) -> tuple[Tensor, Tensor]:
        """One segment at its own taus (N,) -> pose (N, 55, 6), transl (N, 3). The INR runs on one
        intra-op thread: its products round by the thread count (seen at the last bit), and a take
        must have the same bits on any machine (~1.7 ms more per 512 frames)."""
        with intra_op_threads(1):
            pose, transl = query_chain(self.inbetweener, seg.weights, seg.bounds, tau)
        if plant_feet and seg.foot_plan is not None:
            pose, transl = apply_plan(seg.foot_plan, tau, pose, transl)
        if clear_table and seg.arm_lift is not None:
            pose = apply_lift(seg.arm_lift, tau, pose, transl, self._rest_joints.to(pose.dtype))
        return pose, transl

    def manipulation_at(self, tau: Tensor, plant_feet: bool = True, clear_table: bool = True,
                        hold_grip: bool = True) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """The manipulation at its own taus (N,), tau[0] = 0 (the grasp frame: the reference of the
        object fit) -> pose (N, 55, 6), transl (N, 3) and the object following the five fingertips
        and the palm, rot (N, 3, 3), position (N, 3) (stage 4, without the contact hold and, in a
        handover, without the left hand's hold: ``render`` adds both). In a handover the grip hold
        keeps the right fingers at the first grasp's until ``handover_tau`` and then opens them to
        the release keyframe's (handover.py)."""
        seg = self.manipulation
        pose, transl = self._segment(seg, tau, plant_feet, clear_table)
        if hold_grip and self.hands_over and self.handover_tau is not None:
            th1, thT = getattr(seg.weights, "theta_1", None), getattr(seg.weights, "theta_T", None)
            if th1 is not None and thT is not None:
                pose[:, RIGHT_FINGERS] = released(th1[0, RIGHT_FINGERS].to(tau), thT[-1, RIGHT_FINGERS].to(tau),
                                                  tau, float(self.handover_tau), OPEN_S / seg.duration_s)
        elif hold_grip:
            with intra_op_threads(1):
                fingers = held_fingers(seg.weights, seg.bounds, tau)
            if fingers is not None:
                pose[:, RIGHT_FINGERS] = fingers
        verts = self._six_skin.vertices_6d(pose, transl)                  # (N, 6, 3)
        rot, t = object_motion(verts[:, :5], verts[:, 5], self.obj_rot0, self.obj_t0,
                               self.use_object_rotation)
        return pose, transl, rot, t

    def hand_vertices(self, pose: Tensor, transl: Tensor, side: str = "right") -> Tensor:
        """(T, 55, 6), (T, 3) -> (T, H, 3) world positions of every vertex of one hand."""
        if side not in self._hand_skin:
            from ..optim.grasp import left_hand_ids
            ids = self.body.rhand_ids if side == "right" else left_hand_ids(self.body)
            self._hand_skin[side] = PartialSkinner(self.body, ids, self.betas.reshape(1, -1).to(self.obj_t0))
        return self._hand_skin[side](rot6d_to_matrix(pose), transl)[0]

    def _contact(self, pose: Tensor, transl: Tensor, obj_rot: Tensor, obj_t: Tensor,
                 left: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """(T,) contact flags and penetration depth (m, >= 0) of the holding hand vs the object:
        the right one, or the left where ``left`` (T,) says it holds (a handover)."""
        # exact cull: a frame whose palm is farther from the object's centre than the hand's reach
        # plus the object's radius has neither contact nor penetration; skin the hand only elsewhere
        palm = self._six_skin.vertices_6d(pose, transl)[:, 5]            # (T, 3)
        centre = obj_t + (obj_rot @ self._obj_centre[:, None].to(obj_t))[..., 0]
        near = (palm - centre).norm(dim=-1) <= self._reach + HAND_CONTACT_M
        if left is not None:
            near = near & ~left
        contact = torch.zeros(pose.shape[0], dtype=torch.bool)
        penetration = torch.zeros(pose.shape[0], dtype=pose.dtype)
        for side, sel in (("right", near), ("left", left)):
            if sel is None or not bool(sel.any()):
                continue
            hand = self.hand_vertices(pose[sel], transl[sel], side)     # (T', H, 3)
            dmin = self.obj_sdf.query_posed(hand, obj_rot[sel], obj_t[sel]).min(-1).values
            contact[sel], penetration[sel] = dmin < HAND_CONTACT_M, (-dmin).clamp_min(0)
        return contact, penetration

    # ------------------------------------------------------------------ key-pose previews
    def rekeyed(self, plan: Any) -> Interaction | None:
        """A quick preview of this motion re-inbetweened to an edited final grasp keyframe (a
        key-pose drag, toho_core/keypose.py): the hypernetwork re-runs for the manipulation alone,
        on ``plan``'s keyframes (grasp_pose (2, 55, 6), grasp_transl (2, 3)); the approach, the foot
        plan, the arm lift and the contact hold are this motion's. ``Pipeline.realize`` of the
        plan replaces it a moment later with the exact motion. None when the first grasp changed
        too (the approach would need re-planning): then only the realise shows the edit."""
        old = self.plan
        if self.hands_over:   # two manipulation windows: the realise re-makes the release keyframe
            return None
        gp, gt = getattr(plan, "grasp_pose", None), getattr(plan, "grasp_transl", None)
        og, ot = getattr(old, "grasp_pose", None), getattr(old, "grasp_transl", None)
        if gp is None or gt is None or og is None or ot is None:
            return None
        if not (torch.equal(og[0], gp[0]) and torch.equal(ot[0], gt[0])):
            return None
        gp, gt = gp.float(), gt.float()
        w = self.inbetweener.encode(gp[:1], gp[1:], gt[1:] - gt[:1], gt[:1], gp.new_zeros(1, 2))
        man = Segment(self.manipulation.name, w, self.manipulation.duration_s, self.manipulation.foot_plan,
                      None, self.manipulation.arm_lift)
        return dataclasses.replace(self, manipulation=man, plan=plan,
                                   final_obj_pose=[float(x) for x in plan.final_obj_pose],
                                   meta={**self.meta, "grasp_pose": gp, "grasp_transl": gt, "preview": True})

    # ------------------------------------------------------------------ figures
    def metrics(self, take: Take) -> dict:
        """Contact ratio and penetration over the manipulation frames, foot skating over all."""
        from ..metrics import foot_skating_ratio
        man = take.meta.get("manipulation")
        if man is None or not bool(man.any()):
            man = torch.ones(take.n_frames, dtype=torch.bool)
        if take.contact is None or take.penetration is None:
            contact, pen = self._contact(take.pose, take.transl, take.obj_rot, take.obj_transl)
        else:
            contact, pen = take.contact, take.penetration
        b = take.betas.reshape(1, -1).expand(take.n_frames, -1)
        markers = self.body.markers(b, take.pose, take.transl)          # (T, 99, 3)
        return {"contact_ratio": float(contact[man].float().mean()),
                "penetration_mean_m": float(pen[man].mean()),
                "penetration_max_m": float(pen[man].max()),
                "skating_ratio": float(foot_skating_ratio(markers, fps=take.fps)),
                "frames": take.n_frames}

    def final_object_offset(self) -> dict:
        """World-frame final object pose reached by the motion's last frame vs the initial one."""
        take = self.render(n_frames=2, with_contact=False)
        d = (take.obj_transl[-1] - take.obj_transl[0]).tolist()
        return {"translation_m": [round(x, 5) for x in d],
                "distance_m": float(np.linalg.norm(d))}

"""Motion transfer: one take of ours onto a user's rig, with feet and the right hand kept by IK.

Per frame (all frames at once, numpy):

1. every mapped bone gets our joint's world rotation times its rest offset
   (``world_b = G_j A_b rest_b``, :mod:`.align`); unmapped bones keep their rest pose relative to
   their parent;
2. the hips travel like our pelvis scaled by ``s`` = rig leg length / our leg length, about the
   pelvis's place at the grasp (so a bigger rig takes longer steps and still stands where ours
   stands at the object; the object's track is not scaled);
3. feet: where our feet are in contact (the LEMO/SAGA labels of ``toho_core.metrics`` on our foot
   markers), the rig's ankle is pinned where its own leg put it when the contact began and then
   moves as ours moves, scaled; its height follows ours, scaled, so it stays on the floor; a
   two-bone IK (thigh, calf) moves it there, easing in and out over a few frames. Outside the
   contacts the legs are the rotation transfer's. So the retarget adds no foot sliding;
4. the right hand: near the object (our hand within :data:`HAND_NEAR_M` of its surface) a
   two-bone IK on the arm puts the rig's wrist on our wrist, easing in from :data:`HAND_FAR_M`,
   so the object (on its own unchanged track) stays in the hand.

The foot and hand keep their world rotation through the IK (our ankle's and wrist's).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from ...body.skeleton import JOINT_INDEX, PARENTS
from ...data.synth.kinematics import Skeleton
from ...errors import InputError
from ...metrics import foot_contact_labels, foot_marker_idx, heel_marker_idx
from ...motion.take import Take
from ..common import build_rig, build_tracks
from ..root_motion import heading, yaw_matrices
from .align import Alignment, facing, leg_length, rest_offsets
from .ik import collar_assist, contact_runs, contact_weights, solve_chain
from .mapping import RigMapping
from .skeleton import SkeletonAnimation, TargetSkeleton, local_from_world

HAND_NEAR_M = 0.03     # our right hand this close to the object's surface: the rig's wrist is pinned
HAND_FAR_M = 0.15      # ... easing from this far
RAMP_S = 0.15          # foot IK eases in and out over this long (about 4 frames at 30 fps)
LEG_POLE = np.array([0.0, 0.0, 1.0])   # a straight knee bends forward (+Z of our rest)
ARM_POLE = np.array([0.0, 0.0, -1.0])  # a straight elbow points back


@dataclass
class RetargetInfo:
    """What one retarget did (for the CLI's report and tests)."""

    scale: float
    anchor_frame: int
    foot_ik_frames: dict[str, int] = field(default_factory=dict)
    hand_ik_frames: int = 0
    left_hand_ik_frames: int = 0      # a handover's (offhand's) left hand, where it holds the object
    max_foot_shift_m: float = 0.0
    max_hand_shift_m: float = 0.0


class BoundRig:
    """A rig aligned to one body shape: its rest in our frame and :meth:`animate`."""

    def __init__(self, skel: TargetSkeleton, mapping: RigMapping, body, betas):
        self.mapping, self.body = mapping, body
        self.betas = torch.as_tensor(np.asarray(betas, dtype=np.float32)).reshape(-1)
        idx = skel.index()
        self.bone = {j: idx[b] for j, b in mapping.bones.items()}            # joint -> bone
        src = build_rig(body, self.betas)
        self.src_rest = src.rest_joints                                     # (55, 3)
        self.src_floor = float(body.floor_offset(self.betas.reshape(1, -1))[0])
        where = f"the rig '{skel.source}'"
        turn = facing(skel.rest_world[:, :3, 3], self.bone, where)
        world = skel.rest_world.copy()
        world[:, :3, :3] = turn @ world[:, :3, :3]
        world[:, :3, 3] = world[:, :3, 3] @ turn.T
        pos = world[:, :3, 3]
        src_legs = leg_length(self.src_rest, JOINT_INDEX)
        scale = leg_length(pos, self.bone) / src_legs
        if not 0.05 < scale < 20:
            raise InputError(f"{where}: its legs are {scale * src_legs:.3g} m long against our "
                             f"{src_legs:.2f} m; check the file's unit")
        ankles = [self.bone[f"{s}_ankle"] for s in ("left", "right")]
        src_ankle_h = self.src_rest[[JOINT_INDEX["left_ankle"], JOINT_INDEX["right_ankle"]], 1] \
            - self.src_floor
        floor = float(np.mean(pos[ankles, 1] - scale * src_ankle_h))
        world[:, 1, 3] -= floor                                              # stand on y = 0
        joint_of = np.full(skel.n_bones, -1)
        for j, b in self.bone.items():
            joint_of[b] = JOINT_INDEX[j]
        self.align = Alignment(turn, scale, floor, rest_offsets(self.src_rest, world[:, :3, 3],
                                                                self.bone, skel.n_bones), joint_of)
        self.rest = skel.with_rest(world)
        self.rest_rot, self.rest_pos = self.rest.rest_local()
        self.info: RetargetInfo | None = None

    # -------------------------------------------------------------------------------- pieces
    def _fk(self, desired: np.ndarray, hips: np.ndarray,
            top: tuple[int, np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World rotations/positions (T, B, ...) from the mapped bones' world rotations
        ``desired`` (T, B, 3, 3; ignored for unmapped bones) and the hips' world position (T, 3);
        ``top``: (bone, rotations (T, 3, 3), positions (T, 3)) keying an unmapped top bone."""
        t, nb = desired.shape[:2]
        wr = np.empty((t, nb, 3, 3))
        wp = np.empty((t, nb, 3))
        hip_b = self.bone["pelvis"]
        for b, p in enumerate(self.rest.parents):
            if p < 0:
                wr[:, b] = desired[:, b] if self.align.joint_of[b] >= 0 else self.rest.rest_world[b, :3, :3]
                wp[:, b] = self.rest.rest_world[b, :3, 3]
            else:
                wr[:, b] = desired[:, b] if self.align.joint_of[b] >= 0 else wr[:, p] @ self.rest_rot[b]
                wp[:, b] = wp[:, p] + np.einsum("tij,j->ti", wr[:, p], self.rest_pos[b])
            if top is not None and b == top[0]:
                wr[:, b], wp[:, b] = top[1], top[2]
            if b == hip_b:
                wp[:, b] = hips
        return wr, wp

    def root_bone(self) -> int:
        """The top bone above the hips that root motion keys (InputError when the hips are the top)."""
        b = self.bone["pelvis"]
        while self.rest.parents[b] >= 0:
            b = int(self.rest.parents[b])
        if b == self.bone["pelvis"]:
            raise InputError(f"the rig '{self.rest.source}' has no bone above its hips "
                             f"('{self.rest.names[b]}') to carry root motion; export it in place "
                             "(without --root-motion) or add a root bone to the rig")
        return b

    def heel_offsets(self) -> dict[str, np.ndarray]:
        """Per foot, our heel marker as a point in the rig's ankle bone frame (scaled): where the
        skating measure looks on the rig (it moves as our heel moves, scaled, when the ankle does)."""
        rest_m = self.body.markers(self.betas[None], torch.zeros(1, 55, 6).to(self.betas) +
                                   _identity6(), torch.zeros(1, 3)).detach().double().numpy()[0]
        out = {}
        for k, s in zip(heel_marker_idx(), ("left", "right")):
            j = JOINT_INDEX[f"{s}_ankle"]
            b = self.bone[f"{s}_ankle"]
            h = self.align.scale * (rest_m[k] - self.src_rest[j])
            out[s] = self.rest.rest_world[b, :3, :3].T @ self.align.offsets[b].T @ h
        return out

    # -------------------------------------------------------------------------------- animate
    def animate(self, take: Take, name: str | None = None, ik: bool = True,
                root_motion: bool = False) -> SkeletonAnimation:
        """The take on the rig (module doc); ``ik=False``: the rotation transfer alone;
        ``root_motion``: the rig's top bone above the hips (Unreal's ``root``) is keyed on the floor
        under the hips, turned by our pelvis's heading (:mod:`..root_motion`), the hips under it."""
        root = self.root_bone() if root_motion else None
        src = build_rig(self.body, take.betas)
        tr = build_tracks(take, src, name)
        g, p = Skeleton(src.rest_joints, np.asarray(PARENTS)).fk(tr.rot, tr.transl)     # (T, 55, 3, 3), (T, 55, 3)
        t = tr.rot.shape[0]
        s = self.align.scale
        nb = self.rest.n_bones
        desired = np.tile(np.eye(3), (t, nb, 1, 1))
        for j, b in self.bone.items():
            desired[:, b] = g[:, JOINT_INDEX[j]] @ self.align.offsets[b] @ self.rest.rest_world[b, :3, :3]
        hand_d = _hand_distance(take, p)
        anchor = _anchor_frame(take, hand_d)
        floor = self.src_floor
        pel0 = self.src_rest[0].copy()
        pel0[1] -= floor                                   # our pelvis at rest standing on y = 0
        hips = np.empty((t, 3))
        a = p[anchor, 0]
        hips[:, [0, 2]] = a[[0, 2]] + s * (p[:, 0, [0, 2]] - a[[0, 2]])
        hips[:, 1] = self.rest.rest_world[self.bone["pelvis"], 1, 3] + s * (p[:, 0, 1] - pel0[1])
        wr, wp = self._fk(desired, hips)
        info = RetargetInfo(scale=s, anchor_frame=anchor)
        if ik:
            wr = self._feet(take, tr.fps, p, wr, wp, desired, info)
            wr = self._hand(p, hand_d, wr, wp, info)
            left = (take.meta or {}).get("left_holds")
            if left is not None and bool(np.asarray(left).any()):   # offhand: the left hand takes it
                wr = self._hand(p, _hand_distance(take, p, "left"), wr, wp, info, "left")
            desired = np.where((self.align.joint_of >= 0)[None, :, None, None], wr, desired)
            wr, wp = self._fk(desired, hips)
        if root is not None:
            floor_pos = hips.copy()
            floor_pos[:, 1] = 0.0
            turn = yaw_matrices(heading(g[:, 0])) @ self.rest.rest_world[root, :3, :3]
            desired = np.where((self.align.joint_of >= 0)[None, :, None, None], wr, desired)
            wr, wp = self._fk(desired, hips, (root, turn, floor_pos))
        self.info = info
        lr, lp = local_from_world(wr, wp, self.rest.parents)
        keyed = [self.bone["pelvis"]] + ([] if root is None else [root])
        for b in range(nb):
            if b not in keyed:
                lp[:, b] = self.rest_pos[b]
        return SkeletonAnimation(name=tr.name, fps=tr.fps, times=tr.times, rot=lr, pos=lp,
                                 keyed_translation=tuple(keyed))

    def _feet(self, take: Take, fps: float, p: np.ndarray, wr, wp, desired, info: RetargetInfo):
        with torch.no_grad():
            b = take.betas.reshape(1, -1).float().expand(take.n_frames, -1)
            m = self.body.markers(b, take.pose.float(), take.transl.float()).double()
        labels = foot_contact_labels(m[:, foot_marker_idx()], list(range(8)), fps=fps).numpy()
        s = self.align.scale
        ramp = max(1, int(round(RAMP_S * fps)))
        ankle_h0 = self.src_rest[[JOINT_INDEX["left_ankle"], JOINT_INDEX["right_ankle"]], 1] - self.src_floor
        # FOOT_CONTACT order: LHEL RHEL LMT1 LMT5 LTOE RMT1 RMT5 RTOE
        feet: dict[str, np.ndarray] = {"left": np.asarray(labels[:, [0, 2, 3, 4]].any(1)),
                                       "right": np.asarray(labels[:, [1, 5, 6, 7]].any(1))}
        for k, (side, contact) in enumerate(feet.items()):
            chain = (self.bone[f"{side}_hip"], self.bone[f"{side}_knee"], self.bone[f"{side}_ankle"])
            j = JOINT_INDEX[f"{side}_ankle"]
            target = wp[:, chain[2]].copy()
            runs = contact_runs(contact)
            if not runs:
                continue
            near = np.array([min(runs, key=lambda r: _gap(f, r)) for f in range(len(contact))])
            for f in range(len(contact)):
                r0 = near[f][0]
                target[f, [0, 2]] = wp[r0, chain[2], [0, 2]] + s * (p[f, j, [0, 2]] - p[r0, j, [0, 2]])
            ankle_rest_y = self.rest.rest_world[chain[2], 1, 3]
            target[:, 1] = ankle_rest_y + s * (p[:, j, 1] - ankle_h0[k])
            w = contact_weights(contact, ramp)
            wr = solve_chain(wr, wp, chain, target, w, self._pole(chain[0], LEG_POLE))
            info.foot_ik_frames[side] = int((w > 1e-6).sum())
            info.max_foot_shift_m = max(info.max_foot_shift_m, float(
                (w * np.linalg.norm(target - wp[:, chain[2]], axis=-1)).max()))
        return wr

    def _hand(self, p: np.ndarray, hand_d: np.ndarray, wr, wp, info: RetargetInfo, side: str = "right"):
        chain = (self.bone[f"{side}_shoulder"], self.bone[f"{side}_elbow"], self.bone[f"{side}_wrist"])
        w = np.clip((HAND_FAR_M - hand_d) / (HAND_FAR_M - HAND_NEAR_M), 0, 1)
        w = w * w * (3 - 2 * w)
        target = p[:, JOINT_INDEX[f"{side}_wrist"]]
        if side == "right":
            info.hand_ik_frames = int((w > 1e-6).sum())
        else:
            info.left_hand_ik_frames = int((w > 1e-6).sum())
        info.max_hand_shift_m = max(info.max_hand_shift_m if side == "left" else 0.0,
                                    float((w * np.linalg.norm(target - wp[:, chain[2]], axis=-1)).max()))
        collar = self.bone.get(f"{side}_collar")
        if collar is not None:     # a rig's shorter arm reaches with its shoulder girdle too
            wr, wp = collar_assist(wr, wp, collar, chain, target, w)
        return solve_chain(wr, wp, chain, target, w, self._pole(chain[0], ARM_POLE))

    def _pole(self, upper: int, pole_ours: np.ndarray) -> np.ndarray:
        """Our rest pole in the upper bone's own frame (world_b = G A rest_b)."""
        return self.rest.rest_world[upper, :3, :3].T @ self.align.offsets[upper].T @ pole_ours


def _identity6() -> torch.Tensor:
    return torch.tensor([1.0, 0, 0, 0, 1.0, 0])


def _gap(f: int, run: tuple[int, int]) -> int:
    return 0 if run[0] <= f < run[1] else min(abs(f - run[0]), abs(f - (run[1] - 1)))


def _hand_distance(take: Take, p: np.ndarray, side: str = "right") -> np.ndarray:
    """(T,) distance of our hand's joints (wrist, fingers) to the object's vertices (m)."""
    from scipy.spatial import cKDTree

    from ...body.skeleton import LEFT_HAND_JOINTS, RIGHT_HAND_JOINTS
    v = np.asarray(take.obj_mesh.vertices, dtype=np.float64)
    if len(v) == 0:
        return np.full(len(p), np.inf)
    tree = cKDTree(v)
    rot = take.obj_rot.detach().double().numpy()
    tr = take.obj_transl.detach().double().numpy()
    hand = p[:, list(RIGHT_HAND_JOINTS if side == "right" else LEFT_HAND_JOINTS)]   # (T, 16, 3)
    local = np.einsum("tji,thj->thi", rot, hand - tr[:, None])                   # object frame
    d, _ = tree.query(local.reshape(-1, 3))
    return d.reshape(len(p), -1).min(1)


def _anchor_frame(take: Take, hand_d: np.ndarray) -> int:
    """The grasp frame (the take's own, else where our hand comes closest to the object)."""
    g = (take.meta or {}).get("grasp_frame")
    if isinstance(g, (int, np.integer)) and 0 <= int(g) < take.n_frames:
        return int(g)
    return int(np.argmin(hand_d)) if np.isfinite(hand_d).any() else 0

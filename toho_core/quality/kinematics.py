"""One forward pass per take: every joint, rotation and surface point the quality measures read.

The measures never skin the body themselves: :func:`take_kinematics` runs the body once over the
take with the union of the vertex sets they need (99 markers, a uniform subsample of the whole
surface for the table and floor, both hands), so the suite costs one partial skinning.

Body points (ids in the 99-marker layout of ``assets/body/smplx_markers.json``; every body of the
project carries its own vertex ids for these names):
- mouth = mean of MTH1..MTH8 (the eight lip markers round the mouth opening);
- eyes = mean of LEYE1, LEYE2, REYE1, REYE2 (the upper and lower eyelid markers);
- head forward = the head joint's rest +Z (the face looks along +Z in the rest pose);
- head = the vertices skinned mostly to the head, the jaw or the eyes, with the faces among them
  (the hand-in-the-face measure, face.py);
- palms = RIHAND / LIHAND (palm-side hand markers); fingertips = each finger's distal segment, i.e.
  the hand vertices whose dominant skinning joint is thumb3, index3, middle3, ring3 or pinky3; the
  palm region = the hand vertices skinned mostly to the wrist.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
import torch

from ..body.data import farthest_point_ids
from ..body.markers import EYE_MARKERS, MOUTH_MARKERS, marker_names
from ..body.skeleton import JOINT_INDEX, LEFT_HAND_JOINTS
from ..geometry.rotations import rot6d_to_matrix
from ..optim.skinning import PartialSkinner

Array = np.ndarray
REACH_S = 1.0   # the hand's way into the grasp: this long before the grasp frame (s)
FINGERS = ("thumb", "index", "middle", "ring", "pinky")
HEAD_JOINTS = ("head", "jaw", "left_eye_smplhf", "right_eye_smplhf")
# Uniform subsample of the body surface for the table/floor tests: 2000 farthest points of the rest
# mesh are ~3 cm apart on an adult body (1.8 m^2 / 2000 = 9 cm^2 per point), finer than the 4 cm
# table top, so a surface crossing the top always leaves a point inside it.
N_SURFACE = 2000


@dataclass
class BodyIndex:
    """Vertex sets of one body, built once per body (cached)."""

    surface: torch.Tensor              # (N,) vertex ids, uniform over the rest surface
    hands: dict[str, torch.Tensor]     # 'right'/'left' -> (H,) vertex ids
    tips: dict[str, dict[str, Array]]  # hand -> finger (and 'palm') -> positions within hands[hand]
    segments: dict[str, list[Array]]   # hand -> per hand joint (wrist + 15 finger joints) positions
    mouth: list[int]                   # marker indices
    eyes: list[int]
    palms: dict[str, int]              # hand -> marker index
    heels: list[int]                   # LHEL, RHEL marker indices
    toes: list[int]                    # LTOE, RTOE
    head: torch.Tensor                 # (D,) vertex ids of the head, jaw and eyes
    head_faces: Array                  # (F, 3) the faces among them, as positions within ``head``


_INDEX: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def body_index(body) -> BodyIndex:
    """The (cached) vertex sets of ``body``."""
    if body in _INDEX:
        return _INDEX[body]
    names = {n: i for i, n in enumerate(marker_names())}
    v = np.asarray(body.data.v_template)
    dominant = np.asarray(body.data.weights).argmax(1)                      # (V,)
    hands = {"right": torch.as_tensor(body.rhand_ids).long(),
             "left": torch.as_tensor(np.flatnonzero(np.isin(dominant, LEFT_HAND_JOINTS))).long()}
    tips: dict[str, dict[str, Array]] = {}
    segments: dict[str, list[Array]] = {}
    for side, ids in hands.items():
        dom = dominant[ids.numpy()]
        tips[side] = {f: np.flatnonzero(dom == JOINT_INDEX[f"{side}_{f}3"]) for f in FINGERS}
        tips[side]["palm"] = np.flatnonzero(dom == JOINT_INDEX[f"{side}_wrist"])
        segments[side] = [g for g in (np.flatnonzero(dom == j) for j in np.unique(dom)) if len(g)]
    head = np.flatnonzero(np.isin(dominant, [JOINT_INDEX[n] for n in HEAD_JOINTS]))
    pos = np.full(len(v), -1)
    pos[head] = np.arange(len(head))
    faces = pos[np.asarray(body.faces)]
    idx = BodyIndex(
        surface=torch.as_tensor(farthest_point_ids(v, min(N_SURFACE, len(v)))).long(),
        hands=hands, tips=tips, segments=segments,
        mouth=[names[n] for n in MOUTH_MARKERS], eyes=[names[n] for n in EYE_MARKERS],
        palms={"right": names["RIHAND"], "left": names["LIHAND"]},
        heels=[names["LHEL"], names["RHEL"]], toes=[names["LTOE"], names["RTOE"]],
        head=torch.as_tensor(head).long(), head_faces=faces[(faces >= 0).all(1)])
    _INDEX[body] = idx
    return idx


@dataclass
class TakeKinematics:
    """World-frame tracks of one take (numpy float64; T frames). Hands: manipulation frames only."""

    fps: float
    task: str
    grasp_frame: int
    manip: Array          # (T,) bool: the object is in the hand (take.meta['manipulation'])
    local_rot: Array      # (T, 55, 3, 3) joint rotations relative to the parent (rest-aligned frames)
    global_rot: Array     # (T, 55, 3, 3) world rotations
    joints: Array         # (T, 55, 3)
    markers: Array        # (T, 99, 3)
    surface: Array        # (T, N, 3) uniform surface sample (BodyIndex.surface)
    hand_frames: Array    # (M,) frame indices the hand arrays cover (the manipulation frames)
    hands: dict[str, Array]   # 'right'/'left' -> (M, H, 3)
    head: Array           # (M, D, 3) the head's vertices (BodyIndex.head) over the same frames
    obj_rot: Array        # (T, 3, 3)
    obj_transl: Array     # (T, 3)
    obj_vertices: Array   # (V, 3) object frame
    index: BodyIndex
    height: float         # body height (m), rest pose
    left_holds: Array | None = None   # (M,) bool over hand_frames: the left hand holds (a handover)
    reach_frames: Array | None = None  # (R,) the frames of the last REACH_S before the grasp
    reach_hand: Array | None = None    # (R, H, 3) the right hand's vertices over them

    @property
    def n_frames(self) -> int:
        return int(self.joints.shape[0])

    def obj_world(self, local: Array) -> Array:
        """(..., P, 3) object-frame points -> (T, P, 3) world points per frame."""
        return np.einsum("tij,pj->tpi", self.obj_rot, local) + self.obj_transl[:, None]

    def point(self, names: list[int]) -> Array:
        """(T, 3) mean of the given markers."""
        return self.markers[:, names].mean(1)


@torch.no_grad()
def take_kinematics(take, body) -> TakeKinematics:
    """Skin ``take`` once with every vertex the measures need (see module docstring)."""
    idx = body_index(body)
    t = take.n_frames
    meta = take.meta or {}
    manip = meta.get("manipulation")
    g = int(meta.get("grasp_frame", 0))
    manip = np.asarray(manip, bool) if manip is not None else np.arange(t) >= g
    betas = take.betas.reshape(1, -1).float()
    local = rot6d_to_matrix(take.pose.float())                                  # (T, 55, 3, 3)
    transl = take.transl.float()
    ids = torch.cat([body.marker_ids.long(), idx.surface])
    skin = PartialSkinner(body, ids, betas, extra_joints=tuple(range(55)))
    verts, joints, grot = skin(local, transl)                                   # (T, K, 3) ...
    v = verts.double().numpy()
    n_m = len(body.marker_ids)
    frames = np.flatnonzero(manip)
    hand_ids = torch.cat([idx.hands["right"], idx.hands["left"], idx.head])
    hv = PartialSkinner(body, hand_ids, betas)(local[frames], transl[frames])[0].double().numpy() \
        if len(frames) else np.zeros((0, len(hand_ids), 3))
    n_r, n_h = len(idx.hands["right"]), len(idx.hands["right"]) + len(idx.hands["left"])
    lh = meta.get("left_holds")
    reach = np.arange(max(0, g - int(round(REACH_S * float(take.fps)))), g)
    reach = reach[~manip[reach]]
    rv = PartialSkinner(body, idx.hands["right"], betas)(local[reach], transl[reach])[0].double().numpy() \
        if len(reach) else np.zeros((0, len(idx.hands["right"]), 3))
    return TakeKinematics(
        fps=float(take.fps), task=str(meta.get("task", "")), grasp_frame=g, manip=manip,
        local_rot=local.double().numpy(), global_rot=grot.double().numpy(),
        joints=joints.double().numpy(), markers=v[:, :n_m], surface=v[:, n_m:],
        hand_frames=frames, hands={"right": hv[:, :n_r], "left": hv[:, n_r:n_h]}, head=hv[:, n_h:],
        obj_rot=take.obj_rot.double().numpy(), obj_transl=take.obj_transl.double().numpy(),
        obj_vertices=np.asarray(take.obj_mesh.vertices, float), index=idx,
        height=float(body.height(betas)[0]),
        left_holds=None if lh is None else np.asarray(lh, bool)[frames], reach_frames=reach, reach_hand=rv)

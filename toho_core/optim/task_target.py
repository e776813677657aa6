"""Task targets: where the held object has to be at the final keyframe for the task to read as its name.

The sampler (stage 1) draws the final object pose as an offset from the object's *start*, and the
goal net's final keyframe holds it there. In the corpus the body stands where the corpus put it, so
the offset lands at the mouth, before the eyes, out in front. In generation the stance planner and
the shared stance (motion/stance.py) move the body, and the sampled pose can end up 6-19 cm from the
mouth (docs/far_reach_quality.json: 9 of the 21 drink takes at a table miss the 5 cm check with the
cup tilted enough). A target is a region relative to the final keyframe's *own* body: the object's
position moves to the nearest point of it, its rotation stays (the sampled tilt), and the right arm
carries it there (optim/carry.py, in the pipeline). The regions are the quality suite's task checks
(quality/tasks.py) drawn in by a margin, so what passes here passes there:

- drink: the nearest rim point (the top band along the object's up axis) :data:`MOUTH_GAP_M` in
  front of the mouth (the lip markers' mean) along the head's forward axis: the rim at the lower
  lip, not in it (drinking: the rim meets the lower lip, the cup tilted ~30-90 deg);
- pass: the object's centre at least :data:`PASS_AHEAD_M` in front of the pelvis, at chest height
  (:data:`PASS_HEIGHT_M`; held out to a receiver standing in front);
- inspect: the centre :data:`INSPECT_M` from the eyes or nearer (but not nearer than
  :data:`INSPECT_NEAR_M`: the near point of accommodation of an adult eye is ~25 cm) and within
  :data:`INSPECT_CONE_DEG` of the head's forward axis;
- lift: the centre at least :data:`LIFT_M` above where it started.

The move stops short where the hand or the object would come nearer than :data:`FACE_GAP_M` to
the head (:func:`clear_of_head`): a glass held at its bowl meets the lips only as far as the fingers
round it let it (docs/task_target/: at full length the fingers went into the chin).
Where the final keyframe already has the right hand inside the head (deeper than
:data:`BACK_OFF_DEPTH_M`: a mug held by a claw on its rim, brought to the mouth by the sampler,
puts the fingers over the opening into the nose), it is moved out along the head's forward axis
until nothing is deeper than :data:`TOUCH_M` (:func:`off_the_face`, at most :data:`BACK_OFF_MAX_M`)
instead: a cup short of the mouth, not a hand through the face. Depth is the nearest head vertex's
normal sign test of the quality suite (geometry/inside.py, quality/face.py), the hand only as
there: near the lips it reads an object pushed into the mouth shallow (a 1.5 cm cup centred on
the lip markers reads 2-4 mm), and the rim belongs at the lips.

Pour (the opening over the table, tilted) and offhand (the left hand's grasp) have no target here:
both rest on the object's rotation or the other hand, which an arm carry cannot change. A pour's
hand is still moved out of the face; a handover's final keyframe is never moved (its left hand
holds the object where it is).
"""

from __future__ import annotations

import math
import weakref

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import Tensor

from ..body.markers import EYE_MARKERS, MOUTH_MARKERS
from ..body.skeleton import JOINT_INDEX as J
from ..geometry.inside import depth_inside_tree, vertex_normals
from ..geometry.rotations import rot6d_to_matrix
from .grasp import dominant_joints

MOUTH_GAP_M = 0.015       # rim to the lip markers' mean (the check: <= 5 cm)
PASS_AHEAD_M = 0.42       # (the check: >= 0.35 m)
PASS_HEIGHT_M = (0.95, 1.40)   # (the check: 0.9-1.5 m)
INSPECT_M = 0.38          # (the check: <= 0.45 m)
INSPECT_NEAR_M = 0.25
INSPECT_CONE_DEG = 30.0   # (the check: 45 deg)
LIFT_M = 0.18             # (the check: >= 0.15 m)
RIM_BAND_M = 0.01         # the rim: surface points this near the top along the up axis
TARGET_TASKS = ("drink", "pass", "inspect", "lift")
FACE_GAP_M = 0.008        # the hand and the object stay this far off the head's surface
HEAD_JOINTS = ("neck", "head", "jaw", "left_eye_smplhf", "right_eye_smplhf")
STEPS = 20                # the move is checked at every 1/STEPS of its length
BACK_OFF_MAX_M = 0.10     # off_the_face moves the object at most this far out,
BACK_OFF_STEP_M = 0.005   # in steps of this,
BACK_OFF_DEPTH_M = 0.005  # where the hand or the object is deeper than this inside the head,
TOUCH_M = 0.002           # until nothing is deeper than this (touching: lips and chin give)
NEAR_M = 0.04             # (the depth test counts points this near the head's surface)
_HEAD: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_FACES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _body_points(body, betas: Tensor, pose: Tensor, transl: Tensor) -> dict[str, Tensor]:
    """The final keyframe's mouth, eyes, head forward axis, pelvis and its forward axis, all (3,)."""
    b, p, t = betas[None].float(), pose[None].float(), transl[None].float()
    joints, rel, _ = body.skeleton(b, rot6d_to_matrix(p), t)
    markers = body.markers(b, p, t)[0]                                        # (99, 3)
    idx = body.marker_index
    mouth = markers[[idx[n] for n in MOUTH_MARKERS]].mean(0)
    eyes = markers[[idx[n] for n in EYE_MARKERS]].mean(0)
    rots = rel[0, :, :3, :3]
    return {"mouth": mouth, "eyes": eyes, "look": rots[J["head"]][:, 2], "pelvis": joints[0, 0],
            "forward": rots[0][:, 2]}


def target_shift(body, betas: Tensor, pose: Tensor, transl: Tensor, task: str, surface: Tensor,
                 rot0: Tensor, t0: Tensor, rot: Tensor, t: Tensor) -> Tensor:
    """(3,) the move of the object at the final keyframe (pose (55, 6), transl (3,); object at
    (rot (3, 3), t (3,)), surface points (M, 3) in the object frame; it started at (rot0, t0)) into
    ``task``'s target region (module docstring), in the keyframe's frame, Y up. Zeros where it is
    in the region already or the task has none."""
    out = torch.zeros(3, dtype=torch.float32)
    if task not in TARGET_TASKS:
        return out
    s = surface.float()
    rot, t, rot0, t0 = rot.float(), t.float(), rot0.float(), t0.float()
    bp = _body_points(body, betas, pose, transl)
    centre_l = 0.5 * (s.amin(0) + s.amax(0))
    centre = rot @ centre_l + t
    if task == "drink":
        up = rot0.T @ torch.tensor([0.0, 1.0, 0.0])                           # object frame (3,)
        h = s @ up
        rim = s[h >= h.max() - RIM_BAND_M] @ rot.T + t                        # (R, 3)
        aim = bp["mouth"] + MOUTH_GAP_M * bp["look"]
        near = rim[(rim - bp["mouth"]).norm(dim=-1).argmin()]
        return aim - near if float((near - bp["mouth"]).norm()) > 2 * MOUTH_GAP_M else out
    if task == "pass":
        fwd = bp["forward"] * torch.tensor([1.0, 0.0, 1.0])
        fwd = fwd / fwd.norm().clamp_min(1e-9)
        ahead = float((centre - bp["pelvis"]) @ fwd)
        lo, hi = PASS_HEIGHT_M
        move = fwd * max(PASS_AHEAD_M - ahead, 0.0)
        move[1] += min(max(float(centre[1]), lo), hi) - float(centre[1])
        return move
    if task == "inspect":
        v = centre - bp["eyes"]
        dist = float(v.norm())
        look = bp["look"] / bp["look"].norm().clamp_min(1e-9)
        cos = float(v @ look) / max(dist, 1e-9)
        if dist <= INSPECT_M and cos >= math.cos(math.radians(INSPECT_CONE_DEG)):
            return out
        # the nearest point of the cone's cap: turn v into the cone, then bring it within range
        if cos < math.cos(math.radians(INSPECT_CONE_DEG)):
            side = v - (v @ look) * look
            side = side / side.norm().clamp_min(1e-9)
            a = math.radians(INSPECT_CONE_DEG)
            v = dist * (math.cos(a) * look + math.sin(a) * side)
        v = v * min(max(dist, INSPECT_NEAR_M), INSPECT_M) / max(dist, 1e-9)
        return bp["eyes"] + v - centre
    # lift
    rise = float(centre[1] - (rot0 @ centre_l + t0)[1])
    out[1] = max(LIFT_M - rise, 0.0)
    return out


def head_ids(body) -> Tensor:
    """(N,) the vertices skinned mostly to the neck, head, jaw or eyes (cached on the body)."""
    if body not in _HEAD:
        _HEAD[body] = torch.as_tensor(np.flatnonzero(np.isin(dominant_joints(body), [J[n] for n in HEAD_JOINTS])))
    return _HEAD[body]


def _held_and_head(body, betas: Tensor, pose: Tensor, transl: Tensor, surface: Tensor, rot: Tensor,
                   t: Tensor) -> tuple[Tensor, Tensor]:
    """The keyframe's right hand with the held object ((H + M, 3): the hand's vertices, then the
    object's surface points at (rot, t)) and the head's vertices (N, 3)."""
    hand, head = _hand_and_head(body, betas, pose, transl)
    return torch.cat([hand, surface.float() @ rot.float().T + t.float()]), head


def _hand_and_head(body, betas: Tensor, pose: Tensor, transl: Tensor) -> tuple[Tensor, Tensor]:
    """The keyframe's right-hand vertices (H, 3) and head vertices (N, 3)."""
    b, p, tr = betas[None].float(), pose[None].float(), transl[None].float()
    head = body.vertices_at(head_ids(body), b, p, tr)[0]                     # (N, 3)
    hand = body.vertices_at(body.rhand_ids, b, p, tr)[0]                     # (H, 3)
    return hand, head


def _near(points: Tensor, other: Tensor, margin: float) -> Tensor:
    """(P, 3) ``points`` within ``margin`` of ``other``'s (Q, 3) bounding box: the only ones that
    can come within ``margin`` of one of them (exact)."""
    return points[((points >= other.amin(0) - margin) & (points <= other.amax(0) + margin)).all(-1)]


def _hits(held: Tensor, head: Tensor, moves: Tensor) -> np.ndarray:
    """(S,) bool: which of the rigid ``moves`` (S, 3) of ``held`` (P, 3) bring a point within
    :data:`FACE_GAP_M` of ``head`` (N, 3). Only points that can come within the gap are
    compared (:func:`_near`: a point farther than the largest move plus the gap from the other
    set's bounding box never gets nearer than the gap), each moved point's nearest head vertex
    from a k-d tree (exact per pair, so no rounding that depends on the sizes)."""
    none = np.zeros(len(moves), dtype=bool)
    held = _near(held, head, float(moves.norm(dim=-1).max()) + FACE_GAP_M)
    if len(held) == 0:
        return none
    moved = (held.double()[None] + moves.double()[:, None]).reshape(-1, 3)   # (S * P, 3)
    head = _near(head, moved, FACE_GAP_M)
    if len(head) == 0:
        return none
    d, _ = cKDTree(head.double().numpy()).query(moved.numpy(), distance_upper_bound=FACE_GAP_M)
    return (d < FACE_GAP_M).reshape(len(moves), -1).any(1)


def clear_of_head(body, betas: Tensor, pose: Tensor, transl: Tensor, surface: Tensor, rot: Tensor,
                  t: Tensor, shift: Tensor) -> float:
    """The share (0-1) of ``shift`` that the held object (surface points (M, 3), object frame, at
    (rot, t)) and the right hand of the keyframe (pose (55, 6), transl (3,)), moved rigidly with
    it, can go before either comes within :data:`FACE_GAP_M` of the head's vertices. The carried
    arm keeps the wrist-to-object transform, so the hand moves with the object."""
    held, head = _held_and_head(body, betas, pose, transl, surface, rot, t)
    steps = torch.arange(1, STEPS + 1, dtype=torch.float32)[:, None] / STEPS   # (S, 1)
    hit = np.flatnonzero(_hits(held, head, steps * shift.float()))
    return 1.0 if len(hit) == 0 else int(hit[0]) / STEPS


def head_faces(body) -> Tensor:
    """(F, 3) the body's faces among :func:`head_ids`, as positions within it (cached)."""
    if body not in _FACES:
        ids = head_ids(body)
        pos = torch.full((int(body.data.weights.shape[0]),), -1, dtype=torch.long)
        pos[ids] = torch.arange(len(ids))
        f = pos[torch.as_tensor(body.faces, dtype=torch.long)]
        _FACES[body] = f[(f >= 0).all(1)]
    return _FACES[body]


def _depths(held: Tensor, head: Tensor, normals: Tensor, moves: Tensor) -> Tensor:
    """(S,) the deepest point of ``held`` (P, 3) inside the head (vertices (D, 3) and their normals)
    after each rigid move (S, 3). Only points within reach of the head are compared (exact: a
    point farther than NEAR_M from every vertex does not count)."""
    held = _near(held, head, float(moves.norm(dim=-1).max()) + NEAR_M)
    if len(held) == 0:
        return torch.zeros(len(moves))
    moved = held.double().numpy()[None] + moves.double().numpy()[:, None]    # (S, P, 3)
    d = depth_inside_tree(moved.reshape(-1, 3), head.double().numpy(), normals.double().numpy(), NEAR_M)
    return torch.as_tensor(d.reshape(len(moves), -1).max(1), dtype=torch.float32)


def back_off(points: Tensor, head: Tensor, normals: Tensor, look: Tensor) -> Tensor:
    """(3,) the shortest move along ``look`` (3,) (in :data:`BACK_OFF_STEP_M` steps, at most
    :data:`BACK_OFF_MAX_M`) after which none of ``points`` (P, 3) is deeper than :data:`TOUCH_M`
    inside the head (vertices (D, 3) and their normals); zeros where none is deeper than
    :data:`BACK_OFF_DEPTH_M` or no such move gets them out."""
    out = torch.zeros(3, dtype=torch.float32)
    if float(_depths(points, head, normals, out[None])[0]) <= BACK_OFF_DEPTH_M:
        return out
    look = look / look.norm().clamp_min(1e-9)
    k = round(BACK_OFF_MAX_M / BACK_OFF_STEP_M)
    moves = torch.arange(1, k + 1, dtype=torch.float32)[:, None] * BACK_OFF_STEP_M * look   # (k, 3)
    ok = (_depths(points, head, normals, moves) <= TOUCH_M).nonzero()
    return moves[int(ok[0, 0])] if len(ok) else out


def off_the_face(body, betas: Tensor, pose: Tensor, transl: Tensor) -> Tensor:
    """(3,) :func:`back_off` of the keyframe's right hand (pose (55, 6), transl (3,)) along the
    head's forward axis: the move of the held object (and the carried hand with it) that takes
    the hand out of the face. The hand only, as the quality suite's measure (quality/face.py):
    the object's rim belongs at the lips, and there the sign test reads shallow."""
    hand, head = _hand_and_head(body, betas, pose, transl)
    normals = vertex_normals(head[None], head_faces(body))[0]
    return back_off(hand, head, normals, _body_points(body, betas, pose, transl)["look"])

"""A small shipped library of standing and idle start poses, made in code (issue #18 item 2).

Each pose is joint rotations relative to the T-pose (+X the body's left, +Y up, +Z forward), root
facing +Z, placed so the lowest sole vertex touches y = 0. Sign conventions are the quality suite's
(quality/anatomy.py): hip flexion is about -X, knee flexion about +X, left elbow flexion about -Y
(right +Y), finger flexion about -Z (left) / +Z (right); a left arm hangs by a turn about -Z.

Where a pose puts a hand somewhere (on the hip, on the other arm), a tiny deterministic solve (Adam
on the shoulder and elbow, no network) reaches a target measured on the body's own skeleton, so the
pose fits any body shape. A weight-shift pose bends the free knee until both soles are level
(bisection), so both feet stay on the floor. tests/test_start_pose.py checks every pose against the
anatomy limits and the floor.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from ..geometry.rotations import axis_angle_to_matrix, matrix_to_rot6d
from .skeleton import JOINT_INDEX as J
from .skeleton import JOINT_NAMES

Tensor = torch.Tensor
_FINGERS = ("index", "middle", "ring", "pinky")

DESCRIPTIONS: dict[str, str] = {
    "stand": "neutral stand, arms hanging (the hand-made start pose used without a gait bank)",
    "relaxed": "relaxed idle: arms loose, elbows and fingers a little bent, head slightly down",
    "weight-left": "weight on the left leg: hip dropped on the right, right knee bent",
    "weight-right": "weight on the right leg: hip dropped on the left, left knee bent",
    "hands-on-hips": "hands on the hips, elbows out",
    "arms-crossed": "arms crossed in front of the chest",
}
POSE_NAMES: tuple[str, ...] = tuple(DESCRIPTIONS)


def standing_aa(heading: float = 0.0) -> Tensor:
    """(55, 3) axis-angle of the neutral stand facing ``heading`` about +Y (arms hanging)."""
    aa = torch.zeros(55, 3)
    aa[0] = torch.tensor([0.0, heading, 0.0])
    aa[J["left_shoulder"]] = torch.tensor([0.0, 0.0, -1.25])   # arm down (+X arm rotates about -Z)
    aa[J["right_shoulder"]] = torch.tensor([0.0, 0.0, 1.25])
    aa[J["left_elbow"]] = torch.tensor([0.0, -0.15, 0.0])      # slight elbow bend
    aa[J["right_elbow"]] = torch.tensor([0.0, 0.15, 0.0])
    return aa


def _curl(aa: Tensor, amount: float) -> None:
    """Fingers curled by ``amount`` rad per segment (thumb by half), both hands, in place."""
    for side, s in (("left", -1.0), ("right", 1.0)):
        for f in _FINGERS:
            for i in (1, 2, 3):
                aa[J[f"{side}_{f}{i}"]] = torch.tensor([0.0, 0.0, s * amount])
        aa[J[f"{side}_thumb2"]] = torch.tensor([0.0, 0.0, s * 0.5 * amount])


def _relaxed() -> Tensor:
    aa = standing_aa()
    aa[J["left_shoulder"]] = torch.tensor([0.0, 0.15, -1.32])   # a touch forward
    aa[J["right_shoulder"]] = torch.tensor([0.0, -0.15, 1.32])
    aa[J["left_elbow"]] = torch.tensor([0.0, -0.35, 0.0])
    aa[J["right_elbow"]] = torch.tensor([0.0, 0.35, 0.0])
    aa[J["neck"]] = torch.tensor([0.12, 0.0, 0.0])             # head slightly down
    aa[J["left_knee"]] = torch.tensor([0.05, 0.0, 0.0])
    aa[J["right_knee"]] = torch.tensor([0.05, 0.0, 0.0])
    aa[J["left_hip"]] = torch.tensor([-0.05, 0.0, 0.0])
    aa[J["right_hip"]] = torch.tensor([-0.05, 0.0, 0.0])
    _curl(aa, 0.3)
    return aa


# ---------------------------------------------------------------------- solves on the skeleton
def _joints(body, betas: Tensor, aa: Tensor) -> Tensor:
    """(55, 3) axis-angle -> (55, 3) posed joints (rest pelvis at its rest place)."""
    rot = axis_angle_to_matrix(aa)[None]
    return body.skeleton(betas, rot, torch.zeros(1, 3))[0][0]


def _soles(body, betas: Tensor, aa: Tensor, ids: dict[str, Tensor]) -> tuple[float, float]:
    """Lowest y of the left and right foot vertices in pose ``aa`` (no root translation)."""
    v = body.vertices_at(ids["both"], betas, matrix_to_rot6d(axis_angle_to_matrix(aa))[None],
                         torch.zeros(1, 3))[0]
    n = len(ids["left"])
    return float(v[:n, 1].min()), float(v[n:, 1].min())


def _foot_ids(body) -> dict[str, Tensor]:
    """Vertex ids weighted mostly to each ankle/foot joint (the soles)."""
    w = body.smplx.lbs_weights
    left = torch.nonzero(w[:, [J["left_ankle"], J["left_foot"]]].sum(1) > 0.5).flatten()
    right = torch.nonzero(w[:, [J["right_ankle"], J["right_foot"]]].sum(1) > 0.5).flatten()
    return {"left": left, "right": right, "both": torch.cat([left, right])}


def _weight_on(side: str) -> Callable[[object, Tensor], Tensor]:
    """Contrapposto: the free side's hip drops 4 deg, the torso leans back over the standing leg,
    the free knee bends until both soles are level."""
    free = "right" if side == "left" else "left"
    s = 1.0 if side == "left" else -1.0      # +Z roll lifts the left hip

    def build(body, betas: Tensor) -> Tensor:
        aa = _relaxed()
        roll = s * math.radians(4.0)
        aa[0] = torch.tensor([0.0, 0.0, roll])
        aa[J["spine1"]] = torch.tensor([0.0, 0.0, -0.6 * roll])
        aa[J["spine3"]] = torch.tensor([0.0, 0.0, -0.5 * roll])
        aa[J["neck"]] = torch.tensor([0.10, 0.0, 0.0])
        aa[J[f"{side}_hip"]] = torch.tensor([-0.02, 0.0, -roll])   # the standing leg vertical
        aa[J[f"{side}_knee"]] = torch.tensor([0.0, 0.0, 0.0])
        ids = _foot_ids(body)
        lo, hi = 0.0, 0.8
        for _ in range(24):   # free knee bend (rad) that levels the soles
            k = 0.5 * (lo + hi)
            aa[J[f"{free}_hip"]] = torch.tensor([-0.5 * k, 0.0, -roll + s * 0.03])
            aa[J[f"{free}_knee"]] = torch.tensor([k, 0.0, 0.0])
            aa[J[f"{free}_ankle"]] = torch.tensor([-0.5 * k + 0.12, 0.0, 0.0])
            yl, yr = _soles(body, betas, aa, ids)
            gap = (yr - yl) if free == "right" else (yl - yr)      # free sole above the standing one
            if gap > 0:
                hi = k
            else:
                lo = k
        return aa
    return build


def _reach(body, betas: Tensor, aa: Tensor, targets: dict[str, tuple[Tensor, Tensor]],
           steps: int = 300) -> Tensor:
    """Shoulder (3) and elbow flexion (1) per arm so the wrist reaches its target and the elbow its
    hint: targets side -> (wrist (3,), elbow (3,)) in the pose's frame. Deterministic (Adam)."""
    sides = list(targets)
    sh = torch.stack([aa[J[f"{s}_shoulder"]] for s in sides]).clone().requires_grad_(True)
    el = torch.tensor([0.3] * len(sides), requires_grad=True)
    opt = torch.optim.Adam([sh, el], lr=0.03)
    sign = {"left": -1.0, "right": 1.0}
    with torch.enable_grad():
        for _ in range(steps):
            cur = aa.clone()
            for n, s in enumerate(sides):
                cur[J[f"{s}_shoulder"]] = sh[n]
                cur[J[f"{s}_elbow"]] = torch.stack([el.new_zeros(()), sign[s] * el[n], el.new_zeros(())])
            j = _joints(body, betas, cur)
            loss = sum(((j[J[f"{s}_wrist"]] - targets[s][0]) ** 2).sum()
                       + 0.3 * ((j[J[f"{s}_elbow"]] - targets[s][1]) ** 2).sum() for s in sides)
            loss = loss + 1e-3 * (el.clamp_max(0) ** 2).sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
            with torch.no_grad():
                el.clamp_(0.0, 2.5)
    out = aa.clone()
    for n, s in enumerate(sides):
        out[J[f"{s}_shoulder"]] = sh[n].detach()
        out[J[f"{s}_elbow"]] = torch.tensor([0.0, sign[s] * float(el[n]), 0.0])
    return out


def _hands_on_hips(body, betas: Tensor) -> Tensor:
    aa = _relaxed()
    j = _joints(body, betas, aa)
    tg = {}
    for s, x in (("left", 1.0), ("right", -1.0)):
        hip = j[J[f"{s}_hip"]]
        wrist = hip + torch.tensor([x * 0.11, 0.15, 0.08])         # on the iliac crest, in front
        elbow = j[J[f"{s}_shoulder"]] + torch.tensor([x * 0.24, -0.20, 0.0])    # out to the side
        tg[s] = (wrist, elbow)
    aa = _reach(body, betas, aa, tg)
    aa[J["left_wrist"]] = torch.tensor([0.0, 0.0, 0.35])            # hand bent back on the hip
    aa[J["right_wrist"]] = torch.tensor([0.0, 0.0, -0.35])
    return aa


def _arms_crossed(body, betas: Tensor) -> Tensor:
    aa = _relaxed()
    j = _joints(body, betas, aa)
    chest = j[J["spine3"]]
    tg = {}
    for s, x, dz in (("left", 1.0, 0.17), ("right", -1.0, 0.12)):   # left forearm over the right
        wrist = chest + torch.tensor([-x * 0.10, -0.05, dz])         # on the other upper arm
        elbow = j[J[f"{s}_shoulder"]] + torch.tensor([x * 0.05, -0.24, 0.10])
        tg[s] = (wrist, elbow)
    aa = _reach(body, betas, aa, tg)
    _curl(aa, 0.55)                                                  # fingers round the arm
    return aa


_BUILDERS: dict[str, Callable[[object, Tensor], Tensor]] = {
    "stand": lambda body, betas: standing_aa(),
    "relaxed": lambda body, betas: _relaxed(),
    "weight-left": _weight_on("left"),
    "weight-right": _weight_on("right"),
    "hands-on-hips": _hands_on_hips,
    "arms-crossed": _arms_crossed,
}
assert tuple(_BUILDERS) == POSE_NAMES
_CACHE: dict[tuple, tuple[Tensor, float]] = {}


@torch.no_grad()
def library_pose(name: str, body, betas: Tensor) -> tuple[Tensor, float]:
    """Pose ``name`` for shape ``betas`` (10,) -> (55, 6) rotations facing +Z and the root
    translation's y that puts the lowest sole vertex on the floor. KeyError for unknown names
    (the scene checks names against ``scene.START_POSE_LIBRARY``)."""
    b = torch.as_tensor(betas, dtype=torch.float32).reshape(1, -1)
    key = (name, tuple(float(x) for x in b[0]), body.model_id())
    if key not in _CACHE:
        aa = _BUILDERS[name](body, b)
        pose = matrix_to_rot6d(axis_angle_to_matrix(aa))
        v = body.vertices_at(_foot_ids(body)["both"], b, pose[None], torch.zeros(1, 3))[0]
        _CACHE[key] = (pose, -float(v[:, 1].min()))
    pose, y = _CACHE[key]
    return pose.clone(), y


__all__ = ["DESCRIPTIONS", "JOINT_NAMES", "POSE_NAMES", "library_pose", "standing_aa"]

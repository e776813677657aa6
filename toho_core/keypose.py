"""Key-pose editing: inverse kinematics on one grasp keyframe of a variant's plan.

A plan's two refined grasp keyframes (``VariantPlan.grasp_pose`` (2, 55, 6), ``grasp_transl``
(2, 3), world frame) are what the INR inbetweens between; ``Pipeline.realize`` rebuilds the take
from them with the hypernetwork alone. Editing a keyframe is therefore editing the plan, and the
take follows at the cost of one realise.

Edits (``VariantPlan.keypose``): a target for the right or left hand (wrist position), a foot
(ankle position), the pelvis (translation), the head (a look-at point), or a joint's local
rotation. Limbs are solved with an analytic two-bone IK (shoulder-elbow-wrist, hip-knee-ankle):
the elbow or knee turns about its own hinge axis only (the anatomy suite's flexion axis), so it
bends the way it bent and never sideways, then the shoulder or hip swings the limb onto the
target; the hand or foot keeps its world orientation.

What stays put (pins): the feet stay planted unless one of them is the edit (a leg joint's
rotation frees that leg); the right hand holds the object:
- at the *final* keyframe (key 1) the object is where the hand puts it: a right-hand drag (or a
  right-arm joint rotation) moves the hand and the plan's final object pose with it, rigidly, so
  the grasp is kept; any other edit keeps the right hand (and the object) where they are;
- at the *initial* keyframe (key 0) the object stands at the scene's placement, and moving it
  would change the scene (and every variant's plan): the right hand is locked to it. A right-hand
  target or a right-arm rotation there is refused (``KeyPoseError``); move the object in the scene
  instead. Other edits keep the right hand on the object by IK.
A target out of reach, or an edit that would take a joint past the anatomy suite's range of
motion (``quality/anatomy.py``, beyond its tolerance, where it was within before) is refused with
a ``KeyPoseError`` naming the limb or joint; nothing is changed. A designer's drag in the studio
keeps the last pose that was allowed.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, cast

import numpy as np
import torch

from . import limits
from .body.skeleton import JOINT_INDEX as J
from .body.skeleton import JOINT_NAMES, NUM_BODY_JOINTS, PARENTS
from .errors import InputError
from .geometry.rotations import matrix_to_rot6d, np_axis_angle_to_matrix, np_matrix_to_axis_angle, rot6d_to_matrix
from .quality.anatomy import TOLERANCE_DEG, anatomy
from .variant import KeyPoseEdits, VariantPlan, check_keypose_edit, float32_values, keypose_edit_dict

Array = np.ndarray
KEY_NAMES = ("grasp at the initial object pose", "grasp at the final object pose")
REACH_MARGIN = 0.995      # of the limb's full length: a straight limb is as far as a target goes
LOOK_NECK_SHARE = 0.4     # of a look-at turn taken by the neck (the head takes the rest)


class KeyPoseError(InputError):
    """A key-pose edit that cannot be made (out of reach, past a joint's range, the locked grasp)."""


@dataclass(frozen=True)
class Limb:
    """A two-bone chain: root (shoulder/hip), hinge (elbow/knee), end (wrist/ankle)."""

    name: str
    root: int
    hinge: int
    end: int
    hinge_axis: tuple[float, float, float]   # the hinge's flexion axis in its parent's frame


# the anatomy suite's flexion axes (quality/anatomy.py): knee about +X, elbow about +Y
LIMBS = {
    "hand_r": Limb("right arm", J["right_shoulder"], J["right_elbow"], J["right_wrist"], (0.0, 1.0, 0.0)),
    "hand_l": Limb("left arm", J["left_shoulder"], J["left_elbow"], J["left_wrist"], (0.0, 1.0, 0.0)),
    "foot_r": Limb("right leg", J["right_hip"], J["right_knee"], J["right_ankle"], (1.0, 0.0, 0.0)),
    "foot_l": Limb("left leg", J["left_hip"], J["left_knee"], J["left_ankle"], (1.0, 0.0, 0.0)),
}
HANDLE_JOINTS = {"hand_r": J["right_wrist"], "hand_l": J["left_wrist"], "foot_r": J["right_ankle"],
                 "foot_l": J["left_ankle"], "pelvis": J["pelvis"], "look": J["head"]}
HANDLE_NAMES = {"hand_r": "right hand", "hand_l": "left hand", "foot_r": "right foot",
                "foot_l": "left foot", "pelvis": "pelvis", "look": "head look-at"}
LOOK_DISTANCE_M = 0.6     # the look-at handle sits this far in front of the head
EDITABLE_JOINTS = JOINT_NAMES[:NUM_BODY_JOINTS]   # rotation edits: pelvis .. wrists (no fingers)


def _descendants(j: int) -> set[int]:
    out = {j}
    for i in range(len(PARENTS)):
        p = i
        while p >= 0:
            if p == j:
                out.add(i)
                break
            p = PARENTS[p]
    return out


RIGHT_ARM = _descendants(J["right_collar"])
LEGS = {"foot_r": _descendants(J["right_hip"]), "foot_l": _descendants(J["left_hip"])}


# ---------------------------------------------------------------------------------- kinematics
class Keyframe:
    """One keyframe's local rotations (55, 3, 3) and root translation (3,), float64, with forward
    kinematics on the body's rest joints (55, 3)."""

    def __init__(self, rot: Array, transl: Array, rest: Array) -> None:
        self.rot, self.transl, self.rest = rot.copy(), transl.copy(), rest
        self.touched: set[int] = set()

    def fk(self) -> tuple[Array, Array]:
        """(global rotations (55, 3, 3), joint positions (55, 3)) in the world."""
        g = np.empty_like(self.rot)
        p = np.empty((len(PARENTS), 3))
        for i, par in enumerate(PARENTS):
            if par < 0:
                g[i], p[i] = self.rot[i], self.rest[i] + self.transl
            else:
                g[i] = g[par] @ self.rot[i]
                p[i] = p[par] + g[par] @ (self.rest[i] - self.rest[par])
        return g, p

    def set_global(self, j: int, g_new: Array, g: Array) -> None:
        """Give joint ``j`` the world rotation ``g_new`` (its parent's, ``g[parent]``, unchanged)."""
        par = PARENTS[j]
        self.rot[j] = g_new if par < 0 else g[par].T @ g_new
        self.touched.add(j)


def _rot_between(a: Array, b: Array) -> Array:
    """The smallest rotation taking direction ``a`` onto ``b`` (3,) -> (3, 3)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.clip(a @ b, -1, 1))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        return np_axis_angle_to_matrix(perp / np.linalg.norm(perp) * math.pi)
    return np_axis_angle_to_matrix(axis / s * math.atan2(s, c))


def solve_limb(kf: Keyframe, limb: Limb, target: Array, end_rot: Array | None = None,
               keep_world: bool = True) -> None:
    """Two-bone IK: put ``limb``'s end joint at ``target`` (3,), world. The hinge turns about its
    flexion axis only (the smaller of the two turns that give the right root-end distance), the
    root swings the limb onto the target, and the end joint keeps the world rotation ``end_rot``
    (default: the one it has; ``keep_world=False``: its local rotation, the hand turning with the
    forearm). KeyPoseError when the target is out of the limb's reach."""
    g, p = kf.fk()
    end_rot = g[limb.end].copy() if end_rot is None else end_rot
    end_local0 = kf.rot[limb.end].copy()
    a, b, c = p[limb.root], p[limb.hinge], p[limb.end]
    l1, l2 = np.linalg.norm(b - a), np.linalg.norm(c - b)
    d = float(np.linalg.norm(target - a))
    lo, hi = abs(l1 - l2) / REACH_MARGIN + 1e-4, (l1 + l2) * REACH_MARGIN
    if not lo <= d <= hi:
        raise KeyPoseError(f"the {limb.name} cannot reach that point: it is {d:.2f} m from the "
                           f"{JOINT_NAMES[limb.root].replace('_', ' ')}, the {limb.name} reaches "
                           f"{lo:.2f} to {hi:.2f} m")
    # hinge: C'(t) = B + Rot(k, t)(C - B); |C' - A|^2 = d^2 is P cos t + Q sin t = S
    k = g[PARENTS[limb.hinge]] @ np.asarray(limb.hinge_axis)
    k = k / np.linalg.norm(k)
    v, w = c - b, a - b
    big_p = w @ v - (k @ w) * (k @ v)
    big_q = w @ np.cross(k, v)
    big_s = (v @ v + w @ w - d * d) / 2 - (k @ w) * (k @ v)
    m = math.hypot(big_p, big_q)
    if m < 1e-9 or abs(big_s) > m:
        raise KeyPoseError(f"the {limb.name} cannot reach that point: its "
                           f"{JOINT_NAMES[limb.hinge].split('_')[1]} cannot bend to {d:.2f} m")
    phi = math.atan2(big_q, big_p)
    turns = [phi + math.acos(big_s / m), phi - math.acos(big_s / m)]
    turns = [(t + math.pi) % (2 * math.pi) - math.pi for t in turns]
    t = min(turns, key=abs)
    r_hinge = np_axis_angle_to_matrix(k * t)
    kf.set_global(limb.hinge, r_hinge @ g[limb.hinge], g)
    g, p = kf.fk()
    swing = _rot_between(p[limb.end] - a, target - a)
    kf.set_global(limb.root, swing @ g[limb.root], g)
    if keep_world:
        # the swivel (the limb turned about the root-target line) that keeps the end joint's
        # local rotation nearest the one it had: the hand or foot holds its world orientation
        # with the least wrist or ankle turn (no forearm twisted past its range)
        g, _ = kf.fk()
        axis = (target - a) / np.linalg.norm(target - a)
        psi = np.radians(np.arange(-90.0, 90.1, 2.5))
        rs = np_axis_angle_to_matrix(psi[:, None] * axis)                      # (S, 3, 3)
        local = np.einsum("sji,jk->sik", rs @ g[limb.hinge], end_rot)          # (S, 3, 3)
        cos = (np.einsum("sij,ij->s", local, end_local0) - 1) / 2
        best = int(np.argmax(cos - 1e-6 * np.abs(psi)))                        # ties: the least turn
        kf.set_global(limb.root, rs[best] @ g[limb.root], g)
        g, _ = kf.fk()
        kf.set_global(limb.end, end_rot, g)


def look_at(kf: Keyframe, target: Array) -> None:
    """Turn the neck and head so that the head's forward axis (+Z) points at ``target``."""
    g, p = kf.fk()
    h, n = J["head"], J["neck"]
    aim = target - p[h]
    if np.linalg.norm(aim) < 0.05:
        raise KeyPoseError("the look-at point is inside the head: place it at least 5 cm away")
    turn = _rot_between(g[h] @ np.array([0.0, 0.0, 1.0]), aim)
    aa = np_matrix_to_axis_angle(turn)
    head_goal = turn @ g[h]
    kf.set_global(n, np_axis_angle_to_matrix(aa * LOOK_NECK_SHARE) @ g[n], g)
    g, _ = kf.fk()
    kf.set_global(h, head_goal, g)


def euler_xyz_deg(r: Array) -> Array:
    """(3, 3) -> the XYZ Euler angles (deg) of R = Rx(a) Ry(b) Rz(c) (the rotation panel's)."""
    from scipy.spatial.transform import Rotation
    return Rotation.from_matrix(r).as_euler("XYZ", degrees=True)


def matrix_from_euler_xyz_deg(angles: Any) -> Array:
    from scipy.spatial.transform import Rotation
    return Rotation.from_euler("XYZ", np.asarray(angles, float), degrees=True).as_matrix()


# ---------------------------------------------------------------------------------- edits
class KeyPoseEditor:
    """Applies key-pose edits to plans on one body (its rest joints at the scene's betas)."""

    def __init__(self, body: Any, betas: Any) -> None:
        b = torch.as_tensor(betas, dtype=torch.float32).reshape(1, -1)
        with torch.no_grad():
            self.rest = body.rest_joints(b)[0].double().numpy()       # (55, 3)
        self._was: tuple[bytes, dict[str, float]] | None = None   # excess of the last base keyframe

    def keyframe(self, plan: VariantPlan, key: int) -> Keyframe:
        rot = rot6d_to_matrix(plan.grasp_pose[key].double()).numpy()
        return Keyframe(rot, plan.grasp_transl[key].double().numpy(), self.rest)

    def joints(self, plan: VariantPlan, key: int) -> Array:
        """(55, 3) world joint positions of keyframe ``key`` (where the studio draws its handles)."""
        return self.keyframe(plan, key).fk()[1]

    def handles(self, plan: VariantPlan, key: int) -> dict[str, Array]:
        """Handle name -> (3,) world position on keyframe ``key``: wrists, ankles, pelvis and the
        head's look-at point (``LOOK_DISTANCE_M`` along the head's forward axis)."""
        return self._handles_of(self.keyframe(plan, key))

    @staticmethod
    def _handles_of(kf: Keyframe) -> dict[str, Array]:
        g, p = kf.fk()
        out = {name: p[j].copy() for name, j in HANDLE_JOINTS.items()}
        out["look"] = p[J["head"]] + g[J["head"]] @ np.array([0.0, 0.0, LOOK_DISTANCE_M])
        return out

    def local_angles(self, plan: VariantPlan, key: int, joint: str) -> Array:
        """(3,) XYZ Euler degrees of ``joint``'s local rotation on keyframe ``key``."""
        return euler_xyz_deg(self.keyframe(plan, key).rot[_joint(joint)])

    def apply(self, plan: VariantPlan, edit: dict, scene: Any = None) -> VariantPlan:
        """A copy of ``plan`` with ``edit`` applied to its keyframe and recorded in
        ``plan.keypose``; ``scene`` (its object's initial position) checks that a moved final
        object pose stays within reach. KeyPoseError (nothing changed) when it cannot be made."""
        # the numbers as a file keeps them (float32): a replay from a reopened file is exact
        edit = keypose_edit_dict(check_keypose_edit(edit, "key-pose edit"))
        key, kind = edit["key"], edit["kind"]
        if kind == "hand_r" and key == 0:
            raise KeyPoseError("the right hand holds the object at its placement in the scene "
                               "on this keyframe (grasp at the initial object pose): move the "
                               "object in the scene to move this grasp, or edit the final grasp")
        kf = self.keyframe(plan, key)
        g0, p0 = kf.fk()
        self._solve(kf, edit, self._pins(kind, edit.get("joint"), key))
        g1, p1 = kf.fk()
        self._check_anatomy(plan.grasp_pose[key], kf)
        out = copy.deepcopy(plan)
        pose = out.grasp_pose.clone()
        for j in sorted(kf.touched):   # only the joints the edit moved: the others keep their bits
            pose[key, j] = matrix_to_rot6d(torch.as_tensor(kf.rot[j], dtype=torch.float64)).float()
        out.grasp_pose = pose
        if not np.array_equal(kf.transl, plan.grasp_transl[key].double().numpy()):
            out.grasp_transl = out.grasp_transl.clone()
            out.grasp_transl[key] = torch.as_tensor(kf.transl, dtype=torch.float32)
        wr = J["right_wrist"]
        if key == 1 and not (np.allclose(g1[wr], g0[wr], atol=1e-9) and np.allclose(p1[wr], p0[wr], atol=1e-9)):
            out.final_obj_pose = _carry(plan.final_obj_pose, g0[wr], p0[wr], g1[wr], p1[wr])
            if scene is not None:
                try:
                    limits.check_reach(scene.object.position, out.final_obj_pose, "the edited grasp's")
                except InputError as e:
                    raise KeyPoseError(str(e)) from None
        kp = plan.keypose or KeyPoseEdits(plan.grasp_pose.clone(), plan.grasp_transl.clone(),
                                          [float(x) for x in plan.final_obj_pose], [])
        out.keypose = KeyPoseEdits(kp.original_pose.clone(), kp.original_transl.clone(),
                                   list(kp.original_final), list(kp.edits) + [edit], kp.version)
        return out

    def _solve(self, kf: Keyframe, edit: dict, pins: list[str]) -> None:
        """Apply one checked edit to ``kf``, then hold the ``pins`` limbs where they were."""
        kind = edit["kind"]
        g0, p0 = kf.fk()
        if kind == "rotate":
            j = _joint(edit["joint"])
            kf.rot[j] = matrix_from_euler_xyz_deg(edit["angles_deg"])
            kf.touched.add(j)
        elif kind == "pelvis":
            kf.transl = kf.transl + (np.asarray(edit["target"]) - p0[J["pelvis"]])
        elif kind == "look":
            look_at(kf, np.asarray(edit["target"]))
        else:
            # the right hand carries the object and the feet stand flat: they keep their world
            # orientation; the free left hand turns with its forearm
            solve_limb(kf, LIMBS[kind], np.asarray(edit["target"], float), keep_world=kind != "hand_l")
        for limb_name in pins:   # what must stay where it was
            limb = LIMBS[limb_name]
            solve_limb(kf, limb, p0[limb.end], g0[limb.end])

    def apply_to_pose(self, pose: torch.Tensor, transl: torch.Tensor, edit: dict
                      ) -> tuple[torch.Tensor, torch.Tensor]:
        """A pose that holds no object (the start pose: pose (55, 6), transl (3,), world) with
        ``edit`` applied (its ``key`` is ignored): the feet stay planted, both hands are free.
        KeyPoseError (nothing changed) when it cannot be made."""
        edit = keypose_edit_dict(check_keypose_edit({**edit, "key": 1}, "start-pose edit"))
        kf = Keyframe(rot6d_to_matrix(pose.double()).numpy(), transl.double().numpy(), self.rest)
        self._solve(kf, edit, [p for p in self._pins(edit["kind"], edit.get("joint"), 1) if p != "hand_r"])
        self._check_anatomy(pose, kf)
        out = pose.clone()
        for j in sorted(kf.touched):
            out[j] = matrix_to_rot6d(torch.as_tensor(kf.rot[j], dtype=torch.float64)).to(pose.dtype)
        return out, torch.as_tensor(kf.transl, dtype=transl.dtype)

    def pose_handles(self, pose: torch.Tensor, transl: torch.Tensor) -> dict[str, Array]:
        """:meth:`handles` of a pose (55, 6) / (3,) that is not a plan's keyframe (the start pose)."""
        kf = Keyframe(rot6d_to_matrix(pose.double()).numpy(), transl.double().numpy(), self.rest)
        return self._handles_of(kf)

    @staticmethod
    def _pins(kind: str, joint: str | None, key: int) -> list[str]:
        """The limbs held where they are while ``kind`` is edited: the feet and the right hand,
        when the edited joint (the pelvis for a pelvis move) is above them and not in them."""
        if kind == "rotate":
            j = _joint(joint or "")
            if j in RIGHT_ARM and key == 0:
                raise KeyPoseError(f"'{joint}' moves the right hand, which holds the object at its "
                                   "placement on this keyframe (grasp at the initial object pose); "
                                   "edit the final grasp, or move the object in the scene")
        elif kind == "pelvis":
            j = J["pelvis"]
        else:
            return []   # a hand, a foot or the head moves nothing else
        out = []
        for name in ("foot_l", "foot_r", "hand_r"):
            own = RIGHT_ARM if name == "hand_r" else LEGS[name]
            if j not in own and j in _chain_to_root(LIMBS[name].end):
                out.append(name)
        return out

    def _check_anatomy(self, before6: torch.Tensor, kf: Keyframe) -> None:
        """KeyPoseError if the edit takes a joint past its range (beyond the suite's tolerance)
        where it was within it (or further where it was already past it)."""
        rest = self.rest
        key = before6.numpy().tobytes()
        if self._was is None or self._was[0] != key:   # a drag's moves all start from one keyframe
            self._was = (key, _excess(rot6d_to_matrix(before6.double()).numpy(), rest))
        was = self._was[1]
        now = _excess(kf.rot, rest)
        for joint, ex in now.items():
            if ex > TOLERANCE_DEG and ex > was.get(joint, 0.0) + 0.5:
                raise KeyPoseError(f"that pose takes the {joint.replace('_', ' ')} {ex:.0f} deg past "
                                   f"its range of motion (the quality suite allows "
                                   f"{TOLERANCE_DEG:.0f}); try a nearer target")

    def replay(self, plan: VariantPlan, scene: Any = None) -> VariantPlan:
        """The plan's originals with its recorded edits applied again, in order (a check)."""
        if plan.keypose is None:
            return copy.deepcopy(plan)
        base = reset(plan)
        for e in plan.keypose.edits:
            base = self.apply(base, e, scene)
        return base


def _chain_to_root(j: int) -> set[int]:
    out = set()
    while j >= 0:
        out.add(j)
        j = PARENTS[j]
    return out


def reset(plan: VariantPlan) -> VariantPlan:
    """A copy of ``plan`` with its key poses as the refinement made them (no edits)."""
    out = copy.deepcopy(plan)
    if plan.keypose is not None:
        kp = plan.keypose
        out.grasp_pose, out.grasp_transl = kp.original_pose.clone(), kp.original_transl.clone()
        out.final_obj_pose = list(kp.original_final)
        out.keypose = None
    return out


def _joint(name: str) -> int:
    if name not in EDITABLE_JOINTS:
        raise KeyPoseError(f"'{name}' is not a joint that can be rotated; pick one of "
                           f"{', '.join(EDITABLE_JOINTS)}")
    return J[name]


def _excess(rot: Array, rest: Array) -> dict[str, float]:
    """Joint -> degrees past its range of motion (0 within) of one pose's local rotations (55, 3, 3)."""
    k = cast(Any, SimpleNamespace(local_rot=rot[None]))
    res = anatomy(k, rest, tol=0.0)
    return {j: float(w["excess_deg"]) for j, w in res["worst"].items()}


def _carry(final: list[float], g0: Array, p0: Array, g1: Array, p1: Array) -> list[float]:
    """The final object pose (x y z rx ry rz) carried by the hand's move from (g0, p0) to (g1, p1)."""
    r_obj = np_axis_angle_to_matrix(np.asarray(final[3:], float))
    t_obj = np.asarray(final[:3], float)
    delta = g1 @ g0.T
    t_new = delta @ (t_obj - p0) + p1
    r_new = delta @ r_obj
    return float32_values(np.concatenate([t_new, np_matrix_to_axis_angle(r_new)]))

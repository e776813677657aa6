"""Anatomy: each joint's rotation as anatomical angles, against published adult ranges of motion.

Every local rotation is relative to the parent in the rest (T-pose) frame, where the body's axes are
+X = body's left, +Y = up, +Z = forward. A joint's rotation R is decomposed as Cardan angles about a
joint frame P = [e1 e2 e3] (ISB-style order: flexion about e1, then ab/adduction about the floating
e2, then axial rotation about the long axis e3): P^T R P = Rx(a) Ry(b) Rz(c).
The sign of each angle was checked on the bundled body by posing one joint at a time and watching
the child joint move (tests/test_quality_anatomy.py repeats it):
- hip, knee, ankle, toes, trunk, neck: e1 = +X, e2 = +Z, e3 = -Y. Rotation about +X moves the knee
  back (hip extension), the ankle back (knee flexion), the toes down (plantarflexion), the torso
  forward (trunk/neck flexion); about +Z the left knee goes out (left abduction, right adduction);
  about -Y the left toes turn in (left internal rotation; right: external). About +Z the left sole
  turns out (eversion).
- elbow: e1 = +Y, e2 = +Z, e3 = +X: the left wrist moves back about +Y (left flexion is -Y, right
  +Y); the forearm twist about +X turns the thumb down from the palm-down T-pose (pronation, both).
- wrist: e1 = -X (the twist first: the forearm's rotation is proximal to the carpal joints, and the
  SMPL-X wrist joint carries part of it), e2 = +Z, e3 = +Y: about +Z the left hand goes up
  (extension; palms face down in the T-pose) and the right hand down (flexion); about +Y the left
  hand turns back (ulnar).
- fingers, thumb MCP/IP: e3 = the bone's rest direction d, e1 = d x palm normal (-Y), so flexion
  (+a) curls the tip toward the palm; thumb CMC: the total rotation angle only.
- shoulder (collar and shoulder joints together, as the published shoulder ranges are for the whole
  shoulder complex): the humerus direction u in the thorax frame gives the elevation from hanging at
  the side (acos(-u_y)), the extension behind the frontal plane (asin(-u_z)); the twist of the
  rotation about its rest long axis gives internal (+) / external rotation.
Forearm pronation/supination is the elbow's and the wrist's twist together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..body.skeleton import JOINT_INDEX as J
from .kinematics import TakeKinematics

Array = np.ndarray
AAOS = ("American Academy of Orthopaedic Surgeons, Joint Motion: Method of Measuring and Recording "
        "(1965), body joints")
AAOS_HAND = "AAOS (1965) hand and foot table (finger, thumb and toe joints)"
STATED = ("stated tolerance: no published active range (a hinge does not move this way); allows "
          "soft-tissue give and the fixed joint axes of our body")
# A pose counts as an anatomical defect when it passes a limit by more than this: the published
# norms themselves differ by 5-20 deg between sources (e.g. neck extension 45-60, neck
# rotation 60-80, knee hyperextension 5-10), so a smaller excess is within normal people.
TOLERANCE_DEG = 10.0

_X, _Y, _Z = np.eye(3)
LEG = np.stack([_X, _Z, -_Y], 1)      # columns e1, e2, e3
ELBOW = np.stack([_Y, _Z, _X], 1)
WRIST = np.stack([-_X, _Z, _Y], 1)


@dataclass(frozen=True)
class Channel:
    """One anatomical angle: ``sign * cardan[axis]`` (deg), with a limit each way."""

    axis: int                 # 0 = about e1, 1 = e2, 2 = e3
    sign: float
    pos: tuple[str, float]    # name and limit of the positive direction
    neg: tuple[str, float]
    source: str = AAOS


@dataclass(frozen=True)
class JointSpec:
    name: str
    joints: tuple[int, ...]   # local rotations composed in this order (parent first)
    frame: Array | None       # (3, 3) joint frame; None: derived from the rest bone (fingers)
    channels: tuple[Channel, ...]


def _side(s: str) -> float:
    return 1.0 if s == "left" else -1.0


def joint_specs() -> list[JointSpec]:
    """The range-of-motion table (limits in degrees; sources per channel)."""
    specs: list[JointSpec] = []
    for s in ("left", "right"):
        m = _side(s)
        specs += [
            JointSpec(f"{s}_hip", (J[f"{s}_hip"],), LEG, (
                Channel(0, -1, ("flexion", 120), ("extension", 30)),
                Channel(1, m, ("abduction", 45), ("adduction", 30)),
                Channel(2, m, ("internal rotation", 45), ("external rotation", 45)))),
            JointSpec(f"{s}_knee", (J[f"{s}_knee"],), LEG, (
                # extension 0, hyperextension < ~5-10 in the published norms: the upper bound
                Channel(0, 1, ("flexion", 135), ("hyperextension", 10)),
                Channel(1, 1, ("sideways (varus)", 10), ("sideways (valgus)", 10), STATED),
                Channel(2, 1, ("axial rotation", 30), ("axial rotation", 30), STATED))),
            JointSpec(f"{s}_ankle", (J[f"{s}_ankle"],), LEG, (
                Channel(0, 1, ("plantarflexion", 50), ("dorsiflexion", 20)),
                Channel(1, -m, ("inversion", 35), ("eversion", 15)),
                Channel(2, 1, ("toe-in/out", 30), ("toe-in/out", 30), STATED))),
            JointSpec(f"{s}_toes", (J[f"{s}_foot"],), LEG, (
                Channel(0, 1, ("flexion", 45), ("extension", 70), AAOS_HAND),
                Channel(1, 1, ("sideways", 20), ("sideways", 20), STATED),
                Channel(2, 1, ("axial", 20), ("axial", 20), STATED))),
            JointSpec(f"{s}_elbow", (J[f"{s}_elbow"],), ELBOW, (
                # elbow extension 0 (AAOS); hyperextension held to the knee's 10
                Channel(0, -m, ("flexion", 150), ("hyperextension", 10)),
                Channel(1, 1, ("sideways", 15), ("sideways", 15), STATED))),
            JointSpec(f"{s}_wrist", (J[f"{s}_wrist"],), WRIST, (
                Channel(1, -m, ("flexion", 80), ("extension", 70)),
                Channel(2, -m, ("radial deviation", 20), ("ulnar deviation", 30)))),
        ]
        for f in ("index", "middle", "ring", "pinky"):
            specs += [
                JointSpec(f"{s}_{f}1", (J[f"{s}_{f}1"],), None, (
                    Channel(0, 1, ("flexion", 90), ("hyperextension", 45), AAOS_HAND),
                    Channel(1, 1, ("abduction", 20), ("adduction", 20), STATED),
                    Channel(2, 1, ("twist", 15), ("twist", 15), STATED))),
                JointSpec(f"{s}_{f}2", (J[f"{s}_{f}2"],), None, (
                    Channel(0, 1, ("flexion", 100), ("hyperextension", 10), AAOS_HAND),
                    Channel(1, 1, ("sideways", 10), ("sideways", 10), STATED),
                    Channel(2, 1, ("twist", 15), ("twist", 15), STATED))),
                JointSpec(f"{s}_{f}3", (J[f"{s}_{f}3"],), None, (
                    Channel(0, 1, ("flexion", 90), ("hyperextension", 10), AAOS_HAND),
                    Channel(1, 1, ("sideways", 10), ("sideways", 10), STATED),
                    Channel(2, 1, ("twist", 15), ("twist", 15), STATED))),
            ]
        specs += [
            JointSpec(f"{s}_thumb2", (J[f"{s}_thumb2"],), None, (
                Channel(0, 1, ("flexion", 50), ("hyperextension", 10), AAOS_HAND),
                Channel(1, 1, ("sideways", 15), ("sideways", 15), STATED),
                Channel(2, 1, ("twist", 20), ("twist", 20), STATED))),
            JointSpec(f"{s}_thumb3", (J[f"{s}_thumb3"],), None, (
                Channel(0, 1, ("flexion", 80), ("hyperextension", 20), AAOS_HAND),
                Channel(1, 1, ("sideways", 10), ("sideways", 10), STATED),
                Channel(2, 1, ("twist", 15), ("twist", 15), STATED))),
        ]
    specs += [
        JointSpec("trunk", (J["spine1"], J["spine2"], J["spine3"]), LEG, (
            Channel(0, 1, ("flexion", 80), ("extension", 25)),
            Channel(1, 1, ("lateral bending", 35), ("lateral bending", 35)),
            Channel(2, 1, ("rotation", 45), ("rotation", 45)))),
        JointSpec("neck", (J["neck"], J["head"]), LEG, (
            # the upper ends of the published ranges (extension 45-60, rotation 60-80)
            Channel(0, 1, ("flexion", 45), ("extension", 60)),
            Channel(1, 1, ("lateral bending", 45), ("lateral bending", 45)),
            Channel(2, 1, ("rotation", 80), ("rotation", 80)))),
    ]
    return specs


# thumb CMC: total rotation; the largest CMC range (palmar abduction 70, AAOS) bounds it
THUMB_CMC_DEG = 70.0
SHOULDER = {"extension": 60.0, "internal rotation": 70.0, "external rotation": 90.0}
FOREARM = {"pronation": 80.0, "supination": 80.0}


def cardan(r: Array, frame: Array) -> Array:
    """(..., 3, 3) rotations, (3, 3) or (..., 3, 3) frame -> (..., 3) angles (deg), XYZ order."""
    q = np.swapaxes(frame, -1, -2) @ r @ frame
    b = np.arcsin(np.clip(q[..., 0, 2], -1.0, 1.0))
    a = np.arctan2(-q[..., 1, 2], q[..., 2, 2])
    c = np.arctan2(-q[..., 0, 1], q[..., 0, 0])
    return np.rad2deg(np.stack([a, b, c], -1))


def twist_deg(r: Array, axis: Array) -> Array:
    """(..., 3, 3) -> (...,) twist angle (deg) of the swing-twist split about ``axis`` (unit)."""
    from ..geometry.rotations import matrix_to_quaternion
    q = matrix_to_quaternion(torch.as_tensor(r)).numpy()                     # (..., 4) xyzw, w >= 0
    ang = 2 * np.arctan2(q[..., :3] @ axis, q[..., 3])
    return np.rad2deg((ang + np.pi) % (2 * np.pi) - np.pi)


def finger_frame(rest_joints: Array, j: int) -> Array:
    """(3, 3) joint frame of a finger joint from the rest skeleton: e3 along the bone, e1 the hinge."""
    from ..body.skeleton import PARENTS
    children = [c for c, p in enumerate(PARENTS) if p == j]
    d = rest_joints[children[0]] - rest_joints[j] if children else rest_joints[j] - rest_joints[PARENTS[j]]
    e3 = d / np.linalg.norm(d)
    e1 = np.cross(e3, -_Y)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(e3, e1), e3], 1)


def humerus_angles(k: TakeKinematics, side: str) -> dict[str, Array]:
    """Elevation from the side, extension, internal rotation of one arm (deg), each (T,)."""
    r = k.local_rot[:, J[f"{side}_collar"]] @ k.local_rot[:, J[f"{side}_shoulder"]]  # thorax frame
    u = r @ (_side(side) * _X)                                                       # (T, 3)
    return {"elevation": np.rad2deg(np.arccos(np.clip(-u[:, 1], -1, 1))),
            "extension": np.rad2deg(np.arcsin(np.clip(-u[:, 2], 0, 1))),
            "internal rotation": twist_deg(r, _X)}


def joint_angles(k: TakeKinematics, rest_joints: Array,
                 only: tuple[str, ...] | None = None) -> dict[str, dict[str, Array]]:
    """Every joint of the table (or those named in ``only``) as {channel name: (T,) signed angle
    (deg)} (positive direction)."""
    out: dict[str, dict[str, Array]] = {}
    for spec in joint_specs():
        if only is not None and spec.name not in only:
            continue
        r = k.local_rot[:, spec.joints[0]]
        for j in spec.joints[1:]:
            r = r @ k.local_rot[:, j]
        frame = spec.frame if spec.frame is not None else finger_frame(rest_joints, spec.joints[0])
        ang = cardan(r, frame)
        out[spec.name] = {f"{c.pos[0]}|{c.neg[0]}": c.sign * ang[:, c.axis] for c in spec.channels}
    for s in ("left", "right"):
        if only is not None and not any(n.startswith(s + "_") for n in only):
            continue
        h = humerus_angles(k, s)
        out[f"{s}_shoulder"] = {"extension|-": h["extension"],
                                "internal rotation|external rotation": h["internal rotation"],
                                "elevation|-": h["elevation"]}
        pron = cardan(k.local_rot[:, J[f"{s}_elbow"]], ELBOW)[:, 2] \
            - cardan(k.local_rot[:, J[f"{s}_wrist"]], WRIST)[:, 0]
        # the same hand orientation either way round: count the smaller turn
        out[f"{s}_forearm"] = {"pronation|supination": (pron + 180.0) % 360.0 - 180.0}
        cmc = k.local_rot[:, J[f"{s}_thumb1"]]
        tr = np.clip((np.trace(cmc, axis1=-2, axis2=-1) - 1) / 2, -1, 1)
        out[f"{s}_thumb1"] = {"total rotation|-": np.rad2deg(np.arccos(tr))}
    return out


def _limits() -> dict[str, dict[str, tuple[float, float, str]]]:
    """joint -> channel key -> (positive limit, negative limit, source)."""
    lim: dict[str, dict[str, tuple[float, float, str]]] = {}
    for spec in joint_specs():
        lim[spec.name] = {f"{c.pos[0]}|{c.neg[0]}": (c.pos[1], c.neg[1], c.source) for c in spec.channels}
    for s in ("left", "right"):
        lim[f"{s}_shoulder"] = {
            "extension|-": (SHOULDER["extension"], np.inf, AAOS),
            "internal rotation|external rotation": (SHOULDER["internal rotation"],
                                                    SHOULDER["external rotation"], AAOS),
            "elevation|-": (180.0, np.inf, AAOS)}
        lim[f"{s}_forearm"] = {"pronation|supination": (FOREARM["pronation"], FOREARM["supination"], AAOS)}
        lim[f"{s}_thumb1"] = {"total rotation|-": (THUMB_CMC_DEG, np.inf, AAOS_HAND)}
    return lim


def pose_excess(local_rot: Array, rest_joints: Array, joints: tuple[str, ...]) -> Array:
    """(K, 55, 3, 3) local rotations of K poses -> (K,) sum of squared range-of-motion excesses
    (deg^2, no tolerance) over the channels of ``joints`` (names of :func:`joint_angles`): a cost
    for choosing among candidate poses (``optim.carry``)."""
    from types import SimpleNamespace
    k = SimpleNamespace(local_rot=local_rot)            # joint_angles reads only the local rotations
    angles, limits = joint_angles(k, rest_joints, joints), _limits()  # type: ignore[arg-type]
    total = np.zeros(local_rot.shape[0])
    for joint in joints:
        for key, a in angles[joint].items():
            pos, neg, _ = limits[joint][key]
            total += np.maximum(_excess(a, pos, neg), 0.0) ** 2
    return total


def _excess(a: Array, pos: float, neg: float) -> Array:
    """How far signed angles pass their limits (deg; negative: within by that much)."""
    return np.maximum(a - pos, -a - neg)


def anatomy(k: TakeKinematics, rest_joints: Array, tol: float = TOLERANCE_DEG) -> dict:
    """Range-of-motion excesses: count, worst per joint and overall, hinge hyperextension/sideways."""
    angles = joint_angles(k, rest_joints)
    limits = _limits()
    worst: dict[str, dict] = {}
    count = 0
    frames: set[int] = set()
    for joint, chans in angles.items():
        for key, a in chans.items():
            pos, neg, _ = limits[joint][key]
            p, n = key.split("|")
            excess = _excess(a, pos, neg)                                        # (T,) deg
            over = excess > tol
            count += int(over.sum())
            frames.update(np.flatnonzero(over).tolist())
            f = int(excess.argmax())
            if excess[f] > worst.get(joint, {}).get("excess_deg", 0.0):
                worst[joint] = {"excess_deg": round(float(excess[f]), 1), "frame": f,
                                "motion": p if a[f] >= 0 else n, "angle_deg": round(float(abs(a[f])), 1),
                                "limit_deg": pos if a[f] >= 0 else neg}
    top = max(worst.items(), key=lambda kv: kv[1]["excess_deg"], default=(None, {"excess_deg": 0.0}))

    def peak(joint: str, key: str, sign: float) -> float:
        return round(float(max(0.0, (sign * angles[joint][key]).max())), 1)

    hinge = {}
    for s in ("left", "right"):
        hinge[f"{s}_knee"] = {"hyperextension_deg": peak(f"{s}_knee", "flexion|hyperextension", -1),
                              "sideways_deg": round(float(np.abs(angles[f"{s}_knee"]
                                                    ["sideways (varus)|sideways (valgus)"]).max()), 1)}
        hinge[f"{s}_elbow"] = {"hyperextension_deg": peak(f"{s}_elbow", "flexion|hyperextension", -1),
                               "sideways_deg": round(float(np.abs(angles[f"{s}_elbow"]
                                                     ["sideways|sideways"]).max()), 1)}
    return {"tolerance_deg": tol, "violations": count, "frames": sorted(frames),
            "worst_joint": top[0], "worst_excess_deg": top[1]["excess_deg"],
            "worst": dict(sorted(worst.items(), key=lambda kv: -kv[1]["excess_deg"])),
            "hinges": hinge, "pass": count == 0}


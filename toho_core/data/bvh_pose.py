"""BVH motion files as poses on our 55-joint skeleton (a start pose from an imported motion, #18).

``read_bvh`` parses the HIERARCHY (ROOT/JOINT/End Site, OFFSET, CHANNELS) and the MOTION block.
``bvh_pose`` maps one frame onto the SMPL-X joints:

- names: our own joint names first (the files ``toho export --format bvh`` writes), else the usual
  aliases of Mixamo, CMU/ASF and Unreal rigs (``mixamorig:LeftUpLeg``, ``lfemur``, ``thigh_l``...),
  compared without case, prefixes (``mixamorig:``, ``Bip01``) and punctuation. The body's main
  joints must all be found (:data:`REQUIRED`); fingers, toes, collars and extra spine joints are
  optional (a missing one keeps the rest rotation: its parent's rotation carries on).
- axes: the rig's own up (head above pelvis) and left (left hip minus right hip) in its rest pose,
  each snapped to the nearest coordinate axis, turned onto ours (+Y up, +X left, +Z forward), so
  Z-up and -Z-facing files come in upright.
- rest pose: a joint's world rotation is the file's times the turn taking our rest bone onto the
  file's rest bone (joint to its mapped child), so a T-pose file maps exactly and an A-pose or CMU
  rest maps by bone directions.

Local rotation of a joint: the product of its rotation channels in the listed order (applied to
column vectors), degrees. Every failure is an InputError naming the file and what was wrong.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..body.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_BODY_JOINTS, PARENTS
from ..errors import InputError
from ..geometry.rotations import rot_axis

Array = np.ndarray
MAX_BVH_BYTES = 256 * 2 ** 20
MAX_BVH_FRAMES = 100_000
REQUIRED = ("pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
            "spine1", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
            "left_wrist", "right_wrist")
# our joint -> aliases (normalised: lower case, letters and digits only; 'l'/'r' side forms expanded)
_SIDED = {
    "hip": ("upleg", "thigh", "femur", "hip", "upperleg"),
    "knee": ("leg", "shin", "tibia", "knee", "calf", "lowerleg"),
    "ankle": ("foot", "ankle"),
    "foot": ("toebase", "toe", "toes", "ball"),
    "collar": ("clavicle", "collar", "shoulder"),
    "shoulder": ("arm", "humerus", "upperarm", "shoulder"),
    "elbow": ("forearm", "radius", "lowerarm", "elbow"),
    "wrist": ("wrist", "hand"),
}
_CENTRE = {
    "pelvis": ("hips", "pelvis", "hip", "root"),
    "spine1": ("spine", "lowerback", "spine01", "abdomen", "spinelower"),
    "spine2": ("spine1", "spine02", "upperback", "chest", "spinemid"),
    "spine3": ("spine2", "spine03", "thorax", "upperchest", "chest2", "spineupper"),
    "neck": ("neck", "neck01", "neck1", "lowerneck"),
    "head": ("head",),
}
_MAIN_CHILD = {"pelvis": "spine1", "spine1": "neck", "spine2": "neck", "spine3": "neck", "neck": "head",
               "left_hip": "left_knee", "left_knee": "left_ankle", "left_ankle": "left_foot",
               "left_collar": "left_shoulder", "left_shoulder": "left_elbow",
               "left_elbow": "left_wrist", "left_wrist": "left_middle1"}
_MAIN_CHILD.update({k.replace("left", "right"): v.replace("left", "right")
                    for k, v in _MAIN_CHILD.items() if k.startswith("left")})


@dataclass
class BvhMotion:
    """A parsed BVH: per joint name, parent index (-1 root), rest offset (3,), channel names; the
    motion (F, C) in the file's units and degrees, frame time (s)."""

    path: str
    names: list[str]
    parents: list[int]
    offsets: Array
    channels: list[list[str]]
    motion: Array
    frame_time: float

    @property
    def n_frames(self) -> int:
        return int(self.motion.shape[0])


def read_bvh(path: str | os.PathLike) -> BvhMotion:
    """Parse ``path``; InputError (naming the file and the line) for anything not BVH."""
    from ..io_utils import read_text
    p = Path(path)
    tok = read_text(p, MAX_BVH_BYTES, "BVH").split()
    if not tok or tok[0].upper() != "HIERARCHY":
        raise InputError(f"{p}: not a BVH file (it must start with HIERARCHY)")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    stack: list[int] = []
    i, pending, in_end = 1, -1, 0

    def num(k: int) -> float:
        try:
            v = float(tok[k])
        except (ValueError, IndexError) as e:
            raise InputError(f"{p}: expected a number after {' '.join(tok[max(k - 3, 0):k])!r}") from e
        if not np.isfinite(v):
            raise InputError(f"{p}: non-finite number in the hierarchy")
        return v
    while i < len(tok):
        t = tok[i].upper()
        if t in ("ROOT", "JOINT"):
            if i + 1 >= len(tok):
                raise InputError(f"{p}: {t} without a name")
            if t == "ROOT" and names:
                raise InputError(f"{p}: more than one ROOT (one skeleton expected)")
            names.append(tok[i + 1])
            parents.append(stack[-1] if stack else -1)
            offsets.append([0.0, 0.0, 0.0])
            channels.append([])
            pending = len(names) - 1
            i += 2
        elif t == "END":
            in_end, pending = in_end + 1, -2
            i += 2
        elif t == "{":
            if pending == -1:
                raise InputError(f"{p}: '{{' without a joint")
            stack.append(pending if pending >= 0 else -2)
            pending = -1
            i += 1
        elif t == "}":
            if not stack:
                raise InputError(f"{p}: unbalanced '}}' in the hierarchy")
            stack.pop()
            i += 1
            if not stack:
                break
        elif t == "OFFSET":
            vals = [num(i + 1), num(i + 2), num(i + 3)]
            if stack and stack[-1] >= 0:
                offsets[stack[-1]] = vals
            i += 4
        elif t == "CHANNELS":
            n = int(num(i + 1))
            if not stack or stack[-1] < 0 or not 0 <= n <= 6:
                raise InputError(f"{p}: CHANNELS outside a joint or with {n} channels")
            ch = [c.lower() for c in tok[i + 2:i + 2 + n]]
            ok = {"xposition", "yposition", "zposition", "xrotation", "yrotation", "zrotation"}
            if len(ch) != n or not set(ch) <= ok:
                raise InputError(f"{p}: unknown channels {tok[i + 2:i + 2 + n]} (expected X/Y/Z "
                                 "position/rotation)")
            channels[stack[-1]] = ch
            i += 2 + n
        else:
            raise InputError(f"{p}: unexpected {tok[i]!r} in the hierarchy")
    if not names or stack:
        raise InputError(f"{p}: the hierarchy has no joints or is not closed")
    rest = tok[i:]
    if len(rest) < 5 or rest[0].upper() != "MOTION" or rest[1].lower() != "frames:" \
            or rest[3].lower() != "frame" or rest[4].lower() != "time:":
        raise InputError(f"{p}: no MOTION block (MOTION / Frames: N / Frame Time: dt)")
    try:
        n_frames, dt = int(rest[2]), float(rest[5])
        values = np.array(rest[6:], dtype=np.float64)
    except (ValueError, IndexError) as e:
        raise InputError(f"{p}: the MOTION block holds something that is not a number") from e
    n_ch = sum(len(c) for c in channels)
    if not 1 <= n_frames <= MAX_BVH_FRAMES or not (np.isfinite(dt) and dt > 0):
        raise InputError(f"{p}: {n_frames} frames at frame time {dt}: expected 1..{MAX_BVH_FRAMES} "
                         "frames and a positive frame time")
    if values.size != n_frames * n_ch or not np.isfinite(values).all():
        raise InputError(f"{p}: the MOTION block has {values.size} finite numbers, expected "
                         f"{n_frames} frames x {n_ch} channels = {n_frames * n_ch}")
    return BvhMotion(str(p), names, parents, np.array(offsets, dtype=np.float64), channels,
                     values.reshape(n_frames, n_ch), dt)


def _norm(name: str) -> str:
    n = name.split(":")[-1].split("|")[-1].lower()
    n = re.sub(r"^(bip0?1|mixamorig|b_|def_|cc_base_)", "", n)
    return re.sub(r"[^a-z0-9]", "", n)


def _side_forms(side: str, part: str) -> set[str]:
    s = side[0]
    return {f"{side}{part}", f"{s}{part}", f"{part}{s}", f"{part}{side}"}


def map_joints(names: list[str]) -> dict[str, int]:
    """Our joint name -> index in ``names`` (exact names first, then aliases)."""
    exact = {n: i for i, n in enumerate(names) if n in JOINT_INDEX}
    if all(r in exact for r in REQUIRED):
        return exact
    norm: dict[str, int] = {}
    for i, n in enumerate(names):
        norm.setdefault(_norm(n), i)
    out: dict[str, int] = {}
    for ours, aliases in _CENTRE.items():
        hit = next((norm[a] for a in aliases if a in norm and norm[a] not in out.values()), None)
        if hit is not None:
            out[ours] = hit
    for side in ("left", "right"):
        for part, aliases in _SIDED.items():
            for a in aliases:
                hit = next((norm[f] for f in _side_forms(side, a) if f in norm), None)
                if hit is not None and hit not in out.values():
                    out[f"{side}_{part}"] = hit
                    break
        for f in ("index", "middle", "ring", "pinky", "thumb"):
            for k in (1, 2, 3):
                hit = next((norm[x] for x in _side_forms(side, f"hand{f}{k}") | _side_forms(side, f"{f}{k}")
                            if x in norm), None)
                if hit is not None and hit not in out.values():
                    out[f"{side}_{f}{k}"] = hit
    return out


def _local_rotations(m: BvhMotion, frame: int) -> tuple[Array, Array]:
    """(J, 3, 3) local rotations and (3,) root position of one frame."""
    row = m.motion[frame]
    rots = np.tile(np.eye(3), (len(m.names), 1, 1))
    root = m.offsets[0].copy()
    k = 0
    for j, ch in enumerate(m.channels):
        r = np.eye(3)
        pos = np.zeros(3)
        for c in ch:
            v = row[k]
            k += 1
            axis = "xyz".index(c[0])
            if c.endswith("rotation"):
                r = r @ rot_axis(np.eye(3)[axis], np.radians(v))
            else:
                pos[axis] = v
        rots[j] = r
        if j == 0 and any(c.endswith("position") for c in ch):
            root = pos
    return rots, root


def _world(m: BvhMotion, local: Array, root: Array) -> tuple[Array, Array, Array]:
    """World rotations (J, 3, 3), rest-pose positions (J, 3) (root at the origin) and posed
    positions (J, 3) (root at ``root``)."""
    g = np.empty_like(local)
    rest = np.zeros((len(m.names), 3))
    posed = np.zeros((len(m.names), 3))
    for j, p in enumerate(m.parents):
        if p < 0:
            g[j], posed[j] = local[j], root
        else:
            g[j] = g[p] @ local[j]
            rest[j] = rest[p] + m.offsets[j]
            posed[j] = posed[p] + g[p] @ m.offsets[j]
    return g, rest, posed


def _axis(v: Array) -> Array:
    """The signed coordinate axis nearest to ``v``."""
    out = np.zeros(3)
    k = int(np.argmax(np.abs(v)))
    out[k] = np.sign(v[k])
    return out


def _turn(a: Array, b: Array) -> Array:
    """The smallest rotation taking direction ``a`` onto ``b`` (both (3,))."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), float(a @ b)
    s = float(np.linalg.norm(v))
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        return rot_axis(perp / np.linalg.norm(perp), np.pi)
    return rot_axis(v / s, float(np.arctan2(s, c)))


def bvh_pose(m: BvhMotion, frame: int, rest_joints: Array) -> tuple[Array, Array]:
    """Frame ``frame`` of ``m`` on our skeleton with rest joints (55, 3) -> local rotations
    (55, 3, 3) and the world pelvis position (3,) in metres, +Y up (before any floor placement)."""
    jm = map_joints(m.names)
    missing = [r for r in REQUIRED if r not in jm]
    if missing:
        raise InputError(f"{m.path}: cannot map its joints onto the SMPL-X skeleton: nothing for "
                         f"{', '.join(missing)} (its joints: {', '.join(m.names[:40])}"
                         f"{' ...' if len(m.names) > 40 else ''})")
    local, root = _local_rotations(m, frame)
    g_bvh, rest, posed = _world(m, local, root)
    up = rest[jm["head"]] - rest[jm["pelvis"]]
    left = rest[jm["left_hip"]] - rest[jm["right_hip"]]
    left = left - (left @ up) / (up @ up) * up
    if np.linalg.norm(up) < 1e-9 or np.linalg.norm(left) < 1e-9:
        raise InputError(f"{m.path}: its rest pose has the head on the pelvis or the hips on one "
                         "spot: cannot tell up from left")
    # snapped to the nearest axes: rigs are Y- or Z-up facing along an axis, and a rest pose's head
    # is not exactly above its pelvis (ours leans 2-3 deg), which must not tilt the whole motion
    u, lft = _axis(up), _axis(left)
    if abs(float(u @ lft)) > 0.5:
        raise InputError(f"{m.path}: its rest pose's up (pelvis to head) and left (right hip to "
                         "left hip) are the same axis: cannot tell how it stands")
    frame_in = np.stack([lft, u, np.cross(lft, u)], 1)           # columns: file's left, up, forward
    c = frame_in.T                                               # file -> ours (+X left, +Y up, +Z fwd)
    leg_file = np.linalg.norm(rest[jm["left_knee"]] - rest[jm["left_hip"]]) \
        + np.linalg.norm(rest[jm["left_ankle"]] - rest[jm["left_knee"]])
    leg_ours = np.linalg.norm(rest_joints[JOINT_INDEX["left_knee"]] - rest_joints[JOINT_INDEX["left_hip"]]) \
        + np.linalg.norm(rest_joints[JOINT_INDEX["left_ankle"]] - rest_joints[JOINT_INDEX["left_knee"]])
    scale = leg_ours / max(leg_file, 1e-9)
    g_ours = np.tile(np.eye(3), (55, 1, 1))
    align = np.tile(np.eye(3), (55, 1, 1))
    for j, name in enumerate(JOINT_NAMES):
        p = PARENTS[j]
        if name not in jm:
            g_ours[j] = g_ours[p] if p >= 0 else np.eye(3)
            align[j] = align[p] if p >= 0 else np.eye(3)
            continue
        child = _MAIN_CHILD.get(name)
        if child is not None and child not in jm and name == "pelvis":
            child = None
        if child is not None and child in jm:
            d_file = c @ (rest[jm[child]] - rest[jm[name]])
            d_ours = rest_joints[JOINT_INDEX[child]] - rest_joints[j]
            align[j] = _turn(d_ours, d_file) if np.linalg.norm(d_file) > 1e-9 else np.eye(3)
        elif p >= 0:
            align[j] = align[p]
        g_ours[j] = c @ g_bvh[jm[name]] @ c.T @ align[j]
    local_ours = np.empty_like(g_ours)
    for j in range(55):
        p = PARENTS[j]
        local_ours[j] = g_ours[j] if p < 0 else g_ours[p].T @ g_ours[j]
    return local_ours, scale * (c @ posed[jm["pelvis"]])


__all__ = ["NUM_BODY_JOINTS", "REQUIRED", "BvhMotion", "bvh_pose", "map_joints", "read_bvh"]

"""A tiny SMPL-X-layout body made in code (boxes along the bones), so unit tests run in milliseconds.

Same 55 joints, kinematic tree, 10 shape coefficients and 99 named markers as every other body; a few
hundred vertices. Not for looking at: for testing code that must work on any SMPL-X-layout body.
"""

from __future__ import annotations

import numpy as np

from .data import NUM_BETAS, BodyData
from .markers import MARKER_ANCHORS, marker_names
from .skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS

# Offsets from the parent joint in an SMPL-X-like T-pose (m; +X body-left, +Y up, +Z forward).
_LEFT_OFFSETS = {
    "left_hip": (0.06, -0.09, 0.0), "left_knee": (0.04, -0.38, 0.0), "left_ankle": (-0.01, -0.40, -0.04),
    "left_foot": (0.02, -0.05, 0.12), "left_collar": (0.08, 0.11, 0.0), "left_shoulder": (0.12, 0.03, -0.01),
    "left_elbow": (0.26, 0.0, 0.0), "left_wrist": (0.25, 0.0, 0.0), "left_eye_smplhf": (0.03, 0.06, 0.08),
    "left_index1": (0.09, -0.005, 0.025), "left_middle1": (0.095, 0.0, 0.005),
    "left_pinky1": (0.075, -0.01, -0.04), "left_ring1": (0.085, -0.005, -0.02),
    "left_thumb1": (0.025, -0.015, 0.03), "left_thumb2": (0.03, -0.005, 0.025),
    "left_thumb3": (0.025, 0.0, 0.02),
}
for _f in ("index", "middle", "pinky", "ring"):
    _LEFT_OFFSETS[f"left_{_f}2"] = (0.035, 0.0, 0.0)
    _LEFT_OFFSETS[f"left_{_f}3"] = (0.025, 0.0, 0.0)
_CENTRE_OFFSETS = {
    "pelvis": (0.0, 0.95, 0.0), "spine1": (0.0, 0.11, -0.02), "spine2": (0.0, 0.13, 0.0),
    "spine3": (0.0, 0.05, 0.02), "neck": (0.0, 0.22, -0.03), "head": (0.0, 0.09, 0.05),
    "jaw": (0.0, -0.01, 0.05),
}


def fixture_rest_joints() -> np.ndarray:
    """(55, 3) rest joint positions of the fixture body (feet near y = 0)."""
    off = np.zeros((NUM_JOINTS, 3))
    for name, o in _CENTRE_OFFSETS.items():
        off[JOINT_INDEX[name]] = o
    for name, o in _LEFT_OFFSETS.items():
        off[JOINT_INDEX[name]] = o
        off[JOINT_INDEX[name.replace("left_", "right_")]] = (-o[0], o[1], o[2])
    j = np.zeros_like(off)
    for i, p in enumerate(PARENTS):
        j[i] = off[i] if p < 0 else j[p] + off[i]
    return j


_HALF_WIDTH = {"pelvis": 0.09, "spine": 0.08, "head": 0.07, "leg": 0.06, "arm": 0.04, "finger": 0.007}


def _width(name: str) -> float:
    for key in ("thumb", "index", "middle", "ring", "pinky"):
        if key in name:
            return _HALF_WIDTH["finger"]
    if "wrist" in name:
        return 0.02
    if any(k in name for k in ("hip", "knee", "ankle", "foot")):
        return _HALF_WIDTH["leg"] * (0.6 if "ankle" in name or "foot" in name else 1.0)
    if any(k in name for k in ("shoulder", "elbow", "collar")):
        return _HALF_WIDTH["arm"]
    if "head" in name or "neck" in name or "jaw" in name or "eye" in name:
        return 0.05
    return _HALF_WIDTH["spine"]


def _box(a: np.ndarray, b: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """8 vertices and 12 triangles of a box of half-width r from a to b."""
    axis = b - a
    length = np.linalg.norm(axis)
    axis = axis / length if length > 1e-9 else np.array([0.0, 1.0, 0.0])
    helper = np.array([0.0, 1.0, 0.0]) if abs(axis[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    w = np.cross(axis, u)
    ring = np.array([u + w, u - w, -u - w, -u + w]) * r
    verts = np.concatenate([a + ring, b + ring])
    faces = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7],
                      [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5],
                      [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    return verts, faces


def _children(j: int) -> list[int]:
    return [c for c, p in enumerate(PARENTS) if p == j]


def make_fixture_body() -> BodyData:
    joints = fixture_rest_joints()
    verts, faces, owner = [], [], []
    for j in range(NUM_JOINTS):
        kids = _children(j)
        # the segment a joint owns: towards its (first) child, or a short stub for leaves
        if JOINT_NAMES[j] == "pelvis":
            end = joints[JOINT_INDEX["spine1"]]
        elif kids and JOINT_NAMES[j] not in ("spine3", "left_wrist", "right_wrist", "head"):
            end = joints[kids[0]]
        else:
            d = joints[j] - joints[PARENTS[j]]
            end = joints[j] + 0.7 * d / max(np.linalg.norm(d), 1e-9) * min(np.linalg.norm(d), 0.1)
            if JOINT_NAMES[j] in ("left_wrist", "right_wrist"):
                end = joints[j] + np.array([0.08 if "left" in JOINT_NAMES[j] else -0.08, 0, 0])
            if JOINT_NAMES[j] == "head":
                end = joints[j] + np.array([0, 0.18, 0])
        v, f = _box(joints[j], end, _width(JOINT_NAMES[j]))
        faces.append(f + len(verts) * 8)
        verts.append(v)
        owner += [j] * 8
    v_template = np.concatenate(verts).astype(np.float32)
    v_template[:, 1] -= v_template[:, 1].min()  # soles at y = 0
    faces = np.concatenate(faces).astype(np.int64)
    owner = np.array(owner)
    weights = np.zeros((len(v_template), NUM_JOINTS), np.float32)
    weights[np.arange(len(owner)), owner] = 1.0
    # J_regressor: each joint = mean of the first ring of its own box (exactly the joint)
    jreg = np.zeros((NUM_JOINTS, len(v_template)), np.float32)
    for j in range(NUM_JOINTS):
        jreg[j, j * 8: j * 8 + 4] = 0.25
    # shape space: 0 = height (scale about the floor), 1 = width, others small regional scales
    shapedirs = np.zeros((len(v_template), 3, NUM_BETAS), np.float32)
    shapedirs[:, 1, 0] = 0.05 * v_template[:, 1]
    shapedirs[:, 0, 1] = 0.05 * v_template[:, 0]
    for k in range(2, NUM_BETAS):
        sel = owner % (NUM_BETAS - 2) == (k - 2)
        shapedirs[sel, 2, k] = 0.02 * v_template[sel, 2] + 0.002
    names = marker_names()
    marker_ids = np.zeros(len(names), np.int64)
    for i, n in enumerate(names):
        jname, direction = MARKER_ANCHORS[n]
        j = JOINT_INDEX[jname]
        cand = np.arange(j * 8, j * 8 + 8)
        d = np.asarray(direction, float)
        centre = v_template[cand].mean(0)
        marker_ids[i] = cand[np.argmax((v_template[cand] - centre) @ d)]
    return BodyData(name="fixture", v_template=v_template, faces=faces, shapedirs=shapedirs,  # type: ignore[arg-type]  # an array by now
                    J_regressor=jreg, weights=weights, marker_vertices=marker_ids, source="built-in")

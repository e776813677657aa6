"""What every exporter needs from a Take and a body: the rig at rest and the per-frame tracks.

All arrays here are float64 numpy in our world convention (+Y up, metres, right-handed; the body
faces +Z, its left is +X). The SMPL-X root semantics are resolved once, here: the world position of
the pelvis is ``J_rest[0] + transl`` (SMPL-X rotates the body about the rest pelvis), so an exporter
whose pelvis node sits directly under the scene root keys its translation with ``root_pos``.
"""

from __future__ import annotations

import os
import re
import unicodedata
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import trimesh

from ..body.skeleton import JOINT_NAMES, PARENTS
from ..errors import InputError
from ..geometry.rotations import matrix_to_quaternion, rot6d_to_matrix
from ..io_utils import check_writable_folder
from ..motion.take import Take

MAX_INFLUENCES = 4  # skin influences per vertex in glTF (JOINTS_0) and what we keep for FBX too


@dataclass
class Rig:
    """The body at rest for one set of betas (the shape is baked into the rest mesh)."""

    joint_names: tuple[str, ...]   # (55,) SMPL-X names
    parents: np.ndarray            # (55,) int, -1 for the pelvis
    rest_joints: np.ndarray        # (55, 3) world rest positions (shaped)
    local_offsets: np.ndarray      # (55, 3) rest translation of each joint in its parent (pelvis: J[0])
    vertices: np.ndarray           # (V, 3) shaped rest mesh
    faces: np.ndarray              # (F, 3) int
    normals: np.ndarray            # (V, 3) unit vertex normals of the rest mesh
    joint_ids: np.ndarray          # (V, 4) int: the 4 largest influences, 0 where the weight is 0
    joint_weights: np.ndarray      # (V, 4) their weights, renormalised to sum 1
    betas: np.ndarray              # (10,)


@dataclass
class Tracks:
    """Per-frame motion of one take: local joint rotations and the world root and object tracks."""

    name: str
    fps: float
    times: np.ndarray        # (T,) seconds from 0
    rot: np.ndarray          # (T, 55, 3, 3) local joint rotations
    quat: np.ndarray         # (T, 55, 4) the same as unit quaternions (x, y, z, w), sign-continuous
    root_pos: np.ndarray     # (T, 3) world pelvis position = J_rest[0] + transl
    transl: np.ndarray       # (T, 3) SMPL-X transl as stored in the take
    obj_pos: np.ndarray      # (T, 3)
    obj_rot: np.ndarray      # (T, 3, 3)
    obj_quat: np.ndarray     # (T, 4) (x, y, z, w), sign-continuous
    obj_name: str
    obj_vertices: np.ndarray  # (N, 3) object frame
    obj_faces: np.ndarray     # (M, 3) int
    obj_normals: np.ndarray   # (N, 3)


# ---------------------------------------------------------------------------------------- names
def sanitize_name(name: str, fallback: str = "item", max_len: int = 63) -> str:
    """A name every format accepts: ASCII letters, digits, '_', '-', '.'; never empty.

    Why: FBX uses "\\x00\\x01" inside names as its name/class separator, BVH splits on whitespace
    and braces, and DCC tools mangle non-ASCII node names differently; one rule for all formats
    keeps joint/node/animation names identical across the files we write.
    """
    s = unicodedata.normalize("NFKD", str(name)).encode("ascii", "ignore").decode("ascii")
    s = re.sub(r"[^A-Za-z0-9_.\-]+", "_", s).strip("_.-")
    if not s:
        s = fallback
    if s[0].isdigit():
        s = "_" + s
    return s[:max_len]


def unique_names(names: Iterable[str], taken: set[str] | None = None) -> list[str]:
    """Sanitize and de-duplicate (``walk``, ``walk`` -> ``walk``, ``walk_2``)."""
    taken = set() if taken is None else taken
    out = []
    for n in names:
        base = sanitize_name(n)
        cand, k = base, 2
        while cand in taken:
            cand, k = f"{base}_{k}", k + 1
        taken.add(cand)
        out.append(cand)
    return out


def check_output_path(path: str | os.PathLike) -> Path:
    """Refuse paths we cannot write as one file, with a message that says why (InputError)."""
    s = os.fspath(path)
    if not isinstance(s, str):
        s = os.fsdecode(s)
    if not s or not s.strip():
        raise InputError("no output path given")
    if any(ord(c) < 32 or ord(c) == 127 for c in s):
        raise InputError(f"output path {s!r} contains control characters (NUL, newline, ...)")
    p = Path(s)
    if p.is_dir():
        raise InputError(f"output path {s} is a folder; give a file name")
    check_writable_folder(p)
    if len(p.name.encode("utf-8", "surrogateescape")) > 200:
        raise InputError(f"cannot write {s}: file name longer than 200 bytes")
    return p


# ---------------------------------------------------------------------------------------- rig
def _np(t: torch.Tensor | np.ndarray) -> np.ndarray:
    if isinstance(t, torch.Tensor):
        return t.detach().cpu().double().numpy()
    return np.asarray(t, dtype=np.float64)


def top_influences(weights: np.ndarray, k: int = MAX_INFLUENCES) -> tuple[np.ndarray, np.ndarray]:
    """(V, J) weights -> ids (V, k) and weights (V, k): the k largest, renormalised to sum 1.

    Slots with zero weight get joint id 0 (the glTF validator flags a non-zero id with zero weight).
    A vertex without any weight goes to the pelvis, so nothing is left unskinned.
    """
    w = np.asarray(weights, dtype=np.float64).clip(min=0.0)
    order = np.argsort(-w, axis=1, kind="stable")[:, :k]         # (V, k)
    top = np.take_along_axis(w, order, 1)                         # (V, k)
    s = top.sum(1, keepdims=True)
    empty = s[:, 0] <= 0
    top[empty] = 0.0
    top[empty, 0] = 1.0
    order[empty, 0] = 0
    top = top / top.sum(1, keepdims=True)
    order = np.where(top > 0, order, 0)
    return order.astype(np.int64), top


def unit_vectors(v: np.ndarray, fallback=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Normalise rows; zero rows (isolated or degenerate vertices) get ``fallback``."""
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=1, keepdims=True)
    out = np.where(n > 1e-12, v / np.where(n > 1e-12, n, 1.0), np.asarray(fallback))
    return out


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) area-weighted unit vertex normals."""
    m = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    return unit_vectors(np.asarray(m.vertex_normals, dtype=np.float64))


def build_rig(body, betas: torch.Tensor | np.ndarray, bake_shape: bool = True) -> Rig:
    """The shaped rest mesh and skeleton for ``betas`` (``bake_shape=False``: the template, betas 0).

    LBS in any viewer then reproduces our body exactly except for SMPL-X pose correctives
    (posedirs), which no interchange skin format carries.
    """
    b = torch.as_tensor(np.asarray(_np(betas)), dtype=body.j_template.dtype).reshape(1, -1)
    if not bake_shape:
        b = torch.zeros_like(b)
    with torch.no_grad():
        joints = _np(body.rest_joints(b)[0])               # (55, 3)
        verts = _np(body.shaped_vertices(b)[0])            # (V, 3)
    parents = np.asarray(_np(body.parents), dtype=np.int64)
    parents[0] = -1
    if tuple(parents.tolist()) != PARENTS:
        raise InputError("the body's kinematic tree is not the SMPL-X one; cannot export its names")
    local = joints.copy()
    local[1:] = joints[1:] - joints[parents[1:]]
    faces = np.asarray(body.faces, dtype=np.int64)
    ids, w = top_influences(np.asarray(body.data.weights))
    return Rig(joint_names=JOINT_NAMES, parents=parents, rest_joints=joints, local_offsets=local,
               vertices=verts, faces=faces, normals=vertex_normals(verts, faces),
               joint_ids=ids, joint_weights=w, betas=_np(b[0]))


# ---------------------------------------------------------------------------------------- tracks
def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """(T, ..., 4): flip signs so consecutive keys lie in the same hemisphere (shortest slerp)."""
    q = q.copy()
    for t in range(1, q.shape[0]):
        flip = (q[t] * q[t - 1]).sum(-1) < 0
        q[t][flip] *= -1
    return q


def build_tracks(take: Take, rig: Rig, name: str | None = None) -> Tracks:
    """The take's motion as world-space tracks against ``rig`` (see module doc for the root)."""
    pose = take.pose.detach().cpu().double()
    rot = rot6d_to_matrix(pose)                                     # (T, 55, 3, 3)
    quat = matrix_to_quaternion(rot).numpy()                        # (T, 55, 4)
    obj_rot = torch.as_tensor(_np(take.obj_rot))
    # re-orthonormalise the object rotation (it may come from a network or an interpolation)
    u, _, vh = torch.linalg.svd(obj_rot)
    obj_rot = u @ vh
    obj_quat = matrix_to_quaternion(obj_rot).numpy()
    transl = _np(take.transl)
    mesh = take.obj_mesh
    ov = np.asarray(mesh.vertices, dtype=np.float64)
    of = np.asarray(mesh.faces, dtype=np.int64)
    if not np.isfinite(ov).all():
        raise InputError(f"take '{take.name}': the object mesh has NaN/inf vertices")
    if len(of) and (of.min() < 0 or of.max() >= len(ov)):
        raise InputError(f"take '{take.name}': the object mesh has faces pointing past its vertices")
    t = take.n_frames
    return Tracks(
        name=name or take.name, fps=float(take.fps), times=np.arange(t, dtype=np.float64) / take.fps,
        rot=rot.numpy(), quat=continuous_quaternions(quat), root_pos=rig.rest_joints[0] + transl,
        transl=transl, obj_pos=_np(take.obj_transl), obj_rot=obj_rot.numpy(),
        obj_quat=continuous_quaternions(obj_quat), obj_name=take.obj_name, obj_vertices=ov,
        obj_faces=of, obj_normals=vertex_normals(ov, of))


def one_file_takes(takes: Sequence[Take], body, bake_shape: bool, names: Sequence[str] | None,
                   fmt: str) -> tuple[Rig, list[str], list[Tracks]]:
    """What a one-file export (glTF, FBX) of several takes starts from: the takes checked to share
    one body shape (when it is baked) and one object mesh (InputError naming ``fmt`` otherwise),
    the rig, each take's unique name (``names`` or the takes') and its tracks."""
    takes = list(takes)
    if not takes:
        raise InputError("nothing to export: no takes given")
    if len(takes) > 1 and bake_shape and not same_rig(takes):
        raise InputError(f"these takes have different body shapes (betas); one {fmt} holds one "
                         "body: export them as separate files (multiple='files')")
    if len(takes) > 1 and not same_object(takes):
        raise InputError(f"these takes carry different object meshes; one {fmt} holds one object: "
                         "export them as separate files (multiple='files')")
    rig = build_rig(body, takes[0].betas, bake_shape)
    names = list(names) if names else unique_names([t.name for t in takes])
    return rig, names, [build_tracks(t, rig, n) for t, n in zip(takes, names)]


def same_rig(takes: Sequence[Take], atol: float = 1e-6) -> bool:
    """True if every take has the same betas (so they can share one skinned body)."""
    b0 = _np(takes[0].betas)
    return all(np.allclose(_np(t.betas), b0, atol=atol) for t in takes[1:])


def same_object(takes: Sequence[Take]) -> bool:
    """True if every take carries the same object mesh (so they can share one object node)."""
    m0 = takes[0].obj_mesh
    for t in takes[1:]:
        m = t.obj_mesh
        if m is m0:
            continue
        if m.vertices.shape != m0.vertices.shape or m.faces.shape != m0.faces.shape \
                or not np.allclose(m.vertices, m0.vertices) or not np.array_equal(m.faces, m0.faces):
            return False
    return True


def euler_filter(angles: np.ndarray) -> np.ndarray:
    """(T, ..., 3) Euler angles (rad; scipy extrinsic 'xyz' = FBX eEulerXYZ = BVH "Z Y X") made
    continuous along T.

    Each frame picks, among the two equivalent triples (a, b, c) and (a+pi, pi-b, c+pi) and their
    2*pi shifts, the one closest to the previous frame, so linear interpolation between keys never
    spins a joint the long way round. Both triples give the same matrix Rz(c) Ry(b) Rx(a).
    """
    out = np.array(angles, dtype=np.float64, copy=True)
    alt = out + np.array([np.pi, 0.0, np.pi])
    alt[..., 1] = np.pi - out[..., 1]
    two_pi = 2 * np.pi
    for t in range(1, len(out)):
        prev = out[t - 1]
        c1 = out[t] + two_pi * np.round((prev - out[t]) / two_pi)
        c2 = alt[t] + two_pi * np.round((prev - alt[t]) / two_pi)
        use2 = np.abs(c2 - prev).sum(-1, keepdims=True) < np.abs(c1 - prev).sum(-1, keepdims=True)
        out[t] = np.where(use2, c2, c1)
    return out

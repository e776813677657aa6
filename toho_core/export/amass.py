"""AMASS-style ``.npz`` (SMPL-X): what research tools read, and our loader back into a Take.

Written keys (one take per file):
- ``poses`` (T, 165) float64 axis-angle, the 55 SMPL-X joints in SMPL-X order (= AMASS SMPL-X
  layout: root 3, body 63, jaw 3, eyes 6, left hand 45, right hand 45); the same split as
  ``root_orient`` (T,3), ``pose_body`` (T,63), ``pose_jaw`` (T,3), ``pose_eye`` (T,6),
  ``pose_hand`` (T,90);
- ``trans`` (T, 3) SMPL-X transl (the world pelvis is J_rest[0](betas) + trans), ``betas`` (10,),
  ``num_betas``, ``gender``, ``mocap_framerate`` and ``mocap_frame_rate`` (both spellings occur in
  AMASS), ``surface_model_type = 'smplx'``;
- the object: ``obj_trans`` (T,3), ``obj_root_orient`` (T,3) axis-angle, ``obj_name``, and its mesh
  ``obj_vertices`` (N,3), ``obj_faces`` (M,3) so the take can be rebuilt;
- ``up_axis`` ('y' ours, default; 'z' is AMASS's own world convention), ``take_name``,
  ``toho_npz_version``, and ``contact``/``penetration`` when the take has them.
Every value is a plain numeric or unicode array: the file loads with ``allow_pickle=False``.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
import trimesh

from .. import limits
from ..body.skeleton import NUM_JOINTS
from ..errors import InputError
from ..geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle, matrix_to_rot6d, rot6d_to_matrix
from ..motion.take import Take

NPZ_VERSION = 1
GENDERS = ("neutral", "male", "female")
# rotation taking our +Y-up world to a +Z-up world (x, y, z) -> (x, -z, y); its transpose goes back
_Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _np(t) -> np.ndarray:
    if isinstance(t, torch.Tensor):
        return t.detach().cpu().double().numpy()
    return np.asarray(t, dtype=np.float64)


def _rest_pelvis(body, betas: np.ndarray) -> np.ndarray:
    b = torch.as_tensor(betas, dtype=body.j_template.dtype).reshape(1, -1)
    with torch.no_grad():
        return _np(body.rest_joints(b)[0, 0])


def _reframe(q: np.ndarray, root_rot: np.ndarray, transl: np.ndarray, pelvis: np.ndarray,
             obj_rot: np.ndarray, obj_t: np.ndarray):
    """Rotate the whole world by ``q`` (3,3); SMPL-X transl changes because it is about the pelvis."""
    new_root = q @ root_rot
    new_transl = (pelvis + transl) @ q.T - pelvis
    return new_root, new_transl, q @ obj_rot, obj_t @ q.T


def encode(takes: Sequence[Take], body, gender: str = "neutral", up: str = "y") -> bytes:
    """The bytes of one AMASS-style .npz for exactly one take."""
    takes = list(takes)
    if len(takes) != 1:
        raise InputError(f"an AMASS-style npz holds one take, got {len(takes)}: export several files")
    if gender not in GENDERS:
        raise InputError(f"gender must be one of {GENDERS}, got {gender!r}")
    if up not in ("y", "z"):
        raise InputError(f"up must be 'y' (ours) or 'z' (AMASS world), got {up!r}")
    take = takes[0]
    rot = rot6d_to_matrix(take.pose.detach().cpu().double()).numpy()  # (T, 55, 3, 3)
    transl = _np(take.transl)
    obj_rot, obj_t = _np(take.obj_rot), _np(take.obj_transl)
    betas = _np(take.betas)
    if up == "z":
        root, transl, obj_rot, obj_t = _reframe(_Y_TO_Z, rot[:, 0], transl, _rest_pelvis(body, betas),
                                                obj_rot, obj_t)
        rot = rot.copy()
        rot[:, 0] = root
    aa = matrix_to_axis_angle(torch.as_tensor(rot)).numpy()          # (T, 55, 3)
    t = aa.shape[0]
    poses = aa.reshape(t, NUM_JOINTS * 3)
    u, _, vh = np.linalg.svd(obj_rot)
    obj_aa = matrix_to_axis_angle(torch.as_tensor(u @ vh)).numpy()
    mesh = take.obj_mesh
    arrays = dict(
        poses=poses, trans=transl, betas=betas, num_betas=np.array(len(betas)),
        root_orient=poses[:, :3], pose_body=poses[:, 3:66], pose_jaw=poses[:, 66:69],
        pose_eye=poses[:, 69:75], pose_hand=poses[:, 75:165],
        gender=np.array(gender), mocap_framerate=np.array(float(take.fps)),
        mocap_frame_rate=np.array(float(take.fps)), surface_model_type=np.array("smplx"),
        obj_trans=obj_t, obj_root_orient=obj_aa, obj_name=np.array(str(take.obj_name)),
        obj_vertices=np.asarray(mesh.vertices, dtype=np.float64),
        obj_faces=np.asarray(mesh.faces, dtype=np.int64),
        up_axis=np.array(up), take_name=np.array(str(take.name)), toho_npz_version=np.array(NPZ_VERSION))
    task = take.meta.get("task") if isinstance(take.meta, dict) else None
    if isinstance(task, str) and task:
        arrays["task"] = np.array(task)   # what the take does (toho render writes it on each frame)
    if take.contact is not None:
        arrays["contact"] = take.contact.detach().cpu().numpy().astype(bool)
    if take.penetration is not None:
        arrays["penetration"] = _np(take.penetration)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]  # numpy's stub reads **arrays as allow_pickle
    return buf.getvalue()


def _str(a: np.ndarray | None, default: str) -> str:
    if a is None:
        return default
    v = a.item() if a.shape == () else a.reshape(-1)[0]
    return v.decode() if isinstance(v, bytes) else str(v)


def load_amass_npz(path: str | os.PathLike, body=None, up: str | None = None) -> Take:
    """Read an AMASS-style npz (ours, AMASS SMPL-X, or SMPL-H 156-dof poses) into a Take (Y-up).

    ``up``: the file's up axis; None = its ``up_axis`` key, else 'z' (AMASS's convention). A Z-up
    file is turned into our Y-up world, which needs ``body`` (the rest pelvis depends on betas).
    Files without an object track get a placeholder object (a 1 cm cube at the origin,
    ``meta['placeholder_object'] = True``). Never unpickles anything.
    """
    from ..body.data import load_npz_safely
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such motion file: {path}")
    a = load_npz_safely(path)   # sizes checked before reading, pickles refused, one clear error
    for k in ("poses", "trans"):
        if k not in a:
            raise InputError(f"{path}: missing '{k}' (an AMASS-style npz has poses and trans)")
    poses = _numeric(a, "poses", path)
    if poses.ndim != 2:
        raise InputError(f"{path}: poses must be (T, 165), got {poses.shape}")
    t = poses.shape[0]
    if not 1 <= t <= limits.MAX_MOTION_FILE_FRAMES:
        raise InputError(f"{path}: poses has {t} frames; motion files are read with 1 to "
                         f"{limits.MAX_MOTION_FILE_FRAMES} frames")
    if poses.shape[1] == 156:      # SMPL-H: root, 21 body, 30 hand joints -> add jaw and eyes
        poses = np.concatenate([poses[:, :66], np.zeros((t, 9)), poses[:, 66:]], 1)
    if poses.shape[1] != NUM_JOINTS * 3:
        raise InputError(f"{path}: poses must be (T, 165) SMPL-X or (T, 156) SMPL-H axis-angle, "
                         f"got {poses.shape}")
    if np.abs(poses).max() > limits.MAX_ANGLE_RAD:
        raise InputError(f"{path}: poses holds angles beyond {limits.MAX_ANGLE_RAD:g} rad")
    trans = _numeric(a, "trans", path)
    if trans.shape != (t, 3):
        raise InputError(f"{path}: trans must be ({t}, 3), got {trans.shape}")
    if np.abs(trans).max() > limits.WORLD_EXTENT_M:
        raise InputError(f"{path}: trans leaves the +-{limits.WORLD_EXTENT_M:g} m world (metres "
                         "expected)")
    fps_key = next((k for k in ("mocap_framerate", "mocap_frame_rate") if k in a), None)
    if fps_key is None:
        raise InputError(f"{path}: no frame rate (mocap_framerate / mocap_frame_rate)")
    f = _numeric(a, fps_key, path).reshape(-1)
    if f.size != 1:
        raise InputError(f"{path}: '{fps_key}' must be one number, got {f.size}")
    fps = limits.check_number(float(f[0]), f"'{fps_key}'", *limits.MOTION_FILE_FPS_RANGE, str(path),
                              "frames per second")
    betas = np.zeros(10)
    if "betas" in a:
        b = _numeric(a, "betas", path).reshape(-1)[:10]
        betas[:len(b)] = b
        limits.check_betas(betas.tolist(), str(path), "'betas'")
    rot = axis_angle_to_matrix(torch.as_tensor(poses.reshape(t, NUM_JOINTS, 3))).numpy()
    has_obj = "obj_trans" in a and "obj_root_orient" in a
    obj_t = _numeric(a, "obj_trans", path) if has_obj else np.zeros((t, 3))
    obj_aa = _numeric(a, "obj_root_orient", path) if has_obj else np.zeros((t, 3))
    if obj_t.shape != (t, 3) or obj_aa.shape != (t, 3):
        raise InputError(f"{path}: the object track (obj_trans, obj_root_orient) must be ({t}, 3) "
                         f"like the body, got {obj_t.shape} and {obj_aa.shape}")
    if np.abs(obj_t).max() > limits.WORLD_EXTENT_M or np.abs(obj_aa).max() > limits.MAX_ANGLE_RAD:
        raise InputError(f"{path}: the object track leaves the +-{limits.WORLD_EXTENT_M:g} m world")
    obj_rot = axis_angle_to_matrix(torch.as_tensor(obj_aa)).numpy()
    up = (up or _str(a.get("up_axis"), "z")).lower()
    if up not in ("y", "z"):
        raise InputError(f"{path}: up axis must be 'y' or 'z', got {up!r}")
    if up == "z":
        if body is None:
            raise InputError(f"{path} is Z-up (AMASS world): pass the body model to convert it")
        root, trans, obj_rot, obj_t = _reframe(_Y_TO_Z.T, rot[:, 0], trans, _rest_pelvis(body, betas),
                                               obj_rot, obj_t)
        rot[:, 0] = root
    if "obj_vertices" in a and "obj_faces" in a:
        ov, of = _numeric(a, "obj_vertices", path), np.asarray(a["obj_faces"])
        if ov.ndim != 2 or ov.shape[1] != 3 or of.ndim != 2 or of.shape[1] != 3 or not len(of) \
                or of.dtype.kind not in "iu" or len(of) > limits.MAX_MESH_FACES:
            raise InputError(f"{path}: obj_vertices / obj_faces must be (N, 3) numbers and "
                             f"(1..{limits.MAX_MESH_FACES}, 3) integers, got {ov.shape} and "
                             f"{of.shape} {of.dtype}")
        if of.min() < 0 or of.max() >= len(ov) or np.abs(ov).max() > limits.WORLD_EXTENT_M:
            raise InputError(f"{path}: obj_faces refer to vertices that do not exist, or "
                             "obj_vertices are not metres")
        mesh = trimesh.Trimesh(ov, of.astype(np.int64), process=False)
        placeholder = False
    else:
        mesh, placeholder = trimesh.creation.box(extents=(0.01, 0.01, 0.01)), True
    meta = {"source": str(path), "gender": _str(a.get("gender"), "neutral"),
            "placeholder_object": placeholder or not has_obj}
    if "task" in a and isinstance(a["task"], np.ndarray) and a["task"].dtype.kind in "US" \
            and a["task"].size == 1:
        meta["task"] = _str(a["task"], "")[:64]
    f32 = torch.float32
    return Take(
        name=_str(a.get("take_name"), path.stem), fps=fps,
        betas=torch.as_tensor(betas, dtype=f32),
        pose=matrix_to_rot6d(torch.as_tensor(rot)).to(f32),
        transl=torch.as_tensor(trans, dtype=f32), obj_transl=torch.as_tensor(obj_t, dtype=f32),
        obj_rot=torch.as_tensor(obj_rot, dtype=f32), obj_mesh=mesh,
        obj_name=_str(a.get("obj_name"), "object"),
        contact=torch.as_tensor(_track(a, "contact", path, t)).bool() if "contact" in a else None,
        penetration=torch.as_tensor(_track(a, "penetration", path, t), dtype=f32)
        if "penetration" in a else None, meta=meta)


def _numeric(a: dict, key: str, path: Path) -> np.ndarray:
    """Entry ``key`` as finite float64; InputError naming the file and the key otherwise."""
    x = a[key]
    if not isinstance(x, np.ndarray) or x.dtype.kind not in "biuf":
        raise InputError(f"{path}: '{key}' must be numbers, got "
                         f"{getattr(x, 'dtype', type(x).__name__)}")
    x = x.astype(np.float64)
    if not np.isfinite(x).all():
        bad = np.flatnonzero(~np.isfinite(x).reshape(len(x), -1).all(1)) if x.ndim else np.zeros(0, int)
        where = f" (frames {bad[:10].tolist()})" if x.ndim > 1 else ""
        raise InputError(f"{path}: '{key}' holds NaN or infinite values{where}")
    return x


def _track(a: dict, key: str, path: Path, t: int) -> np.ndarray:
    x = _numeric(a, key, path)
    if x.shape != (t,):
        raise InputError(f"{path}: '{key}' must be ({t},) like the body, got {x.shape}")
    return x

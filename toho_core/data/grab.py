"""GRAB-layout sequences: read (and write) ``<root>/grab/s<k>/<object>_<intent>_<n>.npz``.

Layout (GRAB's released files): top-level gender, sbj_id, obj_name, motion_intent, framerate,
n_frames, and nested dicts body{params{transl, global_orient, body_pose, jaw_pose, leye_pose,
reye_pose, left_hand_pose, right_hand_pose, fullpose, expression}, vtemp}, lhand/rhand{params,
vtemp}, object{params{transl, global_orient}, object_mesh}, table{params, table_mesh},
contact{body, object}; mesh entries are paths relative to the dataset root; subject betas sit
beside the subject mesh as ``<vtemp stem>_betas.npy``. Axis-angle rotations, Z-up, 120 fps.

Converting to our canonical :class:`Sequence` (Y-up, 6D, 30 fps):
- axes: p_ours = A p_grab with A = [[1,0,0],[0,0,1],[0,-1,0]] ((x, y, z) -> (x, z, -y));
- SMPL-X rotates the body about the rest pelvis joint J0, not about the world origin, so
  rotating the world by A turns the root into A R and the translation into A (J0 + t) - J0;
  J0 comes from the body model the sequence is read with (``body.rest_joints(betas)[0]``);
- hand poses: 45-D full poses are used directly; PCA coefficients (GRAB: 24) are decoded with the
  SMPL-X hand components if given, else taken from ``body.params.fullpose`` if the file has it,
  else the file is refused with a message saying what is needed;
- downsampled by an integer stride when the ratio is whole (120 -> 30: every 4th frame), else by
  interpolation (slerp per joint).
Our synthesizer adds one optional entry, ``toho`` (grasp frame, table, generator facts); GRAB
files do not have it and the grasp frame is then estimated from the right-hand contact labels.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
import trimesh
from scipy.spatial.transform import Rotation, Slerp

from .. import limits
from ..body.safe_pickle import load_npz_restricted
from ..body.skeleton import RIGHT_HAND_JOINTS
from ..errors import InputError
from ..geometry.rotations import np_axis_angle_to_matrix, np_matrix_to_axis_angle, np_matrix_to_rot6d
from .intents import task_for
from .sequence import Sequence

ZUP_TO_YUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
GRAB_FPS = 120.0
TARGET_FPS = 30.0
WINDOW = 64
WINDOW_S = (WINDOW - 1) / TARGET_FPS   # one training window: the INR's tau 0..1 at 30 fps (s)
STRIDE = 16
REQUIRED_KEYS: tuple[str, ...] = (
    "gender", "sbj_id", "obj_name", "motion_intent", "framerate", "n_frames",
    "body.params.transl", "body.params.global_orient", "body.params.body_pose",
    "body.params.jaw_pose", "body.params.leye_pose", "body.params.reye_pose",
    "body.params.left_hand_pose", "body.params.right_hand_pose", "body.vtemp",
    "lhand.params", "lhand.vtemp", "rhand.params", "rhand.vtemp",
    "object.params.transl", "object.params.global_orient", "object.object_mesh",
    "table.params.transl", "table.params.global_orient", "table.table_mesh",
    "contact.body", "contact.object",
)
# contact labels are SMPL-X joint index + 1; the right hand is the right wrist and fingers
RIGHT_HAND_CONTACT_IDS = np.array(RIGHT_HAND_JOINTS) + 1


# ----------------------------------------------------------------------------- reading raw files

def _get(d: dict, key: str, path: Path):
    cur = d
    for part in key.split("."):
        if not isinstance(cur, dict) or part not in cur:
            raise InputError(f"{path}: missing key '{key}' (a GRAB sequence needs {list(REQUIRED_KEYS)})")
        cur = cur[part]
    return cur


def read_grab_npz(path: str | os.PathLike) -> dict:
    """The raw nested dict of one GRAB-layout file, safely unpickled, every required key checked."""
    path = Path(path)
    raw = load_npz_restricted(path)
    for k in REQUIRED_KEYS:
        _get(raw, k, path)
    return raw


def _scalar(v) -> Any:
    a = np.asarray(v)
    return a.item() if a.size == 1 else a


def _number(v, key: str, path: Path) -> float | int:
    """A one-number entry (GRAB stores n_frames and framerate as 0-d arrays)."""
    x = _scalar(v)
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise InputError(f"{path}: '{key}' must be one number, got {type(x).__name__}")
    return x.item() if isinstance(x, np.generic) else x


def _arr(raw: dict, key: str, path: Path, shape: tuple) -> np.ndarray:
    a = np.asarray(_get(raw, key, path), dtype=np.float64)
    if a.ndim != len(shape) or any(w is not None and s != w for s, w in zip(a.shape, shape)):
        want = "(" + ", ".join("*" if w is None else str(w) for w in shape) + ")"
        raise InputError(f"{path}: '{key}' has shape {a.shape}, expected {want}")
    if not np.isfinite(a).all():
        raise InputError(f"{path}: '{key}' has NaN or infinite values")
    return a


def find_root(path: Path, rel: str, root: str | os.PathLike | None = None) -> Path:
    """Resolve a dataset-relative path (mesh, betas) from the root or from the file upwards.

    A file names paths inside its dataset: absolute paths and ``..`` are refused (a crafted file
    could otherwise make us open ``/etc/passwd`` or anything else the user can read)."""
    r = Path(str(rel))
    if not str(rel).strip() or r.is_absolute() or ".." in r.parts or "\x00" in str(rel):
        raise InputError(f"{path}: refers to {str(rel)[:200]!r}; paths in a dataset file must be "
                         "relative to the dataset root and stay inside it (no '..', no absolute path)")
    cands = [Path(root)] if root is not None else list(path.resolve().parents)[:5]
    for c in cands:
        p = c / r
        if p.exists():
            if not p.resolve().is_relative_to(c.resolve()):
                raise InputError(f"{path}: '{rel}' leads outside the dataset root {c} (a link)")
            return p
    raise InputError(f"{path}: cannot find '{rel}' (looked under "
                     f"{[str(c) for c in cands]}); pass the dataset root that holds 'tools/'")


def load_betas(path: Path, vtemp: str, root=None) -> np.ndarray:
    """Subject betas (10,) from ``<vtemp stem>_betas.npy`` beside the subject mesh."""
    rel = str(vtemp)
    rel = rel[:-4] + "_betas.npy" if rel.endswith(".ply") else rel + "_betas.npy"
    f = find_root(path, rel, root)
    try:
        b = np.load(f, allow_pickle=False)
    except ValueError as e:
        raise InputError(f"{f}: subject betas must be a plain numeric array ({e})") from e
    b = np.asarray(b, dtype=np.float32).reshape(-1)
    out = np.zeros(10, np.float32)
    out[: min(10, len(b))] = b[:10]
    return out


def hand_components_from_smplx(smplx_dir: str | os.PathLike, gender: str = "neutral") -> dict:
    """SMPL-X hand PCA components and means (for GRAB's 24-D hand poses), read without pickle."""
    from ..body.data import find_smplx_file, load_npz_safely
    f = find_smplx_file(smplx_dir, gender)
    a = load_npz_safely(f)
    missing = [k for k in ("hands_componentsl", "hands_componentsr", "hands_meanl", "hands_meanr")
               if k not in a]
    if missing:
        raise InputError(f"{f}: no hand components ({missing}); cannot decode PCA hand poses")
    return {"left": a["hands_componentsl"], "right": a["hands_componentsr"],
            "left_mean": a["hands_meanl"], "right_mean": a["hands_meanr"], "flat_hand_mean": False}


def _hand_pose(raw: dict, side: str, path: Path, t: int, comps: dict | None) -> np.ndarray:
    key = f"body.params.{side}_hand_pose"
    h = _arr(raw, key, path, (t, None))
    n = h.shape[1]
    if n == 45:
        return h
    if comps is not None:
        c = np.asarray(comps[side], np.float64)
        if n > c.shape[0]:
            raise InputError(f"{path}: '{key}' has {n} PCA coefficients, the model has {c.shape[0]}")
        full = h @ c[:n]
        if not comps.get("flat_hand_mean", False):
            full = full + np.asarray(comps[f"{side}_mean"], np.float64)[None]
        return full
    fp = raw["body"]["params"].get("fullpose")
    if fp is not None and np.asarray(fp).shape == (t, 165):
        fp = np.asarray(fp, np.float64)
        return fp[:, 75:120] if side == "left" else fp[:, 120:165]
    raise InputError(f"{path}: '{key}' holds {n}-D PCA hand coefficients; decoding them needs the "
                     "SMPL-X hand components. Pass the SMPL-X model folder (--smplx-dir / "
                     "TOHO_SMPLX_DIR) or use files with 45-D hand poses or a 165-D fullpose.")


def full_pose_aa(raw: dict, path: Path, comps: dict | None = None) -> np.ndarray:
    """(T, 55, 3) axis-angle in SMPL-X joint order, Z-up (GRAB's own frame)."""
    t = int(_scalar(_get(raw, "n_frames", path)))
    g = lambda k, w: _arr(raw, f"body.params.{k}", path, (t, w))
    parts = [g("global_orient", 3), g("body_pose", 63), g("jaw_pose", 3), g("leye_pose", 3),
             g("reye_pose", 3), _hand_pose(raw, "left", path, t, comps),
             _hand_pose(raw, "right", path, t, comps)]
    return np.concatenate(parts, 1).reshape(t, 55, 3)


# ----------------------------------------------------------------------------- conversion

def zup_to_yup_body(root_aa: np.ndarray, transl: np.ndarray, j0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root rotation (T,3) and translation (T,3) from GRAB's Z-up world to ours (Y-up).

    SMPL-X poses the root about the rest pelvis J0: x = R (v - J0) + J0 + t. Rotating the world by
    A gives A R (v - J0) + A (J0 + t), i.e. root A R and translation A (J0 + t) - J0.
    """
    r = ZUP_TO_YUP @ np_axis_angle_to_matrix(root_aa)
    t = (j0 + transl) @ ZUP_TO_YUP.T - j0
    return np_matrix_to_axis_angle(r), t


def yup_to_zup_body(root_aa: np.ndarray, transl: np.ndarray, j0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`zup_to_yup_body` (used by the GRAB-layout writer)."""
    r = ZUP_TO_YUP.T @ np_axis_angle_to_matrix(root_aa)
    t = (j0 + transl) @ ZUP_TO_YUP - j0
    return np_matrix_to_axis_angle(r), t


def _aa_to_6d(aa: np.ndarray) -> np.ndarray:
    return np_matrix_to_rot6d(np_axis_angle_to_matrix(aa))


def resample(aa: np.ndarray, vecs: list[np.ndarray], fps_in: float, fps_out: float
             ) -> tuple[np.ndarray, list[np.ndarray], float]:
    """Resample rotations (T, J, 3) and vectors [(T, k)] from fps_in to fps_out.

    Whole ratios take every k-th frame (GRAB 120 -> 30); others interpolate (slerp / linear).
    Returns (aa, vecs, step) with step = input frames per output frame.
    """
    ratio = fps_in / fps_out
    t = aa.shape[0]
    if abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1:
        k = int(round(ratio))
        return aa[::k], [v[::k] for v in vecs], float(k)
    n = int(np.floor((t - 1) / ratio)) + 1
    src = np.arange(n) * ratio
    out = np.empty((n,) + aa.shape[1:])
    key_t = np.arange(t)
    for j in range(aa.shape[1]):
        out[:, j] = Slerp(key_t, Rotation.from_rotvec(aa[:, j]))(np.minimum(src, t - 1)).as_rotvec()
    vs = [np.stack([np.interp(src, key_t, v[:, c]) for c in range(v.shape[1])], 1) for v in vecs]
    return out, vs, ratio


def _grasp_from_contact(raw: dict, path: Path, t: int) -> tuple[int, int | None]:
    """(first frame the right hand touches the object, frame after the last touch or None)."""
    c = np.asarray(_get(raw, "contact.object", path))
    if c.ndim != 2 or c.shape[0] != t:
        raise InputError(f"{path}: 'contact.object' has shape {c.shape}, expected ({t}, N)")
    touch = np.isin(c, RIGHT_HAND_CONTACT_IDS).any(1)
    if not touch.any():
        return 0, None
    idx = np.flatnonzero(touch)
    release = int(idx[-1]) + 1
    return int(idx[0]), (release if release < t else None)


def _table_from_mesh(raw: dict, path: Path, root) -> dict | None:
    try:
        f = find_root(path, str(_scalar(_get(raw, "table.table_mesh", path))), root)
    except InputError:
        return None
    m = trimesh.load(f, force="mesh", process=False)
    r = np_axis_angle_to_matrix(np.asarray(raw["table"]["params"]["global_orient"], float)[0])
    tr = np.asarray(raw["table"]["params"]["transl"], float)[0]
    v = (np.asarray(m.vertices) @ r.T + tr) @ ZUP_TO_YUP.T  # type: ignore[attr-defined]  # load_mesh gives a Trimesh
    lo, hi = v.min(0), v.max(0)
    centre = 0.5 * (lo + hi)
    centre[1] = 0.0
    return {"height": float(hi[1]), "centre": centre.tolist(), "size": [float(hi[0] - lo[0]),
                                                                        float(hi[2] - lo[2])]}


def load_grab_sequence(path: str | os.PathLike, body, root: str | os.PathLike | None = None,
                       hand_components: dict | None = None, fps: float = TARGET_FPS,
                       with_mesh: bool = True) -> Sequence:
    """One GRAB-layout file -> canonical Sequence (Y-up, 6D, ``fps``).

    body: the BodyModel whose rest pelvis J0 fixes the translation under the axis change.
    root: the dataset root holding ``tools/`` (default: searched upwards from the file).
    Raises InputError (naming the file and key) for missing keys, bad shapes, truncated files,
    unmappable intents and missing meshes/betas.
    """
    path = Path(path)
    raw = read_grab_npz(path)
    t = limits.check_int(_number(raw["n_frames"], "n_frames", path), "'n_frames'", 1,
                         limits.MAX_MOTION_FILE_FRAMES, str(path), "frames")
    fps_in = limits.check_number(_number(raw["framerate"], "framerate", path), "'framerate'",
                                 *limits.MOTION_FILE_FPS_RANGE, str(path), "frames per second")
    intent = str(_scalar(raw["motion_intent"]))
    task = task_for(intent, str(path))
    obj_name = str(_scalar(raw["obj_name"]))
    subject = str(_scalar(raw["sbj_id"]))
    gender = str(_scalar(raw["gender"]))
    aa = full_pose_aa(raw, path, hand_components)
    transl = _arr(raw, "body.params.transl", path, (t, 3))
    o_aa = _arr(raw, "object.params.global_orient", path, (t, 3))
    o_t = _arr(raw, "object.params.transl", path, (t, 3))
    betas = load_betas(path, str(_scalar(raw["body"]["vtemp"])), root)
    with torch.no_grad():
        j0 = body.rest_joints(torch.as_tensor(betas)[None])[0, 0].double().numpy()
    root_aa, transl = zup_to_yup_body(aa[:, 0], transl, j0)
    aa = aa.copy()
    aa[:, 0] = root_aa
    o_r = ZUP_TO_YUP @ np_axis_angle_to_matrix(o_aa)
    o_t = o_t @ ZUP_TO_YUP.T
    ext = raw.get("toho") if isinstance(raw.get("toho"), dict) else None
    if ext is not None and "grasp_frame" in ext:
        g0 = int(_scalar(ext["grasp_frame"]))
        rel = ext.get("release_frame")
        r0 = None if rel is None or int(_scalar(rel)) < 0 else int(_scalar(rel))
    else:
        g0, r0 = _grasp_from_contact(raw, path, t)
    aa_r, (transl_r, o_t_r, o_rv), step = resample(
        aa, [transl, o_t, np_matrix_to_axis_angle(o_r)], fps_in, fps)
    if abs(step - round(step)) >= 1e-6:  # interpolated: the object rotation needs slerp too
        o_rv = Slerp(np.arange(t), Rotation.from_matrix(o_r))(
            np.minimum(np.arange(len(aa_r)) * step, t - 1)).as_rotvec()
    n = len(aa_r)
    grasp = min(int(np.ceil(g0 / step - 1e-9)), n - 1)
    release = None if r0 is None else min(int(np.ceil(r0 / step - 1e-9)), n)
    mesh = None
    if with_mesh:
        from .objects import load_mesh
        mesh = load_mesh(find_root(path, str(_scalar(raw["object"]["object_mesh"])), root))
    if ext is not None and isinstance(ext.get("table"), dict):
        tb = ext["table"]
        table: dict | None = {k: (np.asarray(v).tolist() if not np.isscalar(v) else float(v)) for k, v in tb.items()}  # type: ignore[arg-type]  # a numpy scalar
    else:
        table = _table_from_mesh(raw, path, root)
    o_m = np_axis_angle_to_matrix(o_rv)
    return Sequence(
        name=f"{subject}/{path.stem}", task=task, object_name=obj_name, subject=subject, fps=float(fps),
        betas=betas, pose=_aa_to_6d(aa_r).astype(np.float32), transl=transl_r.astype(np.float32),
        obj_transl=o_t_r.astype(np.float32),
        obj_rot6d=np.concatenate([o_m[:, :, 0], o_m[:, :, 1]], -1).astype(np.float32),
        obj_mesh=mesh if mesh is not None else trimesh.Trimesh(), grasp_frame=grasp,
        release_frame=release, table=table, gender=gender,
        meta={"intent": intent, "source": str(path), "source_fps": fps_in, "source_frames": t,
              "generator": dict(ext) if ext is not None else None})


# ----------------------------------------------------------------------------- folders and windows

def grab_files(root: str | os.PathLike) -> list[Path]:
    """Every sequence file under a GRAB-layout root (``**/s<k>/*.npz``), sorted."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder")
    files = [p for p in root.rglob("*.npz") if p.parent.name.startswith("s")
             and p.parent.name[1:].isdigit()]
    return sorted(files, key=lambda p: (int(p.parent.name[1:]), p.name))


def window_starts(n_frames: int, length: int = WINDOW, stride: int = STRIDE) -> list[int]:
    """Start frames of the windows of ``length`` frames every ``stride`` frames that fit."""
    if n_frames < length:
        return []
    return list(range(0, n_frames - length + 1, stride))


def write_grab_npz(path: str | os.PathLike, record: dict) -> Path:
    """Write a GRAB-layout record (nested dicts become 0-d object arrays), atomically."""
    from ..io_utils import atomic_write_bytes
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: (np.array(v, dtype=object) if isinstance(v, dict) else v)  # type: ignore[arg-type]  # numpy's stub: **kwds as allow_pickle
                                for k, v in record.items()})
    return atomic_write_bytes(path, buf.getvalue())

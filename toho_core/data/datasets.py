"""Torch Datasets for the three learned stages, built from a GRAB-layout corpus folder.

A corpus is read once through the GRAB loader with the given BodyModel (markers, vertices and the
pelvis correction come from the same model the networks use) and cached in ONE file beside it
(``<corpus>/.toho_cache_<hash>.pt``, or under the user cache dir if the corpus is read-only),
holding only tensors, strings and numbers: it loads with ``torch.load(weights_only=True)``. The
hash covers every sequence file (path, size, mtime), the body model id and the cache version.

Frames (docs/ARCHITECTURE.md):
- scene frame: origin on the floor under the object's initial position, +Z = horizontal direction
  from the person's start (pelvis at frame 0) to the object, +Y up;
- window frame: :func:`canonicalize_window`: first-frame pelvis at x = z = 0, facing +Z.

Rows (shapes per item):
- SamplerDataset: task (long), task_onehot (6,), betas (10,), obj_t0 (3,), obj_r0 (6,),
  off_t (3,), off_r (6,)  [scene frame; off_t = t_final - t_init, off_r = 6D(R_final R_init^T)].
- GraspDataset (2 per sequence: the grasp frame and the last frame): pose (55,6), transl (3,),
  betas (10,), obj_t (3,), obj_r (6,), bps (1024,), verts400 (400,3), offsets400 (400,3),
  rhand_offsets (99,3), head_dir (3,), task (long), obj_name (str), keyframe (long: 0 grasp,
  1 final). All in the scene frame. BPS: 2048 object surface samples in scene-frame axes with the
  origin at the object's translation obj_t (its frame origin = its bounding-box centre for our
  objects), encoded against the shipped 1024-point basis. offsets = nearest object surface point
  minus the vertex. ``rhand99_ids`` (99 fixed right-hand vertex ids) are on the dataset.
- WindowDataset: 64-frame windows every 16 frames at 30 fps, canonicalized: pose (64,55,6),
  transl (64,3), betas (10,), markers (64,99,3), foot_contact (64,8) (LEMO/SAGA labels of the 8
  foot markers, computed on the whole sequence), task (long), seq (long), start (long).
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
import trimesh
from torch.utils.data import Dataset

from ..body.skeleton import JOINT_INDEX
from ..errors import InputError, TohoError
from ..geometry import bps as bps_mod
from ..geometry.bps import N_BPS_SAMPLES
from ..geometry.frames import facing_yaw
from ..geometry.rotations import matrix_to_rot6d, np_rotation_about_y, rot6d_to_matrix, rotation_about_y
from ..metrics import foot_contact_labels
from ..tasks import TASKS
from .grab import STRIDE, WINDOW, grab_files, load_grab_sequence, window_starts
from .splits import split_indices

CACHE_VERSION = "toho-datasets-2"  # 2: the scene frame faces the table edge the person stood at
Tensor = torch.Tensor


# ----------------------------------------------------------------------------- frames

def transform_body(pose: Tensor, transl: Tensor, j0: Tensor, rot: Tensor, offset: Tensor
                   ) -> tuple[Tensor, Tensor]:
    """Apply the world map p -> rot p + offset to SMPL-X params.

    pose (T,55,6), transl (T,3), j0 (3,) rest pelvis, rot (3,3) or (T,3,3), offset (3,) or (T,3).
    The root turns about the pelvis J0 (not the origin), so t' = rot (J0 + t) + offset - J0.
    """
    root = rot6d_to_matrix(pose[:, 0])
    new = pose.clone()
    new[:, 0] = matrix_to_rot6d(rot @ root)
    p = j0 + transl
    p = (rot @ p[..., None]).squeeze(-1) + offset
    return new, p - j0


def heading(rot: Tensor) -> Tensor:
    """Yaw about +Y of the body forward axis (+Z) of root rotations (...,3,3)."""
    f = rot[..., :, 2]
    return torch.atan2(f[..., 0], f[..., 2])


def canonicalize_window(pose: Tensor, transl: Tensor, j0: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Rotate about +Y and shift in xz so frame 0 has its pelvis at x = z = 0 facing +Z.

    pose (T,55,6), transl (T,3), j0 (3,). Returns (pose, transl, rot (3,3), offset (3,)) where the
    same world map p -> rot p + offset applies to markers/vertices of the window.
    """
    yaw = heading(rot6d_to_matrix(pose[0, 0]))
    rot = rotation_about_y(-yaw)
    p0 = j0 + transl[0]
    shift = torch.stack([p0[0], torch.zeros_like(p0[0]), p0[2]])
    offset = -(rot @ shift)
    new_pose, new_t = transform_body(pose, transl, j0, rot, offset)
    return new_pose, new_t, rot, offset


def scene_frame(pelvis0: np.ndarray, obj_t0: np.ndarray, table: dict | None = None,
                facing: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(rot (3,3), offset (3,)) of the world -> scene map p_scene = rot p + offset: origin under
    the object, +Z facing it across the table edge the person stood at (``facing``: the pelvis's
    forward axis at the grasp, (3,); default: from the start pelvis to the object), or along
    ``facing`` without a table (geometry/frames.py; the pipeline's rule for the same edge)."""
    toward = (obj_t0 - pelvis0) if facing is None else np.asarray(facing, float)
    yaw = facing_yaw(obj_t0[[0, 2]], toward[[0, 2]], table)
    rot = np_rotation_about_y(-yaw)
    origin = np.array([obj_t0[0], 0.0, obj_t0[2]])
    return rot, -rot @ origin


def facing_at_grasp(seq) -> np.ndarray:
    """(3,) the pelvis's forward axis (world) at a sequence's grasp frame: where its person faced."""
    g = min(int(seq.grasp_frame), seq.n_frames - 1)
    return rot6d_to_matrix(torch.as_tensor(seq.pose[g, 0], dtype=torch.float64)).numpy()[:, 2]


def rhand99_ids(body) -> np.ndarray:
    """99 fixed right-hand vertex ids: farthest-point sampling of body.rhand_ids in the rest pose."""
    from ..body.data import farthest_point_ids
    ids = body.rhand_ids.numpy()
    if len(ids) < 99:
        return np.resize(ids, 99)
    v = body.data.v_template[ids]
    return ids[farthest_point_ids(v, 99)]


# ----------------------------------------------------------------------------- processing

def corpus_hash(files: list[Path], body) -> str:
    h = hashlib.sha1(CACHE_VERSION.encode())
    h.update(body.model_id().encode())
    h.update(np.ascontiguousarray(bps_mod.basis().numpy()).tobytes())
    for f in files:
        st = f.stat()
        h.update(f"{f.name}|{f.parent.name}|{st.st_size}|{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def _nearest_offsets(mesh: trimesh.Trimesh, pts_obj: np.ndarray) -> np.ndarray:
    closest, _, _ = trimesh.proximity.closest_point(mesh, pts_obj)
    return closest - pts_obj


def _process_sequence(seq, body, r99: np.ndarray, rng_seed: int) -> dict:
    t = seq.n_frames
    betas = torch.as_tensor(seq.betas, dtype=torch.float32)
    pose = torch.as_tensor(seq.pose, dtype=torch.float32)
    transl = torch.as_tensor(seq.transl, dtype=torch.float32)
    bb = betas[None].expand(t, -1)
    with torch.no_grad():
        markers = body.markers(bb, pose, transl)                     # (T, 99, 3)
        j0 = body.rest_joints(betas[None])[0, 0]
    fc = foot_contact_labels(markers[:, body.foot_marker_idx].double(), fps=seq.fps).numpy().astype(np.float32)
    # scene frame
    pel0 = (j0 + transl[0]).double().numpy()
    o_t = seq.obj_transl.astype(np.float64)
    o_r = rot6d_to_matrix(torch.as_tensor(seq.obj_rot6d, dtype=torch.float64)).numpy()
    rs, off = scene_frame(pel0, o_t[0], seq.table, facing_at_grasp(seq))
    ri, rf = rs @ o_r[0], rs @ o_r[-1]
    ti, tf = rs @ o_t[0] + off, rs @ o_t[-1] + off
    sampler = np.concatenate([ti, matrix_to_rot6d(torch.as_tensor(ri)).numpy(), tf - ti,
                              matrix_to_rot6d(torch.as_tensor(rf @ ri.T)).numpy()])  # (18,)
    # grasp keyframes
    keys = [min(seq.grasp_frame, t - 1), t - 1]
    kp, kt = transform_body(pose[keys], transl[keys], j0, torch.as_tensor(rs, dtype=torch.float32),
                            torch.as_tensor(off, dtype=torch.float32))
    kb = betas[None].expand(2, -1)
    ids = torch.cat([body.sample_ids, torch.as_tensor(r99, dtype=torch.long)])
    with torch.no_grad():
        verts = body.vertices_at(ids, kb, kp, kt).double().numpy()   # (2, 499, 3) scene frame
        _, rel, _ = body.skeleton(kb, rot6d_to_matrix(kp), kt)
    head = rel[:, JOINT_INDEX["head"], :3, 2].double().numpy()                          # head's +Z in the scene frame
    mesh = seq.obj_mesh
    rng = np.random.default_rng(rng_seed)
    samples, _ = trimesh.sample.sample_surface(mesh, N_BPS_SAMPLES, seed=int(rng.integers(2 ** 31)))
    g: dict[str, Any] = {"pose": kp, "transl": kt, "obj_t": [], "obj_r": [], "bps": [], "verts400": [],
         "offsets400": [], "rhand_offsets": [], "head_dir": []}
    for k, f in enumerate(keys):
        r_s = rs @ o_r[f]
        t_s = rs @ o_t[f] + off
        g["obj_t"].append(t_s)
        g["obj_r"].append(matrix_to_rot6d(torch.as_tensor(r_s)).numpy())
        pts = samples @ r_s.T
        g["bps"].append(bps_mod.encode(torch.as_tensor(pts, dtype=torch.float32)[None])[0].numpy())
        local = (verts[k] - t_s) @ r_s                                 # object frame
        offs = _nearest_offsets(mesh, local) @ r_s.T                   # back to scene axes
        g["verts400"].append(verts[k, :400])
        g["offsets400"].append(offs[:400])
        g["rhand_offsets"].append(offs[400:])
        g["head_dir"].append(head[k] / max(np.linalg.norm(head[k]), 1e-9))
    grasp = {k: torch.as_tensor(np.asarray(v), dtype=torch.float32) if not torch.is_tensor(v) else v
             for k, v in g.items()}
    return {"markers": markers, "foot_contact": torch.as_tensor(fc), "sampler": torch.as_tensor(
        sampler, dtype=torch.float32), "grasp": grasp, "j0": j0}


class Corpus:
    """All processed tensors of one corpus folder (loaded from / saved to the single cache file)."""

    def __init__(self, data: dict, folder: Path, cache_path: Path | None):
        self.data, self.folder, self.cache_path = data, folder, cache_path

    @property
    def names(self) -> list[str]:
        return self.data["names"]

    def __len__(self) -> int:
        return len(self.data["names"])

    @classmethod
    def load(cls, folder: str | os.PathLike, body, cache: bool = True, progress: bool = False,
             cache_dir: str | os.PathLike | None = None) -> Corpus:
        folder = Path(folder)
        files = grab_files(folder)
        if not files:
            raise InputError(f"{folder}: no GRAB-layout sequences (<folder>/**/s<k>/*.npz)")
        key = corpus_hash(files, body)
        path = _cache_path(folder, key, cache_dir)
        if cache and path.exists():
            try:
                return cls(torch.load(path, weights_only=True), folder, path)
            except Exception as e:  # noqa: BLE001 - a stale or damaged cache is rebuilt, never trusted
                warnings.warn(f"{path}: unreadable cache ({e}); rebuilding", stacklevel=2)
        data = _build(files, body, progress)
        data["hash"] = key
        if cache:
            import io

            from ..io_utils import atomic_write_bytes
            buf = io.BytesIO()
            torch.save(data, buf)
            try:
                atomic_write_bytes(path, buf.getvalue())
            except (InputError, OSError) as e:
                warnings.warn(f"could not write the dataset cache {path}: {e}", stacklevel=2)
        return cls(data, folder, path if cache else None)

    def select(self, split: str | None, mode: str = "object", test_objects=None,
               test_subjects=None) -> list[int]:
        """Sequence indices of a split ('train', 'test' or None = all)."""
        idx = list(range(len(self)))
        if split is None:
            return idx
        train, test = split_indices(self.data["objects"], self.data["subjects"], mode,
                                    test_objects, test_subjects)
        if split not in ("train", "test"):
            raise ValueError(f"split must be 'train', 'test' or None, got {split!r}")
        return train if split == "train" else test


def _cache_path(folder: Path, key: str, cache_dir) -> Path:
    name = f".toho_cache_{key}.pt"
    if cache_dir is not None:
        return Path(cache_dir) / name
    if os.access(folder, os.W_OK):
        return folder / name
    from ..paths import cache_dir as user_cache
    return user_cache() / f"{folder.name}_{name[1:]}"


def _build(files: list[Path], body, progress: bool) -> dict:
    from tqdm import tqdm
    r99 = rhand99_ids(body)
    out: dict[str, Any] = {"names": [], "tasks": [], "objects": [], "subjects": [], "betas": [], "pose": [],
           "transl": [], "markers": [], "foot_contact": [], "sampler": [], "j0": [], "grasp_frame": [],
           "lengths": [], "unreadable": [], "rhand99_ids": torch.as_tensor(r99)}
    gkeys = ("pose", "transl", "obj_t", "obj_r", "bps", "verts400", "offsets400", "rhand_offsets",
             "head_dir")
    grasp: dict[str, list] = {k: [] for k in gkeys}
    for f in tqdm(files, desc="dataset", disable=not progress):
        try:
            seq = load_grab_sequence(f, body)
            proc = _process_sequence(seq, body, r99, int(hashlib.sha1(seq.name.encode()).hexdigest()[:8], 16))
        except TohoError as e:
            out["unreadable"].append(f"{f}: {e}")
            continue
        out["names"].append(seq.name)
        out["tasks"].append(TASKS.index(seq.task))
        out["objects"].append(seq.object_name)
        out["subjects"].append(seq.subject)
        out["betas"].append(torch.as_tensor(seq.betas))
        out["pose"].append(torch.as_tensor(seq.pose))
        out["transl"].append(torch.as_tensor(seq.transl))
        out["markers"].append(proc["markers"])
        out["foot_contact"].append(proc["foot_contact"])
        out["sampler"].append(proc["sampler"])
        out["j0"].append(proc["j0"])
        out["grasp_frame"].append(int(seq.grasp_frame))
        out["lengths"].append(seq.n_frames)
        for k in gkeys:
            grasp[k].append(proc["grasp"][k])
    if not out["names"]:
        raise InputError(f"no readable sequences; reasons: {out['unreadable'][:5]}")
    for k in ("betas", "sampler", "j0"):
        out[k] = torch.stack(out[k])
    for k in ("pose", "transl", "markers", "foot_contact"):
        out[k] = torch.cat(out[k])                     # frames of all sequences, back to back
    out["starts"] = torch.as_tensor(np.concatenate([[0], np.cumsum(out["lengths"])[:-1]]))
    out["lengths"] = torch.as_tensor(out["lengths"])
    out["tasks"] = torch.as_tensor(out["tasks"])
    out["grasp_frame"] = torch.as_tensor(out["grasp_frame"])
    out["grasp"] = {k: torch.cat(v) for k, v in grasp.items()}  # 2 rows per sequence
    return out


# ----------------------------------------------------------------------------- datasets

class _Base(Dataset):
    def __init__(self, corpus: Corpus | str | os.PathLike, body=None, split: str | None = None,
                 split_mode: str = "object", test_objects=None, test_subjects=None,
                 cache: bool = True):
        if not isinstance(corpus, Corpus):
            if body is None:
                raise InputError("pass the BodyModel the networks use (body=...)")
            corpus = Corpus.load(corpus, body, cache=cache)
        self.corpus = corpus
        self.seqs = corpus.select(split, split_mode, test_objects, test_subjects)


class SamplerDataset(_Base):
    """One row per sequence: task, betas, initial object pose and the final offset (scene frame)."""

    def __len__(self) -> int:
        return len(self.seqs)

    def __getitem__(self, i: int) -> dict:
        d = self.corpus.data
        s = self.seqs[i]
        row = d["sampler"][s]
        task = d["tasks"][s]
        return {"task": task.long(), "task_onehot": torch.nn.functional.one_hot(task, len(TASKS)).float(),
                "betas": d["betas"][s], "obj_t0": row[:3], "obj_r0": row[3:9], "off_t": row[9:12],
                "off_r": row[12:18]}


class GraspDataset(_Base):
    """Two rows per sequence (grasp frame, final frame), scene frame; see the module docstring."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.rows = [2 * s + k for s in self.seqs for k in (0, 1)]
        self.rhand99_ids = self.corpus.data["rhand99_ids"]

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, i: int) -> dict:
        d = self.corpus.data
        r = self.rows[i]
        s = r // 2
        g = d["grasp"]
        item = {k: g[k][r] for k in g}
        item.update({"betas": d["betas"][s], "task": d["tasks"][s].long(),
                     "obj_name": d["objects"][s], "keyframe": torch.tensor(r % 2)})
        return item


def window_phase(markers: Tensor, transl: Tensor) -> Tensor:
    """(2,) gait clock [phi0, cycles] of a window from its heel markers (T, 99, 3) and root
    translation (T, 3) (gait_phase.py); zeros where the window does not walk (< 0.3 m)."""
    from ..metrics import heel_marker_idx
    from .gait_phase import separation, window_clock
    move = (transl[-1] - transl[0])[[0, 2]].double().numpy()
    if float(np.linalg.norm(move)) < 0.3:
        return torch.zeros(2)
    h = markers[:, heel_marker_idx()].double().numpy()
    return torch.tensor(window_clock(separation(h[:, 0], h[:, 1], move)), dtype=torch.float32)


class WindowDataset(_Base):
    """64-frame windows (stride 16) of every sequence, canonicalized to the window frame."""

    def __init__(self, *a, window: int = WINDOW, stride: int = STRIDE, **kw):
        super().__init__(*a, **kw)
        d = self.corpus.data
        self.window = window
        self.index = [(s, st) for s in self.seqs for st in window_starts(int(d["lengths"][s]), window, stride)]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        d = self.corpus.data
        s, st = self.index[i]
        a = int(d["starts"][s]) + st
        sl = slice(a, a + self.window)
        pose, transl, rot, off = canonicalize_window(d["pose"][sl], d["transl"][sl], d["j0"][s])
        markers = d["markers"][sl] @ rot.T + off
        return {"pose": pose, "transl": transl, "betas": d["betas"][s], "markers": markers,
                "phase": window_phase(markers, transl),
                "foot_contact": d["foot_contact"][sl], "task": d["tasks"][s].long(),
                "seq": torch.tensor(s), "start": torch.tensor(st)}

"""Per-frame body geometry of a Take for display: vertices, joints, markers, right-hand speed.

Skins one frame on demand (what a drag or a scrub needs, a few ms) and caches it; ``bake_all`` fills
the rest in chunks (run it on a worker thread) so playback reads from the cache. Headless (torch).
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import scipy.sparse as sp
import torch

RIGHT_WRIST = 21


def joint_track(body: Any, betas: torch.Tensor, pose: torch.Tensor, transl: torch.Tensor,
                joint: int) -> torch.Tensor:
    """(T, 3) world position of one joint over a take: only its chain to the root is posed."""
    from toho_core.geometry.rotations import rot6d_to_matrix
    parents = [int(p) for p in body.parents.tolist()]
    chain = [joint]
    while parents[chain[-1]] >= 0:
        chain.append(parents[chain[-1]])
    chain.reverse()
    with torch.no_grad():
        rest = body.rest_joints(betas.reshape(1, -1))[0]                 # (55, 3)
        rot = rot6d_to_matrix(pose[:, chain])                            # (T, C, 3, 3)
        g_rot = rot[:, 0]
        pos = rest[chain[0]] + transl                                    # root: rotates about itself
        for c in range(1, len(chain)):
            k, par = chain[c], chain[c - 1]
            pos = pos + (g_rot @ (rest[k] - rest[par]))
            g_rot = g_rot @ rot[:, c]
    return pos


class NormalsOp:
    """Per-vertex normals of a fixed triangle topology: a sparse vertex-face incidence product."""

    def __init__(self, faces: np.ndarray, n_vertices: int) -> None:
        f = np.asarray(faces, dtype=np.int64)
        self.faces = f
        rows = f.ravel()
        cols = np.repeat(np.arange(len(f)), 3)
        self.incidence = sp.csr_matrix((np.ones(len(rows), np.float32), (rows, cols)),
                                       shape=(n_vertices, len(f)))

    def __call__(self, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        a, b, c = v[self.faces[:, 0]], v[self.faces[:, 1]], v[self.faces[:, 2]]
        fn = np.cross(b - a, c - a)  # area-weighted face normals
        vn = self.incidence @ fn
        vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
        if out is not None:
            out[:] = vn
            return out
        return vn.astype(np.float32)



_NORMAL_OPS: dict[int, NormalsOp] = {}


def normals_op(body: Any) -> NormalsOp:
    """One NormalsOp per body model (its topology never changes)."""
    op = _NORMAL_OPS.get(id(body))
    if op is None or op.incidence.shape[0] != int(body.num_vertices):
        op = _NORMAL_OPS[id(body)] = NormalsOp(np.asarray(body.faces), int(body.num_vertices))
    return op


class FrameSource:
    """Lazily skinned frames of one take on one body."""

    def __init__(self, take: Any, body: Any) -> None:
        self.take, self.body = take, body
        self.n = take.n_frames
        self._lock = threading.Lock()
        self._verts: np.ndarray | None = None
        self._joints: np.ndarray | None = None
        self._done = np.zeros(self.n, dtype=bool)
        self._betas = take.betas.detach().float().reshape(1, -1)
        self._pose = take.pose.detach().float()
        self._transl = take.transl.detach().float()
        self._hand_speed: np.ndarray | None = None
        self._normals: np.ndarray | None = None   # (T, V, 3), filled by bake_all
        self.cancelled = False

    def _compute(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        with torch.no_grad():
            out = self.body(self._betas.expand(b - a, -1), self._pose[a:b], self._transl[a:b])
        return out.vertices.numpy().astype(np.float32, copy=False), \
            out.joints.numpy().astype(np.float32, copy=False)

    def _store(self, a: int, v: np.ndarray, j: np.ndarray) -> None:
        with self._lock:
            if self._verts is None:
                self._verts = np.empty((self.n,) + v.shape[1:], np.float32)
                self._joints = np.empty((self.n,) + j.shape[1:], np.float32)
            self._verts[a:a + len(v)] = v
            self._joints[a:a + len(j)] = j
            self._done[a:a + len(v)] = True

    def frame(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (V,3), joints (55,3)) of frame ``i`` (clamped)."""
        i = int(min(max(i, 0), self.n - 1))
        if not self._done[i]:
            v, j = self._compute(i, i + 1)
            self._store(i, v, j)
        return self._verts[i], self._joints[i]

    def markers(self, i: int) -> np.ndarray:
        v, _ = self.frame(i)
        return v[self.body.marker_ids.numpy()]

    def bake_all(self, chunk: int = 16) -> bool:
        """Skin every frame not cached yet (and its normals); stops early (False) when ``cancelled``."""
        if self._normals is not None:
            return True
        i = 0
        while i < self.n:
            if self.cancelled:
                return False
            if self._done[i]:
                i += 1
                continue
            b = min(i + chunk, self.n)
            v, j = self._compute(i, b)
            self._store(i, v, j)
            i = b
        # vertex normals too: playback then only copies arrays on the UI thread
        op = normals_op(self.body)
        normals = np.empty_like(self._verts)
        for f in range(self.n):
            if self.cancelled:
                return False
            op(self._verts[f], out=normals[f])
        self._normals = normals
        return True

    def normals(self, i: int) -> np.ndarray | None:
        """(V, 3) vertex normals of frame ``i`` once baked, else None (the viewer computes them)."""
        n = self._normals
        return None if n is None else n[int(min(max(i, 0), self.n - 1))]

    @property
    def complete(self) -> bool:
        return bool(self._done.all())

    def hand_speed(self) -> np.ndarray:
        """(T,) speed of the right wrist in m/s (forward kinematics of its chain only)."""
        if self._hand_speed is None:
            p = joint_track(self.body, self._betas, self._pose, self._transl, RIGHT_WRIST).numpy()
            d = np.linalg.norm(np.diff(p, axis=0), axis=1) * float(self.take.fps)
            self._hand_speed = np.concatenate([d[:1], d]) if len(d) else np.zeros(self.n)
        return self._hand_speed

    def object_matrix(self, i: int) -> np.ndarray:
        i = int(min(max(i, 0), self.n - 1))
        m = np.eye(4)
        m[:3, :3] = self.take.obj_rot[i].detach().cpu().numpy()
        m[:3, 3] = self.take.obj_transl[i].detach().cpu().numpy()
        return m

    def contact(self, i: int) -> bool:
        c = self.take.contact
        return bool(c[int(min(max(i, 0), self.n - 1))]) if c is not None else False

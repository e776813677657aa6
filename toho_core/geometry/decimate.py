"""Mesh decimation by vertex clustering (numpy only): for user meshes far finer than we can use.

Why clustering: it is a few array passes (a 1.3 M-face mesh in ~2 s on 2 cores), needs no
compiled dependency, and keeps the shape to within one cell, far finer than the object's
SDF grid (~3-5 mm cells) and the goal net's BPS; quadric decimation would keep detail nothing
downstream can see. The result may lose watertightness: the SDF then uses its voxel sign.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh


def cluster_vertices(vertices: np.ndarray, faces: np.ndarray, cell: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Merge the vertices in each cubic cell of side ``cell`` into their mean; drop the faces
    that collapse (two corners in one cell) and duplicates. -> (vertices, faces)."""
    ijk = np.floor((vertices - vertices.min(0)) / cell).astype(np.int64)
    n = ijk.max(0) + 1
    key = (ijk[:, 0] * n[1] + ijk[:, 1]) * n[2] + ijk[:, 2]   # one int per cell: a 1-D unique
    _, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    out_v = np.zeros((len(counts), 3))
    np.add.at(out_v, inv, vertices)
    out_v /= counts[:, None]
    f = inv[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    s = np.sort(f, axis=1)
    m = len(out_v)
    if m < 2_000_000:   # m^3 fits an int64: one int per face
        _, first = np.unique((s[:, 0] * m + s[:, 1]) * m + s[:, 2], return_index=True)
    else:
        _, first = np.unique(s, axis=0, return_index=True)
    return out_v, f[np.sort(first)]


def decimate(mesh: trimesh.Trimesh, target_faces: int,
             progress: Callable[[float, str], None] | None = None) -> trimesh.Trimesh:
    """A mesh with at most ``target_faces`` faces (the input if it has no more)."""
    if len(mesh.faces) <= target_faces:
        return mesh
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    # about two faces per cell of the surface: start there, grow the cell until it fits
    cell = float(np.sqrt(2.0 * mesh.area / target_faces))
    for i in range(12):
        if progress is not None:
            progress(i / 12, f"decimating {len(f)} faces to {target_faces}")
        nv, nf = cluster_vertices(v, f, cell)
        if len(nf) <= target_faces:
            break
        cell *= max(1.05, float(np.sqrt(len(nf) / target_faces)))
    out = trimesh.Trimesh(nv, nf, process=True)
    if progress is not None:
        progress(1.0, f"decimated to {len(out.faces)} faces")
    return out

"""How deep points are inside a closed, posed surface patch, by the nearest vertex's normal.

For a closed surface the sign of ``(p - v) . n`` at the nearest vertex ``v`` (outward normal ``n``)
says inside or outside, and its size is the depth, good near the surface (where it matters: a
hand at a face). Used for the head (the quality suite's hand in the face, quality/face.py, and the
task targets' back-off, optim/task_target.py); only points within ``near`` of the surface count.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import Tensor


def vertex_normals(v: Tensor, faces: Tensor) -> Tensor:
    """(M, D, 3) posed vertices, (F, 3) faces -> (M, D, 3) unit area-weighted vertex normals."""
    a, b, c = (v[:, faces[:, i]] for i in range(3))
    fn = torch.cross(b - a, c - a, dim=-1)                                 # (M, F, 3), |.| = 2 area
    n = torch.zeros_like(v)
    for i in range(3):
        n.index_add_(1, faces[:, i], fn)
    return n / n.norm(dim=-1, keepdim=True).clamp_min(1e-12)


def depth_inside(p: Tensor, v: Tensor, n: Tensor, near: float) -> Tensor:
    """(M, P, 3) points, (M, D, 3) surface vertices with their normals -> (M, P) each point's depth
    inside (m, 0 outside or farther than ``near`` from every vertex)."""
    d, j = torch.cdist(p, v).min(-1)                                        # (M, P)
    vj = torch.gather(v, 1, j[..., None].expand(-1, -1, 3))
    nj = torch.gather(n, 1, j[..., None].expand(-1, -1, 3))
    return (-((p - vj) * nj).sum(-1)).clamp_min(0) * (d < near)


def depth_inside_tree(p: np.ndarray, v: np.ndarray, n: np.ndarray, near: float) -> np.ndarray:
    """:func:`depth_inside` of one surface for many points, the nearest vertex from a k-d tree:
    (P, 3) points, (D, 3) vertices and their normals -> (P,) depths (exact per pair; for the
    planners, which ask for thousands of moved points at once)."""
    d, j = cKDTree(v).query(p, distance_upper_bound=near)                  # j = D where d > near
    inside = d < near
    out = np.zeros(len(p))
    jj = j[inside]
    out[inside] = np.maximum(-((p[inside] - v[jj]) * n[jj]).sum(-1), 0.0)
    return out

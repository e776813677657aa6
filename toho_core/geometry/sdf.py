"""Signed distance to an object mesh: exact (trimesh) for checks, and a grid for loops (torch).

Sign convention everywhere: negative inside the object, positive outside (metres).
The grid is built once per mesh from dense surface samples and their normals (point-to-plane near the
surface, point distance further out) and queried with trilinear interpolation (``grid_sample``), so
it is batched and differentiable: the grasp refinement and the metrics both use it.

Inside/outside: a watertight mesh takes the sign of the samples' normals. A mesh with holes
(scans, CAD exports, decimated meshes) cannot: its normals may point anywhere near a hole, and
an open sheet has no inside at all. Its sign comes from a voxel closing instead (orientation-
free): the grid cells the surface passes through, closed over small gaps, filled; cells
enclosed by that shell are inside. Every open surface also counts as a thin plate
(``SHELL_HALF_M`` each side), so a hand touching a sheet still meets a surface with two sides.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
import trimesh
from scipy import ndimage
from scipy.spatial import cKDTree

SHELL_HALF_M = 0.001   # an open surface is a 2 mm plate: under the 5 mm contact distance
CLOSE_CELLS = 1        # voxel closing radius (cells): holes up to ~2 cells (~1 cm) close;
#                        wider would also fill a mug handle's gap


def exact_signed_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(N,3) -> (N,) exact signed distance (slow; for tests and small sets). Negative inside."""
    closest, dist, tri = trimesh.proximity.closest_point(mesh, points)
    inside = mesh.contains(points) if mesh.is_watertight else np.zeros(len(points), bool)
    return np.where(inside, -dist, dist)


class ObjectSDF:
    """A signed-distance grid over an object's bounding box (object frame).

    resolution: cells along the longest side; margin: padding around the box (m).
    Outside the grid the distance is continued by the distance to the grid box.
    """

    def __init__(self, mesh: trimesh.Trimesh, resolution: int = 64, margin: float = 0.06,
                 n_samples: int = 60000, seed: int = 0):
        lo, hi = mesh.bounds
        lo, hi = lo - margin, hi + margin
        cell = float((hi - lo).max()) / (resolution - 1)
        dims = np.ceil((hi - lo) / cell).astype(int) + 1
        self.lo = lo.astype(np.float32)
        self.hi = (lo + (dims - 1) * cell).astype(np.float32)
        self.cell = cell
        gx, gy, gz = (lo[i] + cell * np.arange(dims[i]) for i in range(3))
        grid = np.stack(np.meshgrid(gx, gy, gz, indexing="ij"), -1).reshape(-1, 3)
        self.watertight = bool(mesh.is_watertight and mesh.is_winding_consistent)
        unsigned, sign = self._distance_from_samples(mesh, grid, n_samples, seed)
        if self.watertight:
            vals = (unsigned * sign).reshape(dims)
        else:
            d = unsigned.reshape(dims)
            vals = np.where(_voxel_inside(d, cell), -d, d) - SHELL_HALF_M
        g = torch.as_tensor(vals.astype(np.float32))  # (X, Y, Z)
        # grid_sample wants (N, C, D, H, W) with W indexed by x: store as (1,1,Z,Y,X)
        self.grid = g.permute(2, 1, 0)[None, None].contiguous()
        self._lo_t = torch.as_tensor(self.lo)
        self._hi_t = torch.as_tensor(self.hi)

    @staticmethod
    def _distance_from_samples(mesh, pts, n_samples, seed) -> tuple[np.ndarray, np.ndarray]:
        """(unsigned distance, sign from the sample normals) of each point."""
        samples, face_idx = trimesh.sample.sample_surface_even(mesh, n_samples, seed=seed) \
            if hasattr(trimesh.sample, "sample_surface_even") else trimesh.sample.sample_surface(mesh, n_samples)
        if len(samples) < n_samples // 2:  # even sampling can under-deliver on tiny meshes
            samples, face_idx = trimesh.sample.sample_surface(mesh, n_samples, seed=seed)
        normals = mesh.face_normals[face_idx]
        samples = np.concatenate([samples, mesh.vertices])
        normals = np.concatenate([normals, mesh.vertex_normals])
        tree = cKDTree(samples)
        k = 4
        dist, idx = tree.query(pts, k=k, workers=-1)
        diff = pts[:, None, :] - samples[idx]  # (N, k, 3)
        plane = (diff * normals[idx]).sum(-1)  # point-to-plane distances
        sign = np.sign(plane.mean(1))
        sign[sign == 0] = 1
        near = dist[:, 0] < 0.01
        return np.where(near, np.abs(plane).mean(1), dist[:, 0]), sign

    def query(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 3) object-frame points -> (...,) signed distance; differentiable in points."""
        shape = points.shape[:-1]
        p = points.reshape(1, -1, 1, 1, 3)
        lo, hi = self._lo_t.to(points), self._hi_t.to(points)
        u = 2 * (p - lo) / (hi - lo) - 1  # [-1, 1]
        inside = F.grid_sample(self.grid.to(points), u.clamp(-1, 1), mode="bilinear",
                               padding_mode="border", align_corners=True).reshape(shape)
        # continuation outside the box: add the distance from the point to the box
        flat = points.reshape(-1, 3)
        out = (torch.clamp(lo - flat, min=0) + torch.clamp(flat - hi, min=0)).norm(dim=-1).reshape(shape)
        return inside + out

    def query_posed(self, points: torch.Tensor, rot: torch.Tensor, transl: torch.Tensor) -> torch.Tensor:
        """World points (B, N, 3) against the object at pose (rot (B,3,3), transl (B,3)) -> (B, N)."""
        local = (points - transl[:, None]) @ rot  # R^T (p - t), row-vector form
        return self.query(local)


def _voxel_inside(d: np.ndarray, cell: float) -> np.ndarray:
    """Inside mask of a grid from its unsigned distances (X, Y, Z) alone, for open meshes.

    The shell (points within a cell of the surface) is closed over gaps of ``CLOSE_CELLS``
    cells and filled; filled points off the shell are inside. A shell point takes the side of
    its nearest point off the shell, so the sign flips at the surface, not a cell away from it."""
    shell = d < cell
    k = CLOSE_CELLS
    closed = ndimage.binary_closing(np.pad(shell, k), np.ones((3, 3, 3), bool), iterations=k)
    closed = closed[(slice(k, -k),) * 3] | shell
    core = ndimage.binary_fill_holes(closed) & ~shell
    if not core.any():
        return core                                      # an open sheet or shell: no inside
    idx = ndimage.distance_transform_edt(shell, return_distances=False, return_indices=True)
    return core | (shell & core[tuple(idx)])

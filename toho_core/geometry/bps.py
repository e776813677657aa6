"""Basis point set (BPS) encoding of an object: distance from 1024 fixed points to the object surface.

The basis is fixed and shipped (``assets/bps_basis_1024.npy``): points uniform in a ball of radius
0.15 m, like GOAL's. Regenerate with :func:`make_basis` (seeded, deterministic).
"""

from __future__ import annotations

import numpy as np
import torch

from ..paths import asset

BPS_RADIUS = 0.15
N_BPS = 1024
N_BPS_SAMPLES = 2048  # surface samples of an object the BPS distances are taken to (data and pipeline)
_BASIS: torch.Tensor | None = None


def make_basis(n: int = N_BPS, radius: float = BPS_RADIUS, seed: int = 13) -> np.ndarray:
    """(n, 3) points uniform in a ball (rejection sampling with a fixed seed)."""
    rng = np.random.default_rng(seed)
    pts: list[np.ndarray] = []
    count = 0
    while count < n:
        p = rng.uniform(-1, 1, size=(4 * n, 3))
        p = p[(p ** 2).sum(1) <= 1]
        pts.append(p)
        count += len(p)
    return (np.concatenate(pts)[:n] * radius).astype(np.float32)


def basis() -> torch.Tensor:
    """The shipped basis, (1024, 3) float32; made and saved on first use if missing."""
    global _BASIS
    if _BASIS is None:
        path = asset("bps_basis_1024.npy")
        if path.exists():
            b = np.load(path, allow_pickle=False)
        else:
            b = make_basis()
        _BASIS = torch.as_tensor(b, dtype=torch.float32)
    return _BASIS


def encode(points: torch.Tensor, centre: torch.Tensor | None = None) -> torch.Tensor:
    """BPS distances of point clouds.

    points: (B, N, 3) object surface samples, already in the frame the basis is laid in.
    centre: optional (B, 3) subtracted first. Returns (B, 1024) distances (m).
    """
    if centre is not None:
        points = points - centre[:, None]
    b = basis().to(points)
    d = torch.cdist(b[None].expand(points.shape[0], -1, -1), points)  # (B, 1024, N)
    return d.min(-1).values

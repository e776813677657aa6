"""Batched Kabsch: the rotation that best aligns two point sets (least squares), reflection-safe."""

from __future__ import annotations

import torch

Tensor = torch.Tensor


def kabsch(p: Tensor, q: Tensor, weights: Tensor | None = None) -> Tensor:
    """Rotation R minimising sum_i w_i |R p_i - q_i|^2 for centred (or direction) sets.

    p, q: (..., N, 3) point sets (not re-centred here: centre them first if they are positions).
    weights: optional (..., N). Returns (..., 3, 3) proper rotations (det = +1).
    """
    if weights is not None:
        p = p * weights[..., None]
    h = p.transpose(-1, -2) @ q  # (..., 3, 3) covariance
    u, _, vh = torch.linalg.svd(h)
    v = vh.transpose(-1, -2)
    d = torch.sign(torch.det(v @ u.transpose(-1, -2)))
    d = torch.where(d == 0, torch.ones_like(d), d)
    diag = torch.ones(h.shape[:-2] + (3,), dtype=h.dtype, device=h.device)
    diag[..., 2] = d
    return v @ torch.diag_embed(diag) @ u.transpose(-1, -2)


def rigid_fit(p: Tensor, q: Tensor) -> tuple[Tensor, Tensor]:
    """(R, t) with q ~= R p + t for (..., N, 3) correspondences."""
    pc, qc = p.mean(-2, keepdim=True), q.mean(-2, keepdim=True)
    r = kabsch(p - pc, q - qc)
    t = qc.squeeze(-2) - (r @ pc.squeeze(-2)[..., None]).squeeze(-1)
    return r, t

"""The evaluation measures of the paper (TOHO, WACV 2024, and the works it cites), batched, torch in /
torch out. The one definition of each measure and threshold: the studio, ``toho eval``, the quality
suite and ``toho data check`` all use these.

Conventions: +Y up, metres; motions at ``fps`` frames per second. Marker tensors are ``(..., T, M, 3)``
(M = 99 in our layout; pass indices for subsets). Every function accepts numpy arrays too.

Definitions (and the choices the papers leave open, fixed here once):
- ADE: mean over frames and markers of the L2 distance between generated and true markers.
- APD: mean over the K(K-1)/2 pairs of samples of their distance, where the distance of two samples
  is the mean L2 over their 3-D points (offsets: one point; marker sequences: every marker, frame).
- Foot skating: frame t (vs t-1) skates when a heel marker (LHEL, RHEL) moves more than 5 mm
  horizontally (xz) while it is below 5 cm at frame t; the ratio is over the T-1 steps. The 5 mm
  is per frame at 30 fps and scales with 30/fps, so a 4x upsampled motion is held to the same
  *speed* (15 cm/s).
- PSKL-J: per joint-coordinate channel, the power spectrum |FFT|^2 over time (full FFT), summed over
  the set of sequences, + 1e-8, normalised over frequency; KL summed over frequency, averaged over
  channels. Both directions are returned.
- Foot contact (LEMO/SAGA): a foot marker is in contact when its speed (forward difference, the
  last frame repeating the previous) < 0.22 m/s and its height < (lowest foot-marker height in the
  sequence) + 0.10 m. Accuracy = fraction of agreeing labels.
- Contact ratio: fraction of (manipulation) frames in which some right-hand vertex is within 5 mm
  of the object surface or inside it. Penetration depth per frame = max(0, -min signed distance);
  reported as max / min / mean over the frames.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

Tensor = torch.Tensor

SKATE_STEP_M = 0.005      # per frame at REFERENCE_FPS
SKATE_HEIGHT_M = 0.05
REFERENCE_FPS = 30.0
CONTACT_SPEED = 0.22      # m/s
CONTACT_HEIGHT_MARGIN = 0.10
HAND_CONTACT_M = 0.005
PSKL_EPS = 1e-8


def _t(x) -> Tensor:
    if torch.is_tensor(x):
        return x if x.is_floating_point() else x.float()
    return torch.as_tensor(np.asarray(x), dtype=torch.float64)


def _layout_index(names: Sequence[str]) -> list[int]:
    from .body.markers import marker_names
    table = {n: i for i, n in enumerate(marker_names())}
    return [table[n] for n in names]


def heel_marker_idx() -> list[int]:
    """Indices of LHEL, RHEL in the 99-marker layout."""
    return _layout_index(("LHEL", "RHEL"))


def foot_marker_idx() -> list[int]:
    """Indices of the 8 foot-contact markers in the 99-marker layout (the order of FOOT_CONTACT)."""
    from .body.markers import FOOT_CONTACT
    return _layout_index(FOOT_CONTACT)


# ---------------------------------------------------------------------------------- distances
def ade(pred, gt, reduce: bool = True) -> Tensor:
    """Average displacement error. (..., T, M, 3) x2 -> scalar (or (...,) with reduce=False)."""
    d = (_t(pred) - _t(gt)).norm(dim=-1)  # (..., T, M)
    return d.mean() if reduce else d.mean((-1, -2))


def apd(samples, sample_dim: int = 0) -> Tensor:
    """Average pairwise distance of K samples along ``sample_dim`` (points in the last axis, 3-D).

    (K, 3) offsets -> mean pairwise L2; (K, T, M, 3) marker sequences -> mean pairwise per-marker
    L2. Every axis but the sample axis and the last (the point coordinates) is averaged.
    """
    x = _t(samples).movedim(sample_dim, 0)
    k = x.shape[0]
    if k < 2:
        return torch.zeros((), dtype=x.dtype)
    i, j = torch.triu_indices(k, k, 1)
    d = (x[i] - x[j]).norm(dim=-1)  # (P, ...)
    return d.mean()


# ---------------------------------------------------------------------------------- feet
def foot_skating_ratio(markers, heel_idx: Sequence[int] | None = None, fps: float = REFERENCE_FPS,
                       floor: float = 0.0, up: int = 1, step_m: float = SKATE_STEP_M,
                       height_m: float = SKATE_HEIGHT_M) -> Tensor:
    """(..., T, M, 3) markers -> (...,) fraction of the T-1 steps in which a heel skates."""
    m = _t(markers)
    if heel_idx is None:
        heel_idx = heel_marker_idx() if m.shape[-2] == 99 else list(range(m.shape[-2]))
    h = m[..., list(heel_idx), :]                        # (..., T, H, 3)
    if h.shape[-3] < 2:
        return torch.zeros(h.shape[:-3], dtype=m.dtype)
    horiz = [a for a in range(3) if a != up]
    step = (h[..., 1:, :, :] - h[..., :-1, :, :])[..., horiz].norm(dim=-1)  # (..., T-1, H)
    height = h[..., up] - floor                                              # (..., T, H)
    low = height[..., 1:, :] < height_m
    skate = ((step > step_m * REFERENCE_FPS / fps) & low).any(-1)           # (..., T-1)
    return skate.to(m.dtype).mean(-1)


def foot_contact_labels(markers, foot_idx: Sequence[int] | None = None, fps: float = REFERENCE_FPS,
                        up: int = 1, speed: float = CONTACT_SPEED,
                        margin: float = CONTACT_HEIGHT_MARGIN) -> Tensor:
    """(..., T, M, 3) -> (..., T, F) bool foot-contact labels (F = 8 foot markers by default).

    Speed of frame t is |p_{t+1} - p_t| * fps (the last frame repeats the previous one); the floor
    is the lowest foot-marker height in the sequence.
    """
    m = _t(markers)
    if foot_idx is None:
        foot_idx = foot_marker_idx() if m.shape[-2] == 99 else list(range(m.shape[-2]))
    f = m[..., list(foot_idx), :]                         # (..., T, F, 3)
    if f.shape[-3] < 2:
        v = torch.zeros(f.shape[:-1], dtype=m.dtype)
    else:
        v = (f[..., 1:, :, :] - f[..., :-1, :, :]).norm(dim=-1) * fps  # (..., T-1, F)
        v = torch.cat([v, v[..., -1:, :]], -2)
    height = f[..., up]                                   # (..., T, F)
    ground = height.amin((-1, -2), keepdim=True)
    return (v < speed) & (height < ground + margin)


def foot_contact_accuracy(pred, gt) -> Tensor:
    """Fraction of agreeing labels. pred: bool labels or logits (> 0 means contact); gt bool."""
    p = pred if torch.is_tensor(pred) else torch.as_tensor(np.asarray(pred))
    p = p if p.dtype == torch.bool else p > 0
    g = (gt if torch.is_tensor(gt) else torch.as_tensor(np.asarray(gt))).bool()
    return (p == g).double().mean()


# ---------------------------------------------------------------------------------- spectra
def power_sum(seq) -> Tensor:
    """(N, T, J, D) -> (T, J*D) |FFT|^2 over time summed over the set (not normalised): lets an
    evaluation accumulate a large set batch by batch (add the sums, then ``normalize_power``)."""
    x = _t(seq).double()
    n, t = x.shape[:2]
    return torch.fft.fft(x.reshape(n, t, -1), dim=1).abs().pow(2).sum(0)


def normalize_power(ps: Tensor) -> Tensor:
    """+ 1e-8 and normalise each channel over frequency (axis 0)."""
    ps = ps + PSKL_EPS
    return ps / ps.sum(0, keepdim=True)


def power_spectrum(seq) -> Tensor:
    """(N, T, J, D) set of sequences -> (T, J*D) spectrum per channel, summed over the set,
    + 1e-8, normalised over frequency (each column sums to 1)."""
    return normalize_power(power_sum(seq))


def ps_kl(p: Tensor, q: Tensor) -> Tensor:
    """KL(p || q) per channel over the frequency axis 0, averaged over channels."""
    return (p * (p / q).log()).sum(0).mean()


def pskl_j(pred, gt) -> tuple[float, float]:
    """PSKL-J of joint trajectories (N, T, J, 3) (any D): returns (KL(P||GT), KL(GT||P)).

    Both sets must have the same T (resample first); they may hold different numbers of sequences.
    """
    p, g = power_spectrum(pred), power_spectrum(gt)
    if p.shape != g.shape:
        raise ValueError(f"PSKL-J needs equal frame counts and channels, got {tuple(p.shape)} vs "
                         f"{tuple(g.shape)}")
    return float(ps_kl(p, g)), float(ps_kl(g, p))


# ---------------------------------------------------------------------------------- hand-object
def contact_ratio(hand_sd, mask=None, thresh: float = HAND_CONTACT_M) -> Tensor:
    """(..., T, H) signed distances of hand vertices (negative inside) -> fraction of frames in
    contact, over the frames where ``mask`` (..., T) is true (all frames if None)."""
    sd = _t(hand_sd)
    touch = (sd.amin(-1) < thresh).to(sd.dtype)          # (..., T)
    if mask is None:
        return touch.mean(-1)
    w = _t(mask).to(sd.dtype)
    return (touch * w).sum(-1) / w.sum(-1).clamp_min(1)


def penetration_per_frame(hand_sd) -> Tensor:
    """(..., T, H) -> (..., T) depth (m, >= 0) of the deepest hand vertex inside the object."""
    return (-_t(hand_sd).amin(-1)).clamp_min(0)


def penetration_depth(hand_sd, mask=None) -> dict[str, float]:
    """Interpenetration depth over a sequence (T, H): {'max', 'min', 'mean'} of the per-frame depth
    over the frames where ``mask`` (T,) is true."""
    d = penetration_per_frame(hand_sd).reshape(-1)
    if mask is not None:
        d = d[_t(mask).reshape(-1).bool()]
    if d.numel() == 0:
        return {"max": 0.0, "min": 0.0, "mean": 0.0}
    return {"max": float(d.max()), "min": float(d.min()), "mean": float(d.mean())}


def hand_signed_distances(sdf, hand_world: Tensor, obj_rot: Tensor, obj_transl: Tensor) -> Tensor:
    """Signed distances (T, H) of world hand vertices (T, H, 3) to an ObjectSDF posed per frame
    (obj_rot (T,3,3), obj_transl (T,3)): p_object = R^T (p - t)."""
    local = torch.einsum("tji,thj->thi", obj_rot, hand_world - obj_transl[:, None])
    return sdf.query(local)

"""Two-bone limb IK on world positions and rotations (torch, batched).

Shared by the hands-over-the-table clean-up (motion/clearance.py) and the put-down's carried grasp
(optim/carry.py): the upper and lower bones keep their lengths and the middle joint stays in the
plane it bent in.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

Tensor = torch.Tensor


def rotation_between(a: Tensor, b: Tensor) -> Tensor:
    """(N, 3, 3) the smallest rotation taking direction a (N, 3) to b (N, 3) (Rodrigues)."""
    a, b = F.normalize(a, dim=-1), F.normalize(b, dim=-1)
    v = torch.linalg.cross(a, b)
    c = (a * b).sum(-1).clamp(min=-1 + 1e-6)
    k = torch.zeros(a.shape[0], 3, 3, dtype=a.dtype)
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    k = k - k.transpose(-1, -2)
    eye = torch.eye(3, dtype=a.dtype).expand_as(k)
    return eye + k + (k @ k) / (1 + c)[:, None, None]


def two_bone(s: Tensor, e: Tensor, w: Tensor, target: Tensor, g_s: Tensor, g_e: Tensor,
             straight_pole: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """Upper/middle joint global rotations (e.g. shoulder/elbow) putting the end (wrist) at
    ``target`` with the bone lengths kept and the middle joint in the plane it had (its swivel).
    s, e, w, target (N, 3) root, middle and end positions; g_s, g_e (N, 3, 3) their rotations;
    straight_pole (N, 3): the bend direction where the limb is straight (else none is taken)."""
    a = (e - s).norm(dim=-1)
    b = (w - e).norm(dim=-1)
    to = target - s
    d = to.norm(dim=-1).clamp(min=(a - b).abs() + 1e-4, max=a + b - 1e-4)
    u = F.normalize(to, dim=-1)
    side = (e - s) - ((e - s) * u).sum(-1, keepdim=True) * u            # the middle joint's swivel
    if straight_pole is not None:
        side = torch.where((side.norm(dim=-1) < 1e-6)[:, None], straight_pole, side)
    v = F.normalize(side, dim=-1, eps=1e-9)
    cos_a = ((a * a + d * d - b * b) / (2 * a * d)).clamp(-1, 1)
    e2 = s + a[:, None] * (cos_a[:, None] * u + (1 - cos_a ** 2).clamp_min(0).sqrt()[:, None] * v)
    w2 = s + d[:, None] * u
    r1 = rotation_between(e - s, e2 - s)
    r2 = rotation_between((r1 @ (w - e)[..., None])[..., 0], w2 - e2)
    return r1 @ g_s, r2 @ r1 @ g_e

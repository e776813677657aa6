"""Metrics on hand-made motions whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from toho_core import metrics as M


def _heels(t: int, xz_step: np.ndarray, height: float) -> torch.Tensor:
    """(T, 99, 3) markers: every marker far up, both heels at ``height`` moving by xz_step (T-1, 2)."""
    m = np.zeros((t, 99, 3))
    m[..., 1] = 1.0
    pos = np.concatenate([[np.zeros(2)], np.cumsum(xz_step, 0)])
    for j, h in enumerate(M.heel_marker_idx()):
        m[:, h, 0] = pos[:, 0] + 0.2 * j
        m[:, h, 2] = pos[:, 1]
        m[:, h, 1] = height
    return torch.as_tensor(m)


def test_ade_zero_and_known_offset():
    g = torch.Generator().manual_seed(0)
    a = torch.randn(4, 20, 99, 3, generator=g)
    assert float(M.ade(a, a)) == 0.0
    assert float(M.ade(a + torch.tensor([0.03, 0.04, 0.0]), a)) == pytest.approx(0.05)
    per = M.ade(a + torch.tensor([0.0, 0.0, 0.1]), a, reduce=False)
    assert per.shape == (4,) and torch.allclose(per, torch.full((4,), 0.1, dtype=per.dtype))


def test_apd_known_values():
    assert float(M.apd(torch.tensor([[0.0, 0, 0], [1.0, 0, 0]]))) == pytest.approx(1.0)
    pts = torch.tensor([[0.0, 0, 0], [1.0, 0, 0], [3.0, 0, 0]])   # pairs 1, 3, 2
    assert float(M.apd(pts)) == pytest.approx(2.0)
    seqs = torch.zeros(2, 5, 99, 3)
    seqs[1, ..., 1] = 0.5                                          # every marker 0.5 apart
    assert float(M.apd(seqs)) == pytest.approx(0.5)
    assert float(M.apd(seqs.movedim(0, 1), sample_dim=1)) == pytest.approx(0.5)
    assert float(M.apd(seqs[:1])) == 0.0


def test_skating_half_the_steps():
    step = np.zeros((20, 2))
    step[10:, 0] = 0.01                      # 1 cm / frame for the last 10 of 20 steps
    m = _heels(21, step, 0.02)
    assert float(M.foot_skating_ratio(m)) == pytest.approx(0.5)
    assert float(M.foot_skating_ratio(_heels(21, step, 0.10))) == 0.0      # lifted: not skating
    assert float(M.foot_skating_ratio(_heels(21, step * 0.4, 0.02))) == 0.0  # 4 mm < 5 mm
    diag = np.zeros((20, 2))
    diag[:5] = 0.004                         # 5.7 mm diagonal in xz: counts horizontally
    assert float(M.foot_skating_ratio(_heels(21, diag, 0.02))) == pytest.approx(0.25)
    # batched, and the threshold follows the frame rate: 2.5 mm/frame at 120 fps is 30 cm/s
    slow = _heels(21, np.full((20, 2), [0.0025, 0.0]), 0.02)
    b = torch.stack([m, slow])
    assert M.foot_skating_ratio(b).tolist() == pytest.approx([0.5, 0.0])
    assert float(M.foot_skating_ratio(slow, fps=120.0)) == pytest.approx(1.0)


def test_foot_contact_labels_and_accuracy():
    t = 30
    m = torch.zeros(t, 99, 3)
    m[..., 1] = 1.0
    foot = M.foot_marker_idx()
    m[:, foot, 1] = 0.02                                 # on the floor
    m[:, foot[0], 2] = torch.arange(t) * 0.3 / 30        # marker 0 moves at 0.3 m/s
    m[:, foot[1], 1] = 0.02 + 0.15                       # marker 1 hovers 15 cm above the lowest
    lab = M.foot_contact_labels(m, fps=30)
    assert lab.shape == (t, 8)
    assert not lab[:, 0].any() and not lab[:, 1].any() and lab[:, 2:].all()
    assert float(M.foot_contact_accuracy(lab, lab)) == 1.0
    half = lab.clone()
    half[: t // 2] = ~half[: t // 2]
    assert float(M.foot_contact_accuracy(half, lab)) == pytest.approx(0.5)
    logits = torch.where(lab, 3.0, -3.0)
    assert float(M.foot_contact_accuracy(logits, lab)) == 1.0


def test_pskl_identical_is_zero():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(8, 64, 55, 3, generator=g)
    a, b = M.pskl_j(x, x)
    assert a == pytest.approx(0, abs=1e-12) and b == pytest.approx(0, abs=1e-12)


def test_pskl_two_known_spectra():
    t, k = 64, 5
    n = torch.arange(t, dtype=torch.float64)
    p = 1 + torch.cos(2 * math.pi * k * n / t)           # DC T^2, bins +-k: T^2/4 each
    q = 1 + 0.5 * torch.cos(2 * math.pi * k * n / t)     # DC T^2, bins +-k: T^2/16 each
    sp = M.power_spectrum(p.reshape(1, t, 1, 1))[:, 0]
    assert float(sp[0]) == pytest.approx(2 / 3) and float(sp[k]) == pytest.approx(1 / 6)
    pp, qq = [2 / 3, 1 / 6, 1 / 6], [8 / 9, 1 / 18, 1 / 18]
    kl_pq = sum(a * math.log(a / b) for a, b in zip(pp, qq))
    kl_qp = sum(b * math.log(b / a) for a, b in zip(pp, qq))
    a, b = M.pskl_j(p.reshape(1, t, 1, 1), q.reshape(1, t, 1, 1))
    assert a == pytest.approx(kl_pq, abs=1e-6) and b == pytest.approx(kl_qp, abs=1e-6)
    assert a == pytest.approx(2 / 3 * math.log(3 / 4) + math.log(3) / 3, abs=1e-6)
    # the set is summed before normalising: two copies give the same answer
    a2, _ = M.pskl_j(p.reshape(1, t, 1, 1).repeat(2, 1, 1, 1), q.reshape(1, t, 1, 1))
    assert a2 == pytest.approx(a, abs=1e-9)
    with pytest.raises(ValueError):
        M.pskl_j(torch.zeros(1, 64, 2, 3), torch.zeros(1, 32, 2, 3))


def test_contact_ratio_and_penetration():
    sd = torch.full((10, 50), 0.05)
    sd[[1, 3, 5, 7], 7] = torch.tensor([0.004, -0.01, 0.0, -0.002])
    assert float(M.contact_ratio(sd)) == pytest.approx(0.4)
    mask = torch.zeros(10, dtype=torch.bool)
    mask[:4] = True                                      # manipulation frames 0-3: 1, 3 touch
    assert float(M.contact_ratio(sd, mask)) == pytest.approx(0.5)
    depth = M.penetration_per_frame(sd)
    assert depth[3] == pytest.approx(0.01) and depth[7] == pytest.approx(0.002) and depth[0] == 0
    stats = M.penetration_depth(sd)
    assert stats["max"] == pytest.approx(0.01) and stats["min"] == 0.0
    assert stats["mean"] == pytest.approx(0.012 / 10)
    stats = M.penetration_depth(sd, mask=torch.tensor([False, False, False, True] + [False] * 6))
    assert stats == {"max": pytest.approx(0.01), "min": pytest.approx(0.01), "mean": pytest.approx(0.01)}


def test_hand_signed_distances_follow_the_object_pose():
    import trimesh

    from toho_core.geometry.rotations import rotation_about_y
    from toho_core.geometry.sdf import ObjectSDF
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    sdf = ObjectSDF(box, resolution=24, n_samples=4000)
    rot = rotation_about_y(torch.tensor([0.0, math.pi / 2]))
    tr = torch.tensor([[0.0, 0, 0], [1.0, 0, 0]])
    # 2 cm outside the +x face in the object frame, posed by each frame's transform
    local = torch.tensor([0.07, 0.0, 0.0])
    world = torch.stack([rot[i] @ local + tr[i] for i in range(2)])[:, None]     # (2, 1, 3)
    d = M.hand_signed_distances(sdf, world, rot, tr)
    assert d.shape == (2, 1) and torch.allclose(d, torch.full((2, 1), 0.02), atol=4e-3)

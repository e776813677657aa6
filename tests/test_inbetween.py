"""The INR inbetweener and its baselines: API, continuity in tau, retiming, frames, post-processing."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import torch

from toho_core.geometry.rotations import axis_angle_to_rot6d, rot6d_to_axis_angle, rot6d_to_matrix, rotation_about_y
from toho_core.models.baselines import CnnInfill, CnnInfillConfig, SlerpInbetweener, resample, slerp_pose
from toho_core.models.inbetween import InbetweenConfig, InbetweenINR, InrWeights, inbetween_losses, rotate_root
from toho_core.motion.timing import preset, taus


def _endpoints(b: int = 3, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    th1 = axis_angle_to_rot6d(torch.randn(b, 55, 3, generator=g) * 0.4)
    thT = axis_angle_to_rot6d(torch.randn(b, 55, 3, generator=g) * 0.4)
    dt = torch.randn(b, 3, generator=g) * torch.tensor([1.0, 0.05, 1.0])
    t1 = torch.randn(b, 3, generator=g)
    return th1, thT, dt, t1


@pytest.fixture(scope="module")
def inr():
    torch.manual_seed(0)
    m = InbetweenINR(InbetweenConfig(head_init_std=1.0)).eval()
    with torch.no_grad():                 # a last layer as large as the others: visible motion
        m.shared_w[-1].mul_(10)
    return m


def test_default_size_fits_the_budget():
    """The default network is the one that ships, and it keeps the sizing note's budget."""
    from toho_core.models.checkpoint import load_checkpoint
    from toho_core.paths import asset
    m = InbetweenINR()
    assert m.num_parameters() * 4 < 20e6      # < 20 MB of float32
    assert m.dims == [65, 128, 256, 256, 256, 128, 341]
    macs = sum(a * b for a, b in zip(m.dims[:-1], m.dims[1:]))
    assert macs < 0.3e6                       # ~0.25 MMAC per queried frame (models/inbetween.py)
    shipped = load_checkpoint(asset("weights", "inbetween.pt"), "inbetween")["config"]
    default = InbetweenConfig()
    for k in ("window", "fourier_freqs", "inr_hidden", "rank", "hyper_width", "hyper_blocks", "hyper_head"):
        assert tuple(np.atleast_1d(shipped[k])) == tuple(np.atleast_1d(getattr(default, k))), k


def test_encode_query_shapes_and_exact_end_frames(inr):
    th1, thT, dt, t1 = _endpoints()
    with torch.no_grad():
        w = inr.encode(th1, thT, dt, t1)
        out = inr.query(w, torch.linspace(0, 1, 37))
    assert isinstance(w, InrWeights) and w.batch_size == 3
    assert out.pose.shape == (3, 37, 55, 6) and out.transl.shape == (3, 37, 3)
    assert out.contact_logits.shape == (3, 37, 8) and out.contact().dtype == torch.bool
    assert torch.allclose(out.pose[:, 0], th1, atol=1e-5) and torch.allclose(out.pose[:, -1], thT, atol=1e-5)
    assert torch.allclose(out.transl[:, 0], t1, atol=1e-5)
    assert torch.allclose(out.transl[:, -1], t1 + dt, atol=1e-5)
    # the interior is the network's, not the linear path
    lin = th1 + 0.5 * (thT - th1)
    assert (inr.query(w, torch.tensor([0.5])).pose[:, 0] - lin).abs().max() > 1e-2


def test_per_variant_tau_and_selection(inr):
    th1, thT, dt, t1 = _endpoints()
    with torch.no_grad():
        w = inr.encode(th1, thT, dt, t1)
        tau = torch.rand(3, 20, generator=torch.Generator().manual_seed(1))
        per = inr.query(w, tau)
        for i in range(3):
            one = inr.query(w.select(i), tau[i])
            assert torch.allclose(one.pose[0], per.pose[i], atol=1e-5)
            assert torch.allclose(one.transl[0], per.transl[i], atol=1e-5)
        both = InrWeights.cat([w.select(0), w.select(2)])
        assert torch.allclose(inr.query(both, tau[0]).pose[1], inr.query(w.select(2), tau[0]).pose[0],
                              atol=1e-6)
        back = InrWeights.from_state(w.state())
        assert torch.equal(inr.query(back, tau[0]).pose, inr.query(w, tau[0]).pose)


def test_grad_and_no_grad_paths_agree(inr):
    th1, thT, dt, t1 = _endpoints()
    tau = torch.linspace(0, 1, 16)
    with torch.no_grad():
        a = inr.query(inr.encode(th1, thT, dt, t1), tau)
    b = inr(th1, thT, dt, tau, t1)
    assert torch.allclose(a.pose, b.pose, atol=1e-5) and torch.allclose(a.transl, b.transl, atol=1e-5)
    assert torch.allclose(a.contact_logits, b.contact_logits, atol=1e-5)


def test_continuity_common_samples_agree(inr):
    """64, 128, 512, 1000-frame queries agree wherever their tau grids coincide (< 1e-5), and each
    agrees with the same taus queried inside one long batch."""
    th1, thT, dt, t1 = _endpoints(2)
    counts = (64, 128, 512, 1000)
    with torch.no_grad():
        w = inr.encode(th1, thT, dt, t1)
        outs = {n: inr.query(w, torch.linspace(0, 1, n, dtype=torch.float64).float()) for n in counts}
        every = torch.cat([torch.linspace(0, 1, n) for n in counts])
        big = inr.query(w, every)
    compared = 0
    for i, n in enumerate(counts):
        for m in counts[i + 1:]:
            for k in range(n):      # tau = k/(n-1) also on the m-grid when j = k (m-1)/(n-1) is integral
                f = Fraction(k, n - 1) * (m - 1)
                if f.denominator == 1:
                    j = int(f)
                    for a, b in ((outs[n].pose, outs[m].pose), (outs[n].transl, outs[m].transl)):
                        assert (a[:, k] - b[:, j]).abs().max() < 1e-5
                    compared += 1
    assert compared >= 2 * 6 + 6      # the ends always; 64~1000 (gcd 9) and 64~512 (gcd 7) more
    off = 0
    for n in counts:
        assert (big.pose[:, off:off + n] - outs[n].pose).abs().max() < 1e-5
        assert (big.transl[:, off:off + n] - outs[n].transl).abs().max() < 1e-5
        off += n
    # smooth: dense sampling has no jumps (max step shrinks with the sampling step)
    d1000 = (outs[1000].pose[:, 1:] - outs[1000].pose[:, :-1]).abs().amax()
    d128 = (outs[128].pose[:, 1:] - outs[128].pose[:, :-1]).abs().amax()
    assert d1000 < d128 / 4


def test_non_uniform_tau_retimes(inr):
    th1, thT, dt, t1 = _endpoints(1)
    curve = preset("slow-to-fast")
    tau = taus(curve, 50)
    with torch.no_grad():
        w = inr.encode(th1, thT, dt, t1)
        retimed = inr.query(w, tau)
        uniform = inr.query(w, taus(None, 50))
        for i in (0, 7, 25, 40, 49):      # frame i of the retimed motion is the motion at curve(u_i)
            single = inr.query(w, torch.tensor([curve.evaluate(i / 49)]))
            assert torch.allclose(retimed.pose[0, i], single.pose[0, 0], atol=1e-5)
    assert (retimed.pose - uniform.pose).abs().max() > 1e-3
    # SLERP's root moves along the straight line, so its progress is exactly the curve
    slerp = SlerpInbetweener()
    s = slerp.query(slerp.encode(th1, thT, dt, t1), tau)
    progress = ((s.transl[0] - t1[0]) @ dt[0]) / (dt[0] @ dt[0])
    assert torch.allclose(progress, tau, atol=1e-5)


def test_world_yaw_and_translation_equivariance(inr):
    th1, thT, dt, t1 = _endpoints()
    tau = torch.linspace(0, 1, 20)
    rot = rotation_about_y(torch.tensor([0.7, -2.0, 3.0]))
    with torch.no_grad():
        a = inr.query(inr.encode(th1, thT, dt, t1), tau)
        b = inr.query(inr.encode(rotate_root(th1, rot), rotate_root(thT, rot),
                                 (rot @ dt[..., None])[..., 0], (rot @ t1[..., None])[..., 0]), tau)
    assert torch.allclose(rotate_root(a.pose, rot), b.pose, atol=1e-4)
    assert torch.allclose((rot[:, None] @ a.transl[..., None])[..., 0], b.transl, atol=1e-4)
    assert torch.allclose(a.contact_logits, b.contact_logits, atol=1e-4)


def test_slerp_baseline():
    th1 = axis_angle_to_rot6d(torch.zeros(1, 55, 3))
    aa = torch.zeros(1, 55, 3)
    aa[0, 4, 0] = math.pi / 2                       # a knee bends 90 degrees
    thT = axis_angle_to_rot6d(aa)
    s = SlerpInbetweener()
    w = s.encode(th1, thT, torch.tensor([[1.0, 0, 2.0]]))
    out = s.query(w, torch.tensor([0.0, 0.5, 1.0]))
    ang = rot6d_to_axis_angle(out.pose[0, :, 4])
    assert torch.allclose(ang[:, 0], torch.tensor([0.0, math.pi / 4, math.pi / 2]), atol=1e-5)
    assert torch.allclose(out.transl[0, 1], torch.tensor([0.5, 0, 1.0]))
    assert out.contact_logits is None


def test_resample_hits_the_frames_and_slerps_between():
    th1, thT, _, _ = _endpoints(1)
    t = 9
    pose = slerp_pose(th1[:, None].expand(1, t, 55, 6), thT[:, None].expand(1, t, 55, 6),
                      torch.linspace(0, 1, t)[None, :, None].expand(1, t, 55))
    transl = torch.randn(1, t, 3)
    on = resample(pose, transl, torch.linspace(0, 1, t))
    assert torch.allclose(on.pose, pose, atol=1e-5) and torch.allclose(on.transl, transl)
    mid = resample(pose, transl, torch.tensor([0.5 / (t - 1)]))
    assert torch.allclose(mid.transl[0, 0], 0.5 * (transl[0, 0] + transl[0, 1]), atol=1e-6)
    # SLERP between two frames of a slerp path stays on the path
    ref = slerp_pose(th1, thT, torch.full((1, 55), 0.5 / (t - 1)))
    assert torch.allclose(rot6d_to_matrix(mid.pose[0, 0]), rot6d_to_matrix(ref[0]), atol=1e-4)


def test_cnn_baseline_api():
    torch.manual_seed(0)
    cnn = CnnInfill(CnnInfillConfig(width=32, levels=2)).eval()
    th1, thT, dt, t1 = _endpoints(2)
    with torch.no_grad():
        w = cnn.encode(th1, thT, dt, t1)
        assert w.pose.shape == (2, 64, 55, 6) and w.logits.shape == (2, 64, 8)
        assert torch.allclose(w.pose[:, 0], th1, atol=1e-5) and torch.allclose(w.pose[:, -1], thT, atol=1e-5)
        assert torch.allclose(w.transl[:, -1], t1 + dt, atol=1e-5)
        on = cnn.query(w, torch.linspace(0, 1, 64))
        assert torch.allclose(rot6d_to_matrix(on.pose), rot6d_to_matrix(w.pose), atol=1e-4)
        up = cnn.query(w, torch.linspace(0, 1, 256))
        assert up.pose.shape == (2, 256, 55, 6)
        rot = rotation_about_y(torch.tensor([1.0, -0.5]))
        w2 = cnn.encode(rotate_root(th1, rot), rotate_root(thT, rot), (rot @ dt[..., None])[..., 0],
                        (rot @ t1[..., None])[..., 0])
        assert torch.allclose(rotate_root(w.pose, rot), w2.pose, atol=1e-4)


def test_losses_backpropagate_into_both_networks(fixture_body):
    from toho_core.train.inbetween import SyntheticWindows, _collate
    ds = SyntheticWindows(fixture_body, 4, seed=0)
    batch = _collate([ds[i] for i in range(4)])
    cfg = InbetweenConfig.tiny()
    m = InbetweenINR(cfg)
    th1, thT, dt = batch["pose"][:, 0], batch["pose"][:, -1], batch["transl"][:, -1] - batch["transl"][:, 0]
    frames = torch.tensor([0, 10, 40, 63])
    out = m(th1, thT, dt, frames.float() / 63)
    loss, logs = inbetween_losses(out, batch, frames, fixture_body, cfg)
    loss.backward()
    assert set(logs) == {"pose", "transl", "marker", "contact"} and all(math.isfinite(v) for v in logs.values())
    assert m.head.weight.grad.abs().sum() > 0 and m.shared_w[0].grad.abs().sum() > 0
    # exact end frames: a perfect interior would give zero loss on the end frames
    out0 = m(th1, thT, dt, torch.tensor([0.0, 1.0]))
    l0, logs0 = inbetween_losses(out0, batch, torch.tensor([0, 63]), fixture_body, cfg)
    assert logs0["pose"] < 1e-10 and logs0["transl"] < 1e-6 and logs0["marker"] < 1e-5


def test_bundled_weights_load_and_keep_their_promises():
    """The shipped checkpoints: present, < 20 MB, loadable safely, exact end frames."""
    from toho_core.models.baselines import load_cnn_infill
    from toho_core.models.inbetween import load_inbetween
    from toho_core.paths import asset
    for name in ("inbetween.pt", "cnn_infill.pt"):
        assert asset("weights", name).stat().st_size < 20e6
    inr, cnn = load_inbetween(), load_cnn_infill()
    th1, thT, dt, t1 = _endpoints(2)
    with torch.no_grad():
        out = inr.query(inr.encode(th1, thT, dt, t1), torch.linspace(0, 1, 64))
        w = cnn.encode(th1, thT, dt, t1)
    assert torch.allclose(out.pose[:, 0], th1, atol=1e-5) and torch.allclose(out.pose[:, -1], thT, atol=1e-5)
    assert torch.allclose(out.transl[:, -1], t1 + dt, atol=1e-5)
    assert torch.allclose(w.pose[:, -1], thT, atol=1e-5)
    assert inr.checkpoint_info["step"] > 0 and cnn.checkpoint_info["step"] > 0


def test_encoded_weights_hold_no_denormals():
    """Saturated FMM gates must not produce denormal floats (they slow CPU matmuls ~100x)."""
    torch.manual_seed(0)
    m = InbetweenINR(InbetweenConfig.tiny()).eval()
    with torch.no_grad():
        m.head.weight.mul_(200.0)              # drive A B^T far into the sigmoid's tails
        w = m.encode(*_endpoints(2)[:3])
    tiny = torch.finfo(torch.float32).tiny
    for t in w.weights:
        assert not ((t != 0) & (t.abs() < tiny)).any()

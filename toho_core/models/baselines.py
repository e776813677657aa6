"""Stage 3 baselines with the inbetweener's encode/query API: SLERP and a convolutional infiller.

(a) ``SlerpInbetweener``: joint rotations by quaternion SLERP between the endpoints, root on the
    straight line. No weights; ``encode`` just keeps the endpoints.
(b) ``CnnInfill``: a 1-D convolutional motion-infilling autoencoder in the spirit of CNN-AE
    (Kaufmann et al. 2020) / SAGA's infiller. Input: a fixed 64-frame window whose interior is
    masked, i.e. replaced by the linear path between the two given endpoint frames, plus a mask
    channel; output: the residual over that path (pose 6D, root offset) and foot-contact logits,
    with the same end-frame post-processing as the INR. Other lengths or timings are *resampled*
    from the 64 frames (SLERP of joint rotations between neighbouring frames, linear root), which
    is exactly the discretisation the INR avoids.
Both work in the window frame internally (heading of theta_1) and answer in the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from ..geometry.rotations import (
    matrix_to_quaternion,
    matrix_to_rot6d,
    quaternion_to_matrix,
    rot6d_to_matrix,
    slerp_quaternion,
)
from .inbetween import (
    N_CONTACT,
    N_JOINTS,
    OUT_DIM,
    POSE_DIM,
    InbetweenOutput,
    _extra_terms,
    _rotate_out_columns,
    heading_rotation,
    rotate_root,
    tau_basis,
)

Tensor = torch.Tensor


# ---------------------------------------------------------------------------------- resampling
def slerp_pose(theta_a: Tensor, theta_b: Tensor, t: Tensor) -> Tensor:
    """Per-joint SLERP of 6D poses (..., 55, 6) x2 with weights t broadcastable to (..., 55)."""
    qa = matrix_to_quaternion(rot6d_to_matrix(theta_a))
    qb = matrix_to_quaternion(rot6d_to_matrix(theta_b))
    q = slerp_quaternion(qa, qb, t.expand(qa.shape[:-1]))
    return matrix_to_rot6d(quaternion_to_matrix(q))


def resample(pose: Tensor, transl: Tensor, tau: Tensor, logits: Tensor | None = None
             ) -> InbetweenOutput:
    """Resample a discrete motion (B, T, 55, 6), (B, T, 3) [, (B, T, C)] at tau (N,) in [0, 1]
    (frame k sits at tau = k / (T - 1)): SLERP of joint rotations between the neighbouring frames,
    linear root and logits."""
    b, t = pose.shape[:2]
    x = tau.to(pose).clamp(0, 1) * (t - 1)
    i0 = x.floor().long().clamp(0, max(t - 2, 0))
    i1 = (i0 + 1).clamp(max=t - 1)
    a = (x - i0.to(x)).clamp(0, 1)                                # (N,)
    p = slerp_pose(pose[:, i0], pose[:, i1], a.expand(b, -1)[..., None].expand(b, -1, N_JOINTS))
    lin = lambda v: v[:, i0] + a[None, :, None] * (v[:, i1] - v[:, i0])
    return InbetweenOutput(p, lin(transl), None if logits is None else lin(logits))


# ---------------------------------------------------------------------------------- (a) SLERP
@dataclass
class SlerpWeights:
    """SLERP's "weights": just the endpoints. theta_1, theta_T (B, 55, 6), dt, t_1 (B, 3)."""

    theta_1: Tensor
    theta_T: Tensor
    dt: Tensor
    t_1: Tensor

    @property
    def batch_size(self) -> int:
        return int(self.theta_1.shape[0])


class SlerpInbetweener:
    """Quaternion SLERP of every joint rotation + linear root: the classic baseline."""

    def encode(self, theta_1: Tensor, theta_T: Tensor, dt: Tensor, t_1: Tensor | None = None
               ) -> SlerpWeights:
        t_1 = torch.zeros_like(dt) if t_1 is None else t_1
        return SlerpWeights(theta_1, theta_T, dt, t_1)

    def query(self, w: SlerpWeights, tau: Tensor) -> InbetweenOutput:
        tau = torch.as_tensor(tau, dtype=w.theta_1.dtype, device=w.theta_1.device).clamp(0, 1)
        b = w.batch_size
        tt = tau[None].expand(b, -1) if tau.dim() == 1 else tau       # (B, N)
        n = tt.shape[1]
        th1 = w.theta_1[:, None].expand(b, n, N_JOINTS, 6)
        thT = w.theta_T[:, None].expand(b, n, N_JOINTS, 6)
        pose = slerp_pose(th1, thT, tt[..., None].expand(b, n, N_JOINTS))
        transl = w.t_1[:, None] + tt[..., None] * w.dt[:, None]
        return InbetweenOutput(pose, transl, None)

    def __call__(self, theta_1, theta_T, dt, tau, t_1=None) -> InbetweenOutput:
        return self.query(self.encode(theta_1, theta_T, dt, t_1), tau)


# ---------------------------------------------------------------------------------- (b) CNN
@dataclass
class CnnInfillConfig:
    version: int = 1
    window: int = 64
    width: int = 192                   # channels of every conv layer
    levels: int = 3                    # stride-2 downsamplings: 64 -> 8 frames at the bottleneck
    kernel: int = 5
    blend_frames: int = 5
    residual_lerp: bool = True
    w_pose: float = 1.0
    w_transl: float = 1.0
    w_marker: float = 1.0
    w_contact: float = 0.1
    train_frames: int = 0              # frames of the predicted window supervised per step (0: all)

    @classmethod
    def tiny(cls) -> CnnInfillConfig:
        return cls(width=32, levels=2)


@dataclass
class CnnWeights:
    """The CNN's answer for a batch of variants: the whole 64-frame window, world frame.

    pose (B, 64, 55, 6), transl (B, 64, 3) (absolute, t_1 included), logits (B, 64, 8).
    ``query`` resamples it; this is what "weights" means for a fixed-length baseline.
    """

    pose: Tensor
    transl: Tensor
    logits: Tensor

    @property
    def batch_size(self) -> int:
        return int(self.pose.shape[0])


def _conv(cin: int, cout: int, k: int, stride: int = 1) -> nn.Module:
    return nn.Sequential(nn.Conv1d(cin, cout, k, stride, padding=k // 2), nn.LeakyReLU(0.2))


class CnnInfill(nn.Module):
    """Conv encoder (stride 2 x levels) - decoder (upsample x levels) with skip connections."""

    def __init__(self, cfg: CnnInfillConfig | None = None):
        super().__init__()
        self.cfg = cfg = cfg or CnnInfillConfig()
        from .blocks import Standardizer
        cin = POSE_DIM + 3 + 1
        self.in_norm = Standardizer(POSE_DIM + 3, min_std=0.05)
        w, k = cfg.width, cfg.kernel
        self.inp = _conv(cin, w, k)
        self.down = nn.ModuleList([_conv(w, w, k, 2) for _ in range(cfg.levels)])
        self.mid = _conv(w, w, 3)
        self.up = nn.ModuleList([_conv(2 * w, w, k) for _ in range(cfg.levels)])
        self.out = nn.Conv1d(w, OUT_DIM, k, padding=k // 2)
        with torch.no_grad():
            self.out.weight.mul_(0.1)
            assert self.out.bias is not None
            self.out.bias.zero_()

    @property
    def blend_tau(self) -> float:
        return self.cfg.blend_frames / (self.cfg.window - 1)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def _net(self, x: Tensor) -> Tensor:  # (B, C, 64) -> (B, 341, 64)
        h = self.inp(x)
        skips = []
        for d in self.down:
            skips.append(h)
            h = d(h)
        h = self.mid(h)
        for u, s in zip(self.up, reversed(skips)):
            h = F.interpolate(h, size=s.shape[-1], mode="linear", align_corners=True)
            h = u(torch.cat([h, s], 1))
        return self.out(h)

    def _window_input(self, th1c: Tensor, thTc: Tensor, dt_c: Tensor, normalize: bool = True
                      ) -> Tensor:
        """The masked window: linear path between the given endpoint frames + mask (B, 334, 64)."""
        b, t = th1c.shape[0], self.cfg.window
        tau = torch.linspace(0, 1, t, dtype=th1c.dtype, device=th1c.device)
        p1, pT = th1c.reshape(b, 1, POSE_DIM), thTc.reshape(b, 1, POSE_DIM)
        pose = p1 + tau[None, :, None] * (pT - p1)                       # (B, T, 330)
        tr = tau[None, :, None] * dt_c[:, None]                           # (B, T, 3)
        feats = torch.cat([pose, tr], -1)
        feats = self.in_norm.norm(feats) if normalize else feats
        mask = torch.zeros(b, t, 1, dtype=th1c.dtype, device=th1c.device)
        mask[:, 0] = mask[:, -1] = 1
        return torch.cat([feats, mask], -1).transpose(1, 2)

    def encode(self, theta_1: Tensor, theta_T: Tensor, dt: Tensor, t_1: Tensor | None = None
               ) -> CnnWeights:
        """World endpoints -> the infilled 64-frame window (world frame)."""
        b, t = theta_1.shape[0], self.cfg.window
        t_1 = torch.zeros_like(dt) if t_1 is None else t_1
        rot = heading_rotation(theta_1)
        th1c, thTc = rotate_root(theta_1, rot), rotate_root(theta_T, rot)
        dt_c = (rot @ dt[..., None])[..., 0]
        raw = self._net(self._window_input(th1c, thTc, dt_c)).transpose(1, 2)   # (B, T, 341)
        tau = torch.linspace(0, 1, t, dtype=raw.dtype, device=raw.device)
        extra = _extra_terms(th1c, thTc, dt_c, raw[:, :1], raw[:, -1:], self.cfg.residual_lerp)
        out = raw + tau_basis(tau, self.blend_tau)[None] @ extra
        out = _rotate_out_columns(out, rot)
        pose = out[..., :POSE_DIM].reshape(b, t, N_JOINTS, 6)
        transl = out[..., POSE_DIM:POSE_DIM + 3] + t_1[:, None]
        return CnnWeights(pose, transl, out[..., POSE_DIM + 3:POSE_DIM + 3 + N_CONTACT])

    def query(self, w: CnnWeights, tau: Tensor) -> InbetweenOutput:
        """Resample the 64-frame window at tau (N,); the exact window frames at tau = k/63."""
        tau = torch.as_tensor(tau, dtype=w.pose.dtype, device=w.pose.device)
        if tau.dim() != 1:
            raise ValueError("CnnInfill.query takes a 1-D tau shared by all variants")
        return resample(w.pose, w.transl, tau, w.logits)

    def forward(self, theta_1: Tensor, theta_T: Tensor, dt: Tensor, t_1: Tensor | None = None
                ) -> InbetweenOutput:
        """Training path: the whole window (no resampling)."""
        w = self.encode(theta_1, theta_T, dt, t_1)
        return InbetweenOutput(w.pose, w.transl, w.logits)

    @torch.no_grad()
    def fit_normalizer(self, theta_1: Tensor, theta_T: Tensor, dt: Tensor) -> None:
        rot = heading_rotation(theta_1)
        x = self._window_input(rotate_root(theta_1, rot), rotate_root(theta_T, rot),
                               (rot @ dt[..., None])[..., 0], normalize=False)
        self.in_norm.fit(x[:, :-1].transpose(1, 2).reshape(-1, POSE_DIM + 3))


def load_cnn_infill(path=None) -> CnnInfill:
    """The trained CNN baseline (default: the bundled ``assets/weights/cnn_infill.pt``);
    ``model.checkpoint_info`` as :func:`~toho_core.models.checkpoint.load_network` sets it."""
    from ..paths import asset
    from .checkpoint import load_network
    return load_network(path or asset("weights", "cnn_infill.pt"), "cnn_infill", CnnInfillConfig,
                        CnnInfill)

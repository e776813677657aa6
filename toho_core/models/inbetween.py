"""Stage 3: the INR motion inbetweener (hypernetwork + FMM-modulated implicit neural representation).

Motion is a continuous function of the temporal coordinate tau in [0, 1]. A hypernetwork (residual
MLP) maps the endpoints [theta_1, theta_T, t_T - t_1] to rank-r FMM factors of every INR layer:
``W = W_shared * 2 sigmoid(A @ B^T)`` (plus a per-variant bias); the INR maps random Fourier features
of tau to 55x6D pose, a 3-D root offset from the linear root path, and 8 foot-contact logits.

Inference is split so the app can re-time live:
- ``encode(theta_1, theta_T, dt, t_1) -> InrWeights``: once per variant (batched); materialises each
  variant's INR weights and folds the post-processing and the world-frame rotation into them;
- ``query(weights, tau) -> InbetweenOutput``: any 1-D tau (or (B, N)), all frames at once: a chain of
  batched matmuls and nothing else per frame.

Frames. The network is trained in the *window frame* (docs/ARCHITECTURE.md): first root at x = z = 0,
pelvis facing +Z. ``encode`` takes world-frame endpoints, rotates them about +Y so theta_1's pelvis
faces +Z, and ``query`` returns world-frame pose/translation (the rotation is folded into the last
layer). Translations are relative to ``t_1`` (zero unless given).

Post-processing (the paper's "replace the end frames by the inputs and blend the first/last 5
frames"), continuous in tau so any frame count gives the same motion: a raised-cosine correction
``w0(tau) (input_1 - F(0)) + w1(tau) (input_T - F(1))`` with support 5/63 of the window at each end,
so tau = 0 and tau = 1 reproduce the inputs exactly and the blend spans 5 frames at 30 fps.

Sizing (why not the paper-sized hidden [128, 256, 512, 512, 512, 256, 128]): that INR costs ~0.9 MFLOP/frame
(4.8 ms for 512 frames on 2 cores, no headroom under the 5 ms target) and its hypernet head (27.7k
outputs) alone is 14-28 MB. We use hidden [128, 256, 256, 256, 128] (0.25 MMAC/frame, ~1.5 ms for
512 frames) with 32 Fourier frequencies, rank 5, and a 384-wide hypernet with a 192-d head input:
~3.4 M parameters, ~14 MB of float32, trainable in minutes on 2 CPUs.

Pose is predicted as a residual over the linear 6D path between the endpoints (like the root offset
over the linear root path): same output, far easier to fit in a few thousand CPU steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import nn

from ..geometry.rotations import rot6d_to_matrix, rotation_about_y
from .blocks import ResMLP, Standardizer

Tensor = torch.Tensor
N_JOINTS = 55
POSE_DIM = N_JOINTS * 6      # 330
N_CONTACT = 8
DATA_FPS = 30.0             # the training windows' frame rate (data.grab.TARGET_FPS)
OUT_DIM = POSE_DIM + 3 + N_CONTACT  # 341: pose 6D, root offset, foot-contact logits
COND_DIM = 2 * POSE_DIM + 3  # theta_1, theta_T, dt


@dataclass
class InbetweenConfig:
    version: int = 1
    window: int = 64                   # training window (frames at 30 fps); tau = frame / (window-1)
    fourier_freqs: int = 32            # random Fourier features: [tau, sin(2 pi f tau), cos(...)]
    fourier_sigma: float = 4.0         # std of the frequencies f (cycles per window)
    fourier_seed: int = 1234           # the frequencies are fixed by this seed (a buffer)
    inr_hidden: tuple[int, ...] = (128, 256, 256, 256, 128)
    rank: int = 5                      # FMM rank r
    hyper_width: int = 384
    hyper_blocks: int = 2
    hyper_head: int = 192              # width feeding the (large) factor head
    head_init_std: float = 0.2         # factors start near 0: modulation 2 sigmoid(AB^T) ~ 1
    residual_lerp: bool = True         # pose = linear 6D path + INR residual
    blend_frames: int = 5              # end blending support (frames at the window rate)
    w_pose: float = 1.0                # loss weights: pose L2, transl L1, marker L1, contact BCE
    w_transl: float = 1.0
    w_marker: float = 1.0
    w_contact: float = 0.1
    w_vel: float = 0.0                 # marker velocity L1 (m/s) on consecutive frame pairs
    w_foot: float = 0.0                # foot-marker speed (m/s) where the data's foot is down
    train_frames: int = 0              # frames sampled per window per step (0: all)
    frame_pairs: bool = False          # sample them as consecutive pairs (i, i+1): velocity losses
    phase_harmonics: int = 0           # gait-phase clock inputs sin/cos(k phi(tau)), k = 1..H (0: none)

    def __post_init__(self) -> None:
        self.inr_hidden = tuple(int(h) for h in self.inr_hidden)

    @classmethod
    def tiny(cls) -> InbetweenConfig:
        return cls(fourier_freqs=8, inr_hidden=(32, 32), hyper_width=64, hyper_blocks=1, hyper_head=32)


@dataclass
class InbetweenOutput:
    """Per-frame result, world frame. pose (B, N, 55, 6), transl (B, N, 3), contact_logits (B, N, 8)
    or None (SLERP)."""

    pose: Tensor
    transl: Tensor
    contact_logits: Tensor | None = None

    def contact(self) -> Tensor | None:
        """(B, N, 8) bool foot contact (logit > 0)."""
        return None if self.contact_logits is None else self.contact_logits > 0


@dataclass
class InrWeights:
    """One batch of variants' INR, ready to query. All tensors have the variant batch B first.

    weights[l] (B, in, out) and biases[l] (B, 1, out) are the modulated layers; ``extra`` (B, 4, 341)
    holds the linear-in-tau terms folded after the last layer: rows [constant, tau, w0(tau), w1(tau)]
    (the linear 6D/root path, the end corrections, t_1). ``heading`` (B, 3, 3) rotates world to the
    window frame. ``theta_1``, ``theta_T`` (B, 55, 6), ``dt``, ``t_1`` (B, 3) are the inputs.
    """

    weights: list[Tensor]
    biases: list[Tensor]
    extra: Tensor
    heading: Tensor
    theta_1: Tensor
    theta_T: Tensor
    dt: Tensor
    t_1: Tensor
    blend_tau: float = 5 / 63
    meta: dict = field(default_factory=dict)
    phase: Tensor | None = None     # (B, 2) gait clock [phi0, cycles] (None: no clock)

    @property
    def batch_size(self) -> int:
        return int(self.theta_1.shape[0])

    def _map(self, fn) -> InrWeights:
        return InrWeights([fn(w) for w in self.weights], [fn(b) for b in self.biases], fn(self.extra),
                          fn(self.heading), fn(self.theta_1), fn(self.theta_T), fn(self.dt),
                          fn(self.t_1), self.blend_tau, dict(self.meta),
                          None if self.phase is None else fn(self.phase))

    def select(self, idx) -> InrWeights:
        """Variants ``idx`` (int, slice or index tensor), keeping the batch dimension."""
        if isinstance(idx, int):
            idx = slice(idx, idx + 1)
        return self._map(lambda t: t[idx])

    def detach(self) -> InrWeights:
        return self._map(lambda t: t.detach())

    def to(self, *args, **kw) -> InrWeights:
        return self._map(lambda t: t.to(*args, **kw))

    def state(self) -> dict:
        """Plain tensors/numbers (for torch.save with weights_only=True)."""
        return {"weights": list(self.weights), "biases": list(self.biases), "extra": self.extra,
                "heading": self.heading, "theta_1": self.theta_1, "theta_T": self.theta_T,
                "dt": self.dt, "t_1": self.t_1, "blend_tau": self.blend_tau,
                **({} if self.phase is None else {"phase": self.phase})}

    @classmethod
    def from_state(cls, d: dict) -> InrWeights:
        return cls(list(d["weights"]), list(d["biases"]), d["extra"], d["heading"], d["theta_1"],
                   d["theta_T"], d["dt"], d["t_1"], float(d["blend_tau"]), phase=d.get("phase"))

    @staticmethod
    def cat(items: list[InrWeights]) -> InrWeights:
        a = items[0]
        c = lambda get: torch.cat([get(w) for w in items])
        return InrWeights([c(lambda w, i=i: w.weights[i]) for i in range(len(a.weights))],
                          [c(lambda w, i=i: w.biases[i]) for i in range(len(a.biases))],
                          c(lambda w: w.extra), c(lambda w: w.heading), c(lambda w: w.theta_1),
                          c(lambda w: w.theta_T), c(lambda w: w.dt), c(lambda w: w.t_1), a.blend_tau,
                          phase=None if all(w.phase is None for w in items) else torch.cat(
                              [w.phase if w.phase is not None else w.dt.new_zeros(w.batch_size, 2)
                               for w in items]))


# ---------------------------------------------------------------------------------- helpers
def heading_rotation(theta_1: Tensor) -> Tensor:
    """(B, 55, 6) -> (B, 3, 3) rotation about +Y taking the pelvis's forward (+Z) direction to +Z."""
    fwd = rot6d_to_matrix(theta_1[:, 0])[..., :, 2]  # (B, 3) third column: local +Z in the world
    yaw = torch.atan2(fwd[:, 0], fwd[:, 2])
    return rotation_about_y(-yaw)


def rotate_root(pose: Tensor, rot: Tensor) -> Tensor:
    """Apply rot (B, 3, 3) to the root joint's two 6D columns of pose (B, ..., 55, 6)."""
    b = pose.shape[0]
    view = (b,) + (1,) * (pose.dim() - 3) + (3, 3)
    r = rot.reshape(view)
    root = pose[..., 0, :]
    c0 = (r @ root[..., :3, None])[..., 0]
    c1 = (r @ root[..., 3:6, None])[..., 0]
    return torch.cat([torch.cat([c0, c1], -1)[..., None, :], pose[..., 1:, :]], -2)


def end_blend_weights(tau: Tensor, blend_tau: float) -> tuple[Tensor, Tensor]:
    """Raised-cosine weights: w0 = 1 at tau = 0 falling to 0 at blend_tau; w1 the mirror at tau = 1."""
    def w(s: Tensor) -> Tensor:
        x = (s / blend_tau).clamp(0, 1)
        return 0.5 * (1 + torch.cos(math.pi * x))
    return w(tau), w(1 - tau)


def tau_basis(tau: Tensor, blend_tau: float) -> Tensor:
    """(..., N) -> (..., N, 4): [1, tau, w0, w1], the coefficients of ``InrWeights.extra``."""
    w0, w1 = end_blend_weights(tau, blend_tau)
    return torch.stack([torch.ones_like(tau), tau, w0, w1], -1)


def _extra_terms(theta_1c: Tensor, theta_Tc: Tensor, dt_c: Tensor, raw0: Tensor, raw1: Tensor,
                 residual_lerp: bool) -> Tensor:
    """(B, 4, 341) rows [const, tau, w0, w1] for the window frame (before rotation and t_1)."""
    b = theta_1c.shape[0]
    z3 = torch.zeros(b, 3, dtype=raw0.dtype, device=raw0.device)
    z8 = torch.zeros(b, N_CONTACT, dtype=raw0.dtype, device=raw0.device)
    p1, pT = theta_1c.reshape(b, POSE_DIM), theta_Tc.reshape(b, POSE_DIM)
    if residual_lerp:
        const = torch.cat([p1, z3, z8], -1)
        slope = torch.cat([pT - p1, dt_c, z8], -1)
    else:
        const = torch.cat([torch.zeros_like(p1), z3, z8], -1)
        slope = torch.cat([torch.zeros_like(p1), dt_c, z8], -1)
    # value at tau=0 before correction: raw0 + const; at tau=1: raw1 + const + slope
    c0 = torch.cat([p1 - (raw0[:, 0, :POSE_DIM] + const[:, :POSE_DIM]), -raw0[:, 0, POSE_DIM:POSE_DIM + 3], z8], -1)
    c1 = torch.cat([pT - (raw1[:, 0, :POSE_DIM] + const[:, :POSE_DIM] + slope[:, :POSE_DIM]),
                    -raw1[:, 0, POSE_DIM:POSE_DIM + 3], z8], -1)
    return torch.stack([const, slope, c0, c1], 1)


def _rotate_out_columns(m: Tensor, rot: Tensor) -> Tensor:
    """Rotate the root-6D (cols 0:3, 3:6) and translation (330:333) output columns of m (B, K, 341)
    from the window frame to the world: row-vector form x_world = x_window @ rot (rot = heading)."""
    parts = [m[..., 0:3] @ rot, m[..., 3:6] @ rot, m[..., 6:POSE_DIM],
             m[..., POSE_DIM:POSE_DIM + 3] @ rot, m[..., POSE_DIM + 3:]]
    return torch.cat(parts, -1)


# ---------------------------------------------------------------------------------- the model
class InbetweenINR(nn.Module):
    """Hypernetwork + FMM INR. ``forward(theta_1, theta_T, dt, tau)`` = ``query(encode(...), tau)``."""

    freqs: Tensor  # (nf,) buffer: the Fourier frequencies

    def __init__(self, cfg: InbetweenConfig | None = None):
        super().__init__()
        self.cfg = cfg = cfg or InbetweenConfig()
        g = torch.Generator().manual_seed(cfg.fourier_seed)
        self.register_buffer("freqs", torch.randn(cfg.fourier_freqs, generator=g, device="cpu")  # CPU: see head
                             * cfg.fourier_sigma)
        self.dims = [1 + 2 * cfg.fourier_freqs + 2 * cfg.phase_harmonics, *cfg.inr_hidden, OUT_DIM]
        self.shared_w = nn.ParameterList()
        self.shared_b = nn.ParameterList()
        for i, (a, b) in enumerate(zip(self.dims[:-1], self.dims[1:])):
            bound = math.sqrt(6.0 / a) if i < len(self.dims) - 2 else 0.1 * math.sqrt(3.0 / a)
            self.shared_w.append(nn.Parameter(torch.empty(a, b).uniform_(-bound, bound, generator=g)))
            self.shared_b.append(nn.Parameter(torch.zeros(b)))
        # factor layout of the head output: per layer A (out, r), B (in, r), bias delta (out)
        self.split = []
        for a, b in zip(self.dims[:-1], self.dims[1:]):
            self.split += [b * cfg.rank, a * cfg.rank, b]
        self.cond_norm = Standardizer(COND_DIM, min_std=0.05)
        self.hyper = nn.Sequential(ResMLP(COND_DIM, cfg.hyper_width, cfg.hyper_blocks),
                                   nn.Linear(cfg.hyper_width, cfg.hyper_head), nn.LeakyReLU(0.2))
        self.head = nn.Linear(cfg.hyper_head, sum(self.split))
        # drawn on the CPU and copied in: the same numbers as nn.init.normal_, and on the meta
        # device (checkpoint.build_network's probe) no random op, whose meta kernel imports
        # torch._dynamo (1.2 s of every pipeline load)
        with torch.no_grad():
            self.head.weight.copy_(torch.empty(self.head.weight.shape, device="cpu").normal_(
                0.0, cfg.head_init_std / math.sqrt(cfg.hyper_head), generator=g))
        nn.init.zeros_(self.head.bias)

    @property
    def blend_tau(self) -> float:
        return self.cfg.blend_frames / (self.cfg.window - 1)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    # ------------------------------------------------------------------ pieces
    def features(self, tau: Tensor, phase: Tensor | None = None) -> Tensor:
        """(1|B, N) -> (1|B, N, 1 + 2 nf [+ 2 H]) random Fourier features of tau, then the gait
        clock: sin/cos of k * 2 pi (phi0 + cycles tau) for phase (B, 2) = [phi0, cycles] (gait
        cycles: left heel strike at 0; zeros for None, or a window without a walk).

        A window's endpoints do not say how many steps lie between them (three or four steps
        join the same two poses), so a regression from them alone averages the phasings into
        feet that glide; the clock says where each step falls."""
        ang = (2 * math.pi) * tau[..., None] * self.freqs
        out = torch.cat([tau[..., None], torch.sin(ang), torch.cos(ang)], -1)
        h = self.cfg.phase_harmonics
        if not h:
            return out
        if phase is None:
            return torch.cat([out, out.new_zeros(out.shape[:-1] + (2 * h,))], -1)
        phi = (2 * math.pi) * (phase[:, 0:1] + phase[:, 1:2] * tau)           # (B, N)
        k = torch.arange(1, h + 1, dtype=tau.dtype, device=tau.device)
        a = phi[..., None] * k
        clock = torch.cat([torch.sin(a), torch.cos(a)], -1)                   # (B, N, 2H)
        # a window with no walk (cycles 0) gets no clock, as in training
        clock = clock * (phase[:, 1:2] != 0).to(clock.dtype)[..., None]
        return torch.cat([out.expand(clock.shape[0], -1, -1), clock], -1)

    def condition(self, theta_1: Tensor, theta_T: Tensor, dt: Tensor) -> Tensor:
        return torch.cat([theta_1.reshape(-1, POSE_DIM), theta_T.reshape(-1, POSE_DIM), dt], -1)

    def _layers(self, cond: Tensor) -> tuple[list[Tensor], list[Tensor]]:
        """(B, 663) window-frame condition -> modulated weights (B, in, out), biases (B, 1, out)."""
        r = self.cfg.rank
        h = self.head(self.hyper(self.cond_norm.norm(cond)))
        chunks = torch.split(h, self.split, -1)
        ws, bs = [], []
        for i, (a, b) in enumerate(zip(self.dims[:-1], self.dims[1:])):
            fa, fb, db = chunks[3 * i], chunks[3 * i + 1], chunks[3 * i + 2]
            logit = fb.reshape(-1, a, r) @ fa.reshape(-1, b, r).transpose(1, 2)
            # clamped: a saturated sigmoid would give exact zeros and *denormal* weights, which
            # make the CPU matmuls of ``query`` ~100x slower (measured); 2 sigmoid(-30) ~ 2e-13
            mod = 2 * torch.sigmoid(logit.clamp(-30.0, 30.0))
            ws.append(self.shared_w[i] * mod)                    # (B, in, out)
            bs.append((self.shared_b[i] + db)[:, None, :])        # (B, 1, out)
        return ws, bs

    @staticmethod
    def _chain(feat: Tensor, ws: list[Tensor], bs: list[Tensor], upto_last: bool = False) -> Tensor:
        """The matmul chain. feat (B|1, N, F) -> (B, N, 341) (the last layer without its bias)."""
        h = torch.matmul(feat, ws[0]).add_(bs[0]) if feat.shape[0] == ws[0].shape[0] \
            else torch.matmul(feat, ws[0]) + bs[0]
        F.silu(h, inplace=True)
        for w, b in zip(ws[1:-1], bs[1:-1]):
            h = torch.baddbmm(b, h, w)
            F.silu(h, inplace=True)
        return torch.bmm(h, ws[-1])

    def _chain_autograd(self, feat: Tensor, ws: list[Tensor], bs: list[Tensor]) -> Tensor:
        h = feat
        for i, (w, b) in enumerate(zip(ws, bs)):
            h = torch.matmul(h, w) + (b if i < len(ws) - 1 else 0)
            if i < len(ws) - 1:
                h = F.silu(h)
        return h

    # ------------------------------------------------------------------ the API
    def encode(self, theta_1: Tensor, theta_T: Tensor, dt: Tensor, t_1: Tensor | None = None,
               phase: Tensor | None = None) -> InrWeights:
        """World-frame endpoints theta_1, theta_T (B, 55, 6), dt = t_T - t_1 (B, 3), optional t_1
        (B, 3) and gait clock phase (B, 2) [phi0, cycles] -> the variants' INR weights (world frame
        folded in)."""
        if phase is not None and not self.cfg.phase_harmonics:
            phase = None                      # a network trained without the clock ignores it
        b = theta_1.shape[0]
        t_1 = torch.zeros(b, 3, dtype=theta_1.dtype, device=theta_1.device) if t_1 is None else t_1
        rot = heading_rotation(theta_1)                               # world -> window (B, 3, 3)
        th1c, thTc = rotate_root(theta_1, rot), rotate_root(theta_T, rot)
        dt_c = (rot @ dt[..., None])[..., 0]
        ws, bs = self._layers(self.condition(th1c, thTc, dt_c))
        grad = torch.is_grad_enabled()
        chain = self._chain_autograd if grad else self._chain
        ends = torch.tensor([0.0, 1.0], dtype=theta_1.dtype, device=theta_1.device)
        f_ends = self.features(ends[None], phase)
        raw_ends = chain(f_ends.expand(b, -1, -1) if grad else f_ends, ws, bs)  # (B, 2, 341), no last bias
        raw_ends = raw_ends + bs[-1]
        extra = _extra_terms(th1c, thTc, dt_c, raw_ends[:, :1], raw_ends[:, 1:], self.cfg.residual_lerp)
        extra = extra.clone()
        extra[:, 0] += bs[-1][:, 0]                                    # the last bias is a constant
        # to the world frame: row-vector rotation by heading (x_world = heading^T x_window)
        ws = ws[:-1] + [_rotate_out_columns(ws[-1], rot)]
        extra = _rotate_out_columns(extra, rot)
        extra[:, 0, POSE_DIM:POSE_DIM + 3] += t_1
        return InrWeights(ws, bs[:-1] + [torch.zeros_like(bs[-1])], extra, rot, theta_1, theta_T, dt,
                          t_1, self.blend_tau, phase=phase)

    def query(self, w: InrWeights, tau: Tensor) -> InbetweenOutput:
        """tau (N,) for every variant or (B, N) -> InbetweenOutput (B, N, ...), world frame.

        Continuous in tau: the same tau gives the same frame whatever N is. tau is clamped to [0, 1].
        """
        tau = torch.as_tensor(tau, dtype=w.extra.dtype, device=w.extra.device).clamp(0, 1)
        t2 = tau[None] if tau.dim() == 1 else tau                       # (1|B, N)
        feat = self.features(t2, w.phase)
        basis = tau_basis(t2, w.blend_tau)                              # (1|B, N, 4)
        if torch.is_grad_enabled():
            b = w.batch_size
            out = self._chain_autograd(feat.expand(b, -1, -1), w.weights, w.biases) \
                + torch.matmul(basis, w.extra)
        else:
            out = self._chain(feat, w.weights, w.biases)
            out = out.add_(torch.matmul(basis, w.extra))
        bsz, n = out.shape[:2]
        return InbetweenOutput(out[..., :POSE_DIM].reshape(bsz, n, N_JOINTS, 6),
                               out[..., POSE_DIM:POSE_DIM + 3], out[..., POSE_DIM + 3:])

    def forward(self, theta_1: Tensor, theta_T: Tensor, dt: Tensor, tau: Tensor,
                t_1: Tensor | None = None, phase: Tensor | None = None) -> InbetweenOutput:
        return self.query(self.encode(theta_1, theta_T, dt, t_1, phase), tau)

    @torch.no_grad()
    def fit_normalizer(self, theta_1: Tensor, theta_T: Tensor, dt: Tensor) -> None:
        """Fit the condition standardiser on training endpoints (window frame)."""
        rot = heading_rotation(theta_1)
        self.cond_norm.fit(self.condition(rotate_root(theta_1, rot), rotate_root(theta_T, rot),
                                          (rot @ dt[..., None])[..., 0]))


# ---------------------------------------------------------------------------------- losses
def inbetween_losses(out: InbetweenOutput, batch: dict, frames: Tensor | None, body,
                     cfg: InbetweenConfig) -> tuple[Tensor, dict]:
    """The paper's losses on a batch of windows: pose L2 (6D), root translation L1 (relative to the
    first frame), 99-marker L1 (body.markers fast path) and foot-contact BCE.

    out: predictions at ``frames`` (N,) of the window (all frames if None).
    """
    pose, transl = batch["pose"], batch["transl"]               # (B, T, 55, 6), (B, T, 3)
    if frames is not None:
        pose, transl = pose[:, frames], transl[:, frames]
        markers_gt = batch["markers"][:, frames]
        contact_gt = batch["foot_contact"][:, frames]
    else:
        markers_gt, contact_gt = batch["markers"], batch["foot_contact"]
    b, n = pose.shape[:2]
    t0 = batch["transl"][:, :1]
    l_pose = (out.pose - pose).pow(2).mean()
    pred_tr = out.transl + t0                                   # back to the data's frame
    l_transl = (pred_tr - transl).abs().mean()
    betas = batch["betas"][:, None].expand(b, n, -1).reshape(b * n, -1)
    mk = body.markers(betas.to(out.pose), out.pose.reshape(b * n, N_JOINTS, 6), pred_tr.reshape(b * n, 3))
    l_marker = (mk.reshape(b, n, -1, 3) - markers_gt).abs().mean()
    total = cfg.w_pose * l_pose + cfg.w_transl * l_transl + cfg.w_marker * l_marker
    logs = {"pose": l_pose.item(), "transl": l_transl.item(), "marker": l_marker.item()}
    if out.contact_logits is not None and cfg.w_contact > 0:
        l_c = F.binary_cross_entropy_with_logits(out.contact_logits, contact_gt.to(out.contact_logits))
        total = total + cfg.w_contact * l_c
        logs["contact"] = l_c.item()
    if getattr(cfg, "frame_pairs", False) and (cfg.w_vel > 0 or cfg.w_foot > 0):  # the CNN baseline's has none
        # frames come as pairs (i, i+1): velocities of the predicted and the data's markers.
        # A regressed walk averages its phases into feet that glide; the data's feet stand still
        # while they are down, so their speed there is penalised directly (MDM's foot-contact loss)
        fps = DATA_FPS
        mk = mk.reshape(b, n // 2, 2, -1, 3)
        gt = markers_gt.reshape(b, n // 2, 2, -1, 3)
        v_p = (mk[:, :, 1] - mk[:, :, 0]) * fps
        v_g = (gt[:, :, 1] - gt[:, :, 0]) * fps
        l_vel = (v_p - v_g).abs().mean()
        down = contact_gt.reshape(b, n // 2, 2, -1).amin(2)                  # (B, n/2, 8) both frames
        feet = v_p[:, :, body.foot_marker_idx].norm(dim=-1)                  # (B, n/2, 8) m/s
        l_foot = (feet * down).sum() / down.sum().clamp_min(1.0)
        total = total + cfg.w_vel * l_vel + cfg.w_foot * l_foot
        logs["vel"], logs["foot"] = l_vel.item(), l_foot.item()
    return total, logs


def window_endpoints(batch: dict) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """theta_1, theta_T (B, 55, 6), dt (B, 3), t_1 (B, 3) of a batch of windows."""
    pose, transl = batch["pose"], batch["transl"]
    return pose[:, 0], pose[:, -1], transl[:, -1] - transl[:, 0], transl[:, 0]


def load_inbetween(path=None) -> InbetweenINR:
    """The trained INR from a checkpoint (default: the bundled ``assets/weights/inbetween.pt``);
    ``model.checkpoint_info`` as :func:`~toho_core.models.checkpoint.load_network` sets it."""
    from ..paths import asset
    from .checkpoint import load_network
    return load_network(path or asset("weights", "inbetween.pt"), "inbetween", InbetweenConfig,
                        InbetweenINR)

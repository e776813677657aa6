"""Stage 2: the GOAL-style grasp keyframe net (a cVAE over whole-body grasps).

Encoder q(z | grasp, condition) sees the grasp: whole-body 6D pose (55x6), root translation, betas,
the 400 fixed body vertices and their offsets to the object, the object's BPS and pose, the task.
Decoder p(grasp | z, condition) is conditioned on betas, BPS (1024), object pose (t 3 + r 6D) and
task, and outputs the whole-body 6D pose, the root translation (relative to the object), the offsets
from 99 fixed right-hand vertices to the object and a head direction. The refinement
(``toho_core.optim.grasp``) turns that raw output into a clean grasp.

Every input and output is standardised with buffers fitted on the training set, so metres, 6D and
BPS distances share one loss scale; the buffers travel in the checkpoint with the 99 hand vertex ids.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import torch
import torch.nn.functional as F
from torch import nn

from ..geometry.bps import N_BPS, N_BPS_SAMPLES
from ..geometry.rotations import matrix_to_rot6d, rot6d_to_matrix
from ..tasks import TASKS
from .blocks import ResMLP, Standardizer, kl_between, latent_generator

Tensor = torch.Tensor
N_JOINTS = 55
N_SAMPLE = 400
N_RHAND = 99


@dataclass
class GoalNetConfig:
    enc_hidden: int = 256
    enc_blocks: int = 2
    dec_hidden: int = 512
    dec_blocks: int = 2
    latent: int = 16
    n_tasks: int = len(TASKS)
    n_betas: int = 10
    dropout: float = 0.0       # in the decoder's residual blocks (training only)
    # loss weights
    w_pose: float = 1.0        # L1 on 6D pose
    w_transl: float = 2.0      # L1 on root translation (m)
    w_verts: float = 5.0       # L1 on the 400 body + 99 right-hand vertices (m), skinned
    w_offsets: float = 5.0     # L1 on the right-hand-to-object offsets (m)
    w_head: float = 0.3        # 1 - cos on the head direction
    w_norm: float = 0.3        # standardised L2 on every output (keeps all heads well scaled)
    kl_weight: float = 5e-3
    learned_prior: bool = False  # p(z | condition) instead of N(0, I) (see GoalNet.prior_of); off:
                                 # the bundled checkpoints, which have no prior net
    temperature: float = 0.0   # z scale at generation time (0 = the mean grasp)


@dataclass
class GoalOutput:
    pose: Tensor           # (B, 55, 6) valid 6D per joint
    transl: Tensor         # (B, 3) root translation, same frame as the object pose (scene frame)
    rhand_offsets: Tensor  # (B, 99, 3) from each of the 99 right-hand vertices to the object (m)
    head_dir: Tensor       # (B, 3) unit vector

    def detach(self) -> GoalOutput:
        return GoalOutput(self.pose.detach(), self.transl.detach(), self.rhand_offsets.detach(),
                          self.head_dir.detach())


ENC_CONT = N_JOINTS * 6 + 3 + 10 + 3 + 6 + N_SAMPLE * 3 * 2 + N_BPS   # 3776 continuous inputs
COND_CONT = 10 + N_BPS + 3 + 6                                          # 1043 continuous cond
OUT_DIM = N_JOINTS * 6 + 3 + N_RHAND * 3 + 3                            # 633 outputs


class GoalNet(nn.Module):
    """GOAL-style grasp cVAE. ``rhand_ids`` (99,) are the body vertex ids the offsets refer to."""

    rhand_ids: Tensor    # (99,) buffers
    sample_ids: Tensor   # (400,)

    def __init__(self, cfg: GoalNetConfig | None = None, rhand_ids: Tensor | None = None,
                 sample_ids: Tensor | None = None):
        super().__init__()
        self.cfg = cfg = cfg or GoalNetConfig()
        nt = cfg.n_tasks
        self.enc_norm = Standardizer(ENC_CONT, min_std=0.01)
        self.cond_norm = Standardizer(COND_CONT, min_std=0.01)
        self.out_norm = Standardizer(OUT_DIM, min_std=0.005)
        with torch.no_grad():  # before fit_stats: identity joint rotations, head facing +Z
            self.out_norm.mean[:N_JOINTS * 6] = torch.tensor([1.0, 0, 0, 0, 1, 0] * N_JOINTS)
            self.out_norm.mean[-1] = 1.0
        self.encoder = ResMLP(ENC_CONT + nt, cfg.enc_hidden, cfg.enc_blocks)
        self.enc_out = nn.Linear(cfg.enc_hidden, 2 * cfg.latent)
        self.decoder = ResMLP(COND_CONT + nt + cfg.latent, cfg.dec_hidden, cfg.dec_blocks, dropout=cfg.dropout)
        if cfg.learned_prior:   # starts at N(0, I)
            self.prior = ResMLP(COND_CONT + nt, cfg.enc_hidden, cfg.enc_blocks)
            self.prior_out = nn.Linear(cfg.enc_hidden, 2 * cfg.latent)
            nn.init.zeros_(self.prior_out.weight)
            nn.init.zeros_(self.prior_out.bias)
        self.dec_out = nn.Linear(cfg.dec_hidden, OUT_DIM)
        nn.init.zeros_(self.dec_out.weight)  # start at the training mean: stable first steps
        nn.init.zeros_(self.dec_out.bias)
        self.register_buffer("rhand_ids", torch.zeros(N_RHAND, dtype=torch.long)
                             if rhand_ids is None else torch.as_tensor(rhand_ids, dtype=torch.long))
        self.register_buffer("sample_ids", torch.zeros(N_SAMPLE, dtype=torch.long)
                             if sample_ids is None else torch.as_tensor(sample_ids, dtype=torch.long))

    # ------------------------------------------------------------------ inputs
    def _onehot(self, task: Tensor) -> Tensor:
        if task.dim() == 2:
            return task.float()
        return F.one_hot(task.long(), self.cfg.n_tasks).float()

    def condition(self, betas: Tensor, bps: Tensor, obj_t: Tensor, obj_r: Tensor, task: Tensor) -> Tensor:
        """Raw decoder condition (B, 1043 + 6): betas (B,10), bps (B,1024), obj_t (B,3), obj_r (B,6),
        task (B,) long or (B,6) one-hot. obj_t sits at [1034:1037] (decode reads it back)."""
        return torch.cat([betas.float(), bps.float(), obj_t.float(), obj_r.float(), self._onehot(task)], -1)

    @staticmethod
    def _obj_t(cond: Tensor) -> Tensor:
        return cond[:, 10 + N_BPS: 13 + N_BPS]

    def encoder_input(self, batch: dict) -> Tensor:
        """Raw encoder input (B, 3776 + 6) from a GraspDataset batch; positions relative to obj_t."""
        b = batch["pose"].shape[0]
        ot = batch["obj_t"].float()
        return torch.cat([
            batch["pose"].reshape(b, -1).float(), batch["transl"].float() - ot, batch["betas"].float(),
            ot, batch["obj_r"].float(), (batch["verts400"].float() - ot[:, None]).reshape(b, -1),
            batch["offsets400"].reshape(b, -1).float(), batch["bps"].float(),
            self._onehot(batch["task"])], -1)

    @staticmethod
    def _anchor(obj_t: Tensor) -> Tensor:
        """What the root translation is predicted relative to: the object in x, z; the floor in y
        (a standing person's root height hardly depends on the object's height)."""
        return obj_t * torch.tensor([1.0, 0.0, 1.0], dtype=obj_t.dtype, device=obj_t.device)

    def target_vector(self, batch: dict) -> Tensor:
        """(B, 633) raw output target [pose, transl - anchor, rhand offsets, head dir]."""
        b = batch["pose"].shape[0]
        return torch.cat([batch["pose"].reshape(b, -1).float(),
                          batch["transl"].float() - self._anchor(batch["obj_t"].float()),
                          batch["rhand_offsets"].reshape(b, -1).float(),
                          F.normalize(batch["head_dir"].float(), dim=-1)], -1)

    def _split_norm(self, x: Tensor, norm: Standardizer) -> Tensor:
        k = self.cfg.n_tasks
        return torch.cat([norm.norm(x[:, :-k]), x[:, -k:]], -1)

    @torch.no_grad()
    def fit_stats(self, enc_in: Tensor, cond: Tensor, target: Tensor) -> None:
        """Fit the standardisers on (N, ...) training encoder inputs, conditions and targets."""
        k = self.cfg.n_tasks
        self.enc_norm.fit(enc_in[:, :-k])
        self.cond_norm.fit(cond[:, :-k])
        self.out_norm.fit(target)

    # ------------------------------------------------------------------ cVAE
    def encode(self, enc_in: Tensor, cond: Tensor) -> tuple[Tensor, Tensor]:
        h = self.encoder(self._split_norm(enc_in, self.enc_norm))
        mu, logvar = self.enc_out(h).chunk(2, -1)
        return mu, logvar.clamp(-10, 6)

    def prior_of(self, cond: Tensor) -> tuple[Tensor, Tensor]:
        """(B, C) raw condition -> the prior's (mu, logvar), each (B, latent): N(0, I) without a
        learned prior. Why learned: with N(0, I) the encoder put the object's height in the latent
        (one dimension correlated -0.82 with it), and a latent drawn without the grasp knows
        nothing of the height: the mean grasp's hand sat at a middle height whatever the table's
        (docs/goalnet_height.md). A prior that reads the condition puts that back."""
        if not self.cfg.learned_prior:
            zero = cond.new_zeros(cond.shape[0], self.cfg.latent)
            return zero, zero
        mu, logvar = self.prior_out(self.prior(self._split_norm(cond, self.cond_norm))).chunk(2, -1)
        return mu, logvar.clamp(-10, 6)

    def latent(self, cond: Tensor, eps: Tensor) -> Tensor:
        """(B, latent) standard-normal draws (scaled by the temperature) -> the decoder's latent:
        mu + sigma * eps under the prior (eps itself under N(0, I))."""
        if not self.cfg.learned_prior:
            return eps
        mu, logvar = self.prior_of(cond)
        return mu + (0.5 * logvar).exp() * eps

    def decode_raw(self, cond: Tensor, z: Tensor) -> Tensor:
        """(B, C), (B, latent) -> standardised output vector (B, 633)."""
        return self.dec_out(self.decoder(torch.cat([self._split_norm(cond, self.cond_norm), z], -1)))

    def unpack(self, cond: Tensor, out_n: Tensor) -> GoalOutput:
        raw = self.out_norm.denorm(out_n)
        b = raw.shape[0]
        i = N_JOINTS * 6
        pose = matrix_to_rot6d(rot6d_to_matrix(raw[:, :i].reshape(b, N_JOINTS, 6)))
        transl = raw[:, i:i + 3] + self._anchor(self._obj_t(cond))
        offs = raw[:, i + 3:i + 3 + N_RHAND * 3].reshape(b, N_RHAND, 3)
        head = F.normalize(raw[:, -3:], dim=-1)
        return GoalOutput(pose, transl, offs, head)

    def decode(self, cond: Tensor, z: Tensor) -> GoalOutput:
        """(B, C) raw condition, (B, latent) -> GoalOutput (the raw, unrefined grasp)."""
        return self.unpack(cond, self.decode_raw(cond, z))

    def forward(self, enc_in: Tensor, cond: Tensor) -> dict:
        mu, logvar = self.encode(enc_in, cond)
        z = mu + torch.randn_like(mu) * (0.5 * logvar).exp()
        out_n = self.decode_raw(cond, z)
        p_mu, p_logvar = self.prior_of(cond)
        return {"out_n": out_n, "grasp": self.unpack(cond, out_n), "mu": mu, "logvar": logvar,
                "prior_mu": p_mu, "prior_logvar": p_logvar}

    @torch.no_grad()
    def generate(self, betas: Tensor, bps: Tensor, obj_t: Tensor, obj_r: Tensor, task: Tensor,
                 seed: int = 0, z: Tensor | None = None, temperature: float | None = None
                 ) -> tuple[GoalOutput, Tensor]:
        """Raw grasps for B conditions: betas (B,10), bps (B,1024), obj_t (B,3), obj_r (B,6),
        task (B,) or (B,6). z (B, latent) if given, else seeded N(0, T^2) -> (GoalOutput, z). z is
        the standard-normal draw: with a learned prior the decoder gets mu + sigma z (``latent``)."""
        cond = self.condition(betas, bps, obj_t, obj_r, task)
        dev = next(self.parameters()).device
        if z is None:
            t = self.cfg.temperature if temperature is None else temperature
            z = torch.randn(cond.shape[0], self.cfg.latent, generator=latent_generator(seed)) * t
        z = z.to(dev)
        cond = cond.to(dev)
        return self.decode(cond, self.latent(cond, z)), z


def goalnet_loss_fn(body):
    """Build loss_fn(model, batch) for the shared loop; ``body`` skins the predicted vertices."""

    def loss_fn(model: nn.Module, batch: dict) -> tuple[Tensor, dict[str, float]]:
        m = cast(GoalNet, model.module if hasattr(model, "module") else model)
        c = m.cfg
        enc_in = m.encoder_input(batch)
        cond = m.condition(batch["betas"], batch["bps"], batch["obj_t"], batch["obj_r"], batch["task"])
        out = model(enc_in, cond)
        g: GoalOutput = out["grasp"]
        betas = batch["betas"].float()
        gt_pose, gt_t = batch["pose"].float(), batch["transl"].float()
        l_pose = (g.pose - gt_pose).abs().sum(-1).mean()
        l_t = (g.transl - gt_t).abs().sum(-1).mean()
        ids = torch.cat([m.sample_ids, m.rhand_ids])
        v = body.vertices_at(ids, betas, g.pose, g.transl)                   # (B, 499, 3)
        with torch.no_grad():
            gt_h = body.vertices_at(m.rhand_ids, betas, gt_pose, gt_t)       # (B, 99, 3)
        gt_v = torch.cat([batch["verts400"].float(), gt_h], 1)
        l_v = (v - gt_v).abs().sum(-1).mean()
        l_off = (g.rhand_offsets - batch["rhand_offsets"].float()).abs().sum(-1).mean()
        l_head = (1 - F.cosine_similarity(g.head_dir, batch["head_dir"].float(), dim=-1)).mean()
        l_norm = (out["out_n"] - m.out_norm.norm(m.target_vector(batch))).pow(2).mean()
        kl = kl_between(out["mu"], out["logvar"], out["prior_mu"], out["prior_logvar"]).mean()
        loss = (c.w_pose * l_pose + c.w_transl * l_t + c.w_verts * l_v + c.w_offsets * l_off
                + c.w_head * l_head + c.w_norm * l_norm + c.kl_weight * kl)
        logs = {"pose": l_pose, "transl_m": l_t, "verts_m": l_v, "offsets_m": l_off, "head": l_head,
                "norm": l_norm, "kl": kl}
        return loss, {k: float(v.detach()) for k, v in logs.items()}

    return loss_fn


KIND = "goalnet"


def load_goalnet(path, device: str | torch.device = "cpu") -> GoalNet:
    """Eval-mode goal net from a checkpoint (weights_only load); ``model.cfg`` is its config,
    ``model.rhand_ids`` / ``model.sample_ids`` the body vertex ids it was trained with and
    ``model.checkpoint_info`` the body-model id, data hash, step and final training losses."""
    from .checkpoint import load_network
    return load_network(path, KIND, GoalNetConfig, GoalNet).to(device)




def object_surface_samples(mesh, n: int = N_BPS_SAMPLES, seed: int = 0) -> Tensor:
    """(n, 3) surface samples of a mesh in its object frame (seeded) for :func:`object_bps`."""
    import numpy as np
    import trimesh
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return torch.as_tensor(np.asarray(pts), dtype=torch.float32)


def object_bps(samples: Tensor, obj_rot: Tensor) -> Tensor:
    """The goal net's BPS input, as the datasets compute it: object-frame samples (N, 3) rotated
    into scene axes by obj_rot (B, 3, 3), origin at the object's translation -> (B, 1024)."""
    from ..geometry.bps import encode
    # variants share the initial object pose: encode each distinct rotation once
    uniq, inv = torch.unique(obj_rot.reshape(-1, 9), dim=0, return_inverse=True)
    rot_u = uniq.reshape(-1, 3, 3)
    pts = samples.to(obj_rot)[None] @ rot_u.transpose(1, 2)              # (U, N, 3)
    return encode(pts)[inv]

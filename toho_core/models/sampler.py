"""Stage 1: the task-conditioned object-parameters sampler (a cVAE, as in the TOHO paper).

Condition c = [task one-hot (6), betas (10), t_init (3), r_init (6D)] in the canonical *scene frame*;
the data x = [t_off (3), r_off (6D)] with ``t_off = t_final - t_init`` and
``r_off = 6D(R_final R_init^T)``. The encoder q(z | x, c) and decoder p(x | z, c) are residual MLPs;
the latent is 16-d. Sampling z ~ N(0, I) from a seeded generator makes variants reproducible, and
``decode(c, z)`` lets the app keep a variant's latent and decode it again later.
The ``use_betas=False`` flag drops betas from the condition (the paper's ablation).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import torch
from torch import nn

from ..geometry.rotations import matrix_to_rot6d, rot6d_to_matrix
from ..tasks import TASKS
from .blocks import ResMLP, Standardizer, kl_normal, latent_generator

Tensor = torch.Tensor
OFFSET_DIM = 9  # t_off (3) + r_off 6D (6)


@dataclass
class SamplerConfig:
    hidden: int = 128          # width of encoder and decoder
    n_blocks: int = 2          # residual blocks in each
    latent: int = 16
    kl_weight: float = 0.01    # weight of KL (recon is in standardised units, summed over 9 dims)
    w_transl: float = 1.0      # recon weight of the 3 translation dims
    w_rot: float = 0.5         # recon weight of the 6 rotation dims
    use_betas: bool = True     # False: the ablation without body shape in the condition
    n_tasks: int = len(TASKS)
    n_betas: int = 10
    temperature: float = 1.0   # scale of z at sampling time
    dropout: float = 0.1       # in the decoder's residual blocks (training only)
    cond_noise: float = 0.1    # Gaussian noise (standardised units) on the continuous condition
                               # while training (more drowns the betas signal: chosen on the
                               # dev corpus, 0.5 made with/without betas equal)


class ObjectSampler(nn.Module):
    """cVAE over the object's final-pose offsets given task, body shape and initial object pose."""

    recon_w: Tensor  # (9,) buffer

    def __init__(self, cfg: SamplerConfig | None = None):
        super().__init__()
        self.cfg = cfg = cfg or SamplerConfig()
        self.n_cont = (cfg.n_betas if cfg.use_betas else 0) + 9      # betas?, t_init, r_init
        self.cond_dim = cfg.n_tasks + self.n_cont
        self.cond_norm = Standardizer(self.n_cont, min_std=0.05)
        self.off_norm = Standardizer(OFFSET_DIM, min_std=0.01)
        self.encoder = ResMLP(self.cond_dim + OFFSET_DIM, cfg.hidden, cfg.n_blocks)
        self.enc_out = nn.Linear(cfg.hidden, 2 * cfg.latent)
        self.decoder = ResMLP(self.cond_dim + cfg.latent, cfg.hidden, cfg.n_blocks, dropout=cfg.dropout)
        self.dec_out = nn.Linear(cfg.hidden, OFFSET_DIM)
        w = torch.tensor([cfg.w_transl] * 3 + [cfg.w_rot] * 6)
        self.register_buffer("recon_w", w, persistent=False)

    # ------------------------------------------------------------------ condition
    def condition(self, task_onehot: Tensor, betas: Tensor, t_init: Tensor, r_init: Tensor) -> Tensor:
        """Raw condition (B, cond_dim): one-hot (B,6), betas (B,10) [dropped if not use_betas],
        t_init (B,3), r_init (B,6). Callers always pass betas; the model decides whether to use it."""
        parts = [task_onehot.float()]
        if self.cfg.use_betas:
            parts.append(betas.float())
        parts += [t_init.float(), r_init.float()]
        return torch.cat(parts, -1)

    def condition_from_batch(self, batch: dict) -> Tensor:
        return self.condition(batch["task_onehot"], batch["betas"], batch["obj_t0"], batch["obj_r0"])

    def _cond_n(self, cond: Tensor) -> Tensor:
        k = self.cfg.n_tasks
        c = self.cond_norm.norm(cond[..., k:])
        if self.training and self.cfg.cond_noise > 0:
            c = c + self.cfg.cond_noise * torch.randn_like(c)
        return torch.cat([cond[..., :k], c], -1)

    @torch.no_grad()
    def fit_stats(self, cond: Tensor, offsets: Tensor) -> None:
        """Fit the standardisers on training conditions (N, cond_dim) and offsets (N, 9)."""
        self.cond_norm.fit(cond[:, self.cfg.n_tasks:])
        self.off_norm.fit(offsets)

    # ------------------------------------------------------------------ cVAE
    def encode(self, cond: Tensor, offsets: Tensor) -> tuple[Tensor, Tensor]:
        """(B, C), (B, 9) -> mu, logvar (B, latent)."""
        h = self.encoder(torch.cat([self._cond_n(cond), self.off_norm.norm(offsets)], -1))
        mu, logvar = self.enc_out(h).chunk(2, -1)
        return mu, logvar.clamp(-10, 6)

    def decode_normalized(self, cond: Tensor, z: Tensor) -> Tensor:
        return self.dec_out(self.decoder(torch.cat([self._cond_n(cond), z], -1)))

    def decode(self, cond: Tensor, z: Tensor) -> Tensor:
        """(B, C), (B, latent) -> offsets (B, 9) = [t_off (3), r_off (6D, a valid rotation)]."""
        raw = self.off_norm.denorm(self.decode_normalized(cond, z))
        r = matrix_to_rot6d(rot6d_to_matrix(raw[..., 3:]))  # Gram-Schmidt: always a rotation
        return torch.cat([raw[..., :3], r], -1)

    def forward(self, cond: Tensor, offsets: Tensor) -> dict[str, Tensor]:
        """Training pass: encode, reparameterise (torch's global RNG), decode."""
        mu, logvar = self.encode(cond, offsets)
        z = mu + torch.randn_like(mu) * (0.5 * logvar).exp()
        return {"offsets": self.decode(cond, z), "mu": mu, "logvar": logvar}

    # ------------------------------------------------------------------ inference
    def latents(self, k: int, seed: int, temperature: float | None = None) -> Tensor:
        """(k, latent) standard-normal latents from ``seed`` (CPU generator: device independent)."""
        t = self.cfg.temperature if temperature is None else temperature
        return torch.randn(k, self.cfg.latent, generator=latent_generator(seed)) * t

    @torch.no_grad()
    def sample(self, cond: Tensor, k: int, seed: int, temperature: float | None = None
               ) -> tuple[Tensor, Tensor]:
        """k variants for one condition (C,) or (1, C) -> (offsets (k, 9), z (k, latent)).

        The same seed gives the same offsets; keep ``z[i]`` to re-decode variant i with ``decode``.
        """
        cond = cond.reshape(1, -1)
        dev = next(self.parameters()).device
        z = self.latents(k, seed, temperature).to(dev)
        return self.decode(cond.to(dev).expand(k, -1), z), z


def sampler_loss(model: nn.Module, batch: dict) -> tuple[Tensor, dict[str, float]]:
    """L2 on offsets (standardised, weighted per dim) + kl_weight * KL; also logs metres/degrees."""
    m = cast(ObjectSampler, model.module if hasattr(model, "module") else model)
    cond = m.condition_from_batch(batch)
    gt = torch.cat([batch["off_t"], batch["off_r"]], -1).float()   # (B, 9)
    out = model(cond, gt)
    pred = out["offsets"]
    err = (m.off_norm.norm(pred) - m.off_norm.norm(gt)).pow(2) * m.recon_w
    recon = err.sum(-1).mean()
    kl = kl_normal(out["mu"], out["logvar"]).mean()
    loss = recon + m.cfg.kl_weight * kl
    with torch.no_grad():
        t_err = (pred[:, :3] - gt[:, :3]).norm(dim=-1).mean()
    return loss, {"recon": float(recon.detach()), "kl": float(kl.detach()), "t_err_m": float(t_err)}


def offsets_to_final(t_init: Tensor, r_init: Tensor, offsets: Tensor) -> tuple[Tensor, Tensor]:
    """Apply offsets (..., 9) to an initial pose (scene frame) -> t_final (..., 3), r_final 6D (..., 6)."""
    t_final = t_init + offsets[..., :3]
    r_final = rot6d_to_matrix(offsets[..., 3:]) @ rot6d_to_matrix(r_init)
    return t_final, matrix_to_rot6d(r_final)


KIND = "sampler"


def load_sampler(path, device: str | torch.device = "cpu") -> ObjectSampler:
    """Eval-mode sampler from a checkpoint (weights_only load). ``model.cfg`` holds its config and
    ``model.checkpoint_info`` its body-model id, data hash, step and final training losses."""
    from .checkpoint import load_network
    return load_network(path, KIND, SamplerConfig, ObjectSampler).to(device)

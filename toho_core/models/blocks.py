"""Shared MLP building blocks: residual blocks (GOAL-style) and per-feature standardisation.

Residual blocks keep deep MLPs trainable in a few thousand steps on CPU; standardisation buffers
(stored in the state dict, so they travel with the checkpoint) let one network mix metres,
6D rotations and BPS distances without hand-tuned scales.
"""

from __future__ import annotations

import torch
from torch import nn

Tensor = torch.Tensor


class ResBlock(nn.Module):
    """y = act(x W_s + F(x)), F = Linear-LN-act-Linear; a projection shortcut when sizes differ."""

    def __init__(self, d_in: int, d_out: int, hidden: int | None = None, slope: float = 0.2,
                 norm: bool = True, dropout: float = 0.0):
        super().__init__()
        hidden = hidden or d_out
        self.fc1 = nn.Linear(d_in, hidden)
        self.fc2 = nn.Linear(hidden, d_out)
        self.norm = nn.LayerNorm(hidden) if norm else nn.Identity()
        self.drop = nn.Dropout(dropout) if dropout > 0 else nn.Identity()
        self.short = nn.Identity() if d_in == d_out else nn.Linear(d_in, d_out, bias=False)
        self.act = nn.LeakyReLU(slope)

    def forward(self, x: Tensor) -> Tensor:  # (B, d_in) -> (B, d_out)
        h = self.drop(self.act(self.norm(self.fc1(x))))
        return self.act(self.short(x) + self.fc2(h))


class ResMLP(nn.Module):
    """Input projection to ``width`` then ``n_blocks`` residual blocks (no output layer)."""

    def __init__(self, d_in: int, width: int, n_blocks: int = 2, norm: bool = True, dropout: float = 0.0):
        super().__init__()
        self.inp = nn.Sequential(nn.Linear(d_in, width), nn.LeakyReLU(0.2))
        self.blocks = nn.Sequential(*[ResBlock(width, width, norm=norm, dropout=dropout)
                                      for _ in range(n_blocks)])
        self.width = width

    def forward(self, x: Tensor) -> Tensor:  # (B, d_in) -> (B, width)
        return self.blocks(self.inp(x))


class Standardizer(nn.Module):
    """Per-feature mean/std kept as buffers: ``norm(x) = (x - mean) / std``, ``denorm`` the inverse.

    Fitted once from training data (``fit``); identity until then, so an untrained model still runs.
    """

    mean: Tensor  # (dim,) buffers
    std: Tensor

    def __init__(self, dim: int, min_std: float = 1e-3):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))
        self.min_std = min_std

    @torch.no_grad()
    def fit(self, x: Tensor) -> None:  # (N, dim)
        x = x.reshape(-1, self.mean.shape[0]).to(self.mean)
        self.mean.copy_(x.mean(0))
        self.std.copy_(x.std(0, unbiased=False).clamp_min(self.min_std))

    def norm(self, x: Tensor) -> Tensor:
        return (x - self.mean) / self.std

    def denorm(self, x: Tensor) -> Tensor:
        return x * self.std + self.mean


def kl_normal(mu: Tensor, logvar: Tensor) -> Tensor:
    """KL(N(mu, exp(logvar)) || N(0, I)) summed over the latent, (B, L) -> (B,)."""
    return 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(-1)


def kl_between(mu: Tensor, logvar: Tensor, p_mu: Tensor, p_logvar: Tensor) -> Tensor:
    """KL(N(mu, e^logvar) || N(p_mu, e^p_logvar)) summed over the latent, (B, L) -> (B,); with
    p = N(0, I) it is ``kl_normal``."""
    return 0.5 * (p_logvar - logvar + (logvar.exp() + (mu - p_mu).pow(2)) / p_logvar.exp() - 1.0).sum(-1)


def latent_generator(seed: int) -> torch.Generator:
    """A CPU generator for latents: the same seed gives the same latents on any device."""
    return torch.Generator(device="cpu").manual_seed(int(seed))

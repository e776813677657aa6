"""Adam, written out for the grasp refinement.

The update of ``torch.optim.Adam`` (its single-tensor path, which CPU tensors take; no weight decay,
no AMSGrad), op for op, so the numbers are the same bits. Why not torch's own: constructing the first
``torch.optim`` optimiser of a process imports ``torch._dynamo`` (1.3 s on 2 cores), the largest part
of a studio's, a ``toho generate``'s or a batch worker's first generation.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

Tensor = torch.Tensor


class Adam:
    """Adam over groups of one or more tensors, each group with its own learning rate.

    ``param_groups``: [{"params": [tensor, ...], "lr": float}] (set "lr" between steps to
    schedule it, as with torch.optim)."""

    def __init__(self, groups: Sequence[tuple[Sequence[Tensor], float]],
                 betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        self.param_groups: list[dict] = [{"params": list(ps), "lr": float(lr)} for ps, lr in groups]
        self.betas, self.eps = (float(betas[0]), float(betas[1])), float(eps)
        self.state: dict[Tensor, dict] = {}

    def zero_grad(self) -> None:
        for g in self.param_groups:
            for p in g["params"]:
                p.grad = None

    @torch.no_grad()
    def step(self) -> None:
        b1, b2 = self.betas
        for g in self.param_groups:
            lr = g["lr"]
            for p in g["params"]:
                if p.grad is None:
                    continue
                grad = p.grad
                st = self.state.get(p)
                if st is None:
                    st = self.state[p] = {"step": 0.0,
                                          "exp_avg": torch.zeros_like(p, memory_format=torch.preserve_format),
                                          "exp_avg_sq": torch.zeros_like(p, memory_format=torch.preserve_format)}
                st["step"] += 1.0
                m, v, step = st["exp_avg"], st["exp_avg_sq"], st["step"]
                m.lerp_(grad, 1 - b1)
                v.mul_(b2).addcmul_(grad, grad, value=1 - b2)
                step_size = lr / (1 - b1 ** step)
                denom = (v.sqrt() / (1 - b2 ** step) ** 0.5).add_(self.eps)
                p.addcdiv_(m, denom, value=-step_size)

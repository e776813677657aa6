"""Shared test setup for the core's tests: small untrained networks on a body, one torch thread."""

from __future__ import annotations

from collections.abc import Iterator

import torch

from toho_core.models.goalnet import GoalNet, GoalNetConfig
from toho_core.models.inbetween import InbetweenConfig, InbetweenINR
from toho_core.models.sampler import ObjectSampler, SamplerConfig
from toho_core.optim.grasp import default_rhand99
from toho_core.pipeline import Pipeline


def one_torch_thread() -> Iterator[None]:
    """Tiny tensors run faster (and steadier on a busy machine) on one intra-op thread; use as
    ``one_thread = pytest.fixture(autouse=True)(one_torch_thread)``. The count is restored after."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def tiny_pipeline(body, cls: type[Pipeline] = Pipeline, inr_cls: type[InbetweenINR] = InbetweenINR) -> Pipeline:
    """A ``cls`` pipeline on ``body`` with small untrained, seeded networks (the plumbing, not quality)."""
    torch.manual_seed(0)
    goal = GoalNet(GoalNetConfig(enc_hidden=32, dec_hidden=32, enc_blocks=1, dec_blocks=1),
                   rhand_ids=default_rhand99(body), sample_ids=body.sample_ids)
    return cls(body, ObjectSampler(SamplerConfig(hidden=32, n_blocks=1)).eval(), goal.eval(),
               inr_cls(InbetweenConfig.tiny()).eval())

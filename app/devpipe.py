"""Pipelines for the studio's tools (benchmark, screenshots): the bundled trained weights when they
are there, else the same-size networks untrained (same compute, so timings hold; motions are not
meaningful). ``describe()`` says which one a run used."""

from __future__ import annotations

from typing import Any


def bundled_weights() -> bool:
    from toho_core.paths import asset
    return all((asset("weights") / f).is_file() for f in ("sampler.pt", "goalnet.pt", "inbetween.pt"))


def pipeline_only() -> Any:
    """Recipe target (picklable: the generation process builds the same pipeline)."""
    return load_pipeline()[0]


def load_pipeline(allow_untrained: bool = True, seed: int = 0, describe_only: bool = False) -> tuple[Any, str]:
    """(pipeline, description); ``describe_only`` returns (None, description) without loading."""
    from toho_core.pipeline import Pipeline
    if bundled_weights():
        desc = "bundled trained weights (assets/weights)"
        return (None if describe_only else Pipeline.load()), desc
    if describe_only:
        return None, "UNTRAINED full-size networks (no weights in assets/weights yet): timings valid, motions not"
    if not allow_untrained:
        raise SystemExit("no trained weights in assets/weights")
    import torch

    from toho_core.body import BodyModel
    from toho_core.models.goalnet import GoalNet, GoalNetConfig
    from toho_core.models.inbetween import InbetweenConfig, InbetweenINR
    from toho_core.models.sampler import ObjectSampler, SamplerConfig
    from toho_core.optim.grasp import default_rhand99
    torch.manual_seed(seed)
    body = BodyModel.load()
    goal = GoalNet(GoalNetConfig(), rhand_ids=default_rhand99(body), sample_ids=body.sample_ids)
    pipe = Pipeline(body, ObjectSampler(SamplerConfig()).eval(), goal.eval(), InbetweenINR(InbetweenConfig()).eval())
    return pipe, "UNTRAINED full-size networks (no weights in assets/weights yet): timings valid, motions not"

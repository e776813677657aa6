"""The one regeneration path (toho_core.regenerate): a plan is kept while it fits the scene, dropped
when the scene moved on, refused when it was made on another body; what it rebuilds is what the
pipeline made."""

from __future__ import annotations

import pytest
import torch
from tiny import tiny_pipeline

from toho_core.pipeline import Pipeline
from toho_core.regenerate import has_stale_plan, job_variant, regenerate
from toho_core.scene import Scene
from toho_core.variant import PlanError


class CountingPipeline(Pipeline):
    """Counts the variants it had to plan (goal net + refinement) instead of rebuilding."""

    planned = 0

    def plan_variants(self, scene, variants, step=None, stages=None):
        CountingPipeline.planned += len(variants)
        return super().plan_variants(scene, variants, step, stages)


@pytest.fixture(scope="module")
def pipe(fixture_body):
    return tiny_pipeline(fixture_body, CountingPipeline)


def _scene(x: float = 0.0) -> Scene:
    s = Scene(task="lift")
    s.object.source = "cylinder"
    s.object.position = (x, 0.8, 0.0)
    return s


def test_a_fitting_plan_is_rebuilt_a_stale_one_replanned_another_body_refused(pipe):
    scene = _scene()
    (v,) = pipe.sample_variants(scene, 1, seed=4)
    (made,) = pipe.generate_variants(scene, [v])
    v.plan = made.plan
    before = CountingPipeline.planned
    (again,) = regenerate(pipe, scene, [v])
    assert CountingPipeline.planned == before                     # rebuilt from the plan
    a, b = made.render(20), again.render(20)
    assert torch.equal(a.pose, b.pose) and torch.equal(a.obj_transl, b.obj_transl)

    moved = _scene(0.1)                                           # the scene was edited since
    assert has_stale_plan(moved, v) and not has_stale_plan(scene, v)
    assert job_variant(moved, v, pipe.body.model_id()).plan is None
    assert v.plan is not None                                     # the caller's variant is untouched
    (replanned,) = regenerate(pipe, moved, [v])
    assert CountingPipeline.planned == before + 1
    assert replanned.plan.fits(moved, v)

    other = job_variant(scene, v, None)                           # body not known yet: not checked
    assert other.plan is not None
    v.plan.body = "smplx-neutral-abcdef"
    with pytest.raises(PlanError, match=r"plan\.body is 'smplx-neutral-abcdef'"):
        regenerate(pipe, scene, [v])
    assert CountingPipeline.planned == before + 1                 # refused before any network ran

"""Rebuilding a scene's variants into motions: the one path the studio and ``toho export`` share.

A variant keeps its saved plan only while the plan was made for the scene and the variant as they
are now (``VariantPlan.fits``); a stale plan (the scene was edited after generation) is dropped and
the variant is planned anew from its seed. A plan made on another body is refused (``PlanError``):
rebuilding it on this body would give another motion than the one saved. Then
``Pipeline.generate_variants`` realises every variant (from its plan when it has one).
"""

from __future__ import annotations

import copy
import os
import threading
from collections.abc import Callable
from typing import Any

from .variant import Variant

Progress = Callable[[float, str], None]


def load_pipeline(weights_dir: str | os.PathLike | None = None, smplx_dir: str | None = None,
                  body: Any = None) -> Any:
    """The pipeline to regenerate on: ``Pipeline.load`` on the bundled (or given) weights and body."""
    from .pipeline import Pipeline
    return Pipeline.load(weights_dir, smplx_dir, body)


def job_variant(scene: Any, variant: Variant, body_id: str | None) -> Variant:
    """A copy of ``variant`` to hand the pipeline: its plan kept only when it was made for
    ``scene`` and the variant; PlanError when the plan was made on a body other than ``body_id``
    (None: the body is not known yet, not checked here)."""
    out = copy.deepcopy(variant)
    if out.plan is not None:
        if not out.plan.fits(scene, out):
            out.plan = None
        elif body_id and out.plan.body != body_id:
            out.plan.check(out.plan.key, body_id, out.seed, f"variant '{variant.name}'")
    return out


def has_stale_plan(scene: Any, variant: Variant) -> bool:
    """Whether ``variant`` carries a plan made for another scene (``job_variant`` drops it)."""
    return variant.plan is not None and not variant.plan.fits(scene, variant)


def regenerate(pipe: Any, scene: Any, variants: list[Variant], progress: Progress | None = None,
               cancel: threading.Event | None = None, names: list[str] | None = None) -> list:
    """The Interactions of ``variants`` in ``scene`` on ``pipe`` (a ``Pipeline``): each rebuilt from
    its plan when the plan still fits (:func:`job_variant`), else planned anew.

    progress(fraction, stage) and cancel as ``Pipeline.generate_variants``; PlanError (before any
    network runs) for a plan made on another body."""
    body_id = pipe.body.model_id()
    jobs = [job_variant(scene, v, body_id) for v in variants]
    return pipe.generate_variants(scene, jobs, progress, cancel, names)

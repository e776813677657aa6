"""A variant: one sampled (or pinned) outcome of the scene, and what the studio knows at run time.

``Variant`` is the persistent part (saved in ``.toho.json`` with its plan, edited through undo
commands); it lives in the core (``toho_core.variant``, shared with the pipeline and ``toho
export``) and is re-exported here. ``VariantRuntime`` holds derived data (the Interaction, the
current Take, job progress) that is never saved and is rebuilt from the plan.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from toho_core.variant import STATUSES, Variant, VariantPlan

__all__ = ["PALETTE", "STATUSES", "Variant", "VariantPlan", "VariantRuntime"]

PALETTE = ("#e6550d", "#3182bd", "#31a354", "#756bb1", "#d6616b", "#17becf", "#bcbd22", "#8c564b")


@dataclass
class VariantRuntime:
    """Derived, unsaved state of a variant."""

    state: str = "empty"      # empty | queued | generating | ready | failed | outdated
    progress: float = 0.0
    stage: str = ""
    error: str = ""
    key: str | None = None    # motion key of ``interaction``
    interaction: Any = None
    take: Any = None
    take_key: tuple | None = None
    metrics: dict | None = None
    metrics_key: tuple | None = None
    extra: dict = field(default_factory=dict)

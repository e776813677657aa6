"""What the studio needs of a pipeline and of the motions it makes (``typing.Protocol``s).

``toho_core.pipeline.Pipeline`` and ``Interaction`` implement them; so do the test fakes
(``tests/test_app_fakes.py``), fully: the studio calls these methods without probing for them.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

from toho_core.scene import Scene
from toho_core.variant import Variant

ProgressFn = Callable[..., None]   # progress(fraction, stage="")


@runtime_checkable
class Motion(Protocol):
    """A generated motion that renders takes at any timing (``toho_core.motion.Interaction``)."""

    body: Any                                   # the BodyModel it was made on
    plan: Any                                   # the VariantPlan it was realised from, or None
    final_obj_pose: list[float] | None          # where the object ends: x y z rx ry rz

    def render(self, n_frames: int | None = None, timing: Any = None, fps: float = 30.0,
               with_contact: bool = True) -> Any: ...

    def metrics(self, take: Any) -> dict: ...


@runtime_checkable
class GenerationPipeline(Protocol):
    """Samples variants, decodes their final poses and generates their motions."""

    body: Any            # the BodyModel motions are made on
    inbetweener: Any     # shared with the motions the generation process sends back

    def sample_variants(self, scene: Scene, k: int, seed: int) -> list[Variant]: ...

    def decode_variants(self, scene: Scene, latents: Sequence[Sequence[float]]) -> list[list[float]]: ...

    def generate_variants(self, scene: Scene, variants: Sequence[Variant], progress: ProgressFn | None = None,
                          cancel: threading.Event | None = None) -> list[Any]: ...

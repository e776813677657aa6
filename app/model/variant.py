"""A variant: one sampled (or pinned) outcome of the scene, and what the studio knows at run time.

``Variant`` is the persistent part (saved in ``.toho.json``, edited through undo commands);
``VariantRuntime`` holds derived data (the Interaction, the current Take, job progress) that is
never saved and is rebuilt from the seed.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from toho_core.errors import InputError

PALETTE = ("#e6550d", "#3182bd", "#31a354", "#756bb1", "#d6616b", "#17becf", "#bcbd22", "#8c564b")
STATUSES = ("candidate", "kept", "discarded")


@dataclass
class Variant:
    """Persistent description of one variant: enough to regenerate its motion."""

    uid: str
    name: str
    colour: str
    seed: int
    latent: list[float] | None = None
    final_obj_pose: list[float] | None = None  # x y z rx ry rz (world)
    pinned: bool = False                         # final pose set by hand, not sampled
    status: str = "candidate"                    # candidate | kept | discarded

    def spec(self, final_pose: list[float] | None = None) -> Any:
        """The pipeline's VariantSpec. A sampled variant's final pose follows from the scene and
        its latent (``final_pose``: that pose decoded for the current scene, or None to let the
        pipeline decode it); a pinned variant's is its own."""
        if self.pinned or self.latent is None:
            return make_spec(self.seed, self.latent, self.final_obj_pose, True)
        return make_spec(self.seed, self.latent, final_pose, False)

    def spec_dict(self) -> dict:
        """What the motion depends on (besides the scene): seed, latent, and a pinned pose."""
        pinned = self.pinned or self.latent is None
        return {"seed": int(self.seed), "latent": self.latent, "pinned": bool(pinned),
                "final_obj_pose": self.final_obj_pose if pinned else None}

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Variant":
        if not isinstance(d, dict):
            raise InputError("a variant entry must be a JSON object")
        try:
            v = cls(**d)
        except TypeError as e:
            raise InputError(f"a variant entry has unexpected or missing fields: {e}") from e
        v.seed = int(v.seed)
        if v.latent is not None:
            v.latent = [float(x) for x in v.latent]
        if v.final_obj_pose is not None:
            v.final_obj_pose = [float(x) for x in v.final_obj_pose]
            if len(v.final_obj_pose) != 6 or not all(math.isfinite(x) for x in v.final_obj_pose):
                raise InputError(f"variant '{v.name}': final_obj_pose needs 6 finite numbers")
        if v.status not in STATUSES:
            raise InputError(f"variant '{v.name}': status '{v.status}' is not one of {STATUSES}")
        return v


def make_spec(seed: int, latent, final_obj_pose, pinned: bool = False) -> Any:
    """Build the pipeline's ``VariantSpec``."""
    from toho_core.pipeline import VariantSpec
    return VariantSpec(seed=int(seed), latent=None if latent is None else list(latent),
                       final_obj_pose=None if final_obj_pose is None else [float(x) for x in final_obj_pose],
                       pinned=bool(pinned))


def spec_fields(spec: Any) -> tuple[int, list[float] | None, list[float] | None]:
    """(seed, latent, final_obj_pose) of a VariantSpec as plain lists."""
    lat = getattr(spec, "latent", None)
    fin = getattr(spec, "final_obj_pose", None)
    conv = (lambda x: None if x is None else [float(v) for v in
                                             (x.tolist() if hasattr(x, "tolist") else x)])
    return int(spec.seed), conv(lat), conv(fin)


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

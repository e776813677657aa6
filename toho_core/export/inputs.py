"""What ``toho export`` can read: turn an input file into Takes, dispatching on its type.

Today: AMASS-style ``.npz`` motions (ours or AMASS's). Scene files (``.toho.json``) need the
generation pipeline (an Interaction rendered at the scene's timing, per variant); the hook is
``_LOADERS`` and the ``variant`` argument, so adding them does not change the command.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

from ..errors import InputError
from ..motion.take import Take
from .amass import load_amass_npz
from .resample import resample_take


def _load_npz(path: Path, body, variant: str | None) -> list[Take]:
    if variant not in (None, "all"):
        raise InputError(f"{path.name} is a single motion; --variant only applies to scene files")
    return [load_amass_npz(path, body=body)]


def _load_scene(path: Path, body, variant: str | None) -> list[Take]:
    raise InputError(f"{path.name}: exporting scene files (.toho.json) needs the generation "
                     "pipeline, which is not available yet; export a motion .npz instead")


# suffix -> loader(path, body, variant) -> [Take]
_LOADERS: dict[str, Callable[[Path, object, str | None], list[Take]]] = {
    ".npz": _load_npz,
    ".toho.json": _load_scene,
}


def load_takes(path: str | os.PathLike, body=None, variant: str | None = None,
               n_frames: int | None = None, fps: float | None = None) -> list[Take]:
    """Takes from ``path`` (resampled to ``n_frames``/``fps`` when given)."""
    p = Path(path)
    name = p.name.lower()
    loader = next((f for suf, f in sorted(_LOADERS.items(), key=lambda kv: -len(kv[0]))
                   if name.endswith(suf)), None)
    if loader is None:
        raise InputError(f"cannot export from '{p.name}': give a motion .npz "
                         f"(or a scene .toho.json once the pipeline is in)")
    if not p.is_file():
        raise InputError(f"no such file: {p}")
    takes = loader(p, body, variant)
    return [resample_take(t, n_frames, fps) for t in takes]

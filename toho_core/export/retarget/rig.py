"""A user's rig as the exporters take it: its skeleton and the mapping of our joints onto it.

:func:`load_rig` reads the skeleton (.fbx through ufbx, .glb/.gltf through pygltflib, a .bvh's
HIERARCHY), then takes
the mapping from ``mapping_path`` if given, else the one saved for that rig (beside it or in the
config folder, :mod:`.mapping`), else detects a preset; a detected mapping is saved for the user
to edit when ``save=True`` (after it has been checked, so a rig that cannot be mapped leaves no
file behind).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ...errors import InputError
from . import presets
from .mapping import RigMapping, detect_mapping, read_mapping, save_mapping, saved_mapping_path
from .read_bvh import read_bvh_skeleton
from .read_fbx import read_fbx_skeleton
from .read_gltf import read_gltf_skeleton
from .skeleton import TargetSkeleton
from .transfer import BoundRig

RIG_SUFFIXES = (".fbx", ".glb", ".gltf", ".bvh")


@dataclass
class TargetRig:
    """A rig file's skeleton and the checked mapping of our joints onto its bones."""

    path: Path
    skeleton: TargetSkeleton
    mapping: RigMapping
    mapping_source: str          # 'file' (given), 'saved' (found beside the rig), 'detected'

    @property
    def preset_title(self) -> str:
        key = self.mapping.preset
        return presets.PRESET_TITLES.get(key or "", key or "custom")

    def bind(self, body, betas) -> BoundRig:
        """The rig aligned to ``body`` with ``betas`` (scale, facing, floor, rest offsets)."""
        return BoundRig(self.skeleton, self.mapping, body, betas)

    def describe(self) -> dict:
        unmapped = sorted(set(self.skeleton.names) - set(self.mapping.bones.values()))
        return {"rig": str(self.path), "bones": self.skeleton.n_bones, "preset": self.mapping.preset,
                "preset_title": self.preset_title, "mapped_joints": len(self.mapping.bones),
                "mapping": str(self.mapping.path) if self.mapping.path else None,
                "mapping_source": self.mapping_source, "unmapped_bones": unmapped}


def read_skeleton(path: str | os.PathLike) -> TargetSkeleton:
    """The skeleton of a rig file (InputError: missing, unreadable, no skeleton, unknown type)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in RIG_SUFFIXES:
        raise InputError(f"cannot read a rig from '{p.name}': give an .fbx, .glb, .gltf or .bvh file")
    if not p.is_file():
        raise InputError(f"the rig file {p} does not exist")
    try:
        with open(p, "rb") as f:
            head = f.read(64)
    except OSError as e:
        raise InputError(f"cannot read the rig file {p}: {e.strerror or e}") from e
    if not head:
        raise InputError(f"the rig file {p} is empty")
    if suffix == ".bvh":
        return read_bvh_skeleton(p)
    return read_fbx_skeleton(p) if suffix == ".fbx" else read_gltf_skeleton(p)


def load_rig(path: str | os.PathLike, mapping_path: str | os.PathLike | None = None,
             save: bool = False) -> TargetRig:
    """The rig at ``path`` with its mapping (module doc); InputError names what is missing."""
    p = Path(path)
    skel = read_skeleton(p)
    if mapping_path is not None:
        mapping, source = read_mapping(mapping_path), "file"
        where = f"the rig mapping '{Path(mapping_path).name}'"
    elif (found := saved_mapping_path(p)) is not None:
        mapping, source = read_mapping(found), "saved"
        where = f"the rig mapping '{found}'"
    else:
        mapping, source = detect_mapping(skel.names), "detected"
        if mapping.preset is None:
            raise InputError(f"the rig '{p.name}' follows none of the presets (Mixamo, Unreal "
                             f"mannequin, CMU-style BVH); its bones are {', '.join(skel.names[:16])}"
                             f"{' ...' if skel.n_bones > 16 else ''}: write a mapping file and pass "
                             "it with --rig-map (README: Retargeting)")
        where = f"the {presets.PRESET_TITLES[mapping.preset]} preset on '{p.name}'"
    mapping.check(skel.names, where)
    rig = TargetRig(p, skel, mapping, source)
    if save and source == "detected":
        save_mapping(mapping, p)
    return rig

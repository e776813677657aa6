"""Meshes the scene needs for display: the object (library or file) and the table.

Uses ``toho_core.data.objects`` (the object library and its validating mesh loader) when present.
Headless: numpy + trimesh only.
"""

from __future__ import annotations

import functools
import os
import warnings

import numpy as np
import trimesh

from toho_core.data import objects as _objects
from toho_core.errors import InputError
from toho_core.scene import TableSpec

MESH_SUFFIXES = _objects.MESH_SUFFIXES


def library_objects() -> list[str]:
    """Names of the bundled objects (the core's library), e.g. ['mug', 'bottle', ...]."""
    return list(_objects.list_objects())


def is_mesh_path(source: str) -> bool:
    return os.sep in source or source.lower().endswith(MESH_SUFFIXES)


@functools.lru_cache(maxsize=32)
def _object_mesh(source: str, seed: int, mtime: float, units: str = "m"
                 ) -> tuple[trimesh.Trimesh, tuple[str, ...]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if is_mesh_path(source):
            mesh = _objects.load_mesh(source, units=units)
        else:
            mesh = _objects.make_object(source, seed).mesh
    return mesh, tuple(str(w.message) for w in caught)


def _mtime(source: str) -> float:
    if is_mesh_path(source) and not os.path.exists(source):
        raise InputError(f"the mesh file '{source}' does not exist; pick another file or a "
                         "library object")
    return os.path.getmtime(source) if is_mesh_path(source) else 0.0


def object_mesh(source: str, seed: int = 0, units: str = "m") -> trimesh.Trimesh:
    """The object mesh in its own frame (+Y up, metres; a file read in ``units``). Raises
    InputError with a readable message (``UnitError`` when another unit would fit)."""
    return _object_mesh(source, int(seed), _mtime(source), units)[0]


def mesh_warnings(source: str, seed: int = 0, units: str = "m") -> tuple[str, ...]:
    """What the loader did to this object (e.g. 'decimated', 'turned the right way out')."""
    return _object_mesh(source, int(seed), _mtime(source), units)[1]


def bottom_offset(mesh: trimesh.Trimesh, rot: np.ndarray) -> float:
    """Height of the lowest point of ``mesh`` rotated by ``rot`` (3x3) relative to its origin."""
    return float((np.asarray(mesh.vertices) @ np.asarray(rot).T)[:, 1].min())


def table_meshes(centre: tuple[float, float], size: tuple[float, float], height: float,
                 thickness: float = TableSpec.TOP_M) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """(top, legs) boxes of the table in world coordinates (the core's TableSpec geometry)."""
    leg_w = TableSpec.LEG_M
    cx, cz = centre
    sx, sz = size
    top = trimesh.creation.box(extents=(sx, thickness, sz))
    top.apply_translation((cx, height - thickness / 2, cz))
    legs = []
    leg_h = max(height - thickness, 0.01)
    for dx in (-1, 1):
        for dz in (-1, 1):
            leg = trimesh.creation.box(extents=(leg_w, leg_h, leg_w))
            leg.apply_translation((cx + dx * (sx / 2 - leg_w), leg_h / 2, cz + dz * (sz / 2 - leg_w)))
            legs.append(leg)
    return top, trimesh.util.concatenate(legs)

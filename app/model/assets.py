"""Meshes the scene needs for display: the object (library or file) and the table.

Uses ``toho_core.data.objects`` (the object library and its validating mesh loader) when present.
Headless: numpy + trimesh only.
"""

from __future__ import annotations

import functools
import os

import numpy as np
import trimesh

from toho_core.errors import InputError

try:
    from toho_core.data import objects as _objects  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover - before the core's object library exists
    _objects = None

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def library_objects() -> list[str]:
    """Names of the bundled objects (the core's library), e.g. ['mug', 'bottle', ...]."""
    if _objects is not None:
        return list(_objects.list_objects())
    return ["mug"]


def is_mesh_path(source: str) -> bool:
    return os.sep in source or source.lower().endswith(MESH_SUFFIXES)


@functools.lru_cache(maxsize=32)
def _object_mesh(source: str, seed: int, mtime: float) -> trimesh.Trimesh:
    if is_mesh_path(source):
        if _objects is not None and hasattr(_objects, "load_mesh"):
            return _objects.load_mesh(source)
        return load_mesh_fallback(source)
    if _objects is not None:
        return _objects.make_object(source, seed)
    if source != "mug":
        raise InputError(f"unknown library object '{source}'")
    m = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=24)
    m.apply_translation((0, 0, 0.05))
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))
    return m


def object_mesh(source: str, seed: int = 0) -> trimesh.Trimesh:
    """The object mesh in its own frame (+Y up). Raises InputError with a readable message."""
    mtime = os.path.getmtime(source) if is_mesh_path(source) and os.path.exists(source) else 0.0
    if is_mesh_path(source) and not os.path.exists(source):
        raise InputError(f"the mesh file '{source}' does not exist; pick another file or a "
                         "library object")
    return _object_mesh(source, int(seed), mtime)


def load_mesh_fallback(path: str) -> trimesh.Trimesh:
    """Load and sanity-check a mesh file (stand-in for the core's ``load_mesh``)."""
    try:
        m = trimesh.load(path, force="mesh")
    except Exception as e:  # trimesh raises many kinds
        raise InputError(f"could not read the mesh '{path}': {e}. Export it as OBJ, PLY, STL "
                         "or GLB and try again") from e
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise InputError(f"'{path}' holds no triangles; pick a file with a surface mesh")
    if not np.isfinite(m.vertices).all():
        raise InputError(f"'{path}' has NaN or infinite vertex positions")
    ext = float(np.max(m.extents))
    if ext > 3.0 or ext < 0.005:
        raise InputError(f"'{path}' is {ext:.3g} units across; objects must be 5 mm..3 m "
                         "(metres). Rescale it and import again")
    return m


def bottom_offset(mesh: trimesh.Trimesh, rot: np.ndarray) -> float:
    """Height of the lowest point of ``mesh`` rotated by ``rot`` (3x3) relative to its origin."""
    return float((np.asarray(mesh.vertices) @ np.asarray(rot).T)[:, 1].min())


def table_meshes(centre: tuple[float, float], size: tuple[float, float], height: float,
                 thickness: float = 0.04) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """(top, legs) boxes of the table in world coordinates."""
    cx, cz = centre
    sx, sz = size
    top = trimesh.creation.box(extents=(sx, thickness, sz))
    top.apply_translation((cx, height - thickness / 2, cz))
    legs = []
    leg_h = max(height - thickness, 0.01)
    for dx in (-1, 1):
        for dz in (-1, 1):
            leg = trimesh.creation.box(extents=(0.04, leg_h, 0.04))
            leg.apply_translation((cx + dx * (sx / 2 - 0.04), leg_h / 2, cz + dz * (sz / 2 - 0.04)))
            legs.append(leg)
    return top, trimesh.util.concatenate(legs)

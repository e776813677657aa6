"""The object library and mesh loading with validation.

The library is generated on demand and deterministic: ``make_object("mug", seed=3)`` always gives
the same mug (sizes drawn from the seed), so nothing needs shipping in ``assets/objects``.
``load_mesh`` is the one door user meshes come through: it refuses empty or non-finite meshes,
repairs what trimesh can (merged vertices, holes, normals) and fixes obvious unit mistakes
(a mug 90 units tall is millimetres) with a warning, and refuses what it cannot make sense of.
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import numpy as np
import trimesh

from ..errors import InputError
from .synth.shapes import BUILDERS, ObjectShape

# Hand-sized objects: the largest side must lie in this range (m) after unit fixing.
MIN_EXTENT_M = 0.005
MAX_EXTENT_M = 1.5
_TYPICAL_EXTENT_M = 0.15
_UNITS = (("m", 1.0), ("cm", 0.01), ("mm", 0.001))


def list_objects() -> list[str]:
    """Names of the procedural object classes."""
    return sorted(BUILDERS)


def make_object(name: str, seed: int = 0, size: float | None = None) -> ObjectShape:
    """Build one object of class ``name``; sizes come from ``seed``.

    size: optional largest side (m) to scale the whole object (and its grasp regions) to.
    """
    if name not in BUILDERS:
        raise InputError(f"unknown object '{name}'; the library has {list_objects()}")
    rng = np.random.default_rng([seed, _name_key(name)])
    shape = BUILDERS[name](rng)
    if size is not None:
        if not (MIN_EXTENT_M <= size <= MAX_EXTENT_M):
            raise InputError(f"object size {size} m is not hand-sized "
                             f"({MIN_EXTENT_M}..{MAX_EXTENT_M} m)")
        k = float(size) / float(shape.mesh.extents.max())
        shape.mesh.apply_scale(k)
        for g in shape.grasps:
            g.centre = g.centre * k
            g.sym_point = g.sym_point * k
            g.radius *= k
        shape.overhang *= k
        shape.params = {**shape.params, "scale": k}
    shape.params = {**shape.params, "seed": int(seed)}
    return shape


def _name_key(name: str) -> int:
    """A stable integer per name (Python's hash() is salted per process)."""
    return int.from_bytes(name.encode("utf-8")[:8].ljust(8, b"\0"), "little") % (2 ** 31)


def guess_units(extent: float) -> tuple[str, float] | None:
    """(unit name, factor to metres) that makes ``extent`` a plausible hand-sized object, or None."""
    best = None
    for unit, k in _UNITS:
        e = extent * k
        if MIN_EXTENT_M <= e <= MAX_EXTENT_M:
            score = abs(math.log(e / _TYPICAL_EXTENT_M))
            if best is None or score < best[0]:
                best = (score, unit, k)
    return None if best is None else (best[1], best[2])


def validate_mesh(mesh: trimesh.Trimesh, source: str = "mesh",
                  require_watertight: bool = False) -> trimesh.Trimesh:
    """Check and repair a mesh in place-ish; returns the (possibly rescaled) mesh.

    Raises InputError for: no faces, non-finite vertices, zero size, an extent no unit makes
    hand-sized, and (if ``require_watertight``) holes trimesh could not fill.
    """
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"{source}: expected a triangle mesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0 or len(mesh.vertices) == 0:
        raise InputError(f"{source}: the mesh is empty (no faces)")
    if not np.isfinite(mesh.vertices).all():
        raise InputError(f"{source}: the mesh has NaN or infinite vertex coordinates")
    extent = float(mesh.extents.max())
    if extent <= 0:
        raise InputError(f"{source}: the mesh has zero size")
    units = guess_units(extent)
    if units is None:
        raise InputError(f"{source}: largest side is {extent:g} units; in metres, centimetres or "
                         f"millimetres that is not a hand-sized object ({MIN_EXTENT_M}-"
                         f"{MAX_EXTENT_M} m). Rescale the mesh to metres.")
    unit, k = units
    if unit != "m":
        warnings.warn(f"{source}: largest side {extent:g} looks like {unit}; rescaled to metres "
                      f"({extent * k:.3f} m)")
        mesh = mesh.copy()
        mesh.apply_scale(k)
    if not mesh.is_watertight:
        mesh = mesh.copy()
        mesh.merge_vertices()
        trimesh.repair.fill_holes(mesh)
        trimesh.repair.fix_normals(mesh)
        if not mesh.is_watertight:
            msg = (f"{source}: the mesh is not watertight and trimesh could not close it; "
                   "inside/outside (penetration) will be approximate")
            if require_watertight:
                raise InputError(msg)
            warnings.warn(msg)
    return mesh


def load_mesh(path: str | os.PathLike, require_watertight: bool = False) -> trimesh.Trimesh:
    """Load a .ply/.obj/.stl/.glb object mesh and validate it (see :func:`validate_mesh`)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: mesh file not found")
    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as e:  # trimesh raises many kinds on bad files
        raise InputError(f"{path}: cannot read the mesh ({type(e).__name__}: {e})") from e
    if isinstance(mesh, trimesh.Scene):
        if not mesh.geometry:
            raise InputError(f"{path}: the file holds no geometry")
        mesh = mesh.dump(concatenate=True)
    return validate_mesh(mesh, str(path), require_watertight)

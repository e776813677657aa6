"""The object library and mesh loading with validation.

The library is generated on demand and deterministic: ``make_object("mug", seed=3)`` always gives
the same mug (sizes drawn from the seed), so nothing needs shipping in ``assets/objects``.
``load_mesh`` is the one door user meshes come through. Before any slow work it checks the
format, the file size, the face count and that every vertex is finite; the length unit is the
caller's (metres unless told: a mesh is never rescaled on a guess), and a size no hand can hold
is refused with the units that would fit. Then it decimates meshes above
``limits.DECIMATE_FACES`` faces (with progress), turns inside-out meshes the right way out and
closes small holes; a mesh that stays open keeps a robust inside/outside (``ObjectSDF``'s voxel
sign). Each repair is stated in a warning (the CLI prints them as notes).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh

from .. import limits
from ..errors import InputError
from .synth.shapes import BUILDERS, ObjectShape

# Hand-sized objects: the largest side must lie in this range (m) after the unit is applied.
MIN_EXTENT_M, MAX_EXTENT_M = limits.OBJECT_EXTENT_RANGE_M
_TYPICAL_EXTENT_M = 0.15
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def list_objects() -> list[str]:
    """Names of the procedural object classes."""
    return sorted(BUILDERS)


def make_object(name: str, seed: int = 0, size: float | None = None) -> ObjectShape:
    """Build one object of class ``name``; sizes come from ``seed``.

    size: optional largest side (m) to scale the whole object (and its grasp regions) to.
    """
    if name not in BUILDERS:
        raise InputError(f"unknown object '{name}'; the library has {list_objects()}")
    seed = limits.check_seed(seed, "object seed")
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


def units_that_fit(extent: float) -> list[tuple[str, float]]:
    """(unit, size in metres) for each unit that makes ``extent`` hand-sized, most plausible first."""
    fits = [(u, extent * k) for u, k in limits.UNITS.items() if MIN_EXTENT_M <= extent * k <= MAX_EXTENT_M]
    return sorted(fits, key=lambda f: abs(math.log(f[1] / _TYPICAL_EXTENT_M)))


def guess_units(extent: float) -> tuple[str, float] | None:
    """(unit name, factor to metres) that makes ``extent`` a plausible hand-sized object, or None.
    Only a hint for messages: a mesh is never rescaled on a guess."""
    fits = units_that_fit(extent)
    return None if not fits else (fits[0][0], limits.UNITS[fits[0][0]])


def _note(msg: str) -> None:
    warnings.warn(msg, MeshNote, stacklevel=3)


class MeshNote(UserWarning):
    """What the loader did to a mesh (decimated, turned the right way out, holes closed)."""


class UnitError(InputError):
    """A mesh whose size is not hand-sized in the unit it was read in; ``fits`` lists the
    (unit, size in metres) that would make it one, most plausible first (the studio asks)."""

    def __init__(self, message: str, extent: float, fits: list[tuple[str, float]]):
        super().__init__(message)
        self.extent, self.fits = extent, fits


def validate_mesh(mesh: trimesh.Trimesh, source: str = "mesh", require_watertight: bool = False,
                  units: str = "m", progress: Callable[[float, str], None] | None = None
                  ) -> trimesh.Trimesh:
    """Check and repair a mesh; returns a new mesh in metres (the input is not modified).

    Raises InputError for: no faces, too many faces, non-finite vertices, faces past the
    vertices, zero size, a size that is not hand-sized in ``units``, and (if
    ``require_watertight``) a mesh that stays open after repair.
    """
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"{source}: expected a triangle mesh, got {type(mesh).__name__}")
    if units not in limits.UNITS:
        raise InputError(f"unknown length unit {units!r}; use one of {', '.join(limits.UNITS)}")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces)
    if len(f) == 0 or len(v) == 0:
        raise InputError(f"{source}: the mesh is empty (no faces)")
    if len(f) > limits.MAX_MESH_FACES:
        raise InputError(f"{source}: {len(f)} faces; meshes are read up to {limits.MAX_MESH_FACES} "
                         "faces: simplify it in your modelling tool first")
    if not np.isfinite(v).all():
        bad = int((~np.isfinite(v)).any(1).sum())
        raise InputError(f"{source}: the mesh has NaN or infinite vertex coordinates ({bad} of "
                         f"{len(v)} vertices)")
    if f.min() < 0 or f.max() >= len(v):
        raise InputError(f"{source}: faces refer to vertices that do not exist")
    k = limits.UNITS[units]
    extent = float((v.max(0) - v.min(0)).max())
    if extent <= 0:
        raise InputError(f"{source}: the mesh has zero size")
    if not MIN_EXTENT_M <= extent * k <= MAX_EXTENT_M:
        fits = units_that_fit(extent)
        hint = ("; if its unit is " + " or ".join(f"{u} ({m:.3g} m)" for u, m in fits)
                + ", say so (toho generate --units " + fits[0][0] + "; the studio asks when you import)"
                if fits else "; no length unit makes it one: rescale the mesh")
        size = f"{extent:g} m" if units == "m" else f"{extent:g} {units} = {extent * k:.3g} m"
        raise UnitError(f"{source}: largest side is {size} (read in {units}), not a hand-sized "
                        f"object ({MIN_EXTENT_M:g}-{MAX_EXTENT_M:g} m){hint}", extent, fits)
    mesh = trimesh.Trimesh(v * k, f, process=True)  # merges duplicate vertices, drops degenerates
    if len(mesh.faces) == 0:
        raise InputError(f"{source}: every face is degenerate (zero area)")
    if len(mesh.faces) > limits.DECIMATE_FACES:
        n = len(mesh.faces)
        from ..geometry.decimate import decimate
        mesh = decimate(mesh, limits.DECIMATE_FACES, progress)
        _note(f"{source}: {n} faces decimated to {len(mesh.faces)} (meshes above "
              f"{limits.DECIMATE_FACES} faces are simplified; finer detail is below what the "
              "grasp and contact see)")
        if progress is not None:
            progress(1.0, "checking winding and holes")
    if mesh.is_watertight:
        if not mesh.is_winding_consistent:
            trimesh.repair.fix_winding(mesh)
        if mesh.volume < 0:
            mesh.invert()
            _note(f"{source}: the mesh was inside out (its faces point inwards); turned the right "
                  "way out")
        return mesh
    filled = mesh.copy()
    trimesh.repair.fill_holes(filled)
    # fill_holes closes triangle and quad holes; a triangle soup "closes" by doubling every face
    # (watertight, zero volume): take its result only when it added a few faces
    if filled.is_watertight and len(filled.faces) - len(mesh.faces) <= max(8, len(mesh.faces) // 50):
        trimesh.repair.fix_normals(filled)
        if filled.volume < 0:
            filled.invert()
        _note(f"{source}: the mesh had small holes; closed them")
        return filled
    trimesh.repair.fix_normals(mesh, multibody=True)
    if require_watertight:
        raise InputError(f"{source}: the mesh is not watertight and its holes could not be closed")
    _note(f"{source}: the mesh is not watertight (open edges); inside and outside come from a "
          "voxel closing of its surface (holes up to ~1 cm close, open sheets count as 2 mm thick)")
    return mesh


BIG_FILE_BYTES = 8 * 2 ** 20   # reading reports progress above this (~1 s to parse)
_LOADED: dict[tuple, tuple[trimesh.Trimesh, list[str]]] = {}  # the last few meshes loaded
_LOADED_MAX = 4


def load_mesh(path: str | os.PathLike, require_watertight: bool = False, units: str = "m",
              progress: Callable[[float, str], None] | None = None) -> trimesh.Trimesh:
    """Load an OBJ/PLY/STL/OFF/GLB/glTF object mesh in ``units`` and validate it (see
    :func:`validate_mesh`). ``progress(fraction, stage)`` hears about slow steps.

    The last few results are kept (keyed by the file's path, size and modification time): a
    command reads its object twice (placement, then the pipeline), and a big mesh's decimation
    should happen once. A hit returns a copy and repeats the loader's notes."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: mesh file not found")
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, units, require_watertight)
    if key in _LOADED:
        mesh, notes = _LOADED[key]
        for n in notes:
            _note(n)
        return mesh.copy()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MeshNote)
        mesh = _load_mesh(path, require_watertight, units, progress)
    notes = [str(w.message) for w in caught if issubclass(w.category, MeshNote)]
    for w in caught:   # pass everything on as it came
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if len(_LOADED) >= _LOADED_MAX:
        _LOADED.pop(next(iter(_LOADED)))
    _LOADED[key] = (mesh, notes)
    return mesh.copy()


def _load_mesh(path: Path, require_watertight: bool, units: str,
               progress: Callable[[float, str], None] | None) -> trimesh.Trimesh:
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputError(f"{path.name}: unsupported mesh format '{suffix or '(none)'}'; use "
                         "OBJ, PLY, STL, OFF, GLB or glTF")
    size = path.stat().st_size
    if size > limits.MAX_MESH_FILE_BYTES:
        raise InputError(f"{path}: {size / 2 ** 20:.0f} MB; mesh files are read up to "
                         f"{limits.MAX_MESH_FILE_BYTES // 2 ** 20} MB")
    if progress is not None and size > BIG_FILE_BYTES:   # small files: nothing worth a line
        progress(0.0, f"reading {path.name} ({size / 2 ** 20:.0f} MB)")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # trimesh's own parser chatter
            # process=False: NaN vertices must reach the check, not be dropped with their faces
            mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as e:  # trimesh raises many kinds on bad files
        raise InputError(f"{path}: cannot read the mesh ({type(e).__name__}: {e})") from e
    if isinstance(mesh, trimesh.Scene):
        mesh = mesh.dump(concatenate=True) if mesh.geometry else None  # type: ignore[assignment]  # checked just below
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{path}: no triangles in the file (a point cloud or an unreadable "
                         f"{suffix[1:].upper()}); give a triangle mesh")
    return validate_mesh(mesh, str(path), require_watertight, units, progress)

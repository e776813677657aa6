"""Resolving what a scene names as its object: a library class or a mesh file on disk."""

from __future__ import annotations

from pathlib import Path

import trimesh

from ..errors import InputError
from .objects import list_objects, load_mesh, make_object

_DESCRIPTIONS = {
    "mug": "a mug with a handle", "bottle": "a bottle with a neck", "glass": "a drinking glass",
    "box": "a rectangular box", "cylinder": "a plain cylinder (can, tube)", "sphere": "a ball",
    "bowl": "an open bowl", "hammer": "a tool with a long handle and a head", "knife": "a blade tool",
    "torus": "a ring", "camera": "a camera-like box with a lens", "wineglass": "a stemmed glass",
}


def resolve_object(source: str, seed: int = 0, units: str = "m",
                   progress=None) -> tuple[str, trimesh.Trimesh]:
    """(display name, mesh in its object frame, metres) for a library name or a mesh path in
    ``units`` (a library object is always in metres)."""
    if not source:
        raise InputError("no object given: name a library object (toho objects) or a mesh file")
    if source in list_objects():
        return source, make_object(source, seed).mesh
    p = Path(source).expanduser()
    if p.suffix or p.exists():
        return p.stem, load_mesh(p, units=units, progress=progress)
    raise InputError(f"unknown object '{source}': not a library object ({', '.join(list_objects())}) "
                     "and not a mesh file path")


def rest_height(mesh: trimesh.Trimesh) -> float:
    """Height of the object origin above the surface the object stands on (m)."""
    return float(-mesh.bounds[0][1])


def describe_objects() -> list[dict]:
    rows = []
    for name in list_objects():
        shape = make_object(name, 0)
        ext = shape.mesh.extents
        rows.append({"name": name, "description": _DESCRIPTIONS.get(name, name),
                     "size_m": [round(float(e), 3) for e in ext], "tasks": list(shape.tasks)})
    return rows

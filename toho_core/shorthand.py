"""A Scene from the short description ``toho generate`` and ``toho batch`` lines take.

One place for the rule both use: the object rests on the table (or the floor) at the origin unless
its pose is given, the table is centred under it, and the human starts at (x, z) with a heading.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from .errors import InputError
from .scene import HumanSpec, ObjectSpec, Scene, TableSpec


def scene_from_shorthand(task: str, object: str = "mug", object_seed: int = 0,
                         object_pose: Sequence[float] | None = None,
                         final_pose: Sequence[float] | None = None, table_height: float = 0.75,
                         start: Sequence[float] = (0.0, -2.0, 0.0), betas: Sequence[float] | None = None,
                         units: str = "m", progress: Callable[[float, str], None] | None = None) -> Scene:
    """The scene; checked as generable before any network is loaded.

    object_pose / final_pose: 6 values (x, y, z, axis-angle); start: (x, z, heading rad);
    table_height <= 0: no table (the object rests on the floor)."""
    from .data.library import resolve_object, rest_height
    betas = list(betas or [])
    if len(betas) > 10:
        raise InputError(f"--betas takes at most 10 values (as does a batch line's \"betas\"), got {len(betas)}")
    betas += [0.0] * (10 - len(betas))
    if len(start) != 3:
        raise InputError(f"start must be [x, z, heading], got {list(start)!r}")
    on_table = table_height > 0
    if object_pose is None:
        _, mesh = resolve_object(object, object_seed, units, progress=progress)
        base = table_height if on_table else 0.0
        pos, rot = (0.0, base + rest_height(mesh), 0.0), (0.0, 0.0, 0.0)
    else:
        if len(object_pose) != 6:
            raise InputError(f"object_pose takes 6 values (x, y, z, axis-angle), got {len(object_pose)}")
        x, y, z, a, b, c = (float(v) for v in object_pose)
        pos, rot = (x, y, z), (a, b, c)
    scene = Scene(task=task,
                  object=ObjectSpec(object, object_seed, pos, rot, tuple(final_pose) if final_pose else None,
                                    units),
                  table=TableSpec(enabled=on_table, centre=(pos[0], pos[2]), height=max(table_height, 0.0)),
                  human=HumanSpec(tuple(betas), (start[0], start[1]), start[2]))
    scene.check_generable()
    return scene

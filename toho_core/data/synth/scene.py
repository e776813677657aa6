"""Scene sampling: a table of random size, height and placement, one object on it, a body shape.

All random draws come from ``numpy.random.default_rng([seed, 0])``: the same seed gives the same
scene. World frame: +Y up, metres. The table's near edge (the person's side) faces ``edge_normal``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import trimesh

from ...geometry.rotations import rot_y
from ...tasks import TASKS
from .shapes import ObjectShape

Array = np.ndarray
TABLE_TOP_THICKNESS = 0.03
TABLE_LEG = 0.05  # square legs this wide (m)


@dataclass
class Scene:
    seed: int
    task: str
    obj: ObjectShape
    betas: Array          # (10,)
    table_centre: Array   # (3,) floor point under the table centre
    table_yaw: float
    table_size: tuple[float, float]  # (width along the near edge, depth)
    table_height: float   # top surface height (m)
    edge_normal: Array    # (3,) outward normal of the near edge (towards where the person stands)
    edge_point: Array     # (3,) floor point in the middle of the near edge
    obj_rot: Array        # (3, 3) initial object rotation (world)
    obj_pos: Array        # (3,) initial object translation (world)

    def table_dict(self) -> dict:
        return {"height": float(self.table_height), "centre": self.table_centre.astype(float).tolist(),
                "size": [float(self.table_size[0]), float(self.table_size[1])],
                "yaw": float(self.table_yaw)}


@cache
def objects_for_task(task: str) -> tuple[str, ...]:
    """Object classes that can do ``task`` (a mug can be drunk from, a hammer cannot)."""
    from ..objects import list_objects, make_object
    return tuple(n for n in list_objects() if task in make_object(n, 0).tasks)


def sample_betas(rng: np.random.Generator, n: int = 10) -> Array:
    """Body shape: standard normal, clipped to +-2.5 (the first components carry stature)."""
    return np.clip(rng.normal(0.0, 1.0, n), -2.5, 2.5).astype(np.float32)


def sample_scene(seed: int, task: str | None = None, obj_name: str | None = None,
                 betas: Array | None = None) -> Scene:
    """One random scene. task/object/betas may be fixed by the caller (e.g. per-subject betas)."""
    from ..objects import make_object
    rng = np.random.default_rng([seed, 0])
    task = task or TASKS[int(rng.integers(len(TASKS)))]
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}")
    names = objects_for_task(task)
    obj_name = obj_name or names[int(rng.integers(len(names)))]
    obj = make_object(obj_name, seed=int(rng.integers(2 ** 31)))
    if betas is None:
        betas = sample_betas(rng)
    width, depth = rng.uniform(0.8, 1.4), rng.uniform(0.6, 0.9)
    height = rng.uniform(0.68, 0.98)
    yaw = rng.uniform(-np.pi, np.pi)
    centre = np.array([rng.uniform(-1.0, 1.0), 0.0, rng.uniform(-1.0, 1.0)])
    r_t = rot_y(yaw)
    normal = r_t @ np.array([0.0, 0.0, -1.0])
    edge = centre + normal * depth / 2
    along = r_t @ np.array([1.0, 0.0, 0.0])
    # object orientation: tools and mugs turn their handle to the person, others any yaw
    if obj.facing is not None:
        to_person = normal
        want = rot_y(obj.facing_offset + rng.uniform(-0.35, 0.35)) @ to_person
        f = obj.facing
        obj_yaw = np.arctan2(want[0], want[2]) - np.arctan2(f[0], f[2])
    else:
        obj_yaw = rng.uniform(-np.pi, np.pi)
    r_o = rot_y(obj_yaw)
    lateral = rng.uniform(-0.25, 0.25) * width
    half_h = float(-obj.mesh.bounds[0, 1])
    if obj.overhang > 0:
        g = r_o @ obj.grasps[0].centre
        inset = float(g @ normal) - obj.overhang  # grasp centre sticks out past the edge
    else:
        inset = rng.uniform(0.07, 0.17)
    pos = edge - normal * inset + along * lateral
    pos[1] = height + half_h
    return Scene(seed, task, obj, np.asarray(betas, np.float32), centre, float(yaw), (width, depth),
                 float(height), normal, edge, r_o, pos)


def table_mesh(scene: Scene) -> trimesh.Trimesh:
    """The table in the world frame: a top slab and four legs (closed boxes)."""
    w, d = scene.table_size
    h = scene.table_height
    parts = [trimesh.creation.box(extents=(w, TABLE_TOP_THICKNESS, d))]
    parts[0].apply_translation([0, h - TABLE_TOP_THICKNESS / 2, 0])
    leg = TABLE_LEG
    for sx in (-1, 1):
        for sz in (-1, 1):
            b = trimesh.creation.box(extents=(leg, h - TABLE_TOP_THICKNESS, leg))
            b.apply_translation([sx * (w / 2 - leg), (h - TABLE_TOP_THICKNESS) / 2, sz * (d / 2 - leg)])
            parts.append(b)
    m = trimesh.util.concatenate(parts)
    t = np.eye(4)
    t[:3, :3] = rot_y(scene.table_yaw)
    t[:3, 3] = scene.table_centre
    m.apply_transform(t)
    return m  # type: ignore[return-value]  # a Trimesh: concatenated boxes

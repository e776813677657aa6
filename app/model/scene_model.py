"""The scene sub-model: the scene being staged (task, object, table, start pose) and the timing
curve, with the checks an edit passes before it may enter the undo stack. No Qt.

It builds the snapshots the document's undo commands swap; ``apply`` sets one part and emits
``changed(part)`` (or ``timing``). Placement helpers rest the object on whatever lies under it.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import asdict
from typing import Any

from toho_core import limits
from toho_core.errors import InputError
from toho_core.geometry.rotations import np_axis_angle_to_matrix
from toho_core.motion.timing import TimingCurve
from toho_core.scene import Scene

from . import assets
from .events import Event, EventGroup

SCENE_KEYS = ("task", "object", "table", "human", "scene")
KEEP = object()   # human_with: leave the start pose as it is


def check_finite(vals: Any, what: str) -> None:
    if not all(math.isfinite(v) for v in vals):
        raise InputError(f"the {what} must be finite numbers")


class SceneEvents(EventGroup):
    changed: Event   # (part: str) task | object | table | human | all
    timing: Event    # () the timing curve changed


class SceneModel:
    """The scene and the timing curve of one studio file."""

    def __init__(self) -> None:
        self.scene = Scene()
        self.timing = TimingCurve.preset("uniform")
        self.events = SceneEvents()

    # ---------------------------------------------------------------- snapshots
    def snapshot(self, key: str) -> Any:
        s = self.scene
        if key == "task":
            return s.task
        if key in ("object", "table", "human"):
            return asdict(getattr(s, key))
        if key == "scene":
            return s.to_dict()
        if key == "timing":
            return self.timing.to_dict()
        raise KeyError(key)

    @staticmethod
    def check(key: str, value: Any) -> None:
        """The core's field checks (limits.py) on an object/table/human snapshot: InputError
        before the edit enters the undo stack."""
        if key in ("object", "table", "human"):
            Scene.from_dict({key: value})

    def apply(self, key: str, value: Any) -> None:
        """Set one part from a snapshot (the undo commands call this) and tell listeners."""
        value = copy.deepcopy(value)
        if key == "task":
            self.scene.task = value
            self.events.changed.emit("task")
        elif key in ("object", "table", "human"):
            setattr(self.scene, key, getattr(Scene.from_dict({key: value}), key))
            self.events.changed.emit(key)
        elif key == "scene":
            self.scene = Scene.from_dict(value)
            self.events.changed.emit("all")
        elif key == "timing":
            self.timing = TimingCurve.from_dict(value)
            self.events.timing.emit()
        else:
            raise KeyError(key)

    def load(self, scene: Scene, timing: TimingCurve) -> None:
        """Replace both without events (a whole-document load announces everything itself)."""
        self.scene, self.timing = scene, timing

    def to_json(self) -> str:
        """The scene as canonical JSON (what decoded ghost poses are tagged with)."""
        return json.dumps(self.scene.to_dict(), sort_keys=True)

    def timing_copy(self) -> TimingCurve:
        return TimingCurve.from_dict(self.timing.to_dict())

    # ---------------------------------------------------------------- placement
    def object_mesh(self) -> Any:
        o = self.scene.object
        return assets.object_mesh(o.source, o.seed, o.units)

    def surface_height(self, x: float, z: float) -> float:
        """Height of what lies under (x, z): the table top inside its footprint, else the floor."""
        t = self.scene.table
        if t.enabled and abs(x - t.centre[0]) <= t.size[0] / 2 and abs(z - t.centre[1]) <= t.size[1] / 2:
            return float(t.height)
        return 0.0

    def resting_height(self, x: float, z: float, rotation: Any, mesh: Any = None) -> float:
        """The object's y at (x, z) turned by ``rotation`` (axis-angle) so it rests on the surface."""
        mesh = self.object_mesh() if mesh is None else mesh
        return self.surface_height(x, z) - assets.bottom_offset(mesh, np_axis_angle_to_matrix(rotation))

    def object_with_source(self, source: str, seed: int = 0, units: str = "m") -> dict:
        """The object snapshot using a library object or a mesh file (read in ``units``), resting
        where the object is now. Loads the mesh first: a bad file raises InputError here."""
        mesh = assets.object_mesh(source, seed, units)
        o = asdict(self.scene.object)
        o.update(source=source, seed=int(seed), pinned_final=None,
                 units=units if assets.is_mesh_path(source) else "m")
        x, _, z = o["position"]
        o["position"] = (x, self.resting_height(x, z, o["rotation"], mesh), z)
        return o

    def object_with_pose(self, position: Any = None, rotation: Any = None) -> dict:
        o = asdict(self.scene.object)
        if position is not None:
            o["position"] = tuple(float(v) for v in position)
        if rotation is not None:
            o["rotation"] = tuple(float(v) for v in rotation)
        check_finite(list(o["position"]) + list(o["rotation"]), "object pose")
        return o

    def table_with(self, **fields: Any) -> dict:
        t = asdict(self.scene.table)
        unknown = set(fields) - set(t)
        if unknown:
            raise KeyError(f"unknown table fields {unknown}")
        t.update(fields)
        return t

    def human_with(self, position: Any = None, heading: float | None = None, betas: Any = None,
                   pace: float | None = None, start_pose: Any = KEEP) -> dict:
        h = asdict(self.scene.human)
        if start_pose is not KEEP:   # None: the default start (the walker's stand)
            h["start_pose"] = copy.deepcopy(start_pose)
        if pace is not None:
            h["pace"] = limits.check_number(pace, "walking pace", *limits.PACE_RANGE)
        if position is not None:
            h["position"] = (float(position[0]), float(position[1]))
        if heading is not None:
            h["heading"] = float(math.remainder(float(heading), 2 * math.pi))
        if betas is not None:
            if len(betas) != 10:
                raise InputError(f"betas need 10 values, got {len(betas)}")
            h["betas"] = tuple(float(b) for b in betas)
        check_finite(list(h["position"]) + [h["heading"]] + list(h["betas"]), "start pose")
        return h

"""A scene: what the designer sets up before generating (task, object, table, start human).

Plain data, JSON-serialisable (the studio's ``.toho.json`` files and ``toho generate`` share it).
World frame: +Y up, metres; heading is the rotation about +Y of the body's facing (+Z at 0 rad).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from .data.sequence import TASKS
from .errors import InputError

SCENE_VERSION = 1


@dataclass
class ObjectSpec:
    """The object: a library name (``"mug"``) or a mesh path, with its initial pose."""

    source: str = "mug"                       # library name or path to a mesh file
    seed: int = 0                             # size variation of a library object
    position: tuple[float, float, float] = (0.0, 0.8, 0.0)  # world position of the object origin
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)  # axis-angle (rad), world
    pinned_final: tuple[float, ...] | None = None  # optional user-pinned final pose: x y z rx ry rz


@dataclass
class TableSpec:
    enabled: bool = True
    centre: tuple[float, float] = (0.0, 0.0)   # x, z of the table top's centre
    size: tuple[float, float] = (0.8, 0.6)     # x, z extent (m)
    height: float = 0.75                       # top surface height (m)


@dataclass
class HumanSpec:
    betas: tuple[float, ...] = (0.0,) * 10
    position: tuple[float, float] = (0.0, -2.0)  # start x, z on the floor
    heading: float = 0.0                         # rad about +Y; 0 faces +Z
    gender: str = "neutral"


@dataclass
class Scene:
    task: str = "drink"
    object: ObjectSpec = field(default_factory=ObjectSpec)
    table: TableSpec = field(default_factory=TableSpec)
    human: HumanSpec = field(default_factory=HumanSpec)

    def validate(self) -> None:
        if self.task not in TASKS:
            raise InputError(f"unknown task '{self.task}'; expected one of {', '.join(TASKS)}")
        if len(self.human.betas) != 10:
            raise InputError(f"betas must have 10 values, got {len(self.human.betas)}")
        vals = list(self.human.betas) + list(self.object.position) + list(self.object.rotation) \
            + list(self.human.position) + [self.human.heading]
        if any(v != v or abs(v) == float("inf") for v in vals):
            raise InputError("the scene holds NaN or infinite numbers (object pose, start pose or betas)")
        if self.object.pinned_final is not None and len(self.object.pinned_final) != 6:
            raise InputError("a pinned final object pose needs 6 numbers: x y z rx ry rz")

    def to_dict(self) -> dict:
        return {"version": SCENE_VERSION, **asdict(self)}

    @classmethod
    def from_dict(cls, d: dict) -> "Scene":
        if not isinstance(d, dict):
            raise InputError("a scene must be a JSON object")
        v = d.get("version", SCENE_VERSION)
        if not isinstance(v, int) or v > SCENE_VERSION:
            raise InputError(f"scene version {v} is not supported (this build reads <= {SCENE_VERSION})")
        try:
            obj = ObjectSpec(**{**d.get("object", {})})
            obj.position = tuple(obj.position)
            obj.rotation = tuple(obj.rotation)
            if obj.pinned_final is not None:
                obj.pinned_final = tuple(obj.pinned_final)
            table = TableSpec(**d.get("table", {}))
            table.centre, table.size = tuple(table.centre), tuple(table.size)
            human = HumanSpec(**d.get("human", {}))
            human.betas, human.position = tuple(human.betas), tuple(human.position)
            s = cls(task=d.get("task", "drink"), object=obj, table=table, human=human)
        except TypeError as e:
            raise InputError(f"scene has an unexpected field: {e}") from e
        s.validate()
        return s

"""A scene: what the designer sets up before generating (task, object, table, start human).

Plain data, JSON-serialisable (the studio's ``.toho.json`` files and ``toho generate`` share it).
World frame: +Y up, metres; heading is the rotation about +Y of the body's facing (+Z at 0 rad).
``from_dict`` checks a dict field by field (type, length, finiteness, range: ``limits.py``) and
names the field that is wrong; ``check_generable`` adds what only generation needs (reach).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, ClassVar

from . import limits
from .errors import InputError
from .tasks import TASKS

SCENE_VERSION = 1


@dataclass
class ObjectSpec:
    """The object: a library name (``"mug"``) or a mesh path, with its initial pose."""

    source: str = "mug"                       # library name or path to a mesh file
    seed: int = 0                             # size variation of a library object
    position: tuple[float, float, float] = (0.0, 0.8, 0.0)  # world position of the object origin
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)  # axis-angle (rad), world
    pinned_final: tuple[float, ...] | None = None  # optional user-pinned final pose: x y z rx ry rz
    units: str = "m"                          # length unit of a mesh file (limits.UNITS)


@dataclass
class TableSpec:
    """The scene's table: a top ``TOP_M`` thick on four square legs ``LEG_M`` wide, each centred
    ``LEG_M`` in from its corner (what the studio draws and the quality suite measures against)."""

    TOP_M: ClassVar[float] = 0.04
    LEG_M: ClassVar[float] = 0.04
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
    pace: float = 1.0                            # walking speed x the gait bank walker's own (0.6-1.5)
    # where the approach starts (start_pose.py): None = the gait bank walker's standing pose (or
    # the hand-made stand without a bank); {"library": NAME}; {"file": PATH, "frame": N} (a take
    # .npz, an AMASS-style .npz or a .bvh; negative frames count from the end); {"pose": (55, 6)
    # rotations, "transl": (3,)} inline (a chained take's start: the previous take's last frame)
    start_pose: dict | None = None


GENDERS = ("neutral", "male", "female")
START_POSE_LIBRARY = ("stand", "relaxed", "weight-left", "weight-right", "hands-on-hips", "arms-crossed")
START_POSE_KINDS = ("library", "file", "pose")


def _start_pose(v: Any, where: str) -> dict | None:
    """A checked start-pose dict (see HumanSpec.start_pose), in its canonical form, or None."""
    if v is None:
        return None
    if not isinstance(v, dict):
        raise InputError(f"{where} must be null or a JSON object with one of "
                         f"{', '.join(START_POSE_KINDS)}, got {type(v).__name__}")
    kinds = [k for k in START_POSE_KINDS if k in v]
    allowed = {"library": {"library"}, "file": {"file", "frame"}, "pose": {"pose", "transl"}}
    if len(kinds) != 1:
        raise InputError(f"{where} must have exactly one of {', '.join(START_POSE_KINDS)}, got "
                         f"{', '.join(sorted(map(str, v))) or 'none'}")
    kind = kinds[0]
    extra = sorted(str(k) for k in v if k not in allowed[kind])
    if extra:
        raise InputError(f"{where} has unexpected fields: {', '.join(extra)} (a '{kind}' start pose "
                         f"has {', '.join(sorted(allowed[kind]))})")
    if kind == "library":
        name = v["library"]
        if name not in START_POSE_LIBRARY:
            raise InputError(f"{where}.library: unknown pose {name!r}; expected one of "
                             f"{', '.join(START_POSE_LIBRARY)}")
        return {"library": name}
    if kind == "file":
        path = limits.check_text(v["file"], f"{where}.file", empty_ok=False)
        frame = limits.check_int(v.get("frame", -1), f"{where}.frame", -limits.MAX_MOTION_FILE_FRAMES,
                                 limits.MAX_MOTION_FILE_FRAMES - 1)
        return {"file": path, "frame": frame}
    pose = v["pose"]
    if not isinstance(pose, (list, tuple)) or len(pose) != 55:
        raise InputError(f"{where}.pose must be 55 rows of 6 numbers (6D joint rotations), got "
                         f"{len(pose) if isinstance(pose, (list, tuple)) else type(pose).__name__}")
    rows = []
    for j, row in enumerate(pose):
        r = limits.check_vector(row, f"{where}.pose[{j}]", 6, bound=2.0)
        for a in (r[:3], r[3:]):
            if not 0.5 <= math.hypot(*a) <= 1.5:
                raise InputError(f"{where}.pose[{j}] is not a 6D rotation (two unit columns), got "
                                 f"{list(r)}")
        rows.append(r)
    return {"pose": tuple(rows), "transl": limits.check_vector(v.get("transl"), f"{where}.transl", 3)}


def _pose6(v: Any, name: str) -> tuple[float, ...]:
    """x y z (m) rx ry rz (rad): six finite numbers within the world and angle bounds."""
    t = limits.check_vector(v, name, 6, bound=math.inf)
    limits.check_vector(t[:3], name, 3)
    limits.check_vector(t[3:], name + " rotation", 3, bound=limits.MAX_ANGLE_RAD)
    return t


def _part(d: Any, cls: type, where: str) -> dict:
    """The fields of one part (object/table/human) checked for type, with the defaults filled."""
    if d is None:
        d = {}
    if not isinstance(d, dict):
        raise InputError(f"{where} must be a JSON object, got {type(d).__name__}")
    names = {f.name for f in fields(cls)}
    extra = sorted(str(k) for k in d if k not in names)
    if extra:
        raise InputError(f"{where} has unexpected fields: {', '.join(extra)} (expected "
                         f"{', '.join(sorted(names))})")
    return {**asdict(cls()), **d}


def check_start_pose(v: Any, where: str = "start pose") -> dict | None:
    """A start-pose value checked and in its canonical form (the studio's chooser uses it)."""
    return _start_pose(v, where)


def _start_pose_dict(sp: dict) -> dict:
    """A start pose as plain JSON-ready lists (the inline pose's rows are tuples in memory)."""
    if "pose" in sp:
        return {"pose": [list(r) for r in sp["pose"]], "transl": list(sp["transl"])}
    return dict(sp)


@dataclass
class Scene:
    task: str = "drink"
    object: ObjectSpec = field(default_factory=ObjectSpec)
    table: TableSpec = field(default_factory=TableSpec)
    human: HumanSpec = field(default_factory=HumanSpec)

    def validate(self, where: str = "scene") -> None:
        """Types, lengths, finiteness and ranges of every field (InputError names the field)."""
        Scene.from_dict(self._raw_dict(), where)

    def check_generable(self, where: str = "scene") -> None:
        """What generating this scene needs beyond valid fields: the object within reach of the
        floor and of the start position, a pinned final pose the hand can carry it to."""
        self.validate(where)
        lo, hi = limits.OBJECT_HEIGHT_RANGE_M
        ox, oy, oz = self.object.position
        if oy < lo:
            raise InputError(f"the object is below the floor (y = {oy:.3f} m); place it on the "
                             "floor (y >= 0) or on the table")
        if oy > hi:
            raise InputError(f"the object is {oy:.2f} m high: out of reach (expected <= {hi:g} m)")
        sx, sz = self.human.position
        dist = math.hypot(ox - sx, oz - sz)
        if dist > limits.MAX_APPROACH_M:
            raise InputError(f"the object is {dist:.1f} m from the start position; the approach "
                             f"covers at most {limits.MAX_APPROACH_M:g} m: move the human or the "
                             "object closer")
        if self.object.pinned_final is not None:
            limits.check_reach(self.object.position, self.object.pinned_final,
                               f"{where}.object.pinned_final")

    def _raw_dict(self) -> dict:
        return {"task": self.task, "object": asdict(self.object), "table": asdict(self.table),
                "human": asdict(self.human)}

    def to_dict(self) -> dict:
        """The dict ``dataclasses.asdict`` gives, written out: the studio calls this for every
        variant on every edit (motion keys, plan keys), and asdict's deep copy cost ~0.4 ms."""
        o, t, h = self.object, self.table, self.human
        obj = {"source": o.source, "seed": o.seed, "position": tuple(o.position),
               "rotation": tuple(o.rotation),
               "pinned_final": None if o.pinned_final is None else tuple(o.pinned_final)}
        if o.units != "m":  # the default is left out, so plan keys of older files still match
            obj["units"] = o.units
        return {"version": SCENE_VERSION, "task": self.task, "object": obj,
                "table": {"enabled": t.enabled, "centre": tuple(t.centre), "size": tuple(t.size),
                          "height": t.height},
                "human": {"betas": tuple(h.betas), "position": tuple(h.position),
                          "heading": h.heading, "gender": h.gender,
                          # the defaults are left out, so plan keys of older files still match
                          **({"pace": h.pace} if h.pace != 1.0 else {}),
                          **({"start_pose": _start_pose_dict(h.start_pose)}
                             if h.start_pose is not None else {})}}

    @classmethod
    def from_dict(cls, d: Any, where: str = "scene") -> Scene:
        """A checked Scene from its dict (missing parts and fields take their defaults)."""
        if not isinstance(d, dict):
            raise InputError(f"{where} must be a JSON object, got {type(d).__name__}")
        v = d.get("version", SCENE_VERSION)
        if isinstance(v, bool) or not isinstance(v, int) or v > SCENE_VERSION:
            raise InputError(f"{where}.version {v!r} is not supported (this build reads "
                             f"<= {SCENE_VERSION})")
        extra = sorted(str(k) for k in d if k not in ("version", "task", "object", "table", "human"))
        if extra:
            raise InputError(f"{where} has unexpected fields: {', '.join(extra)}")
        task = d.get("task", "drink")
        if task not in TASKS:
            raise InputError(f"unknown task {task!r}; expected one of {', '.join(TASKS)}")
        w = f"{where}.object"
        o = _part(d.get("object"), ObjectSpec, w)
        units = o["units"]
        if units not in limits.UNITS:
            raise InputError(f"{w}.units must be one of {', '.join(limits.UNITS)}, got {units!r}")
        obj = ObjectSpec(
            source=limits.check_text(o["source"], f"{w}.source", empty_ok=False),
            seed=limits.check_seed(o["seed"], f"{w}.seed"),
            position=limits.check_vector(o["position"], f"{w}.position", 3),
            rotation=limits.check_vector(o["rotation"], f"{w}.rotation", 3, bound=limits.MAX_ANGLE_RAD),
            pinned_final=None if o["pinned_final"] is None
            else _pose6(o["pinned_final"], f"{w}.pinned_final"),
            units=units)
        w = f"{where}.table"
        t = _part(d.get("table"), TableSpec, w)
        if not isinstance(t["enabled"], bool):
            raise InputError(f"{w}.enabled must be true or false, got {t['enabled']!r}")
        size = limits.check_vector(t["size"], f"{w}.size", 2)
        if min(size) <= 0:
            raise InputError(f"{w}.size must be two positive numbers (m), got {list(size)}")
        table = TableSpec(t["enabled"], limits.check_vector(t["centre"], f"{w}.centre", 2), size,
                          limits.check_number(t["height"], f"{w}.height", 0.0,
                                              limits.MAX_TABLE_HEIGHT_M, unit="m"))
        w = f"{where}.human"
        h = _part(d.get("human"), HumanSpec, w)
        if h["gender"] not in GENDERS:
            raise InputError(f"{w}.gender must be one of {', '.join(GENDERS)}, got {h['gender']!r}")
        human = HumanSpec(limits.check_betas(h["betas"], name=f"{w}.betas"),
                          limits.check_vector(h["position"], f"{w}.position", 2),
                          limits.check_number(h["heading"], f"{w}.heading", -limits.MAX_ANGLE_RAD,
                                              limits.MAX_ANGLE_RAD, unit="rad"), h["gender"],
                          limits.check_number(h["pace"], f"{w}.pace", *limits.PACE_RANGE),
                          _start_pose(h["start_pose"], f"{w}.start_pose"))
        return cls(task=task, object=obj, table=table, human=human)

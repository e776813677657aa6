"""What a batch makes: a list of takes read from a JSONL file of scenes or expanded from a grid.

A JSONL line is one take: either ``{"scene": {...}}`` (a ``.toho.json`` scene part, i.e.
``Scene.to_dict()``) or the shorthand of ``toho generate`` (``task``, ``object``, ``object_seed``,
``object_pose``, ``final_pose``, ``table_height``, ``start`` [x, z, heading], ``betas``, ``units``
of a mesh file), plus
``variants``, ``seed``, ``frames``, ``fps``, ``formats``, ``root_motion`` (glb/gltf/fbx get a floor
root bone, as ``toho export --root-motion``) and an optional ``id``. A grid (``.json``,
``.yaml``) lists ``tasks`` x ``objects`` x ``placements`` x ``betas`` x ``seeds`` and the shared
options; it expands in that order, so the same grid always gives the same takes with the same ids.

A line that cannot be read becomes a failed take with its error: the batch reports it and goes on.
"""

from __future__ import annotations

import itertools
import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError

FORMATS = ("glb", "gltf", "fbx", "bvh", "npz")
MAX_TAKES = 100_000
MAX_SPEC_BYTES = 64 * 2 ** 20
SHORTHAND = ("task", "object", "object_seed", "object_pose", "final_pose", "table_height", "start", "betas",
             "units")
OPTIONS = ("variants", "seed", "frames", "fps", "formats", "root_motion", "id")
ROOT_MOTION_FORMATS = ("glb", "gltf", "fbx")   # the skinned formats that can carry a root bone


@dataclass
class TakeSpec:
    """One take of a batch: the scene (``Scene.to_dict()``) and how to generate and write it."""

    index: int
    id: str
    scene: dict | None
    variants: int = 1
    seed: int = 0
    frames: int | None = None
    fps: float = 30.0
    formats: list[str] = field(default_factory=lambda: ["glb"])
    root_motion: bool = False                 # glb/gltf/fbx: a floor root bone (export's root_motion)
    error: str | None = None                  # the line could not be read: reported, not run

    def to_dict(self) -> dict:
        return asdict(self)


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", str(text)).strip("-.")[:60] or "take"


def _scene(d: dict) -> dict:
    """A Scene dict from a line: its ``scene`` part, or the ``toho generate`` shorthand."""
    from ..scene import Scene
    from ..shorthand import scene_from_shorthand
    if "scene" in d:
        return Scene.from_dict(d["scene"]).to_dict()
    if "task" not in d:
        raise InputError("a take needs a \"scene\" object or at least a \"task\"")
    start = d.get("start", (0.0, -2.0, 0.0))
    if not isinstance(start, (list, tuple)) or len(start) != 3:
        raise InputError(f"\"start\" must be [x, z, heading], got {start!r}")
    return scene_from_shorthand(d["task"], d.get("object", "mug"), int(d.get("object_seed", 0)),
                                d.get("object_pose"), d.get("final_pose"), float(d.get("table_height", 0.75)),
                                [float(x) for x in start], d.get("betas"), d.get("units", "m")).to_dict()


def _take(index: int, d: Any, defaults: dict) -> TakeSpec:
    """Parse one take; a bad one comes back with ``error`` set."""
    tid = f"{index:04d}"
    try:
        if not isinstance(d, dict):
            raise InputError(f"a take must be a JSON object, got {type(d).__name__}")
        d = {**defaults, **d}
        unknown = sorted(set(d) - set(SHORTHAND) - set(OPTIONS) - {"scene"})
        if unknown:
            raise InputError(f"unknown field(s) {unknown}; a take has \"scene\" or "
                             f"{', '.join(SHORTHAND)}, and {', '.join(OPTIONS)}")
        scene = _scene(d)
        variants, seed = d.get("variants", 1), d.get("seed", 0)
        if not isinstance(variants, int) or not 1 <= variants <= 16:
            raise InputError(f"\"variants\" must be an integer 1..16, got {variants!r}")
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2 ** 62:
            raise InputError(f"\"seed\" must be an integer in [0, 2^62), got {seed!r}")
        frames = d.get("frames")
        if frames is not None and (not isinstance(frames, int) or not 2 <= frames <= 2048):
            raise InputError(f"\"frames\" must be an integer 2..2048, got {frames!r}")
        fps = d.get("fps", 30.0)
        if not isinstance(fps, (int, float)) or not 1 <= float(fps) <= 240:
            raise InputError(f"\"fps\" must be a number 1..240, got {fps!r}")
        formats = d.get("formats", ["glb"])
        formats = [formats] if isinstance(formats, str) else formats
        if not isinstance(formats, list) or not formats or any(f not in FORMATS for f in formats):
            raise InputError(f"\"formats\" must list some of {', '.join(FORMATS)}, got {formats!r}")
        root_motion = d.get("root_motion", False)
        if not isinstance(root_motion, bool):
            raise InputError(f"\"root_motion\" must be true or false, got {root_motion!r}")
        if root_motion and not set(formats) & set(ROOT_MOTION_FORMATS):
            raise InputError(f"\"root_motion\" adds a root bone to {', '.join(ROOT_MOTION_FORMATS)} "
                             f"files; \"formats\" {formats!r} has none of them")
        obj = scene["object"]["source"]
        name = d.get("id") or f"{scene['task']}-{Path(str(obj)).stem}-s{seed}"
        return TakeSpec(index, f"{tid}-{slug(name)}", scene, variants, seed, frames, float(fps),
                        list(dict.fromkeys(formats)), root_motion)
    except (InputError, TypeError, ValueError, KeyError) as e:
        msg = str(e) if isinstance(e, InputError) else f"{type(e).__name__}: {e}"
        return TakeSpec(index, f"{tid}-bad", None, error=msg)


def expand_grid(g: dict) -> list[TakeSpec]:
    """tasks x objects x placements x betas x seeds, in that order."""
    if not isinstance(g, dict):
        raise InputError("a grid must be a JSON/YAML object with \"tasks\" and \"objects\"")
    unknown = sorted(set(g) - {"tasks", "objects", "placements", "betas", "seeds", "variants", "frames",
                                "fps", "formats", "root_motion"})
    if unknown:
        raise InputError(f"unknown grid field(s) {unknown}; a grid has tasks, objects, placements, "
                         "betas, seeds, variants, frames, fps, formats, root_motion")
    axes = []
    for name, default in (("tasks", None), ("objects", ["mug"]), ("placements", [{}]),
                          ("betas", [None]), ("seeds", [0])):
        vals = g.get(name, default)
        if not isinstance(vals, list) or not vals:
            raise InputError(f"grid \"{name}\" must be a non-empty list")
        axes.append(vals)
    n = 1
    for a in axes:
        n *= len(a)
    if n > MAX_TAKES:
        raise InputError(f"the grid expands to {n} takes; at most {MAX_TAKES} per batch")
    shared = {k: g[k] for k in ("variants", "frames", "fps", "formats", "root_motion") if k in g}
    out = []
    for i, (task, obj, place, betas, seed) in enumerate(itertools.product(*axes)):
        if not isinstance(place, dict):
            out.append(TakeSpec(i, f"{i:04d}-bad", None, error=f"a placement must be an object, got {place!r}"))
            continue
        line = {**shared, **place, "task": task, "object": obj, "seed": seed}
        if betas is not None:
            line["betas"] = betas
        out.append(_take(i, line, {}))
    return out


def read_spec(path: str | Path) -> list[TakeSpec]:
    """The takes of a JSONL scene list or a JSON/YAML grid (by extension)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"no such batch spec: {p}")
    if p.stat().st_size > MAX_SPEC_BYTES:
        raise InputError(f"{p.name} is {p.stat().st_size} bytes; a batch spec holds at most "
                         f"{MAX_SPEC_BYTES // 2 ** 20} MiB")
    text = p.read_text(encoding="utf-8")
    suffix = p.suffix.lower()
    if suffix == ".jsonl":
        takes = []
        lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        if len(lines) > MAX_TAKES:
            raise InputError(f"{p.name} lists {len(lines)} takes; at most {MAX_TAKES} per batch")
        for i, ln in enumerate(lines):
            try:
                d = json.loads(ln)
            except (json.JSONDecodeError, RecursionError) as e:
                takes.append(TakeSpec(i, f"{i:04d}-bad", None, error=f"line {i + 1} is not JSON: {e}"))
                continue
            takes.append(_take(i, d, {}))
        if not takes:
            raise InputError(f"{p.name} lists no takes")
        return takes
    if suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise InputError("reading a YAML grid needs PyYAML (pip install pyyaml); or write it as "
                             ".json") from None
        try:
            g = yaml.safe_load(text)
        except yaml.YAMLError as e:
            raise InputError(f"{p.name} is not valid YAML: {e}") from None
        return expand_grid(g)
    if suffix == ".json":
        try:
            g = json.loads(text)
        except (json.JSONDecodeError, RecursionError) as e:
            raise InputError(f"{p.name} is not valid JSON: {e}") from None
        return expand_grid(g)
    raise InputError(f"{p.name}: a batch spec is a .jsonl scene list or a .json/.yaml grid")

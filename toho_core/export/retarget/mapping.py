"""The joint-to-bone mapping of one rig: detected from a preset, editable as a JSON file.

File format (``<rig file>.toho-map.json`` beside the rig, or in the user's config folder when the
rig's folder is read-only)::

    {"format": "toho-rig-map", "version": 1, "rig": "hero.fbx", "preset": "mixamo",
     "bones": {"pelvis": "mixamorig:Hips", "left_hip": "mixamorig:LeftUpLeg", ...}}

``bones`` maps our joint names (``toho_core.body.skeleton.JOINT_NAMES``) to the rig's bone names;
a joint left out (or null) is not driven. A user edits the file to fix or extend the mapping; the
next export of that rig picks it up (or pass it with ``--rig-map``). Writes are atomic.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

from ...body.skeleton import JOINT_INDEX
from ...errors import InputError
from ...io_utils import atomic_write_json, read_json
from . import presets

FORMAT = "toho-rig-map"
VERSION = 1
SUFFIX = ".toho-map.json"
# what a retarget cannot do without: the legs and arms carry the IK and the scale, the pelvis the
# root; every other joint is optional
REQUIRED: tuple[str, ...] = ("pelvis", "left_hip", "right_hip", "left_knee", "right_knee",
                             "left_ankle", "right_ankle", "left_shoulder", "right_shoulder",
                             "left_elbow", "right_elbow", "left_wrist", "right_wrist")


@dataclass
class RigMapping:
    """Our joint name -> the rig's bone name."""

    bones: dict[str, str]
    preset: str | None = None          # the preset it was made from ('custom' once edited)
    path: Path | None = None           # the file it was read from or saved to
    notes: list[str] = field(default_factory=list)

    def check(self, bone_names: tuple[str, ...] | list[str], where: str) -> None:
        """InputError naming every required joint not mapped, and bones the rig does not have."""
        known = set(bone_names)
        bad_joint = sorted(j for j in self.bones if j not in JOINT_INDEX)
        if bad_joint:
            raise InputError(f"{where}: {', '.join(bad_joint)} are not joints of ours; the keys of "
                             "'bones' are SMPL-X joint names (pelvis, left_hip, ...)")
        missing_bone = sorted(f"{j} -> '{b}'" for j, b in self.bones.items() if b not in known)
        if missing_bone:
            raise InputError(f"{where} maps onto bones the rig does not have: "
                             f"{', '.join(missing_bone[:12])}")
        missing = [j for j in REQUIRED if not self.bones.get(j)]
        if missing:
            raise InputError(f"{where} misses required joints: {', '.join(missing)} (map each to "
                             "a bone of the rig in the mapping file's 'bones')")
        dup = sorted({b for b in self.bones.values() if list(self.bones.values()).count(b) > 1})
        if dup:
            raise InputError(f"{where} maps several joints onto one bone: {', '.join(dup)}")

    def to_dict(self, rig_name: str) -> dict:
        order = sorted(self.bones, key=lambda j: JOINT_INDEX.get(j, 99))
        return {"format": FORMAT, "version": VERSION, "rig": rig_name, "preset": self.preset,
                "bones": {j: self.bones[j] for j in order}}


def detect_mapping(bone_names: tuple[str, ...] | list[str]) -> RigMapping:
    """The mapping of the best-matching preset (empty with preset None when none matches)."""
    key, _ = presets.detect(bone_names)
    if key is None:
        return RigMapping({}, None)
    return RigMapping(presets.resolve(key, bone_names), key)


def read_mapping(path: str | os.PathLike) -> RigMapping:
    """A mapping file (InputError: unreadable, not a mapping, wrong types)."""
    p = Path(path)
    data = read_json(p)
    where = f"the rig mapping '{p.name}'"
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError(f"{where} is not a TOHO rig mapping (no \"format\": \"{FORMAT}\")")
    if data.get("version") != VERSION:
        raise InputError(f"{where} has version {data.get('version')!r}; this TOHO reads {VERSION}")
    bones = data.get("bones")
    if not isinstance(bones, dict) or not all(isinstance(k, str) for k in bones) \
            or not all(v is None or isinstance(v, str) for v in bones.values()):
        raise InputError(f"{where}: 'bones' must map joint names to bone names (strings or null)")
    preset = data.get("preset")
    return RigMapping({k: v for k, v in bones.items() if v}, preset if isinstance(preset, str) else None,
                      path=p)


def config_dir() -> Path:
    """Where mappings of rigs in read-only folders go (honours ``XDG_CONFIG_HOME``)."""
    base = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config")
    return base / "toho" / "rig-maps"


def beside(rig: Path) -> Path:
    return rig.with_name(rig.name + SUFFIX)


def in_config(rig: Path) -> Path:
    digest = hashlib.sha1(str(rig.resolve()).encode("utf-8", "surrogateescape")).hexdigest()[:10]
    return config_dir() / f"{rig.stem[:40]}-{digest}{SUFFIX}"


def saved_mapping_path(rig: Path) -> Path | None:
    """The mapping saved for ``rig`` (beside it first, then in the config folder), if any."""
    for p in (beside(rig), in_config(rig)):
        if p.is_file():
            return p
    return None


def save_mapping(mapping: RigMapping, rig: Path) -> Path:
    """Write ``mapping`` beside ``rig``, or in the config folder if that folder is not writable."""
    data = mapping.to_dict(rig.name)
    for p in (beside(rig), in_config(rig)):
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_json(p, data)
        except (OSError, InputError):
            continue
        mapping.path = p
        return p
    raise InputError(f"cannot save the mapping of '{rig.name}' beside it or in {config_dir()}")

"""Bone-name presets: our 55 SMPL-X-layout joints onto Mixamo, Unreal's mannequin and CMU-style BVH
rigs, and the detection of the preset a rig follows.

A preset maps each of our joints to candidate bone names, first match wins; a bone already taken
by an earlier joint is skipped, so one table serves rigs with 3 or 5 spine bones (the UE4 and UE5
mannequins). Names are compared after :func:`normalize` (namespace and ``mixamorig`` prefixes off,
case folded), so ``mixamorig:LeftArm``, ``mixamorig1_LeftArm`` and ``LeftArm`` all match.
Joints a rig has no bone for (the jaw, eyes, fingers of a CMU rig) stay unmapped: they are simply
not driven, and the bones of theirs we have no joint for (twist, IK and end bones) keep their rest
pose relative to their parent.
"""

from __future__ import annotations

import re

from ...body.skeleton import JOINT_NAMES

_FINGERS = ("index", "middle", "pinky", "ring", "thumb")
_SIDES = (("left", "Left", "l", "L"), ("right", "Right", "r", "R"))

# joints resolved in this order (the spine top-down, so the 5-bone spine picks spine_05 first)
RESOLVE_ORDER: tuple[str, ...] = ("pelvis", "spine3", "spine2", "spine1") + tuple(
    n for n in JOINT_NAMES if n not in ("pelvis", "spine1", "spine2", "spine3"))


def _mixamo() -> dict[str, tuple[str, ...]]:
    t: dict[str, tuple[str, ...]] = {
        "pelvis": ("Hips",), "spine1": ("Spine",), "spine2": ("Spine1",), "spine3": ("Spine2", "Spine1"),
        "neck": ("Neck",), "head": ("Head",)}
    for side, cap, _, _ in _SIDES:
        t.update({f"{side}_hip": (f"{cap}UpLeg",), f"{side}_knee": (f"{cap}Leg",),
                  f"{side}_ankle": (f"{cap}Foot",), f"{side}_foot": (f"{cap}ToeBase",),
                  f"{side}_collar": (f"{cap}Shoulder",), f"{side}_shoulder": (f"{cap}Arm",),
                  f"{side}_elbow": (f"{cap}ForeArm",), f"{side}_wrist": (f"{cap}Hand",),
                  f"{side}_eye_smplhf": (f"{cap}Eye",)})
        for f in _FINGERS:
            for i in (1, 2, 3):
                t[f"{side}_{f}{i}"] = (f"{cap}Hand{f.capitalize()}{i}",)
    return t


def _unreal() -> dict[str, tuple[str, ...]]:
    t: dict[str, tuple[str, ...]] = {
        "pelvis": ("pelvis",), "spine3": ("spine_05", "spine_03"), "spine2": ("spine_03", "spine_02"),
        "spine1": ("spine_01",), "neck": ("neck_01",), "head": ("head",)}
    for side, _, s, _ in _SIDES:
        t.update({f"{side}_hip": (f"thigh_{s}",), f"{side}_knee": (f"calf_{s}",),
                  f"{side}_ankle": (f"foot_{s}",), f"{side}_foot": (f"ball_{s}",),
                  f"{side}_collar": (f"clavicle_{s}",), f"{side}_shoulder": (f"upperarm_{s}",),
                  f"{side}_elbow": (f"lowerarm_{s}",), f"{side}_wrist": (f"hand_{s}",)})
        for f in _FINGERS:
            for i in (1, 2, 3):
                t[f"{side}_{f}{i}"] = (f"{f}_0{i}_{s}",)
    return t


def _cmu() -> dict[str, tuple[str, ...]]:
    """The CMU motion-capture BVH skeleton (the MotionBuilder-friendly release's names)."""
    t: dict[str, tuple[str, ...]] = {
        "pelvis": ("Hips",), "spine1": ("LowerBack",), "spine2": ("Spine",), "spine3": ("Spine1",),
        "neck": ("Neck",), "head": ("Head",)}
    for side, cap, _, short in _SIDES:
        t.update({f"{side}_hip": (f"{cap}UpLeg",), f"{side}_knee": (f"{cap}Leg",),
                  f"{side}_ankle": (f"{cap}Foot",), f"{side}_foot": (f"{cap}ToeBase",),
                  f"{side}_collar": (f"{cap}Shoulder",), f"{side}_shoulder": (f"{cap}Arm",),
                  f"{side}_elbow": (f"{cap}ForeArm",), f"{side}_wrist": (f"{cap}Hand",),
                  f"{side}_index1": (f"{cap}HandIndex1",), f"{side}_thumb1": (f"{short}Thumb",)})
    return t


PRESETS: dict[str, dict[str, tuple[str, ...]]] = {"mixamo": _mixamo(), "unreal": _unreal(),
                                                   "cmu": _cmu()}
PRESET_TITLES = {"mixamo": "Mixamo", "unreal": "Unreal mannequin", "cmu": "CMU-style BVH"}
# bones only one preset has: they break ties between presets that share names (Mixamo and CMU
# both say Hips, LeftUpLeg, LeftArm ...)
_MARKERS = {"mixamo": ("Spine2", "LeftHandIndex1", "LeftToeBase"), "cmu": ("LHipJoint", "LowerBack"),
            "unreal": ("pelvis", "thigh_l")}


def normalize(name: str) -> str:
    """A bone name without namespace (``a:b``, ``a|b``) or ``mixamorig`` prefix, case folded."""
    s = re.split(r"[:|]", str(name))[-1]
    s = re.sub(r"^mixamorig\d*_", "", s, flags=re.IGNORECASE)
    return s.casefold()


def resolve(preset: str, bones: tuple[str, ...] | list[str]) -> dict[str, str]:
    """Our joint -> the rig's bone for ``preset`` (joints without a bone left out)."""
    table = PRESETS[preset]
    by_norm: dict[str, str] = {}
    for b in bones:
        by_norm.setdefault(normalize(b), b)
    used: set[str] = set()
    out: dict[str, str] = {}
    for joint in RESOLVE_ORDER:
        for cand in table.get(joint, ()):
            bone = by_norm.get(cand.casefold())
            if bone is not None and bone not in used:
                out[joint] = bone
                used.add(bone)
                break
    return out


def detect(bones: tuple[str, ...] | list[str]) -> tuple[str | None, float]:
    """The preset a rig's bone names follow and the fraction of its bones found (None, 0: none).

    Score: the share of the preset's joints that resolve, plus a small bonus for the bones only
    that preset has; a preset that finds fewer than half its joints does not count.
    """
    names = {normalize(b) for b in bones}
    best, best_score = None, 0.0
    for key, table in PRESETS.items():
        share = len(resolve(key, bones)) / len(table)
        bonus = 0.01 * sum(m.casefold() in names for m in _MARKERS[key])
        if share >= 0.5 and share + bonus > best_score:
            best, best_score = key, share + bonus
    return best, min(best_score, 1.0)

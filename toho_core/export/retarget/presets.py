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


_LIMB_JOINTS = ("hip", "knee", "ankle", "foot", "collar", "shoulder", "elbow", "wrist")
# Mixamo and the CMU skeleton name their limbs alike; {C} is Left/Right, {s} l/r
_CAPITAL_LIMBS = "{C}UpLeg {C}Leg {C}Foot {C}ToeBase {C}Shoulder {C}Arm {C}ForeArm {C}Hand"
_UNREAL_LIMBS = "thigh_{s} calf_{s} foot_{s} ball_{s} clavicle_{s} upperarm_{s} lowerarm_{s} hand_{s}"


def _limbs(template: str, side: str, cap: str, s: str) -> dict[str, tuple[str, ...]]:
    names = template.format(C=cap, s=s).split()
    return {f"{side}_{j}": (n,) for j, n in zip(_LIMB_JOINTS, names)}


def _fingers(side: str, name) -> dict[str, tuple[str, ...]]:
    """Our 15 finger joints of one hand -> ``name(finger, segment)``."""
    return {f"{side}_{f}{i}": (name(f, i),) for f in _FINGERS for i in (1, 2, 3)}


def _mixamo() -> dict[str, tuple[str, ...]]:
    t: dict[str, tuple[str, ...]] = {
        "pelvis": ("Hips",), "spine1": ("Spine",), "spine2": ("Spine1",), "spine3": ("Spine2", "Spine1"),
        "neck": ("Neck",), "head": ("Head",)}
    for side, cap, _, _ in _SIDES:
        t.update(_limbs(_CAPITAL_LIMBS, side, cap, ""))
        t[f"{side}_eye_smplhf"] = (f"{cap}Eye",)
        t.update(_fingers(side, lambda f, i, cap=cap: f"{cap}Hand{f.capitalize()}{i}"))
    return t


def _unreal() -> dict[str, tuple[str, ...]]:
    t: dict[str, tuple[str, ...]] = {
        "pelvis": ("pelvis",), "spine3": ("spine_05", "spine_03"), "spine2": ("spine_03", "spine_02"),
        "spine1": ("spine_01",), "neck": ("neck_01",), "head": ("head",)}
    for side, _, s, _ in _SIDES:
        t.update(_limbs(_UNREAL_LIMBS, side, "", s))
        t.update(_fingers(side, lambda f, i, s=s: f"{f}_0{i}_{s}"))
    return t


def _cmu() -> dict[str, tuple[str, ...]]:
    """The CMU motion-capture BVH skeleton (the MotionBuilder-friendly release's names)."""
    t: dict[str, tuple[str, ...]] = {
        "pelvis": ("Hips",), "spine1": ("LowerBack",), "spine2": ("Spine",), "spine3": ("Spine1",),
        "neck": ("Neck",), "head": ("Head",)}
    for side, cap, _, short in _SIDES:
        t.update(_limbs(_CAPITAL_LIMBS, side, cap, ""))
        t.update({f"{side}_index1": (f"{cap}HandIndex1",), f"{side}_thumb1": (f"{short}Thumb",)})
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

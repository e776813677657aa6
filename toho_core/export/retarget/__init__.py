"""Retargeting (#18 item 3): our 55-joint takes onto a user's own skeleton (.fbx, .glb/.gltf).

One job per module: :mod:`.read_fbx` / :mod:`.read_gltf` read a rig's bones and rest pose,
:mod:`.presets` holds the Mixamo / Unreal mannequin / CMU-style names and detects them,
:mod:`.mapping` the editable per-rig JSON mapping, :mod:`.align` the rest-pose alignment (facing,
scale from leg length, floor, per-bone rest offsets), :mod:`.ik` the two-bone IK that keeps feet
and the right hand, :mod:`.transfer` the transfer itself, :mod:`.rig` loads it all. The glTF and
FBX writers take a rig through their ``skeleton`` parameter (``export_take(..., rig=PATH)``).
"""

from __future__ import annotations

from .mapping import REQUIRED, RigMapping, read_mapping, save_mapping
from .presets import PRESET_TITLES, PRESETS, detect
from .rig import RIG_SUFFIXES, TargetRig, load_rig, read_skeleton
from .skeleton import SkeletonAnimation, TargetSkeleton
from .transfer import BoundRig, RetargetInfo

__all__ = ["PRESETS", "PRESET_TITLES", "REQUIRED", "RIG_SUFFIXES", "BoundRig", "RetargetInfo",
           "RigMapping", "SkeletonAnimation", "TargetRig", "TargetSkeleton", "detect", "load_rig",
           "read_mapping", "read_skeleton", "save_mapping"]

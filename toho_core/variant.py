"""A variant and its plan: what a scene's variant is, and the results it is rebuilt from.

``Variant`` is the one variant type of the core, the studio and the scene files: the designer's
intent (seed, sampler latent or pinned final object pose, name, colour, status) plus, once it has
been generated, its ``VariantPlan``.

``VariantPlan`` holds what is expensive or chaotic to recompute: the final object pose the latent
decoded to, the goal net's latents and the *refined* grasp keyframes, and the two segment
durations. The grasp refinement amplifies last-bit differences (another CPU family, another batch
shape) into another grasp, so a plan is saved, never regenerated: an ``Interaction`` is rebuilt
from it by running only the hypernetwork and the planners (smooth, cheap functions of the plan).

A plan carries the key of what it was made for (scene + the variant's seed/latent/pinned pose) and
the body's id, so a stale or foreign plan is recognised instead of silently shown.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import uuid
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from . import limits
from .errors import InputError

Tensor = torch.Tensor
PLAN_VERSION = 1
KEYPOSE_VERSION = 1       # of ``VariantPlan.keypose`` (key-pose edits; a plan without edits has none)
KEYPOSE_KINDS = ("hand_r", "hand_l", "foot_r", "foot_l", "pelvis", "look", "rotate")
MAX_KEYPOSE_EDITS = 256
STATUSES = ("candidate", "kept", "discarded")
N_JOINTS = 55


class PlanError(InputError):
    """A saved plan cannot be used (wrong shape, NaN, a newer version, another body or scene)."""


def _short(x: float) -> float:
    """The shortest decimal that reads back as the same float32 (exact, and ~9 digits in JSON)."""
    return float(str(np.float32(x)))


def _floats(t: Tensor | np.ndarray | list) -> list:
    a = np.asarray(t.detach().cpu().numpy() if isinstance(t, torch.Tensor) else t, dtype=np.float32)
    return np.vectorize(_short, otypes=[float])(a).tolist() if a.size else a.tolist()


def float32_values(t: Tensor | np.ndarray | list) -> list:
    """Numbers as a plan file keeps them: each the shortest decimal of its float32 (so a value
    computed now equals the value a reopened file reads)."""
    return _floats(t)


def plan_key(scene: Any, variant: Variant) -> str:
    """What a variant's plan depends on, hashed: the scene and the variant's seed/latent/pin. The
    walking pace and the start pose are not in it: they change the walk (realised from the plan),
    not stages 1-2."""
    sd = scene.to_dict()
    sd["human"].pop("pace", None)
    sd["human"].pop("start_pose", None)
    d = {"scene": sd, "variant": variant.spec_dict()}
    return hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:20]


@dataclass
class VariantPlan:
    """The saved result of stages 1-2 for one variant (world frame, +Y up, metres).

    final_obj_pose (6,) x y z rx ry rz; goal_z (2, L) goal-net latents of the grasps at the
    object's initial and final poses; grasp_pose (2, 55, 6) and grasp_transl (2, 3) the refined
    keyframes; durations (approach_s, manipulation_s): the approach's at planning time (realising
    re-plans the walk, so a new walking pace keeps the plan)."""

    key: str
    body: str
    seed: int
    final_obj_pose: list[float]
    goal_z: Tensor
    grasp_pose: Tensor
    grasp_transl: Tensor
    durations: tuple[float, float]
    version: int = PLAN_VERSION
    keypose: KeyPoseEdits | None = None   # the designer's key-pose edits (grasp_* hold the result)

    def to_dict(self) -> dict:
        d = {"version": self.version, "key": self.key, "body": self.body, "seed": int(self.seed),
             "final_obj_pose": _floats(self.final_obj_pose), "goal_z": _floats(self.goal_z),
             "grasp_pose": _floats(self.grasp_pose), "grasp_transl": _floats(self.grasp_transl),
             "durations": [float(d) for d in self.durations]}
        if self.keypose is not None:   # absent without edits: such files are as before, byte for byte
            d["keypose"] = self.keypose.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Any, where: str = "the variant") -> VariantPlan:
        """Read and check a saved plan; PlanError names ``where`` and the field that is wrong."""
        v = _versioned(d, "plan", PLAN_VERSION, where, ", or regenerate the variant from its seed")
        for k in ("key", "body"):
            if not isinstance(d.get(k), str) or not d[k]:
                raise PlanError(f"{where}: plan.{k} must be a non-empty string, got {d.get(k)!r}")
        seed = d.get("seed")
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2 ** 63:
            raise PlanError(f"{where}: plan.seed must be an integer in [0, 2^63), got {seed!r}")

        def arr(name: str, shape: tuple[int | None, ...]) -> np.ndarray:
            return _plan_array(d, name, shape, where)

        f32 = lambda a: torch.as_tensor(a, dtype=torch.float32)
        final = arr("final_obj_pose", (6,))
        goal_z = f32(arr("goal_z", (2, None)))
        pose = f32(arr("grasp_pose", (2, N_JOINTS, 6)))
        transl = f32(arr("grasp_transl", (2, 3)))
        dur = arr("durations", (2,))                                          # float64: as saved
        if not (dur > 0).all() or float(dur.max()) > 600:
            raise PlanError(f"{where}: plan.durations must be two positive numbers of seconds "
                            f"(at most 600), got {dur.tolist()}")
        kp = None if d.get("keypose") is None else KeyPoseEdits.from_dict(d["keypose"], where)
        return cls(d["key"], d["body"], seed, final.tolist(), goal_z, pose, transl,
                   (float(dur[0]), float(dur[1])), v, kp)

    def fits(self, scene: Any, variant: Variant) -> bool:
        """Was this plan made for ``scene`` and ``variant`` (the seed, latent or pin)?"""
        return self.key == plan_key(scene, variant)

    def check(self, key: str, body: str, seed: int, where: str) -> None:
        """PlanError unless this plan was made for ``key`` (scene + variant) on ``body``."""
        if self.body != body:
            raise PlanError(f"{where}: plan.body is '{self.body}' but this build uses body "
                            f"'{body}'; load that body (--smplx-dir) or regenerate the variant")
        if int(self.seed) != int(seed):
            raise PlanError(f"{where}: plan.seed {self.seed} does not match the variant's seed {seed}")
        if self.key != key:
            raise PlanError(f"{where}: plan.key does not match the scene and the variant (the plan "
                            "was made for another object, start, task or latent); regenerate it")


@dataclass
class KeyPoseEdits:
    """Key-pose edits of a plan (``toho_core.keypose``): the keyframes the refinement made
    and the edits applied to them, in order. The plan's ``grasp_pose``/``grasp_transl``/
    ``final_obj_pose`` hold the edited result (what ``Pipeline.realize`` reads, so a reopened file
    realises the edited take without re-running the IK); these originals allow a reset and a
    replay. An edit is a dict: ``{"key": 0|1, "kind": "hand_r"|"hand_l"|"foot_r"|"foot_l"|
    "pelvis"|"look", "target": [x, y, z]}`` (world, metres) or ``{"key": 0|1, "kind": "rotate",
    "joint": NAME, "angles_deg": [x, y, z]}`` (the joint's local rotation, XYZ Euler degrees)."""

    original_pose: Tensor            # (2, 55, 6) the refined keyframes before any edit
    original_transl: Tensor          # (2, 3)
    original_final: list[float]      # (6,) the final object pose before any edit
    edits: list[dict]
    version: int = KEYPOSE_VERSION

    def to_dict(self) -> dict:
        return {"version": self.version, "original_pose": _floats(self.original_pose),
                "original_transl": _floats(self.original_transl),
                "original_final": _floats(self.original_final),
                "edits": [keypose_edit_dict(e) for e in self.edits]}

    @classmethod
    def from_dict(cls, d: Any, where: str) -> KeyPoseEdits:
        """Read and check ``plan.keypose``; PlanError names ``where`` and the field that is wrong."""
        v = _versioned(d, "plan.keypose", KEYPOSE_VERSION, where)
        edits = d.get("edits")
        if not isinstance(edits, list) or len(edits) > MAX_KEYPOSE_EDITS:
            raise PlanError(f"{where}: plan.keypose.edits must be a list of at most "
                            f"{MAX_KEYPOSE_EDITS} edits")
        out = [check_keypose_edit(e, f"{where}: plan.keypose.edits[{i}]") for i, e in enumerate(edits)]

        def sub(name: str, shape: tuple[int | None, ...]) -> np.ndarray:
            return _plan_array(d, name, shape, where, "keypose.")
        pose = torch.as_tensor(sub("original_pose", (2, N_JOINTS, 6)), dtype=torch.float32)
        transl = torch.as_tensor(sub("original_transl", (2, 3)), dtype=torch.float32)
        final = sub("original_final", (6,)).tolist()
        return cls(pose, transl, final, out, v)


def _versioned(d: Any, field_: str, newest: int, where: str, hint: str = "") -> int:
    """``d``'s version, checked: ``d`` a JSON object, its version a positive integer this build reads."""
    if not isinstance(d, dict):
        raise PlanError(f"{where}: {field_} must be a JSON object, got {type(d).__name__}")
    v = d.get("version")
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        raise PlanError(f"{where}: {field_}.version must be a positive integer, got {v!r}")
    if v > newest:
        raise PlanError(f"{where}: {field_}.version {v} was written by a newer TOHO Studio (this "
                        f"build reads up to {newest}); update to open it{hint}")
    return v


def _plan_array(d: dict, name: str, shape: tuple[int | None, ...], where: str,
                prefix: str = "") -> np.ndarray:
    """``d[name]`` as a float64 array of ``shape`` (None: any length), finite and within 1e4."""
    what = f"{where}: plan.{prefix}{name}"
    try:
        a = np.asarray(d.get(name), dtype=np.float64)
    except (TypeError, ValueError):
        raise PlanError(f"{what} must be an array of numbers of shape {_shape_text(shape)}") from None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        raise PlanError(f"{what} has shape {tuple(a.shape)}, expected {_shape_text(shape)}")
    if not np.isfinite(a).all():
        raise PlanError(f"{what} holds NaN or infinite values")
    if np.abs(a).max(initial=0.0) > 1e4:
        raise PlanError(f"{what} holds values beyond 1e4 (expected metres, radians or 6D rotations)")
    return a


def keypose_edit_dict(e: dict) -> dict:
    """An edit as saved: float32-exact short decimals (a reopen replays the same numbers)."""
    out: dict[str, Any] = {"key": int(e["key"]), "kind": str(e["kind"])}
    if e["kind"] == "rotate":
        out["joint"] = str(e["joint"])
        out["angles_deg"] = _floats(e["angles_deg"])
    else:
        out["target"] = _floats(e["target"])
    return out


def check_keypose_edit(e: Any, where: str) -> dict:
    """One key-pose edit checked for its fields (the joint's name is checked when it is applied)."""
    if not isinstance(e, dict):
        raise PlanError(f"{where} must be a JSON object")
    key, kind = e.get("key"), e.get("kind")
    if key not in (0, 1) or isinstance(key, bool):
        raise PlanError(f"{where}.key must be 0 (grasp at the initial object pose) or 1 (at the "
                        f"final one), got {key!r}")
    if kind not in KEYPOSE_KINDS:
        raise PlanError(f"{where}.kind must be one of {', '.join(KEYPOSE_KINDS)}, got {kind!r}")
    field_, known = ("angles_deg", {"key", "kind", "joint", "angles_deg"}) if kind == "rotate" \
        else ("target", {"key", "kind", "target"})
    extra = sorted(set(e) - known)
    if extra:
        raise PlanError(f"{where} has unexpected fields: {', '.join(extra)}")
    vals = e.get(field_)
    if not isinstance(vals, list) or len(vals) != 3 or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            and abs(x) <= 1e4 for x in vals):
        raise PlanError(f"{where}.{field_} must be 3 finite numbers (at most 1e4), got {vals!r}")
    out: dict[str, Any] = {"key": int(key), "kind": kind, field_: [float(x) for x in vals]}
    if kind == "rotate":
        joint = e.get("joint")
        if not isinstance(joint, str) or not joint:
            raise PlanError(f"{where}.joint must be a joint name, got {joint!r}")
        out["joint"] = joint
    return out


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("L" if s is None else str(s) for s in shape) + ")"


def new_uid() -> str:
    return uuid.uuid4().hex[:10]


@dataclass
class Variant:
    """One sampled (or pinned) outcome of a scene: the designer's intent and, once generated, its plan.

    A sampled variant's final object pose follows from its latent and the scene (the pipeline
    decodes it); a pinned one's is ``final_obj_pose`` itself."""

    seed: int
    latent: list[float] | None = None
    final_obj_pose: list[float] | None = None   # world x y z rx ry rz (axis-angle)
    pinned: bool = False
    uid: str = field(default_factory=new_uid)
    name: str = ""
    colour: str = ""
    status: str = "candidate"                    # candidate | kept | discarded
    plan: VariantPlan | None = None
    temperature: float | None = None            # the goal net's latent scale; None: limits.GRASP_TEMPERATURE

    @property
    def is_pinned(self) -> bool:
        return self.pinned or self.latent is None

    def spec_dict(self) -> dict:
        """What the motion depends on (besides the scene): seed, latent, a pinned pose and the grasp
        temperature (left out when it is the default, so plan keys of older files still match)."""
        pinned = self.is_pinned
        return {"seed": int(self.seed), "latent": self.latent, "pinned": bool(pinned),
                "final_obj_pose": self.final_obj_pose if pinned else None,
                **({} if self.temperature is None else {"temperature": float(self.temperature)})}

    def without_plan(self) -> Variant:
        out = copy.copy(self)
        out.plan = None
        return out

    def to_dict(self) -> dict:
        return {"uid": self.uid, "name": self.name, "colour": self.colour, "seed": int(self.seed),
                "latent": self.latent, "final_obj_pose": self.final_obj_pose,
                "pinned": bool(self.pinned), "status": self.status,
                **({} if self.temperature is None else {"temperature": float(self.temperature)}),
                "plan": None if self.plan is None else self.plan.to_dict()}

    @classmethod
    def from_dict(cls, d: Any, plan_errors: dict[str, str] | None = None) -> Variant:
        """Read a variant entry. A bad plan raises PlanError, unless ``plan_errors`` is given: then
        the variant loads without its plan and ``plan_errors[uid]`` says what was wrong."""
        if not isinstance(d, dict):
            raise InputError("a variant entry must be a JSON object")
        known = {"uid", "name", "colour", "seed", "latent", "final_obj_pose", "pinned", "status", "plan",
                 "temperature"}
        extra = sorted(set(d) - known)
        if extra:
            raise InputError(f"a variant entry has unexpected fields: {', '.join(extra)}")
        name = d.get("name", "")
        if not isinstance(name, str):
            raise InputError(f"a variant's name must be text, got {type(name).__name__}")
        where = f"variant '{name}'"
        seed = d.get("seed")
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2 ** 63:
            raise InputError(f"{where}: seed must be an integer in [0, 2^63), got {seed!r}")
        uid = d.get("uid") or new_uid()
        colour = d.get("colour", "")
        if not isinstance(uid, str) or not isinstance(colour, str):
            raise InputError(f"{where}: uid and colour must be text")
        latent = _vector(d.get("latent"), where, "latent", None)
        final = _vector(d.get("final_obj_pose"), where, "final_obj_pose", 6)
        status = d.get("status", "candidate")
        if status not in STATUSES:
            raise InputError(f"{where}: status '{status}' is not one of {STATUSES}")
        temperature = d.get("temperature")
        if temperature is not None:
            temperature = limits.check_number(temperature, f"{where}: temperature", *limits.TEMPERATURE_RANGE)
        plan = None
        if d.get("plan") is not None:
            try:
                plan = VariantPlan.from_dict(d["plan"], where)
            except PlanError as e:
                if plan_errors is None:
                    raise
                plan_errors[uid] = str(e)
        return cls(seed, latent, final, bool(d.get("pinned", False)), uid, name, colour, status, plan,
                   temperature)


def _vector(x: Any, where: str, name: str, n: int | None) -> list[float] | None:
    if x is None:
        return None
    if not isinstance(x, (list, tuple)) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in x):
        raise InputError(f"{where}: {name} must be a list of numbers")
    if n is not None and len(x) != n:
        raise InputError(f"{where}: {name} needs {n} numbers, got {len(x)}")
    if n is None and not 1 <= len(x) <= 256:
        raise InputError(f"{where}: {name} needs 1..256 numbers, got {len(x)}")
    out = [float(v) for v in x]
    if not all(math.isfinite(v) for v in out):
        raise InputError(f"{where}: {name} holds NaN or infinite values")
    return out

"""Chained takes (issue #18 item 2): takes that start where the previous one ended, one animation.

A chain is a JSON document (``toho chain SPEC.json --out FILE``)::

    {"toho_chain": 1,
     "scene": {...},                     # a scene dict (scene.py): object, table, the first start
     "fps": 30, "plant_feet": true,
     "takes": [
       {"kind": "task", "task": "drink", "seed": 3},            # a TOHO take (approach + task)
       {"kind": "put_down", "at": [x, y, z, rx, ry, rz]},      # carry the object to a spot, let go
       {"kind": "walk", "to": [x, z], "heading": 3.14, "end_pose": "relaxed"}]}

Every take after the first starts from the previous take's last frame: its body pose, root
position and heading (an inline ``human.start_pose``, start_pose.py, kept bit for bit), and the
object where the previous take left it. Kinds:

- ``task``: the pipeline's interaction (sampler or ``final_pose`` pinned, goal net, INR chain) of
  ``task``. It ends with the object in the hand (offhand: in the left hand, which no later take
  knows how to go on from: an offhand take ends its chain).
- ``put_down``: Pipeline.put_down: the first grasp keyframe is the previous take's last frame
  (no re-grasp); the hand carries the object to ``at`` and the take ends there. Needs a previous
  take that ends holding the object.
- ``walk``: Pipeline.walk_to: the approach's chain of windows from the current pose to a floor
  target ``to`` (x, z), stopping in the relaxed stand facing ``heading``, then settling in place
  into another library pose (``end_pose``, default ``stand``; the INR stops badly in most other
  poses: arms-crossed 40 pops, against 6 with the settle); no object interaction (the object stays
  where it is, so the hand must be empty).

``seed`` (default 0) seeds each take's random choices. The joined take drops each later take's
first frame (it is the previous take's last), so the animation is continuous in position; the
quality suite's pop measure (quality/smoothness.py) checks the joins for velocity jumps.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import torch

from . import limits
from .errors import InputError
from .geometry.rotations import matrix_to_axis_angle
from .motion.take import Take
from .scene import START_POSE_LIBRARY, Scene
from .start_pose import inline_spec, placed, pose_root, source_pose

CHAIN_VERSION = 1
KINDS = ("task", "put_down", "walk")
_FIELDS = {"task": {"kind", "task", "seed", "final_pose"},
           "put_down": {"kind", "at", "seed"},
           "walk": {"kind", "to", "heading", "end_pose", "seed"}}
MAX_TAKES = 32
ARRIVE_POSE = "relaxed"     # the pose a walk's INR windows stop in (a settle then takes up end_pose)


@dataclass
class TakeSpec:
    kind: str
    seed: int = 0
    task: str = "drink"
    final_pose: tuple[float, ...] | None = None    # task: a pinned final object pose
    at: tuple[float, ...] | None = None            # put_down: x y z rx ry rz
    to: tuple[float, float] | None = None          # walk: floor target x, z
    heading: float = 0.0                           # walk: facing at the end (rad about +Y)
    end_pose: str = "stand"                        # walk: library pose to end in


@dataclass
class ChainSpec:
    scene: Scene
    takes: list[TakeSpec]
    fps: float = 30.0
    plant_feet: bool = True     # False: the INR's own legs in every take (no foot planting)

    @classmethod
    def from_dict(cls, d: Any, where: str = "chain") -> ChainSpec:
        """A checked chain (InputError naming the field that is wrong)."""
        if not isinstance(d, dict):
            raise InputError(f"{where} must be a JSON object, got {type(d).__name__}")
        if d.get("toho_chain") != CHAIN_VERSION:
            raise InputError(f"{where}: not a TOHO chain (expected \"toho_chain\": {CHAIN_VERSION})")
        extra = sorted(str(k) for k in d if k not in ("toho_chain", "scene", "fps", "plant_feet", "takes"))
        if extra:
            raise InputError(f"{where} has unexpected fields: {', '.join(extra)}")
        scene = Scene.from_dict(d.get("scene", {}), f"{where}.scene")
        fps = limits.check_fps(d.get("fps", 30.0), f"{where}.fps")
        plant = d.get("plant_feet", True)
        if not isinstance(plant, bool):
            raise InputError(f"{where}.plant_feet must be true or false, got {plant!r}")
        raw = d.get("takes")
        if not isinstance(raw, list) or not 1 <= len(raw) <= MAX_TAKES:
            raise InputError(f"{where}.takes must be a list of 1 to {MAX_TAKES} takes")
        takes = [_take(t, f"{where}.takes[{i}]") for i, t in enumerate(raw)]
        if takes[0].kind != "task":
            raise InputError(f"{where}.takes[0] must be a task take: a put_down or a walk starts "
                             "where a previous take ended")
        holding = False
        for i, t in enumerate(takes):
            if t.kind == "put_down" and not holding:
                raise InputError(f"{where}.takes[{i}]: a put_down needs the object in the hand: the "
                                 "previous take must be a task take")
            if t.kind != "task" and i and takes[i - 1].kind == "task" and takes[i - 1].task == "offhand":
                raise InputError(f"{where}.takes[{i}]: an offhand take ends with the object in the left "
                                 "hand, and put_down and walk takes go on from a right-hand hold: end "
                                 "the chain with the offhand take")
            if t.kind == "task" and holding:
                raise InputError(f"{where}.takes[{i}]: a task take reaches for the object where it "
                                 "stands, but the hand still holds it: put it down first (a put_down take)")
            if t.kind == "walk" and holding:
                raise InputError(f"{where}.takes[{i}]: a walk needs empty hands: put the object down "
                                 "first (a put_down take)")
            holding = t.kind == "task"
        return cls(scene, takes, float(fps), plant)


def _take(t: Any, w: str) -> TakeSpec:
    from .tasks import TASKS
    if not isinstance(t, dict) or t.get("kind") not in KINDS:
        raise InputError(f"{w} must be an object with \"kind\": one of {', '.join(KINDS)}")
    kind = t["kind"]
    extra = sorted(str(k) for k in t if k not in _FIELDS[kind])
    if extra:
        raise InputError(f"{w} has unexpected fields: {', '.join(extra)} (a {kind} take has "
                         f"{', '.join(sorted(_FIELDS[kind]))})")
    out = TakeSpec(kind, limits.check_seed(t.get("seed", 0), f"{w}.seed"))
    if kind == "task":
        if t.get("task") not in TASKS:
            raise InputError(f"{w}.task must be one of {', '.join(TASKS)}, got {t.get('task')!r}")
        out.task = t["task"]
        if t.get("final_pose") is not None:
            out.final_pose = limits.check_vector(t["final_pose"], f"{w}.final_pose", 6)
    elif kind == "put_down":
        if "at" not in t:
            raise InputError(f"{w}: a put_down needs \"at\": the spot x y z rx ry rz")
        out.at = limits.check_vector(t["at"], f"{w}.at", 6)
    else:
        if "to" not in t:
            raise InputError(f"{w}: a walk needs \"to\": the floor target x z")
        out.to = limits.check_vector(t["to"], f"{w}.to", 2)
        out.heading = limits.check_number(t.get("heading", 0.0), f"{w}.heading", -limits.MAX_ANGLE_RAD,
                                          limits.MAX_ANGLE_RAD, unit="rad")
        out.end_pose = t.get("end_pose", "stand")
        if out.end_pose not in START_POSE_LIBRARY:
            raise InputError(f"{w}.end_pose must be one of {', '.join(START_POSE_LIBRARY)}, got "
                             f"{out.end_pose!r}")
    return out


@dataclass
class ChainResult:
    takes: list[Take]                 # each take as rendered
    joined: Take                      # one continuous animation
    joins: list[int]                  # frame of the joined take where each later take begins
    info: list[dict] = field(default_factory=list)


def _continue_scene(base: Scene, prev: Take, body) -> Scene:
    """``base`` starting at ``prev``'s last frame: inline start pose, position and heading from
    its root, the object where ``prev`` left it."""
    scene = copy.deepcopy(base)
    spec = inline_spec(prev.pose[-1], prev.transl[-1])
    scene.human.start_pose = spec
    betas = torch.tensor(scene.human.betas, dtype=torch.float32)
    scene.human.position, scene.human.heading = pose_root(source_pose(spec, body, betas), body, betas)
    scene.object.position = tuple(float(x) for x in prev.obj_transl[-1])  # type: ignore[assignment]
    scene.object.rotation = tuple(float(x) for x in matrix_to_axis_angle(prev.obj_rot[-1].double()))  # type: ignore[assignment]
    scene.object.pinned_final = None
    return scene


def _render_walk(pipe, seg, scene: Scene, prev: Take, fps: float, name: str, plant_feet: bool) -> Take:
    """A walk segment at ``fps`` (uniform timing, planted feet); the object stays as ``prev`` left it."""
    from .motion.approach import query_chain
    from .motion.footplant import apply_plan
    n = int(round(seg.duration_s * fps)) + 1
    limits.check_frames(n, "walk frames")
    tau = torch.linspace(0, 1, n, dtype=prev.transl.dtype)
    with torch.no_grad():
        pose, transl = query_chain(pipe.inbetweener, seg.weights, seg.bounds, tau)
        if plant_feet and seg.foot_plan is not None:
            pose, transl = apply_plan(seg.foot_plan, tau, pose, transl)
    return Take(name=name, fps=fps, betas=torch.tensor(scene.human.betas, dtype=torch.float32),
                pose=pose, transl=transl, obj_transl=prev.obj_transl[-1:].expand(n, 3).clone(),
                obj_rot=prev.obj_rot[-1:].expand(n, 3, 3).clone(), obj_mesh=prev.obj_mesh,
                obj_name=prev.obj_name, contact=torch.zeros(n, dtype=torch.bool),
                penetration=torch.zeros(n, dtype=prev.transl.dtype),
                meta={"task": "walk", "grasp_frame": n, "manipulation": torch.zeros(n, dtype=torch.bool)})


def run_chain(pipe, spec: ChainSpec, progress=None) -> ChainResult:
    """Generate every take of ``spec`` in order, each from the end of the previous one."""
    takes: list[Take] = []
    info: list[dict] = []
    body = pipe.body
    for i, t in enumerate(spec.takes):
        if progress is not None:
            progress(i / len(spec.takes), f"take {i + 1}/{len(spec.takes)}: {t.kind}")
        name = f"{i + 1}_{t.task if t.kind == 'task' else t.kind}"
        scene = copy.deepcopy(spec.scene) if i == 0 else _continue_scene(spec.scene, takes[-1], body)
        if t.kind == "task":
            scene.task = t.task
            scene.object.pinned_final = t.final_pose
            (inter,) = pipe.generate(scene, 1, t.seed)
            take = inter.render(fps=spec.fps, plant_feet=spec.plant_feet)
            info.append({"kind": "task", "task": t.task, "approach": inter.meta.get("approach")})
        elif t.kind == "put_down":
            prev = takes[-1]
            scene.object.pinned_final = t.at
            inter = pipe.put_down(scene, prev.pose[-1], prev.transl[-1], t.seed, name)
            take = inter.render(fps=spec.fps, plant_feet=spec.plant_feet)
            info.append({"kind": "put_down", "at": list(t.at or ())})
        else:
            prev = takes[-1]
            betas = torch.tensor(scene.human.betas, dtype=torch.float32)
            sp = source_pose({"library": t.end_pose}, body, betas)
            j0 = body.rest_joints(betas[None])[0, 0]
            assert t.to is not None
            end_pose, end_transl = placed(sp, t.to, t.heading, j0)
            # the INR stops in the relaxed stand, a settle takes up another end pose (it starts at
            # rest, so it is left out when there is nothing to take up)
            stop = None if t.end_pose == ARRIVE_POSE else \
                placed(source_pose({"library": ARRIVE_POSE}, body, betas), t.to, t.heading, j0)
            seg = pipe.walk_to(scene, end_pose, end_transl, t.seed, arrive=stop)
            take = _render_walk(pipe, seg, scene, prev, spec.fps, name, spec.plant_feet)
            info.append({"kind": "walk", "to": list(t.to), "windows": len(seg.bounds) - 1
                         if seg.bounds is not None else 1})
        take.name = name
        takes.append(take)
    joined, joins = join_takes(takes, spec.fps)
    if progress is not None:
        progress(1.0, "done")
    return ChainResult(takes, joined, joins, info)


def join_takes(takes: list[Take], fps: float) -> tuple[Take, list[int]]:
    """One Take of ``takes`` back to back; each later take's first frame (the previous take's
    last) is dropped. Returns the take and the frame where each later take begins."""
    parts = [takes[0]] + [_tail(t) for t in takes[1:]]
    joins = []
    n = 0
    for p in parts[:-1]:
        n += p.n_frames
        joins.append(n)

    def cat(key: str) -> torch.Tensor:
        return torch.cat([getattr(p, key).to(takes[0].transl.dtype) if key != "contact" else getattr(p, key)
                          for p in parts])
    manip = torch.cat([_manip(p) for p in parts])
    has_contact = all(p.contact is not None and p.penetration is not None for p in parts)
    first = takes[0]
    return Take(name="chain", fps=fps, betas=first.betas.clone(), pose=cat("pose"), transl=cat("transl"),
                obj_transl=cat("obj_transl"), obj_rot=cat("obj_rot"), obj_mesh=first.obj_mesh,
                obj_name=first.obj_name, contact=cat("contact") if has_contact else None,
                penetration=cat("penetration") if has_contact else None,
                meta={"task": " > ".join(str(t.meta.get("task", t.name)) for t in takes),
                      "grasp_frame": int(first.meta.get("grasp_frame", 0)), "manipulation": manip,
                      "joins": joins}), joins


def _manip(t: Take) -> torch.Tensor:
    m = t.meta.get("manipulation")
    return m if m is not None else torch.zeros(t.n_frames, dtype=torch.bool)


def _tail(t: Take) -> Take:
    """``t`` without its first frame."""
    def cut(x):
        return None if x is None else x[1:]
    meta = dict(t.meta)
    if meta.get("manipulation") is not None:
        meta["manipulation"] = meta["manipulation"][1:]
    meta["grasp_frame"] = max(int(meta.get("grasp_frame", 0)) - 1, 0)
    return Take(name=t.name, fps=t.fps, betas=t.betas, pose=t.pose[1:], transl=t.transl[1:],
                obj_transl=t.obj_transl[1:], obj_rot=t.obj_rot[1:], obj_mesh=t.obj_mesh,
                obj_name=t.obj_name, contact=cut(t.contact), penetration=cut(t.penetration), meta=meta)


def join_report(result: ChainResult, body) -> dict:
    """The joins measured: position jumps (body joints, object) and the pop measure around each."""
    from .quality.kinematics import take_kinematics
    from .quality.smoothness import smoothness
    k = take_kinematics(result.joined, body)
    sm = smoothness(k)
    out = {"pops": sm["pops"], "pop_frames": sm["pop_frames"], "pass": sm["pass"], "joins": []}
    for f in result.joins:
        joint_jump = float((torch.as_tensor(k.joints[f]) - torch.as_tensor(k.joints[f - 1])).norm(dim=-1).max())
        obj_jump = float((result.joined.obj_transl[f] - result.joined.obj_transl[f - 1]).norm())
        near = [p for p in sm["pop_frames"] if abs(p - f) <= 2]
        out["joins"].append({"frame": f, "max_joint_step_m": round(joint_jump, 4),
                             "object_step_m": round(obj_jump, 4), "pops_near": near})
    out["frames"] = result.joined.n_frames
    out["duration_s"] = round(result.joined.duration, 3)
    return out


__all__ = ["CHAIN_VERSION", "KINDS", "ChainResult", "ChainSpec", "TakeSpec", "join_report", "join_takes",
           "run_chain"]

"""Motion quality as a person sees it (issue #13): one suite of measures per take, one per scene.

``evaluate_take(take, body, scene)`` -> a JSON-able dict with every measure (one module each):
scene contact (``scene_contact``), anatomy (``anatomy``), smoothness (``smoothness``), gait over
the approach (``gait``), hand-object (``hand_object``), the task check (``tasks``) and the paper's
per-take figures (``paper``), plus ``headline``: pass/fail of the five figures the studio shows
(table penetration, pops, slip, task, anatomy). ``evaluate_scene(takes, body, scene)`` adds the
diversity of a scene's variants (``diversity``). Every threshold lives next to its measure with its
source or justification; docs/quality.md lists them.
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from .anatomy import TOLERANCE_DEG, anatomy
from .diversity import diversity
from .face import hand_in_face
from .gait import GaitNorms, gait
from .hand_object import hand_object
from .kinematics import take_kinematics
from .paper import paper_take
from .scene_contact import PENETRATION_TOL_M, Table, scene_contact
from .smoothness import POP_ACC, smoothness
from .tasks import TaskChecks, task_check

__all__ = ["QualityConfig", "Table", "evaluate_scene", "evaluate_take", "headline", "object_sdf"]

_SDF: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass
class QualityConfig:
    """Thresholds of the suite (defaults: the cited/justified values of each module)."""

    penetration_tol_m: float = PENETRATION_TOL_M
    anatomy_tol_deg: float = TOLERANCE_DEG
    pop_acc: dict = field(default_factory=lambda: dict(POP_ACC))
    gait: GaitNorms = field(default_factory=GaitNorms)
    tasks: TaskChecks = field(default_factory=TaskChecks)
    per_frame: bool = True          # keep the per-frame contact arrays in the result


def object_sdf(mesh):
    """The signed-distance grid of an object mesh, built once per mesh (the pipeline's settings)."""
    if mesh not in _SDF:
        from ..optim.grasp import GraspObject
        _SDF[mesh] = GraspObject.from_mesh(mesh).sdf
    return _SDF[mesh]


def _table(scene) -> Table | None:
    if scene is None or isinstance(scene, Table):
        return scene
    if isinstance(scene, dict):
        return Table.from_dict(scene)
    return Table.from_scene(scene)


@torch.no_grad()
def evaluate_take(take, body, scene=None, sdf=None, config: QualityConfig | None = None) -> dict:
    """Every measure of one take. ``scene``: a Scene (its table), a Table, a synthesized table dict,
    or None (no table); ``sdf``: the object's ObjectSDF (default: built once per mesh and cached)."""
    cfg = config or QualityConfig()
    t0 = time.perf_counter()
    table = _table(scene)
    k = take_kinematics(take, body)
    rest = body.rest_joints(take.betas.reshape(1, -1).float())[0].double().numpy()
    sdf = sdf if sdf is not None else object_sdf(take.obj_mesh)
    res: dict[str, Any] = {"take": {"name": take.name, "task": k.task, "object": take.obj_name, "frames": k.n_frames,
                    "fps": k.fps, "grasp_frame": k.grasp_frame}}
    res["scene_contact"] = scene_contact(k, table, cfg.penetration_tol_m)
    if not cfg.per_frame:
        res["scene_contact"].pop("per_frame")
    res["anatomy"] = anatomy(k, rest, cfg.anatomy_tol_deg)
    res["smoothness"] = smoothness(k, cfg.pop_acc)
    res["gait"] = gait(k, cfg.gait)
    res["hand_object"] = hand_object(k, sdf)
    face = hand_in_face(k)
    res["hand_object"]["hand_in_face"] = face
    if not face["pass"]:
        res["hand_object"].setdefault("flags", []).append("hand in the face")
    res["task"] = task_check(k, table, cfg.tasks, res["hand_object"])
    res["paper"] = paper_take(k)
    res["headline"] = headline(res)
    res["seconds"] = round(time.perf_counter() - t0, 4)
    return res


def headline(res: dict) -> dict:
    """The five figures the studio's variant cards and ``generate --report`` show, pass/fail each."""
    sc = res["scene_contact"]
    body_table = sc.get("body_table", {"max_m": 0.0, "pass": True})
    ho = res["hand_object"]
    sl = ho.get("slip", {"max_mm": 0.0, "max_deg": 0.0, "pass": True})
    an, sm = res["anatomy"], res["smoothness"]
    h: dict[str, Any] = {"table_penetration": {"depth_m": body_table["max_m"],
                               "past_edge_m": sc.get("body_table_top", {}).get("past_edge_max_m", 0.0),
                               "frames": body_table.get("frames_over", 0), "pass": body_table["pass"]},
         "pops": {"count": sm["pops"], "frames": sm["pop_frames"][:20], "pass": sm["pass"]},
         "slip": {"mm": sl["max_mm"], "deg": sl["max_deg"], "pass": sl["pass"]},
         "task": {"task": res["task"]["task"], "pass": bool(res["task"]["pass"])},
         "anatomy": {"violations": an["violations"], "worst_deg": an["worst_excess_deg"],
                     "worst_joint": an["worst_joint"], "pass": an["pass"]}}
    h["pass"] = all(v["pass"] for v in h.values())
    return h


@torch.no_grad()
def evaluate_scene(takes: list, body, scene=None, sdf=None, config: QualityConfig | None = None,
                   results: list[dict] | None = None) -> dict:
    """Every take of a scene's variants, and their diversity (APD of whole motion, approach, grasp).

    ``results``: the takes' ``evaluate_take`` results if already computed (not recomputed)."""
    if results is None:
        results = [evaluate_take(t, body, scene, sdf, config) for t in takes]
    markers = []
    for t in takes:
        b = t.betas.reshape(1, -1).float().expand(t.n_frames, -1)
        markers.append(body.markers(b, t.pose.float(), t.transl.float()).double().numpy())
    grasp = [int((t.meta or {}).get("grasp_frame", 0)) for t in takes]
    return {"takes": results, "diversity": diversity(markers, grasp),
            "headline_pass": [r["headline"]["pass"] for r in results],
            "seconds": round(float(np.sum([r["seconds"] for r in results])), 3)}

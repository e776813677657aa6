"""``toho eval generate``: the pipeline's acceptance check on object classes the networks never saw.

For every task and each unseen class (mug, wineglass by default: held out of every training split),
the default scene (the object on a 0.75 m table at the origin, the human starting 2 m away) is
generated with k variants, exactly as ``toho generate`` does. Per (class, task): contact ratio and
penetration over the manipulation frames (also without the contact hold), foot skating over the
whole motion (with the planted feet, and of the INR's own legs for reference), and the APD of the
sampled final object positions.
Also checks that the same seed reproduces the motion bit for bit.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from ..io_utils import atomic_write_json
from ..tasks import TASKS

DEFAULT_OBJECTS = ("mug", "wineglass")
TARGETS = {"contact_ratio": (">=", 0.85), "penetration_mean_m": ("<=", 0.01), "skating_ratio": ("<=", 0.1),
           "apd_final_m": (">", 0.05)}


def _apd(points: np.ndarray) -> float:
    """Average pairwise distance of (k, 3) points."""
    k = len(points)
    if k < 2:
        return 0.0
    d = np.linalg.norm(points[:, None] - points[None], axis=-1)
    return float(d.sum() / (k * (k - 1)))


def check_generate(weights: str | Path | None = None, objects=DEFAULT_OBJECTS, tasks=TASKS,
                   k: int = 3, seed: int = 11, smplx_dir: str | None = None) -> dict:
    from ..pipeline import Pipeline
    from ..scene import Scene
    pipe = Pipeline.load(weights, smplx_dir)
    rows: dict[str, dict] = {}
    for obj in objects:
        for task in tasks:
            scene = Scene(task=task)
            scene.object.source = obj
            t = time.perf_counter()
            inters = pipe.generate(scene, k, seed=seed)
            gen_s = time.perf_counter() - t
            figs = []
            for inter in inters:
                m = inter.metrics(inter.render())
                m["skating_ratio_unplanted"] = inter.metrics(inter.render(plant_feet=False))["skating_ratio"]
                m["contact_ratio_no_hold"] = inter.metrics(inter.render(hold_contact=False))["contact_ratio"]
                figs.append(m)
            row = {key: float(np.mean([f[key] for f in figs])) for key in
                   ("contact_ratio", "penetration_mean_m", "skating_ratio", "skating_ratio_unplanted",
                    "contact_ratio_no_hold")}
            row["penetration_max_m"] = float(max(f["penetration_max_m"] for f in figs))
            row["apd_final_m"] = _apd(np.array([i.final_obj_pose[:3] for i in inters]))
            row["generate_s"] = round(gen_s, 3)
            rows[f"{obj}/{task}"] = {a: round(b, 4) if isinstance(b, float) else b for a, b in row.items()}
    # same seed -> the same motion, bit for bit
    scene = Scene(task=tasks[0])
    scene.object.source = objects[0]
    a = pipe.generate(scene, 2, seed=seed)[1].render()
    b = pipe.generate(scene, 2, seed=seed)[1].render()
    same = bool(torch.equal(a.pose, b.pose) and torch.equal(a.obj_transl, b.obj_transl))
    met = {key: all(_holds(r[key], *TARGETS[key]) for r in rows.values()) for key in TARGETS}
    return {"date": time.strftime("%Y-%m-%d %H:%M"), "weights": str(pipe.weights_dir),
            "body": pipe.body.name, "objects": list(objects), "k": k, "seed": seed,
            "same_seed_identical": same, "targets": {a: f"{o} {v}" for a, (o, v) in TARGETS.items()},
            "targets_met": met, "rows": rows}


def _holds(x: float, op: str, v: float) -> bool:
    return x >= v if op == ">=" else x <= v if op == "<=" else x > v


def format_table(res: dict) -> str:
    lines = ["| object / task | contact | contact, no hold | pen. mean (mm) | pen. max (mm) | skating "
             "| skating, INR legs | APD final (m) |", "|---|---|---|---|---|---|---|---|"]
    for name, r in res["rows"].items():
        lines.append(f"| {name.replace('/', ' / ')} | {r['contact_ratio']:.2f} | {r['contact_ratio_no_hold']:.2f} | "
                     f"{1000 * r['penetration_mean_m']:.1f} | {1000 * r['penetration_max_m']:.1f} | "
                     f"{r['skating_ratio']:.3f} | {r['skating_ratio_unplanted']:.2f} | {r['apd_final_m']:.2f} |")
    lines.append("")
    lines.append(f"same seed identical: {res['same_seed_identical']}; targets met: {res['targets_met']}")
    return "\n".join(lines)


def run(args) -> int:
    res = check_generate(args.weights, k=3, seed=args.seed if args.seed else 11, smplx_dir=args.smplx_dir)
    print(format_table(res))
    if args.json:
        atomic_write_json(args.json, res)
    return 0

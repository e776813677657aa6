"""Benchmark stages 1-2: sampler + goal net + grasp refinement for k = 1 and k = 6 variants.

``python bench/bench_sampler_goalnet.py [--json FILE] [--threads 2] [--runs 7] [--weights DIR]``.
One run of k variants = sample k final object poses (stage 1), BPS of the object at the initial and
the k final poses, the goal net on 2k conditions (a grasp at the initial pose per variant and one at
each final pose, as the pipeline batches them), and the refinement of the 2k grasps (batched).
Per-object setup (SDF grid, surface samples: built once per object and cached by the pipeline) and
model loading are timed separately and not in ``k*_s``. Target: ``k6_s`` < 1.5 s on 2 cores.
Trained weights from ``--weights`` (default assets/weights) if present, else untrained networks of
the default configs (same cost); the JSON says which.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from _report import emit

from toho_core.body import BodyModel
from toho_core.data.objects import make_object
from toho_core.geometry.rotations import identity_rot6d, rot6d_to_matrix
from toho_core.models.goalnet import GoalNet, load_goalnet, object_bps, object_surface_samples
from toho_core.models.sampler import ObjectSampler, load_sampler, offsets_to_final
from toho_core.optim.grasp import GraspObject, RefineConfig, refine_grasps


def _models(wdir: Path, body) -> tuple[ObjectSampler, GoalNet, bool]:
    if (wdir / "sampler.pt").exists() and (wdir / "goalnet.pt").exists():
        return load_sampler(wdir / "sampler.pt"), load_goalnet(wdir / "goalnet.pt"), True
    from toho_core.optim.grasp import default_rhand99
    return (ObjectSampler().eval(), GoalNet(rhand_ids=default_rhand99(body), sample_ids=body.sample_ids).eval(),
            False)


def one_run(k: int, sampler, goalnet, body, gobj, samples, betas, seed: int, cfg: RefineConfig) -> dict:
    """Stage times (ms) of one k-variant run."""
    st = {}
    t = time.perf_counter()
    task = torch.zeros(6)
    task[1] = 1.0                                                    # 'pass'
    t0 = torch.tensor([[0.0, 0.85, 0.0]])                            # scene frame: object on a table
    r0 = identity_rot6d(1)
    with torch.no_grad():
        cond = sampler.condition(task[None], betas[None], t0, r0)
        off, _ = sampler.sample(cond, k, seed)
        tf, rf = offsets_to_final(t0.expand(k, 3), r0.expand(k, 6), off)
    st["sampler_ms"] = 1000 * (time.perf_counter() - t)
    t = time.perf_counter()
    obj_t = torch.cat([t0.expand(k, 3), tf])                                   # (2k, 3)
    obj_r6 = torch.cat([r0.expand(k, 6), rf])
    obj_r = rot6d_to_matrix(obj_r6)
    with torch.no_grad():
        bps = object_bps(samples, obj_r)                                       # (2k, 1024)
    st["bps_ms"] = 1000 * (time.perf_counter() - t)
    t = time.perf_counter()
    b2 = betas[None].expand(2 * k, -1)
    raw, _ = goalnet.generate(b2, bps, obj_t, obj_r6, task[None].expand(2 * k, -1), seed=seed)
    st["goalnet_ms"] = 1000 * (time.perf_counter() - t)
    t = time.perf_counter()
    refine_grasps(body, b2, raw.pose, raw.transl, raw.rhand_offsets, gobj, obj_r, obj_t,
                  rhand99=goalnet.rhand_ids, cfg=cfg)
    st["refine_ms"] = 1000 * (time.perf_counter() - t)
    st["total_ms"] = sum(st.values())
    return st


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--weights", default=str(ROOT / "assets" / "weights"))
    ap.add_argument("--object", default="mug")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    t = time.perf_counter()
    body = BodyModel.load()
    setup = {"body_load_ms": 1000 * (time.perf_counter() - t)}
    t = time.perf_counter()
    sampler, goalnet, trained = _models(Path(a.weights), body)
    setup["models_load_ms"] = 1000 * (time.perf_counter() - t)
    mesh = make_object(a.object, seed=0).mesh
    t = time.perf_counter()
    gobj = GraspObject.from_mesh(mesh)
    samples = object_surface_samples(mesh)
    setup["object_setup_ms"] = 1000 * (time.perf_counter() - t)
    betas = torch.zeros(10)
    cfg = RefineConfig()
    out: dict = {}
    stage_ms: dict = {}
    for k in (1, 6):
        one_run(k, sampler, goalnet, body, gobj, samples, betas, 0, cfg)      # warm-up
        runs = [one_run(k, sampler, goalnet, body, gobj, samples, betas, s + 1, cfg) for s in range(a.runs)]
        out[f"k{k}_s"] = round(statistics.median(r["total_ms"] for r in runs) / 1000, 4)
        stage_ms[f"k{k}"] = {key: round(statistics.median(r[key] for r in runs), 2) for key in runs[0]}
        out[f"k{k}_runs_s"] = [round(r["total_ms"] / 1000, 4) for r in runs]
    res = {**out, "stage_ms": stage_ms, "setup_ms": {k: round(v, 1) for k, v in setup.items()},
           "target_k6_s": 1.5, "meets_target": out["k6_s"] < 1.5, "refine_steps": cfg.steps,
           "trained_weights": trained, "body": body.model_id(), "threads": a.threads, "runs": a.runs,
           "object": a.object, "machine": platform.node(), "cpus": os.cpu_count(),
           "load_avg_1m": round(os.getloadavg()[0], 2), "torch": torch.__version__,
           "date": datetime.datetime.now().isoformat(timespec="seconds")}
    emit(res, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark the quality suite: ``evaluate_take`` on a 300-frame take (target < 0.5 s on 2 cores).

``python bench/bench_quality.py [--json FILE] [--runs 9] [--threads 2] [--frames 300]``: the default
scene (drink, mug, 0.75 m table) generated with the bundled weights, rendered at 300 frames, then the
whole suite timed (median of --runs after one warm-up) with the object's SDF grid built (it is built
once per object and cached, as the pipeline does; its build time is reported apart), plus the share
of each part (the one skinning pass and each measure family) from one profiled run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from _report import cpu_model, emit


def parts(take, body, scene, sdf) -> dict[str, float]:
    """Seconds of each stage of one evaluate_take, run stage by stage."""
    from toho_core import quality as q
    from toho_core.quality.anatomy import anatomy
    from toho_core.quality.gait import gait
    from toho_core.quality.hand_object import hand_object
    from toho_core.quality.kinematics import take_kinematics
    from toho_core.quality.paper import paper_take
    from toho_core.quality.scene_contact import scene_contact
    from toho_core.quality.smoothness import smoothness
    from toho_core.quality.tasks import task_check
    out: dict[str, float] = {}

    def timed(name, fn):
        t = time.perf_counter()
        r = fn()
        out[name] = round(1000 * (time.perf_counter() - t), 1)
        return r
    with torch.no_grad():
        table = q._table(scene)
        k = timed("kinematics_ms", lambda: take_kinematics(take, body))
        rest = body.rest_joints(take.betas.reshape(1, -1))[0].double().numpy()
        timed("scene_contact_ms", lambda: scene_contact(k, table))
        timed("anatomy_ms", lambda: anatomy(k, rest))
        timed("smoothness_ms", lambda: smoothness(k))
        timed("gait_ms", lambda: gait(k))
        ho = timed("hand_object_ms", lambda: hand_object(k, sdf))
        timed("task_ms", lambda: task_check(k, table, left_touch_end=ho.get("left_touch_end")))
        timed("paper_ms", lambda: paper_take(k))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, default=None, help="also write the result here")
    ap.add_argument("--runs", type=int, default=9, help="timed runs (median; at least 5)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--weights")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    from toho_core.pipeline import Pipeline
    from toho_core.quality import evaluate_take
    from toho_core.scene import Scene
    pipe = Pipeline.load(a.weights)
    scene = Scene(task="drink")
    inter = pipe.generate(scene, 1, seed=0)[0]
    take = inter.render(n_frames=a.frames, with_contact=False)
    t = time.perf_counter()
    from toho_core.optim.grasp import GraspObject
    GraspObject.from_mesh(take.obj_mesh)
    sdf_s = time.perf_counter() - t
    sdf = inter.obj_sdf
    evaluate_take(take, pipe.body, scene, sdf)                      # warm-up
    times = []
    for _ in range(max(5, a.runs)):
        t = time.perf_counter()
        res = evaluate_take(take, pipe.body, scene, sdf)
        times.append(time.perf_counter() - t)
    out = {"suite_s_300": round(statistics.median(times), 4), "frames": take.n_frames,
           "runs_s": [round(x, 4) for x in times], "target_s": 0.5,
           "parts_ms": parts(take, pipe.body, scene, sdf),
           "sdf_build_once_s": round(sdf_s, 3), "headline_pass": res["headline"]["pass"],
           "torch_threads": torch.get_num_threads(), "torch": torch.__version__,
           "cpu_count": os.cpu_count(), "processor": cpu_model(), "body": pipe.body.name,
           "date": time.strftime("%Y-%m-%d %H:%M"), "loadavg_1min": round(os.getloadavg()[0], 2)}
    emit(out, a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())

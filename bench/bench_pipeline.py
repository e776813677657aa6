"""Benchmark: end-to-end `generate` for 1 and 6 variants at 120 frames, each stage's share, re-timing.

Prints JSON: generate_s {"1": s, "6": s} (median of --runs), stage_share (fractions of the 6-variant
run), retime_ms_512 (new timing curve, 512 frames, median; no network runs: the body and object
tracks, what a timing drag re-renders), retime_with_contact_ms_512 (the same plus the exact
per-frame hand-object contact and penetration, which the studio computes off the UI thread), and
the machine with its load average.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import torch
from _report import emit  # bench/ is the script's folder


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", help="also write the JSON here")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--weights")
    ap.add_argument("--task", default="drink", help="the scene's task (offhand: a handover, motion/handover.py)")
    ap.add_argument("--no-task-targets", dest="task_targets", action="store_false",
                    help="without the task targets (optim/task_target.py), to measure their cost")
    ap.add_argument("--no-way-in", dest="way_in", action="store_false",
                    help="without the way-in clean-up (motion/way_in.py), to measure its cost")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    from toho_core.motion.timing import TimingCurve
    from toho_core.pipeline import Pipeline
    from toho_core.scene import Scene
    pipe = Pipeline.load(a.weights)
    pipe.task_targets = a.task_targets
    pipe.way_in = a.way_in
    scene = Scene(task=a.task)
    scene.object.position = (0.0, 0.80, 0.0)
    pipe.generate(scene, 1, seed=0)                      # warm-up: object cache, allocator
    out: dict = {"task_targets": a.task_targets, "way_in": a.way_in, "generate_s": {},
                 "machine": f"{platform.node()} {platform.machine()} "
                 f"{os.cpu_count()} cpus, torch {torch.__version__}, {a.threads} threads",
                 "date": time.strftime("%Y-%m-%d"), "body": pipe.body.name, "runs": a.runs, "task": a.task}
    stage_tot: dict[str, float] = {}
    for k in (1, 6):
        times = []
        for r in range(a.runs):
            t = time.perf_counter()
            inters = pipe.generate(scene, k, seed=100 + r)
            takes = [i.render(120) for i in inters]
            times.append(time.perf_counter() - t)
            if k == 6:
                for key, v in inters[0].stage_s.items():
                    stage_tot[key] = stage_tot.get(key, 0.0) + v
        out["generate_s"][str(k)] = round(statistics.median(times), 4)
    total = stage_tot.pop("total_s")
    out["stage_share"] = {k.removesuffix("_s"): round(v / total, 3) for k, v in stage_tot.items()}
    inter = pipe.generate(scene, 1, seed=7)[0]
    curve = TimingCurve.preset("ease-in-out")
    for key, contact in (("retime_ms_512", False), ("retime_with_contact_ms_512", True)):
        rt = []
        for _ in range(max(10, 4 * a.runs)):
            curve.move_point(1, curve.points[1][0], min(0.99, curve.points[1][1] + 1e-4))  # a drag
            t = time.perf_counter()
            inter.render(512, curve, with_contact=contact)
            rt.append(time.perf_counter() - t)
        out[key] = round(1000 * statistics.median(rt), 2)
    out["takes_frames"] = takes[0].n_frames
    out["load_avg_end"] = os.getloadavg()
    emit(out, a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: what variant plans cost in a scene file, and how fast a saved scene opens.

A scene with 8 generated variants is saved twice, with and without plans. Prints JSON: file
sizes (bytes) and the plans' share (target: 8 plans add < 200 kB); open_first_frame_s = read and
validate the file, rebuild the current variant from its plan (hypernetwork, foot plan, contact
hold) and render its take at the scene's frame count, which is what the studio needs to show the
first frame (target < 1 s on 2 cores; the pipeline is loaded, as in a running studio);
open_all_s = the same for all 8 variants; regenerate_all_s = generating the 8 from their seeds
instead (what a version-1 file costs). Medians of --runs, with the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import torch
from _report import cpu_model, emit  # bench/ is the script's folder


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", help="also write the JSON here")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--variants", type=int, default=8)
    a = ap.parse_args()
    from toho_core import scenefile as sf
    from toho_core.motion.timing import TimingCurve
    from toho_core.pipeline import Pipeline
    from toho_core.scene import Scene
    from toho_core.variant import Variant
    pipe = Pipeline.load()
    scene = Scene(task="drink")
    vs = pipe.sample_variants(scene, a.variants, 0)
    t = time.perf_counter()
    inters = pipe.generate_variants(scene, vs)
    first_generate_s = time.perf_counter() - t
    for i, (v, inter) in enumerate(zip(vs, inters)):
        v.uid, v.name, v.plan = f"v{i}", f"Variant {i + 1}", inter.plan
    timing, n_frames = TimingCurve.preset("ease-in-out"), 120
    kw = dict(timing=timing, n_frames=n_frames, body=pipe.body.model_id(), current="v0",
              fingerprints={v.uid: sf.take_fingerprint(i.render(n_frames, timing, with_contact=False))
                            for v, i in zip(vs, inters)})
    folder = Path(tempfile.mkdtemp())
    with_plans, without = folder / "with.toho.json", folder / "without.toho.json"
    with_plans.write_text(json.dumps(sf.scene_file_dict(scene, vs, **kw)))
    without.write_text(json.dumps(sf.scene_file_dict(scene, [v.without_plan() for v in vs], **kw)))
    size_with, size_without = with_plans.stat().st_size, without.stat().st_size

    def open_scene(k: int | None) -> float:
        t = time.perf_counter()
        state = sf.read_document_file(with_plans)
        s = Scene.from_dict(state["scene"])
        picked = [Variant.from_dict(d) for d in state["variants"]][:k]
        for inter in pipe.generate_variants(s, picked):
            inter.render(state["n_frames"], TimingCurve.from_dict(state["timing"]), with_contact=False)
        return time.perf_counter() - t

    def regenerate() -> float:
        t = time.perf_counter()
        for inter in pipe.generate_variants(scene, [v.without_plan() for v in vs]):
            inter.render(n_frames, timing, with_contact=False)
        return time.perf_counter() - t

    open_scene(1)                                                   # warm-up
    res = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "machine": f"{platform.node()} {platform.machine()} {cpu_model()}, "
                   f"{os.cpu_count()} cpus, torch {torch.__version__}",
        "load_avg_1m": round(os.getloadavg()[0], 2), "runs": a.runs, "variants": a.variants,
        "file_bytes_with_plans": size_with, "file_bytes_without_plans": size_without,
        "plans_bytes": size_with - size_without,
        "plan_bytes_per_variant": round((size_with - size_without) / a.variants),
        "open_first_frame_s": round(statistics.median(open_scene(1) for _ in range(a.runs)), 4),
        "open_all_s": round(statistics.median(open_scene(None) for _ in range(a.runs)), 4),
        "regenerate_all_s": round(statistics.median(regenerate() for _ in range(a.runs)), 4),
        "first_generate_s": round(first_generate_s, 4),
    }
    res["targets"] = {"plans_bytes < 200 kB": res["plans_bytes"] < 200_000,
                      "open_first_frame_s < 1": res["open_first_frame_s"] < 1.0}
    emit(res, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Preview-video benchmark (``toho render``): seconds to film a 300-frame take to an MP4 at the
default size (960x540, side camera), median of 3 runs; target < 60 s on 2 cores.

The take is a drink generated with the bundled weights on the default body (what users film); the
generation is not timed. Without the weights, the procedural demo take (``make_demo_take``) on the
same body; the JSON says which. Each run is ``app.video.render_video`` end to end: the off-screen
window, skinning, drawing (software OpenGL here), H.264 encoding, the atomic rename.

    python bench/bench_render.py --json bench_render.json [--frames 300] [--runs 3] [--camera side]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch

from bench._report import cpu_model, emit


def _take(frames: int):
    """(take, body, what it is): a generated drink, else the demo take."""
    from toho_core.paths import asset
    from toho_core.pipeline import Pipeline
    from toho_core.scene import Scene
    if all((asset("weights") / f).is_file() for f in ("sampler.pt", "goalnet.pt", "inbetween.pt")):
        pipe = Pipeline.load()
        inter = pipe.generate(Scene(task="drink"), k_variants=1, seed=1)[0]
        return inter.render(n_frames=frames, fps=30.0), pipe.body, "drink, bundled weights"
    from toho_core.body import BodyModel
    from toho_core.export.demo import make_demo_take
    return make_demo_take(n_frames=frames, fps=30.0, name="bench"), BodyModel.load(), "demo take"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--camera", default="side")
    ap.add_argument("--target-s", type=float, default=60.0)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)   # as the studio's video process
    from app.video import DEFAULT_SIZE, VideoOptions, render_video, require_renderer
    require_renderer()
    take, body, what = _take(a.frames)
    opts = VideoOptions(a.camera, DEFAULT_SIZE["mp4"])
    res: dict = {"take": what, "frames": take.n_frames, "fps": take.fps, "camera": a.camera,
                 "size": list(opts.size or ()), "vertices": int(body.num_vertices), "runs": a.runs,
                 "cpu": cpu_model(), "cpu_count": os.cpu_count(), "python": platform.python_version(),
                 "load_avg_before": [round(x, 2) for x in os.getloadavg()]}
    with tempfile.TemporaryDirectory(prefix="toho-bench-render-") as d:
        out = Path(d) / "bench.mp4"
        render_video([take], out, body, VideoOptions(a.camera, (64, 48)))   # warm-up: imports, GL
        times = []
        for _ in range(a.runs):
            t = time.perf_counter()
            render_video([take], out, body, opts)
            times.append(time.perf_counter() - t)
        res["file_bytes"] = out.stat().st_size
    med = statistics.median(times)
    res.update({"times_s": [round(t, 2) for t in times], "median_s": round(med, 2),
                "frames_per_s": round(take.n_frames / med, 1), "target_s": a.target_s,
                "meets_target": med < a.target_s,
                "load_avg_after": [round(x, 2) for x in os.getloadavg()]})
    emit(res, a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())

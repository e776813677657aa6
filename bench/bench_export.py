"""Export benchmark: time to export a 300-frame take to each format (median of several runs), and
the file sizes. Uses the real default body (assets/body/default_body.npz) when it exists, else the
fixture body; the JSON says which.

    python bench/bench_export.py --json bench_export.json [--frames 300] [--runs 5]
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

from toho_core.body import BodyModel, load_body_npz, make_fixture_body
from toho_core.body.data import default_body_path
from toho_core.export import FORMATS, export_take
from toho_core.export.demo import make_demo_take


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads (exports are many small tensor ops: 1 is fastest on a busy box)")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    path = default_body_path()
    if path.exists():
        body, which = BodyModel(load_body_npz(path)), f"default ({path.name})"
    else:
        body, which = BodyModel(make_fixture_body()), "fixture (default body missing)"
    take = make_demo_take(n_frames=a.frames, fps=30.0, name="bench")
    res: dict = {"body": which, "vertices": body.num_vertices, "faces": int(len(body.faces)),
                 "frames": a.frames, "fps": 30.0, "runs": a.runs, "torch_threads": a.threads,
                 "cpu": platform.processor() or platform.machine(), "cpu_count": os.cpu_count(),
                 "python": platform.python_version(),
                 "load_avg_before": [round(x, 2) for x in os.getloadavg()],
                 "formats": {}}
    with tempfile.TemporaryDirectory(prefix="toho-bench-export-") as d:
        for fmt in FORMATS:
            out = Path(d) / f"bench.{fmt}"
            export_take(take, out, body=body)                 # warm-up (imports, caches)
            times = []
            for _ in range(a.runs):
                t = time.perf_counter()
                export_take(take, out, body=body)
                times.append(time.perf_counter() - t)
            res["formats"][fmt] = {"median_s": round(statistics.median(times), 4),
                                   "min_s": round(min(times), 4), "bytes": out.stat().st_size}
            print(f"{fmt:>5}: {1000 * statistics.median(times):8.1f} ms  {out.stat().st_size / 1e6:7.2f} MB")
    res["load_avg_after"] = [round(x, 2) for x in os.getloadavg()]
    print(f"body: {which}, {body.num_vertices} vertices, {a.frames} frames, "
          f"load average {res['load_avg_after'][0]}")
    if a.json:
        from toho_core.io_utils import atomic_write_json
        atomic_write_json(a.json, res)
    return 0


if __name__ == "__main__":
    sys.exit(main())

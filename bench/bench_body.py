"""Benchmark the body layer: forward of 64 frames (all vertices) and the markers-only fast path.

``python bench/bench_body.py [--json FILE] [--body NPZ] [--threads 2] [--runs 9]``. A benchmark, not a
test: it prints (and optionally writes) the medians; the target is forward_64_ms < 200 on 2 cores.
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

from _report import cpu_model, emit

from toho_core.body import BodyModel, load_body_npz
from toho_core.body.data import load_default_body
from toho_core.geometry.rotations import axis_angle_to_rot6d


def _median_ms(fn, runs: int) -> tuple[float, list[float]]:
    fn()  # warm-up (allocations, kernels)
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        times.append(1000.0 * (time.perf_counter() - t))
    return statistics.median(times), times


def bench(body: BodyModel, frames: int = 64, runs: int = 9) -> dict:
    g = torch.Generator().manual_seed(0)
    betas = torch.randn(frames, 10, generator=g)
    pose = axis_angle_to_rot6d(0.3 * torch.randn(frames, 55, 3, generator=g))
    transl = torch.randn(frames, 3, generator=g)
    with torch.no_grad():
        fwd, fwd_all = _median_ms(lambda: body(betas, pose, transl), runs)
        mk, mk_all = _median_ms(lambda: body.markers(betas, pose, transl), runs)
    return {
        "forward_64_ms": round(fwd, 2), "markers_64_ms": round(mk, 2),
        "vertices": body.num_vertices, "frames": frames, "runs": runs,
        "forward_runs_ms": [round(t, 2) for t in fwd_all],
        "markers_runs_ms": [round(t, 2) for t in mk_all],
        "body": body.name, "torch_threads": torch.get_num_threads(), "torch": torch.__version__,
        "cpu_count": os.cpu_count(), "machine": platform.machine(),
        "processor": cpu_model(), "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "loadavg_1min": round(os.getloadavg()[0], 2),  # other work on the machine skews timings
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, default=None, help="also write the result here")
    ap.add_argument("--body", type=Path, default=None, help="body npz (default: the bundled body)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--runs", type=int, default=9, help="timed runs (median; at least 7)")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    body = BodyModel(load_body_npz(a.body) if a.body else load_default_body())
    res = bench(body, runs=max(7, a.runs))
    emit(res, a.json)


if __name__ == "__main__":
    main()

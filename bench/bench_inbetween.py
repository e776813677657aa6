"""Benchmark of the stage-3 inbetweener's inference split: ``encode`` once, ``query`` at any tau.

    python bench/bench_inbetween.py --json runs/bench_inbetween.json [--threads 2] [--repeats 200]

Medians of many runs (after warm-up), torch limited to ``--threads`` intra-op threads (2: the
target machine). ``matmul_bound_ratio_512``: the 512-frame query time divided by the time of one
dense float32 matmul with the same FLOPs, (512 x K) @ (K x K), the two timed alternately (median
of the pair ratios) -- how far the query is from what the hardware does at best with this much
arithmetic (1.0 = no overhead at all).
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _report import emit

from toho_core.geometry.rotations import axis_angle_to_rot6d
from toho_core.models.inbetween import InbetweenINR, load_inbetween
from toho_core.paths import asset

FRAMES = (64, 256, 512, 1024)


P10: dict[str, float] = {}


def median_ms(fn, repeats: int, warmup: int = 10, key: str | None = None) -> float:
    """Median wall time (ms); the 10th percentile goes to ``P10[key]`` (on a shared machine the
    median carries the other tenants' load, the p10 is close to what a quiet machine does)."""
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    if key is not None:
        P10[key] = round(sorted(ts)[len(ts) // 10] * 1e3, 4)
    return statistics.median(ts) * 1e3


def paired_ms(fa, fb, repeats: int, warmup: int = 10) -> tuple[float, float, float]:
    """Medians of fa and fb timed alternately (same load conditions for both) and the median of
    their per-pair ratio."""
    for _ in range(warmup):
        fa(), fb()
    ta, tb = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        fa()
        t1 = time.perf_counter()
        fb()
        ta.append(t1 - t)
        tb.append(time.perf_counter() - t1)
    ratio = statistics.median(a / b for a, b in zip(ta, tb))
    return statistics.median(ta) * 1e3, statistics.median(tb) * 1e3, ratio


def query_flops(model: InbetweenINR, n: int, variants: int = 1) -> int:
    """Multiply-adds x 2 of one query: the matmul chain plus the 4-term tau basis."""
    per = sum(a * b for a, b in zip(model.dims[:-1], model.dims[1:])) + 4 * model.dims[-1]
    return 2 * per * n * variants


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--weights", help="inbetween.pt (default: the bundled one, else a fresh model)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    path = Path(args.weights) if args.weights else asset("weights", "inbetween.pt")
    if path.exists():
        model, source = load_inbetween(path), str(path)
    else:
        model, source = InbetweenINR().eval(), "untrained default config (same cost)"
    g = torch.Generator().manual_seed(0)
    th1 = axis_angle_to_rot6d(torch.randn(6, 55, 3, generator=g) * 0.3)
    thT = axis_angle_to_rot6d(torch.randn(6, 55, 3, generator=g) * 0.3)
    dt = torch.randn(6, 3, generator=g)
    res: dict = {"query_ms": {}, "query_ms_6_variants": {}, "encode_ms": {}}
    with torch.inference_mode():
        w6 = model.encode(th1, thT, dt)
        w1 = w6.select(0)
        for b in ("1", "6"):
            res["encode_ms"][b] = round(median_ms(lambda b=int(b): model.encode(th1[:b], thT[:b], dt[:b]),
                                                  max(20, args.repeats // 4), key=f"encode_{b}"), 4)
        for n in FRAMES:
            tau = torch.linspace(0, 1, n)
            reps = args.repeats if n <= 512 else max(50, args.repeats // 2)
            res["query_ms"][str(n)] = round(median_ms(lambda tau=tau: model.query(w1, tau), reps,
                                                      key=f"query_{n}"), 4)
            res["query_ms_6_variants"][str(n)] = round(median_ms(lambda tau=tau: model.query(w6, tau),
                                                                 max(30, reps // 3), key=f"query6_{n}"), 4)
        flops = query_flops(model, 512)
        k = int(round(math.sqrt(flops / (2 * 512))))
        a, bm = torch.randn(512, k), torch.randn(k, k)
        tau512 = torch.linspace(0, 1, 512)
        q512, mm, ratio = paired_ms(lambda: model.query(w1, tau512), lambda: a @ bm, args.repeats)
        median_ms(lambda: a @ bm, args.repeats, key="dense_matmul_512")
    # query and matmul timed alternately, so both see the same load: median of the pair ratios
    res["matmul_bound_ratio_512"] = round(ratio, 3)
    res["meta"] = {
        "dense_matmul_ms_512": round(mm, 4), "query_ms_512_paired": round(q512, 4),
        "dense_matmul_shape": [512, k, k],
        "p10_ms": dict(P10),
        "matmul_bound_ratio_512_p10": round(P10["query_512"] / P10["dense_matmul_512"], 3),
        "query_gflop_512": round(flops / 1e9, 4),
        "query_gflops_512": round(flops / res["query_ms"]["512"] / 1e6, 1),
        "inr_dims": model.dims, "parameters": model.num_parameters(), "weights": source,
        "threads": args.threads, "repeats": args.repeats,
        "load_avg_1m": round(os.getloadavg()[0], 2),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, torch {torch.__version__}",
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
    }
    emit(res, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

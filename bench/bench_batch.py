"""Benchmark: `toho batch` throughput on a 24-take grid, for 1 and 2 local workers and Ray (2 CPUs).

Prints JSON: takes_per_min per engine (wall clock from start to summary, pipeline loads included),
steady_s_per_take (from the first finished take to the last, divided by the takes in between: what
a long batch costs per take once the workers are up), the scaling ratio 2 workers / 1 worker, the
overhead of Ray vs 2 local workers (whole run and steady state), and each worker's peak RSS. Every
engine writes the same bytes (checked here too). --runs repeats each engine; medians are reported.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from _report import cpu_model, emit  # bench/ is the script's folder

GRID = {"tasks": ["lift", "pass", "offhand", "drink", "pour", "inspect"],
        "objects": ["mug", "bottle", "wineglass", "box"], "seeds": [0], "variants": 1,
        "frames": 60, "formats": ["glb"]}


def files(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for d in sorted(out.iterdir()) if d.is_dir()
            for p in sorted(d.iterdir())}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", help="also write the JSON here")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--no-ray", action="store_true")
    a = ap.parse_args()
    from toho_core.batch import expand_grid, run_batch
    specs = expand_grid(GRID)
    tmp = Path(tempfile.mkdtemp(prefix="bench-batch-"))
    engines = [("local_1", 1, None), ("local_2", 2, None)] + ([] if a.no_ray else [("ray_2", 2, "local")])
    res: dict = {"date": time.strftime("%Y-%m-%d %H:%M"), "takes": len(specs), "runs": a.runs,
                 "machine": f"{cpu_model()}, {os.cpu_count()} cpus", "engines": {}}
    ref = None
    for name, workers, ray in engines:
        walls, steadies, rss = [], [], []
        for r in range(a.runs):
            out = tmp / f"{name}-{r}"
            finished: list[float] = []
            t0 = time.perf_counter()
            s = run_batch(specs, out, workers=workers, ray=ray, progress=False, sheet=0,
                          on_row=lambda row, finished=finished: finished.append(time.perf_counter()))
            walls.append(time.perf_counter() - t0)
            steadies.append((finished[-1] - finished[0]) / max(len(finished) - 1, 1))
            assert s["ok"] == len(specs), s
            got = files(out)
            ref = ref or got
            assert got == ref, f"{name} wrote other bytes"
            by_worker: dict[int, float] = {}
            for row in s["rows"]:
                by_worker[row["worker"]] = max(by_worker.get(row["worker"], 0.0), row["worker_peak_rss_mb"])
            rss.append(sorted(by_worker.values()))
            shutil.rmtree(out)
        wall = statistics.median(walls)
        res["engines"][name] = {"workers": workers, "wall_s": round(wall, 2),
                                "takes_per_min": round(60 * len(specs) / wall, 1),
                                "steady_s_per_take": round(statistics.median(steadies), 3),
                                "worker_peak_rss_mb": rss[-1]}
    e = res["engines"]
    res["scaling_2_over_1"] = round(e["local_2"]["takes_per_min"] / e["local_1"]["takes_per_min"], 3)
    res["steady_scaling_2_over_1"] = round(e["local_1"]["steady_s_per_take"] / e["local_2"]["steady_s_per_take"], 3)
    if "ray_2" in e:
        res["ray_overhead_whole_run"] = round(e["ray_2"]["wall_s"] / e["local_2"]["wall_s"] - 1, 3)
        res["ray_overhead_per_take"] = round(e["ray_2"]["steady_s_per_take"] / e["local_2"]["steady_s_per_take"] - 1, 3)
    res["load_avg_end"] = [round(x, 2) for x in os.getloadavg()]
    emit(res, a.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

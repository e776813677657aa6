"""Benchmark: `toho batch` throughput on a 24-take grid, for 1 and 2 local workers and Ray (2 CPUs).

Every run of every engine is a fresh Python process (as a `toho batch` call is), so no engine
starts with caches another run warmed. Prints JSON: takes_per_min per engine (wall clock of
``run_batch`` from start to summary: pipeline load and worker start included, interpreter start not),
steady_s_per_take (over the second half of the takes, from the middle one finishing to the last: what
a long batch costs per take once the workers are up), the scaling ratio 2 workers / 1 worker, the
overhead of Ray vs 2 local workers (whole run and steady state), and each worker's peak RSS. Every
engine writes the same bytes (checked here too). --runs repeats each engine; medians are reported.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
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


def one_run(workers: int, ray: str | None, out: str, seeds: int = 1) -> dict:
    """One engine run in this (fresh) process: wall, finish times of the takes, summary rows."""
    from toho_core.batch import expand_grid, run_batch
    GRID["seeds"] = list(range(seeds))
    finished: list[float] = []
    t0 = time.perf_counter()
    s = run_batch(expand_grid(GRID), out, workers=workers, ray=ray, progress=False, sheet=0,
                  on_row=lambda row: finished.append(time.perf_counter()))
    return {"wall": time.perf_counter() - t0, "finished": finished, "ok": s["ok"], "rows": s["rows"]}


def run_fresh(workers: int, ray: str | None, out: Path, seeds: int = 1) -> dict:
    here = str(Path(__file__).parent)
    code = (f"import json, sys; sys.path.insert(0, {here!r}); from bench_batch import one_run; "
            f"print('RESULT ' + json.dumps(one_run({workers}, {ray!r}, {str(out)!r}, {seeds})))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", help="also write the JSON here")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--no-ray", action="store_true")
    ap.add_argument("--seeds", type=int, default=1, help="seeds per task x object: 24 takes each")
    a = ap.parse_args()
    GRID["seeds"] = list(range(a.seeds))
    from toho_core.batch import expand_grid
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
            s = run_fresh(workers, ray, out, a.seeds)
            finished = s["finished"]
            walls.append(s["wall"])
            h = len(finished) // 2        # the second half: every worker up and warm
            steadies.append((finished[-1] - finished[h]) / max(len(finished) - 1 - h, 1))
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

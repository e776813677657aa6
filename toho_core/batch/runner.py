"""Run a batch: takes in this process, in N local worker processes, or as Ray actors.

Each worker loads the pipeline once and makes whole takes (``take.run_take``); the driver shows a
progress bar (rate, ETA), writes ``summary.json``/``summary.csv`` (one row per take, in spec order)
and a contact sheet of the first takes. A take's files depend only on its spec (the pipeline's
variants are batch invariant and single-threaded), so 1 worker, N workers and Ray write the same
bytes. ``resume`` skips take folders that exist (they are complete by construction).
"""

from __future__ import annotations

import csv
import gc
import io
import json
import multiprocessing as mp
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from ..errors import InputError
from .spec import TakeSpec
from .take import REPORT, THUMB, base_row, clean_partials, is_complete, run_take, summary_fields, take_dir

_PIPE: Any = None                      # the worker process's pipeline (loaded once)
CSV_FIELDS = ("index", "id", "status", "error", "task", "object", "seed", "variants", "frames",
              "contact_ratio_min", "penetration_max_m", "skating_ratio_max", "time_s", "files")


def load_pipeline(weights: str | None, smplx_dir: str | None):
    import torch

    from ..pipeline import Pipeline
    torch.set_num_threads(1)              # one core per worker; generation is single-threaded anyway
    return Pipeline.load(weights, smplx_dir)


def one_core():
    """numpy's BLAS on one thread (a context; also called for good in each worker process). A
    worker is one core: a second BLAS thread per worker oversubscribes the machine, and a
    threaded BLAS sum rounds by its thread count, which must not reach a take's bytes."""
    from threadpoolctl import threadpool_limits
    return threadpool_limits(limits=1, user_api="blas")


def _init(weights: str | None, smplx_dir: str | None) -> None:
    global _PIPE
    one_core()
    _PIPE = load_pipeline(weights, smplx_dir)


def _init_forked() -> None:
    """A forked worker inherits the driver's loaded pipeline; it only pins itself to one core."""
    import torch
    torch.set_num_threads(1)
    one_core()


def object_keys(todo: list[TakeSpec]) -> list[tuple[str, int, str]]:
    """The distinct objects (source, seed, units) of the takes, in first-use order."""
    from ..scene import Scene
    keys: dict[tuple[str, int, str], None] = {}
    for s in todo:
        if not s.error and s.scene:
            o = Scene.from_dict(s.scene).object
            keys.setdefault((o.source, o.seed, o.units), None)
    return list(keys)


def warm(pipe, objects: list[tuple[str, int, str]]) -> None:
    """Build what every worker would otherwise build for itself on its first takes: each object's
    mesh, SDF grid and BPS samples (``object_keys``), and the quality suite's vertex sets of the
    body (~0.5 s an object, ~0.9 s the body). Caches only: a take's bytes do not change."""
    from ..quality.kinematics import body_index
    body_index(pipe.body)
    for source, seed, units in objects:
        try:
            pipe.objects.get(source, seed, units)
        except Exception:  # noqa: BLE001 - a bad object fails its own take, with its error
            pass


def _work(args: tuple[dict, str]) -> dict:
    spec_d, out = args
    return run_take(_PIPE, TakeSpec(**spec_d), Path(out))


def _local(todo: list[TakeSpec], out: Path, workers: int, weights, smplx_dir) -> Iterator[dict]:
    global _PIPE
    if not todo:
        return
    if workers <= 1:
        pipe = load_pipeline(weights, smplx_dir)
        with one_core():
            for s in todo:
                yield run_take(pipe, s, out)
        return
    if "fork" in mp.get_all_start_methods():
        # Load once here and fork: workers share the weights copy-on-write and start in
        # milliseconds (a spawned worker re-imports torch and reloads the pipeline: ~5 s each on
        # 2 cores, a third of a 24-take batch). The driver also makes the first take itself, so
        # every lazy first-use cost (imports, allocator, object caches) is paid once, before the
        # fork, and not once per worker. Each worker then runs torch on one thread
        # (_init_forked), so it never needs an OpenMP thread team, which a fork does not carry.
        _PIPE = load_pipeline(weights, smplx_dir)
        warm(_PIPE, object_keys(todo))
        with one_core():
            yield run_take(_PIPE, todo[0], out)
        rest = [(s.to_dict(), str(out)) for s in todo[1:]]
        try:
            if rest:
                gc.freeze()   # the collector would touch (and so copy) every inherited object page
                with mp.get_context("fork").Pool(min(workers, len(rest)), initializer=_init_forked) as pool:
                    yield from pool.imap_unordered(_work, rest, chunksize=1)
        finally:
            gc.unfreeze()
            _PIPE = None
        return
    jobs = [(s.to_dict(), str(out)) for s in todo]
    # macOS/Windows: no fork; each worker loads the pipeline
    with mp.get_context("spawn").Pool(workers, initializer=_init, initargs=(weights, smplx_dir)) as pool:
        yield from pool.imap_unordered(_work, jobs, chunksize=1)


def run_batch(specs: list[TakeSpec], out: str | Path, workers: int = 1, ray: str | None = None,
              resume: bool = False, weights: str | None = None, smplx_dir: str | None = None,
              sheet: int = 16, progress: bool = True,
              on_row: Callable[[dict], None] | None = None) -> dict:
    """Make every take of ``specs`` under ``out``; returns the summary (also written there).

    ``ray``: None (local processes), "auto" or an address ("HOST:PORT", "ray://..."), or "local" to
    start a Ray runtime in this process (``workers`` CPUs)."""
    out = Path(out)
    if workers < 1 or workers > 256:
        raise InputError(f"--workers must be 1..256, got {workers}")
    out.mkdir(parents=True, exist_ok=True)
    clean_partials(out)
    done = [s for s in specs if not s.error and is_complete(out, s)]
    if done and not resume:
        raise InputError(f"'{out}' already holds {len(done)} of these takes; add --resume to finish "
                         "the batch, or write to another --out")
    done_ids = {s.id for s in done}
    todo = [s for s in specs if s.id not in done_ids]
    rows: dict[int, dict] = {}
    for s in done:
        rows[s.index] = _resumed_row(out, s)
    t0 = time.perf_counter()
    bar = _bar(len(specs), len(done), progress)
    if ray is not None:
        from .ray_backend import run_ray
        results = run_ray(todo, out, ray, workers, weights, smplx_dir)
    else:
        results = _local(todo, out, workers, weights, smplx_dir)
    for row in results:
        rows[row["index"]] = row
        if on_row is not None:
            on_row(row)
        if bar is not None:
            bar.set_postfix_str(f"{row['id']} {row['status']}", refresh=False)
            bar.update(1)
    if bar is not None:
        bar.close()
    ordered = [rows[s.index] for s in specs]
    ok = [r for r in ordered if r["status"] == "ok"]
    summary = {"takes": len(ordered), "ok": len(ok), "failed": len(ordered) - len(ok),
               "resumed": len(done), "workers": workers, "engine": "ray" if ray is not None else "local",
               "wall_s": round(time.perf_counter() - t0, 3), "rows": ordered}
    _write_summary(out, summary)
    if sheet > 0 and ok:
        from .sheet import contact_sheet
        contact_sheet([out / r["id"] / THUMB for r in ok[:sheet]], out / "contact_sheet.png")
    return summary


def _resumed_row(out: Path, s: TakeSpec) -> dict:
    report = json.loads((take_dir(out, s) / REPORT).read_text())
    return {**base_row(s), **summary_fields(report), "status": "ok", "resumed": True}


def _bar(total: int, initial: int, show: bool):
    if not show:
        return None
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, unit="take", dynamic_ncols=True, desc="toho batch")


def _write_summary(out: Path, summary: dict) -> None:
    from ..io_utils import atomic_write_json, atomic_write_text
    atomic_write_json(out / "summary.json", summary)
    buf = io.StringIO()
    extra = sorted({k for r in summary["rows"] for k in r} - set(CSV_FIELDS) - {"resumed"})
    w = csv.DictWriter(buf, fieldnames=list(CSV_FIELDS) + extra, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in summary["rows"]:
        w.writerow({**r, "files": " ".join(r.get("files") or [])})
    atomic_write_text(out / "summary.csv", buf.getvalue())


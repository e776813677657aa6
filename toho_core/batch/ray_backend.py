"""The same takes as Ray actors: one pipeline per actor, results streamed back through the object store.

Imported only for ``toho batch --ray`` (``pip install toho-studio[cluster]``): nothing else in the
core imports Ray. Each actor makes a take in its own scratch folder and returns the files' bytes,
so workers need no shared filesystem with the driver; the driver writes them with the same
all-or-nothing rename as local workers, so the output layout and ``--resume`` are the same.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from ..errors import InputError
from .spec import TakeSpec
from .take import PARTIAL, run_take, take_dir


def _ray():
    try:
        import ray
    except ImportError:
        raise InputError("--ray needs Ray: pip install 'toho-studio[cluster]' (or pip install ray)") from None
    return ray


class _TakeMaker:
    """Actor body: loads the pipeline once, makes takes into a scratch folder, returns bytes."""

    def __init__(self, weights: str | None, smplx_dir: str | None,
                 objects: list[tuple[str, int, str]]) -> None:
        from .runner import load_pipeline, one_core, warm
        one_core()
        self.pipe = load_pipeline(weights, smplx_dir)
        warm(self.pipe, objects)   # as local workers get from their fork
        self.scratch = Path(tempfile.mkdtemp(prefix="toho-ray-"))

    def make(self, spec_d: dict) -> tuple[dict, dict[str, bytes]]:
        spec = TakeSpec(**spec_d)
        row = run_take(self.pipe, spec, self.scratch)
        files: dict[str, bytes] = {}
        folder = take_dir(self.scratch, spec)
        if row["status"] == "ok":
            files = {p.name: p.read_bytes() for p in sorted(folder.iterdir())}
        shutil.rmtree(folder, ignore_errors=True)
        return row, files


def _write(out: Path, spec_id: str, files: dict[str, bytes]) -> None:
    partial = out / f"{PARTIAL}{spec_id}-ray"
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    for name, data in files.items():
        (partial / name).write_bytes(data)
    os.replace(partial, out / spec_id)


def run_ray(todo: list[TakeSpec], out: Path, address: str, workers: int, weights: str | None,
            smplx_dir: str | None) -> Iterator[dict]:
    """Rows of ``todo`` as their actors finish (``address``: "local", "auto" or a Ray address)."""
    ray = _ray()
    started = False
    if not ray.is_initialized():
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
    try:
        n = max(1, min(workers, len(todo)))
        maker = ray.remote(num_cpus=1)(_TakeMaker)
        from .runner import object_keys
        objects = object_keys(todo)
        actors = [maker.remote(weights, smplx_dir, objects) for _ in range(n)]
        from ray.util import ActorPool
        pool = ActorPool(actors)
        for row, files in pool.map_unordered(lambda a, s: a.make.remote(s.to_dict()), todo):
            if row["status"] == "ok":
                _write(out, row["id"], files)
            yield row
    finally:
        if started:
            ray.shutdown()

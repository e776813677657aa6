"""One take of a batch: generate its variants, write its files, plan and report, all or nothing.

Everything is made in a hidden ``.partial-<id>-<pid>`` folder and renamed to ``<id>`` at the end:
a take folder exists only when all its files do, so ``--resume`` trusts any take folder it finds
and a killed batch leaves only ``.partial-*`` folders, which the next run removes. Nothing in a
take's files depends on the worker, the worker count or the time (same seed -> same bytes).
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path
from typing import Any

from ..errors import user_message
from .spec import TakeSpec

PARTIAL = ".partial-"
REPORT = "report.json"
PLAN = "scene.toho.json"
THUMB = "thumb.png"


def take_dir(out: Path, spec: TakeSpec) -> Path:
    return out / spec.id


def is_complete(out: Path, spec: TakeSpec) -> bool:
    return (take_dir(out, spec) / REPORT).is_file()


def clean_partials(out: Path) -> int:
    """Remove what killed runs left behind; returns how many folders went."""
    n = 0
    for p in out.glob(PARTIAL + "*"):
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
            n += 1
    return n


def export_files(takes: list, folder: Path, spec: TakeSpec, body) -> list[str]:
    """Write ``take.<fmt>`` for each of the spec's formats; the names written. ``root_motion``
    reaches the formats that carry a root bone (glb/gltf/fbx); bvh/npz keep the SMPL-X root."""
    from ..export import export_take
    from .spec import ROOT_MOTION_FORMATS
    files = []
    for fmt in spec.formats:
        opts: dict[str, Any] = {"root_motion": True} if spec.root_motion and fmt in ROOT_MOTION_FORMATS else {}
        files += [p.name for p in export_take(takes, folder / f"take.{fmt}", body=body, **opts)]
    return files


def make_take(pipe, spec: TakeSpec, folder: Path) -> dict:
    """Generate ``spec`` and write its files into ``folder``; returns the take's report."""
    from ..io_utils import atomic_write_json
    from ..motion.timing import TimingCurve
    from ..scene import Scene
    from ..scenefile import scene_file_dict, take_fingerprint, write_scene_file
    scene = Scene.from_dict(spec.scene)
    inters = pipe.generate(scene, spec.variants, spec.seed)
    takes = [i.render(spec.frames, None, spec.fps) for i in inters]
    files = export_files(takes, folder, spec, pipe.body)
    variants = [_variant(inter, i) for i, inter in enumerate(inters)]
    n = takes[0].n_frames
    write_scene_file(folder / PLAN, scene_file_dict(
        scene, variants, chosen=variants[0].uid, current=variants[0].uid, timing=TimingCurve.preset("uniform"),
        n_frames=n, fps=spec.fps, sample_seed=spec.seed + spec.variants, body=pipe.body.model_id(),
        fingerprints={v.uid: take_fingerprint(t) for v, t in zip(variants, takes)}))
    from ..io_utils import atomic_write_bytes
    from ..quality import QualityConfig, evaluate_scene
    from .sheet import png_bytes, thumbnail
    qs = evaluate_scene(takes, pipe.body, scene, inters[0].obj_sdf, QualityConfig(per_frame=False))
    atomic_write_bytes(folder / THUMB, png_bytes(thumbnail(takes[0], pipe.body)))
    report = {"id": spec.id, "task": scene.task, "object": scene.object.source, "seed": spec.seed,
              "frames": n, "fps": spec.fps, "files": sorted(files + [PLAN, REPORT, THUMB]),
              "variants": [_figures(i, t, q) for i, t, q in zip(inters, takes, qs["takes"])],
              "diversity": qs["diversity"]}
    atomic_write_json(folder / REPORT, report)
    return report


def _variant(inter, i: int):
    """The scene-file Variant of a generated Interaction, with its plan (the studio opens it)."""
    from ..variant import Variant
    pinned = inter.latent is None
    return Variant(seed=inter.seed, latent=inter.latent,
                   final_obj_pose=list(inter.final_obj_pose) if pinned else None, pinned=pinned,
                   uid=f"v{i + 1}", name=f"variant {i + 1}", plan=inter.plan)


def _figures(inter, take, quality: dict) -> dict:
    """Per-variant figures of the report: the pipeline's own and the quality suite's."""
    m = {k: (round(v, 6) if isinstance(v, float) else v) for k, v in inter.metrics(take).items()}
    q = {k: v for k, v in quality.items() if k != "seconds"}          # timings vary run to run
    return {"name": inter.name, "seed": inter.seed, **m, "quality": q}


def base_row(spec: TakeSpec) -> dict:
    """A summary row's fields that come from the spec alone (a take not made yet: failed)."""
    return {"index": spec.index, "id": spec.id, "status": "failed", "error": spec.error or "",
            "task": (spec.scene or {}).get("task", ""),
            "object": ((spec.scene or {}).get("object") or {}).get("source", ""),
            "seed": spec.seed, "variants": spec.variants, "files": [], "time_s": 0.0}


def run_take(pipe, spec: TakeSpec, out: Path) -> dict:
    """Make one take under ``out`` (atomically); returns its summary row (never raises for the
    take's own failures: they are the row's ``error``)."""
    row = base_row(spec)
    if spec.error:
        return row
    t = time.perf_counter()
    partial = out / f"{PARTIAL}{spec.id}-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    try:
        report = make_take(pipe, spec, partial)
        os.replace(partial, take_dir(out, spec))       # the take appears whole, or not at all
    except Exception as e:  # noqa: BLE001 - one take's failure is its row, the batch goes on
        shutil.rmtree(partial, ignore_errors=True)
        row["error"] = user_message(e)
        row["time_s"] = round(time.perf_counter() - t, 3)
        return row
    return {**row, **summary_fields(report), "status": "ok", "error": "",
            "time_s": round(time.perf_counter() - t, 3), "worker": os.getpid(),
            "worker_peak_rss_mb": round(_peak_rss_mb(), 1)}


def _peak_rss_mb() -> float:
    """This process's peak resident memory (MB; Linux reports KiB), 0 where unknown."""
    try:
        import resource
    except ImportError:
        return 0.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def summary_fields(report: dict) -> dict:
    """The figures a summary row carries: worst over the take's variants."""
    vs = report.get("variants") or [{}]
    row = {"files": report.get("files", []), "frames": report.get("frames"),
           "contact_ratio_min": min(v.get("contact_ratio", float("nan")) for v in vs),
           "penetration_max_m": max(v.get("penetration_max_m", float("nan")) for v in vs),
           "skating_ratio_max": max(v.get("skating_ratio", float("nan")) for v in vs)}
    heads = [v["quality"]["headline"] for v in vs if isinstance(v.get("quality"), dict)]
    if heads:   # the quality suite's headline, all variants: pass only if every variant passes
        row["quality_pass"] = all(h["pass"] for h in heads)
        for k in ("table_penetration", "pops", "slip", "task", "anatomy"):
            row[f"quality_{k}"] = all(h[k]["pass"] for h in heads)
        row["table_penetration_max_m"] = max(h["table_penetration"]["depth_m"] for h in heads)
        row["slip_max_mm"] = max(h["slip"]["mm"] for h in heads)
        row["pops_max"] = max(h["pops"]["count"] for h in heads)
    return row

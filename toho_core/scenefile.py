"""Studio scene files (``.toho.json``): the format, reading, validation and writing (no Qt).

A file holds the scene, each variant (seed, latent or pinned final pose, name, status) with its
``VariantPlan`` (the refined grasp keyframes and what else the motion is rebuilt from, see
``variant.py``), the timing curve and frames/fps. Opening a file rebuilds each motion from its
plan, so the studio and ``toho export`` show exactly what was saved, on any machine. A small
fingerprint of each motion lets a reader check that it did.

Version 1 files (before plans) still open: their variants are regenerated once from their seeds,
and the reader says so (``state["legacy"]``), since a regenerated grasp can differ from the saved one.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from . import limits
from .errors import InputError
from .io_utils import atomic_write_json, read_json
from .motion.timing import TimingCurve
from .scene import Scene
from .variant import STATUSES, Variant  # noqa: F401 - re-exported: the file's variant type

FORMAT = "toho-studio-scene"
FILE_VERSION = 2           # 2: variants carry their plans
SUFFIX = ".toho.json"
MAX_FRAMES = limits.MAX_FRAMES  # re-exported (the studio's frame range)
LEGACY_NOTE = ("was written by an older TOHO Studio (file version {v}) without variant plans: its "
               "variants are regenerated from their seeds, so a grasp can differ from the one that "
               "was saved. Save the scene to keep the motions as they are now")


# ------------------------------------------------------------------ fingerprints
def take_fingerprint(take: Any) -> dict:
    """A few numbers that identify a baked motion (root and object tracks at 5 frames)."""
    t = take.n_frames
    idx = sorted({0, t // 4, t // 2, (3 * t) // 4, t - 1})
    tr = take.transl.detach().cpu().numpy()[idx]
    ot = take.obj_transl.detach().cpu().numpy()[idx]
    pose = take.pose.detach().cpu().numpy()
    return {"n_frames": t, "fps": float(take.fps), "frames": idx,
            "transl": np.round(tr, 6).tolist(), "obj_transl": np.round(ot, 6).tolist(),
            "pose_mean": round(float(pose.mean()), 7), "pose_abs_mean": round(float(np.abs(pose).mean()), 7)}


def fingerprint_distance(a: dict, b: dict) -> float:
    """Largest difference between two fingerprints (inf if not comparable)."""
    if a.get("n_frames") != b.get("n_frames") or a.get("frames") != b.get("frames"):
        return math.inf
    d = [np.abs(np.asarray(a[k]) - np.asarray(b[k])).max() for k in ("transl", "obj_transl")]
    d += [abs(a[k] - b[k]) for k in ("pose_mean", "pose_abs_mean")]
    return float(max(d))


# ------------------------------------------------------------------ reading
def parse_document_dict(d: Any, where: str = "the file") -> dict:
    """Validate a loaded JSON dict; raises InputError saying what is wrong and what to do.

    Returns the normalised state: scene, variants (dicts), chosen, current, timing, n_frames, fps,
    plant_feet (the takes' foot planting: on unless the file says false), sample_seed,
    fingerprints, body, recovery, plan_errors ({uid: message} of plans that could not be used:
    those variants load without a plan, the rest of the scene opens) and legacy (a note
    when the file predates plans, else None). A bare core Scene dict reads as a file without variants.
    """
    if not isinstance(d, dict):
        raise InputError(f"{where} is not a TOHO scene (expected a JSON object)")
    if d.get("format") != FORMAT:
        if "task" in d and "object" in d:  # a bare core Scene (e.g. from `toho generate`)
            d = {"format": FORMAT, "version": FILE_VERSION, "scene": d, "variants": []}
        else:
            raise InputError(f"{where} is not a TOHO Studio scene (no \"format\": \"{FORMAT}\")")
    v = d.get("version")
    if not isinstance(v, int) or v < 1:
        raise InputError(f"{where} has no valid version number")
    if v > FILE_VERSION:
        raise InputError(f"{where} was written by a newer TOHO Studio (file version {v}, this build "
                         f"reads up to {FILE_VERSION}); update the studio to open it")
    try:
        if "scene" not in d:
            raise InputError("no \"scene\" field")
        scene = Scene.from_dict(d["scene"])
        plan_errors: dict[str, str] = {}
        raw = d.get("variants", [])
        if not isinstance(raw, list):
            raise InputError(f"\"variants\" must be a list, got {type(raw).__name__}")
        if len(raw) > limits.MAX_FILE_VARIANTS:
            raise InputError(f"{len(raw)} variants; a file holds at most {limits.MAX_FILE_VARIANTS}")
        variants = [Variant.from_dict(x, plan_errors) for x in raw]
        uids = [x.uid for x in variants]
        if len(set(uids)) != len(uids):
            raise InputError("two variants share one id")
        timing = TimingCurve.from_dict(d.get("timing") or TimingCurve.preset("uniform").to_dict())
        n_frames = limits.check_frames(d.get("n_frames", 120), "n_frames")
        fps = limits.check_fps(d.get("fps", 30.0), "fps")
        sample_seed = limits.check_seed(d.get("sample_seed", 0), "sample_seed")
        plant_feet = d.get("plant_feet", True)
        if not isinstance(plant_feet, bool):
            raise InputError(f"\"plant_feet\" must be true or false, got {plant_feet!r}")
        chosen, current, body = (_optional_text(d, k) for k in ("chosen", "current", "body"))
        fingerprints = d.get("fingerprints") or {}
        if not isinstance(fingerprints, dict) or not all(
                isinstance(k, str) and isinstance(x, dict) for k, x in fingerprints.items()):
            raise InputError("\"fingerprints\" must map variant ids to objects")
        recovery = d.get("recovery")
        if recovery is not None and not isinstance(recovery, dict):
            raise InputError(f"\"recovery\" must be an object, got {type(recovery).__name__}")
    except InputError as e:
        raise InputError(f"{where} is damaged: {e}") from e
    except (KeyError, TypeError, ValueError) as e:
        raise InputError(f"{where} is damaged or incomplete ({type(e).__name__}: {e})") from e
    legacy = LEGACY_NOTE.format(v=v) if v < 2 and variants else None
    return {"scene": scene.to_dict(), "variants": [x.to_dict() for x in variants],
            "chosen": chosen, "current": current, "timing": timing.to_dict(),
            "n_frames": n_frames, "fps": fps, "plant_feet": plant_feet, "sample_seed": sample_seed,
            "fingerprints": fingerprints, "body": body,
            "recovery": recovery, "plan_errors": plan_errors, "legacy": legacy}


def _optional_text(d: dict, key: str) -> str | None:
    x = d.get(key)
    return None if x is None else limits.check_text(x, f"\"{key}\"")


def scene_file_dict(scene: Scene, variants: list[Variant], *, chosen: str | None = None,
                    current: str | None = None, timing: TimingCurve | None = None,
                    n_frames: int = 120, fps: float = 30.0, sample_seed: int = 0,
                    body: str | None = None, fingerprints: dict | None = None,
                    plant_feet: bool = True) -> dict:
    """The JSON dict of a scene file (what the studio saves and ``toho batch`` writes per take).

    Only plans made for this scene and these variants are written: a stale plan (the scene was
    edited after generation) would rebuild another motion, so such a variant is saved without one."""
    out = []
    for v in variants:
        d = v.to_dict()
        if v.plan is not None and not v.plan.fits(scene, v):
            d["plan"] = None
        out.append(d)
    return {"format": FORMAT, "version": FILE_VERSION, "scene": scene.to_dict(), "variants": out,
            "chosen": chosen, "current": current,
            "timing": (timing or TimingCurve.preset("uniform")).to_dict(),
            "n_frames": int(n_frames), "fps": float(fps), "plant_feet": bool(plant_feet),
            "sample_seed": int(sample_seed), "body": body or None, "fingerprints": fingerprints or {}}


# ------------------------------------------------------------------ writing
def scene_file_path(path: str | os.PathLike) -> Path:
    """Where a scene file named ``path`` goes: ``SUFFIX`` is appended unless the name ends in .json."""
    p = Path(path)
    return p if p.name.endswith(".json") else p.with_name(p.name + SUFFIX)


def write_scene_file(path: str | os.PathLike, data: dict) -> Path:
    """Atomically write ``data`` (a :func:`scene_file_dict`, maybe with extra fields such as an
    autosave's ``"recovery"``) to :func:`scene_file_path` of ``path``; returns where it went.
    A reader never sees half a file: a failed write leaves the old file as it was."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError(f"not a scene-file dict (no \"format\": \"{FORMAT}\"); build it with scene_file_dict")
    p = scene_file_path(path)
    atomic_write_json(p, data)
    return p


def read_document_file(path: str | os.PathLike) -> dict:
    """Read and validate a ``.toho.json`` file (see :func:`parse_document_dict`)."""
    p = Path(path)
    return parse_document_dict(read_json(p), f"'{p.name}'")

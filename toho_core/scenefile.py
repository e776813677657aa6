"""Studio scene files (``.toho.json``): the format, its variants, reading and validation (no Qt).

A file holds the scene, each variant's seed/latent/pinned final pose, the timing curve and
frames/fps: enough to regenerate the same motions (the studio and ``toho export`` both do). It also
keeps a small fingerprint of each generated motion so a reader can tell whether regeneration
reproduced it. Writing lives with the studio's document (``app.model.files``).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .motion.timing import TimingCurve
from .scene import Scene

FORMAT = "toho-studio-scene"
FILE_VERSION = 1
SUFFIX = ".toho.json"
STATUSES = ("candidate", "kept", "discarded")


@dataclass
class Variant:
    """Persistent description of one variant: enough to regenerate its motion."""

    uid: str
    name: str
    colour: str
    seed: int
    latent: list[float] | None = None
    final_obj_pose: list[float] | None = None  # x y z rx ry rz (world)
    pinned: bool = False                         # final pose set by hand, not sampled
    status: str = "candidate"                    # candidate | kept | discarded

    def spec(self, final_pose: list[float] | None = None) -> Any:
        """The pipeline's VariantSpec. A sampled variant's final pose follows from the scene and
        its latent (``final_pose``: that pose decoded for the current scene, or None to let the
        pipeline decode it); a pinned variant's is its own."""
        if self.pinned or self.latent is None:
            return make_spec(self.seed, self.latent, self.final_obj_pose, True)
        return make_spec(self.seed, self.latent, final_pose, False)

    def spec_dict(self) -> dict:
        """What the motion depends on (besides the scene): seed, latent, and a pinned pose."""
        pinned = self.pinned or self.latent is None
        return {"seed": int(self.seed), "latent": self.latent, "pinned": bool(pinned),
                "final_obj_pose": self.final_obj_pose if pinned else None}

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Variant":
        if not isinstance(d, dict):
            raise InputError("a variant entry must be a JSON object")
        try:
            v = cls(**d)
        except TypeError as e:
            raise InputError(f"a variant entry has unexpected or missing fields: {e}") from e
        v.seed = int(v.seed)
        if v.latent is not None:
            v.latent = [float(x) for x in v.latent]
        if v.final_obj_pose is not None:
            v.final_obj_pose = [float(x) for x in v.final_obj_pose]
            if len(v.final_obj_pose) != 6 or not all(math.isfinite(x) for x in v.final_obj_pose):
                raise InputError(f"variant '{v.name}': final_obj_pose needs 6 finite numbers")
        if v.status not in STATUSES:
            raise InputError(f"variant '{v.name}': status '{v.status}' is not one of {STATUSES}")
        return v


def make_spec(seed: int, latent, final_obj_pose, pinned: bool = False) -> Any:
    """Build the pipeline's ``VariantSpec``."""
    from .pipeline import VariantSpec
    return VariantSpec(seed=int(seed), latent=None if latent is None else list(latent),
                       final_obj_pose=None if final_obj_pose is None else [float(x) for x in final_obj_pose],
                       pinned=bool(pinned))


def spec_fields(spec: Any) -> tuple[int, list[float] | None, list[float] | None]:
    """(seed, latent, final_obj_pose) of a VariantSpec as plain lists."""
    def conv(x: Any) -> list[float] | None:
        return None if x is None else [float(v) for v in (x.tolist() if hasattr(x, "tolist") else x)]
    return int(spec.seed), conv(getattr(spec, "latent", None)), conv(getattr(spec, "final_obj_pose", None))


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
    sample_seed, fingerprints, body, recovery. A bare core Scene dict reads as a file without variants.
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
        scene = Scene.from_dict(d["scene"])
        variants = [Variant.from_dict(x) for x in d.get("variants", [])]
        uids = [x.uid for x in variants]
        if len(set(uids)) != len(uids):
            raise InputError("two variants share one id")
        timing = TimingCurve.from_dict(d.get("timing") or TimingCurve.preset("uniform").to_dict())
        n_frames, fps = int(d.get("n_frames", 120)), float(d.get("fps", 30.0))
        if not 2 <= n_frames <= 2048 or not 1 <= fps <= 240:
            raise InputError(f"frames/fps out of range ({n_frames} frames at {fps} fps)")
    except InputError as e:
        raise InputError(f"{where} is damaged: {e}") from e
    except (KeyError, TypeError, ValueError) as e:
        raise InputError(f"{where} is damaged or incomplete ({type(e).__name__}: {e})") from e
    return {"scene": scene.to_dict(), "variants": [x.to_dict() for x in variants],
            "chosen": d.get("chosen"), "current": d.get("current"), "timing": timing.to_dict(),
            "n_frames": n_frames, "fps": fps, "sample_seed": int(d.get("sample_seed", 0)),
            "fingerprints": d.get("fingerprints") or {}, "body": d.get("body"),
            "recovery": d.get("recovery")}


def read_document_file(path: str | os.PathLike) -> dict:
    """Read and validate a ``.toho.json`` file (see :func:`parse_document_dict`)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"'{p}' does not exist; pick another file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"could not read '{p}': {e}") from e
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"'{p.name}' is not valid JSON (line {e.lineno}, column {e.colno}: {e.msg}). "
                         "The file may be truncated or edited by hand; open another file or "
                         "restore a backup") from e
    return parse_document_dict(d, f"'{p.name}'")

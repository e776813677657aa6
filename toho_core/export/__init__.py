"""Exporters: baked Takes -> glTF 2.0 (.glb/.gltf), binary FBX 7.4, BVH, AMASS-style .npz.

``export_take(takes, path, format=None, body=None, **options)`` is the one entry point the CLI and
the studio use. Every file is encoded in memory first and then written atomically (temporary file
beside the target + rename), so an error never leaves a partial file behind. World conventions
everywhere: +Y up, metres, right-handed, the body faces +Z (see each module for its format's
units/axes: FBX says 1 unit = 1 m via UnitScaleFactor=100, BVH is metres or centimetres).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from .. import limits
from ..errors import InputError
from ..io_utils import atomic_write_bytes
from ..motion.take import Take
from .common import check_output_path, sanitize_name, unique_names

# format -> (encoder(takes, body, **opts) -> bytes, options it accepts, several takes per file?)
_ENCODERS: dict[str, tuple[Callable[..., bytes], frozenset[str], bool]] = {}


def _register() -> None:
    from . import amass, bvh, gltf
    from .fbx import scene as fbx_scene
    _ENCODERS.update({
        "glb": (lambda takes, body, **o: gltf.encode(takes, body, binary=True, **o),
                frozenset({"bake_shape", "root_motion", "rig", "rig_map"}), True),
        "gltf": (lambda takes, body, **o: gltf.encode(takes, body, binary=False, **o),
                 frozenset({"bake_shape", "root_motion", "rig", "rig_map"}), True),
        "fbx": (fbx_scene.encode, frozenset({"bake_shape", "compress", "root_motion", "rig", "rig_map"}),
                True),
        "bvh": (bvh.encode, frozenset({"bake_shape", "unit"}), False),
        "npz": (amass.encode, frozenset({"gender", "up"}), False),
    })


FORMATS = ("glb", "gltf", "fbx", "bvh", "npz")
MULTIPLE = ("auto", "one", "files")


def format_options(fmt: str) -> frozenset[str]:
    """The options ``export_take`` accepts for format ``fmt`` (InputError for an unknown one)."""
    if not _ENCODERS:
        _register()
    if fmt not in _ENCODERS:
        raise InputError(f"unknown export format {fmt!r}: use one of {', '.join(FORMATS)}")
    return _ENCODERS[fmt][1]


def format_from_path(path: str | os.PathLike) -> str:
    """'glb' for 'walk.glb', ... ; InputError for an extension we do not write."""
    ext = Path(os.fspath(path)).suffix.lower().lstrip(".")
    if ext not in FORMATS:
        raise InputError(f"cannot tell the export format from '{Path(os.fspath(path)).name}': "
                         f"use one of .{', .'.join(FORMATS)} or pass format=")
    return ext


def _as_list(takes: Take | Iterable[Take]) -> list[Take]:
    if isinstance(takes, Take):
        return [takes]
    if takes is None:
        raise InputError("nothing to export: no takes given")
    out = list(takes)
    if not out:
        raise InputError("nothing to export: no takes given")
    for t in out:
        if not isinstance(t, Take):
            raise InputError(f"export_take wants Take objects, got {type(t).__name__}")
    return out


def validate_take(take: Take) -> None:
    """Take.validate (empty, NaN, shapes, fps) plus the object mesh the exporters write."""
    take.validate()
    if take.n_frames > limits.MAX_FRAMES:
        raise InputError(f"take '{take.name}' has {take.n_frames} frames; exports hold at most "
                         f"{limits.MAX_FRAMES}: resample it (toho export --fps 30 or --frames N)")
    if take.fps > limits.MOTION_FILE_FPS_RANGE[1]:
        raise InputError(f"take '{take.name}' runs at {take.fps:g} fps; exports go up to "
                         f"{limits.MOTION_FILE_FPS_RANGE[1]:g} fps")
    import numpy as np
    v = np.asarray(take.obj_mesh.vertices, dtype=np.float64)
    f = np.asarray(take.obj_mesh.faces)
    if not np.isfinite(v).all():
        raise InputError(f"take '{take.name}': the object mesh has NaN/inf vertices")
    if f.min() < 0 or f.max() >= len(v):
        raise InputError(f"take '{take.name}': the object mesh has faces pointing past its vertices")


def output_paths(path: Path, takes: Sequence[Take]) -> list[Path]:
    """One file per take: ``stem_<take name><suffix>`` beside ``path`` (names sanitized, unique)."""
    if len(takes) == 1:
        return [path]
    names = unique_names([t.name for t in takes])
    return [path.with_name(f"{sanitize_name(path.stem, 'take')}_{n}{path.suffix}") for n in names]


def export_take(takes: Take | Iterable[Take], path: str | os.PathLike, format: str | None = None,
                body=None, multiple: str = "auto",
                progress: Callable[[float, str], None] | None = None, **options) -> list[Path]:
    """Write ``takes`` to ``path``; returns the files written.

    format: glb | gltf | fbx | bvh | npz (None: from the extension).
    body: the BodyModel the takes were made with (None: ``BodyModel.load()``, the default body).
    multiple: 'auto' (one file for glb/gltf/fbx, one file per take for bvh/npz), 'one' (all takes
    as animations of one file; they must share betas and object) or 'files' (one file per take,
    named ``stem_<take>.ext``).
    options: glb/gltf ``bake_shape``, ``root_motion``; fbx ``bake_shape``, ``compress``,
    ``root_motion``; bvh ``bake_shape``, ``unit`` ('m' | 'cm'); npz ``gender``, ``up`` ('y' | 'z').
    ``root_motion=True`` adds a ``root`` bone on the floor under the pelvis carrying its horizontal
    travel and heading (:mod:`.root_motion`); the default (False) is the in-place layout.
    ``rig`` (glb/gltf/fbx): a rig file (.fbx/.glb/.gltf) or a loaded ``retarget.TargetRig``: the
    takes are retargeted onto its skeleton (:mod:`.retarget`; ``rig_map``: a mapping file).
    progress: optional ``callback(fraction in [0, 1], stage)`` (the studio's export job uses it).
    Raises InputError (nothing written) for an empty or invalid take (0 frames, NaN), a bad path,
    an unknown format or option.
    """
    if not _ENCODERS:
        _register()
    items = _as_list(takes)
    fmt = (format or format_from_path(path)).lower().lstrip(".")
    if fmt not in _ENCODERS:
        raise InputError(f"unknown export format {format!r}: use one of {', '.join(FORMATS)}")
    if multiple not in MULTIPLE:
        raise InputError(f"multiple must be one of {MULTIPLE}, got {multiple!r}")
    encoder, allowed, multi_ok = _ENCODERS[fmt]
    bad = sorted(set(options) - allowed)
    if bad:
        raise InputError(f"{fmt} export does not take option(s) {bad}; it takes {sorted(allowed)}")
    for t in items:
        validate_take(t)
    target = check_output_path(path)
    if options.get("rig") is not None:
        from .retarget import TargetRig, load_rig
        rig, rig_map = options["rig"], options.pop("rig_map", None)
        options["rig"] = rig if isinstance(rig, TargetRig) else load_rig(rig, rig_map)
    elif options.pop("rig_map", None) is not None:
        raise InputError("a rig mapping (rig_map) needs a rig (rig=FILE)")
    if multiple == "one" and not multi_ok and len(items) > 1:
        raise InputError(f"a .{fmt} file holds one take; use multiple='files' or 'auto'")
    per_file = multiple == "files" or (multiple == "auto" and not multi_ok)
    if body is None:
        body = getattr(items[0], "body", None)
    if body is None:
        from ..body import BodyModel
        body = BodyModel.load()

    def report(f: float, stage: str) -> None:
        if progress is not None:
            progress(f, stage)

    # encode everything first: most failures happen here, before any file is touched
    names = unique_names([t.name for t in items])
    if per_file:
        paths = output_paths(target, items)
        for p in paths:
            check_output_path(p)
        groups = [([t], [n]) for t, n in zip(items, names)]
    else:
        paths, groups = [target], [(items, names)]
    blobs = []
    for k, (group, group_names) in enumerate(groups):
        report(0.9 * k / len(groups), f"encoding {fmt}")
        blobs.append(_encode(encoder, fmt, group, body, group_names, options))
    report(0.9, "writing")
    written: list[Path] = []
    try:
        for p, data in zip(paths, blobs):
            existed = p.exists()
            try:
                atomic_write_bytes(p, data)
            except InputError:
                raise
            except OSError as e:
                raise InputError(f"cannot write {p}: {e.strerror or e}") from e
            if not existed:
                written.append(p)
    except BaseException:
        for p in written:  # all or nothing: remove the files this call created
            try:
                p.unlink()
            except OSError:
                pass
        raise
    report(1.0, "done")
    return paths


def _encode(encoder, fmt: str, takes: list[Take], body, names: list[str], options: dict) -> bytes:
    if fmt in ("glb", "gltf"):
        return encoder(takes, body, anim_names=names, **options)
    if fmt == "fbx":
        return encoder(takes, body, stack_names=names, **options)
    return encoder(takes, body, **options)


from .amass import load_amass_npz  # noqa: E402
from .inputs import SceneMismatchWarning, load_takes  # noqa: E402
from .resample import resample_take  # noqa: E402

__all__ = ["FORMATS", "SceneMismatchWarning", "export_take", "format_from_path", "format_options",
           "load_amass_npz", "load_takes", "resample_take"]

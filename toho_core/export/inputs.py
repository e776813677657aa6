"""What ``toho export`` can read: turn an input file into Takes, dispatching on its type.

- AMASS-style ``.npz`` motions (ours or AMASS's): one take, resampled with ``--frames/--fps``.
- Studio scene files (``.toho.json``): the chosen variant (or ``--variant NAME|all``) rebuilt
  from its saved plan (``regenerate.regenerate``, the path the studio opens a file with) and
  rendered at the file's timing curve, frame count and fps, as the studio shows it. A variant
  without a plan (a version-1 file) is regenerated from its seed, with a warning.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from pathlib import Path

from .. import limits
from ..errors import InputError
from ..motion.take import Take
from .amass import load_amass_npz
from .resample import resample_take, target_frames

REPRO_TOL = 1e-4  # fingerprint distance above which a regenerated take "differs" from the saved one


class SceneMismatchWarning(UserWarning):
    """A scene's variant regenerated to another motion than the one saved (other weights/body)."""


class LegacySceneWarning(UserWarning):
    """A scene's variant had no saved plan and was regenerated from its seed."""


def _load_npz(path: Path, body, variant: str | None, n_frames: int | None = None,
              fps: float | None = None, weights: str | os.PathLike | None = None) -> list[Take]:
    if variant not in (None, "all"):
        raise InputError(f"{path.name} is a single motion; --variant only applies to scene files")
    return [resample_take(load_amass_npz(path, body=body), n_frames, fps)]


def pick_variants(state: dict, variant: str | None, where: str = "the scene") -> list:
    """The ``Variant``s of a parsed scene file that ``variant`` selects.

    None: the chosen variant, else the first one not discarded; 'all': every one not discarded;
    otherwise the variant with that name (or uid), discarded or not. InputError when none fits.
    """
    from ..variant import Variant
    vs = [Variant.from_dict(d) for d in state.get("variants", [])]
    if not vs:
        raise InputError(f"{where} has no variants to export: sample variants in the studio and "
                         "save, or make the motion with `toho generate`")
    live = [v for v in vs if v.status != "discarded"]
    names = ", ".join(f"'{v.name}'" + (" (discarded)" if v.status == "discarded" else "") for v in vs)
    if variant is None:
        chosen = [v for v in vs if v.uid == state.get("chosen")]
        if chosen or live:
            return (chosen or live)[:1]
        raise InputError(f"every variant of {where} is discarded; name one with --variant "
                         f"(there are {names})")
    if variant == "all":
        if not live:
            raise InputError(f"every variant of {where} is discarded; name one with --variant "
                             f"(there are {names})")
        return live
    hits = [v for v in vs if v.name == variant] or [v for v in vs if v.uid == variant] \
        or [v for v in vs if v.name.casefold() == variant.strip().casefold()]
    if not hits:
        raise InputError(f"{where} has no variant '{variant}'; there are {names} (or use --variant all)")
    if len(hits) > 1:
        raise InputError(f"{where} has {len(hits)} variants named '{variant}'; pick one by its id: "
                         + ", ".join(v.uid for v in hits))
    return hits


def scene_frames(n_file: int, fps_file: float, n_frames: int | None, fps: float | None
                 ) -> tuple[int, float]:
    """Frame count and rate to render a scene at: the file's, or ``--frames/--fps`` by the rules of
    :func:`resample_take` (:func:`target_frames`; one of them alone keeps the scene's duration)."""
    if fps is not None:
        limits.check_fps(fps, "--fps")
    if n_frames is not None:
        limits.check_frames(n_frames, "--frames")
    n, f = target_frames(n_file, fps_file, n_frames, fps)
    return limits.check_frames(max(2, n), "the frame count (--fps x the scene's duration)"), f


def _load_scene(path: Path, body, variant: str | None, n_frames: int | None = None,
                fps: float | None = None, weights: str | os.PathLike | None = None) -> list[Take]:
    from ..motion.timing import TimingCurve
    from ..regenerate import has_stale_plan, load_pipeline, regenerate
    from ..scene import Scene
    from ..scenefile import fingerprint_distance, read_document_file, take_fingerprint
    state = read_document_file(path)
    where = f"'{path.name}'"
    scene = Scene.from_dict(state["scene"])
    try:
        scene.check_generable()   # reach and distances, before the networks load
    except InputError as e:
        raise InputError(f"{where}: {e}") from e
    picked = pick_variants(state, variant, where)
    n, f = scene_frames(state["n_frames"], state["fps"], n_frames, fps)
    timing = TimingCurve.from_dict(state["timing"])
    for v in picked:
        if v.uid in state["plan_errors"]:
            raise InputError(f"{where}: {state['plan_errors'][v.uid]}")
    if state["legacy"]:
        warnings.warn(f"{where} {state['legacy']}", LegacySceneWarning, stacklevel=2)
    else:
        for v in picked:
            if v.plan is None or has_stale_plan(scene, v):
                why = ("it was not generated when the scene was saved" if v.plan is None else
                       "the plan was made for another scene or variant")
                warnings.warn(f"{where}, variant '{v.name}': no usable saved plan ({why}); "
                              "regenerated from its seed", LegacySceneWarning, stacklevel=2)
    pipe = load_pipeline(weights, body=body)
    inters = regenerate(pipe, scene, picked, names=[v.name for v in picked])
    pf = state["plant_feet"]
    takes = [inter.render(n, timing, f, plant_feet=pf) for inter in inters]
    saved_body, body_id = state.get("body"), None
    for v, inter, take in zip(picked, inters, takes):
        saved = state["fingerprints"].get(v.uid)
        if not isinstance(saved, dict):
            continue
        check = take if n == state["n_frames"] else \
            inter.render(state["n_frames"], timing, state["fps"], with_contact=False, plant_feet=pf)
        try:
            d = fingerprint_distance(saved, take_fingerprint(check))
        except (KeyError, TypeError, ValueError):
            continue  # an unreadable fingerprint is not worth a warning
        if d > REPRO_TOL:
            body_id = body_id or pipe.body.model_id()
            why = (f"the scene was made with body '{saved_body}', this export uses '{body_id}'"
                   if saved_body and saved_body != body_id else
                   f"the weights ({pipe.weights_dir}) or the body differ from the ones that made it")
            warnings.warn(f"{where}, variant '{v.name}': the regenerated motion differs from the "
                          f"saved one by {d:.3g} ({why})", SceneMismatchWarning, stacklevel=2)
    return takes


# suffix -> loader(path, body, variant, n_frames, fps, weights) -> [Take] (resampled/rendered)
_LOADERS: dict[str, Callable[..., list[Take]]] = {
    ".npz": _load_npz,
    ".toho.json": _load_scene,
}


def load_takes(path: str | os.PathLike, body=None, variant: str | None = None,
               n_frames: int | None = None, fps: float | None = None,
               weights: str | os.PathLike | None = None) -> list[Take]:
    """Takes from ``path`` at ``n_frames``/``fps`` when given.

    A motion ``.npz`` is resampled; a scene ``.toho.json`` is regenerated with the networks in
    ``weights`` (None: the bundled ones) on ``body`` and rendered (see :func:`pick_variants` for
    ``variant``). Warns (``SceneMismatchWarning``) when a variant does not reproduce its saved motion.
    """
    p = Path(path)
    name = p.name.lower()
    loader = next((f for suf, f in sorted(_LOADERS.items(), key=lambda kv: -len(kv[0]))
                   if name.endswith(suf)), None)
    if loader is None:
        raise InputError(f"cannot export from '{p.name}': give a motion .npz or a studio scene "
                         ".toho.json")
    if not p.is_file():
        raise InputError(f"no such file: {p}")
    return loader(p, body, variant, n_frames=n_frames, fps=fps, weights=weights)

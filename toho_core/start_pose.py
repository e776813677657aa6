"""The start pose as a real input (issue #18 item 2): the paper's "starting human status".

A scene's ``human.start_pose`` (scene.py) names where the approach starts:

- ``{"library": NAME}``: a pose of the shipped library (body/pose_library.py), made for the scene's
  body shape, feet on the floor;
- ``{"file": PATH, "frame": N}``: frame N (negative: from the end; default -1, the last) of a take
  ``.npz`` this project exports, an AMASS-style ``.npz`` (poses/trans/betas, SMPL-X order, Y- or
  Z-up) or a ``.bvh`` (joints mapped by name, data/bvh_pose.py); set on the floor (its lowest
  sole vertex at y = 0);
- ``{"pose": (55, 6), "transl": (3,)}``: inline, kept exactly (what a chained take starts from:
  the previous take's last frame, chain.py).

:func:`start_key` places it for the pipeline: the pose's pelvis goes to ``human.position`` and its
facing to ``human.heading`` (a turn about +Y). :func:`source_pose` gives the pose where its source
has it, so a command or the studio can take the position and heading *from* the pose's root
(:func:`pose_root`) when the user picks it; then the placement is the identity and a chained take
starts bit for bit where the previous one ended. Without a start pose nothing here runs (the
generated motion of such scenes is unchanged).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from .body.pose_library import library_pose
from .errors import InputError
from .geometry.rotations import matrix_to_rot6d, rot6d_to_matrix
from .motion.gait_bank import turn_root
from .scene import START_POSE_LIBRARY, Scene, check_start_pose

Tensor = torch.Tensor
FILE_SUFFIXES = (".npz", ".bvh")


@dataclass
class SourcePose:
    """A pose where its source has it: rotations (55, 6) (root in the world), the SMPL-X root
    translation (3,) for the scene's body (pelvis = rest pelvis + transl), and what it is."""

    pose: Tensor
    transl: Tensor
    label: str


def parse_start_arg(text: str) -> dict:
    """``toho generate --start-pose``: ``NAME`` (library) or ``FILE[:FRAME]`` -> a start-pose dict."""
    if not isinstance(text, str) or not text.strip():
        raise InputError("--start-pose wants a library pose name or FILE[:FRAME]")
    text = text.strip()
    if text in START_POSE_LIBRARY:
        return {"library": text}
    path, frame = text, -1
    head, sep, tail = text.rpartition(":")
    if sep and head and (tail.lstrip("-").isdigit()):
        path, frame = head, int(tail)
    if Path(path).suffix.lower() not in FILE_SUFFIXES:
        raise InputError(f"--start-pose {text!r}: not a library pose ({', '.join(START_POSE_LIBRARY)}) "
                         f"nor a motion file ({', '.join(FILE_SUFFIXES)}) [:FRAME]")
    return check_start_pose({"file": path, "frame": frame}, "--start-pose")  # type: ignore[return-value]


def _grounded(body, betas: Tensor, pose: Tensor, transl: Tensor) -> Tensor:
    """transl moved up or down so the pose's lowest vertex touches y = 0."""
    with torch.no_grad():
        v = body(betas[None], pose[None], transl[None]).vertices[0]
    out = transl.clone()
    out[1] -= float(v[:, 1].min())
    return out


_FILE_CACHE: dict[tuple, SourcePose] = {}


def _from_file(spec: dict, body, betas: Tensor) -> SourcePose:
    """A file's frame, read once per file version, frame, body and shape (the studio's start
    ghost asks on every redraw)."""
    path = Path(spec["file"])
    if not path.is_file():
        raise InputError(f"start pose file '{path}' does not exist")
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size, int(spec["frame"]), body.model_id(),
           tuple(float(b) for b in betas))
    if key not in _FILE_CACHE:
        if len(_FILE_CACHE) > 16:
            _FILE_CACHE.clear()
        _FILE_CACHE[key] = _read_file(path, int(spec["frame"]), body, betas)
    sp = _FILE_CACHE[key]
    return SourcePose(sp.pose.clone(), sp.transl.clone(), sp.label)


def _read_file(path: Path, frame: int, body, betas: Tensor) -> SourcePose:
    suffix = path.suffix.lower()
    j0 = body.rest_joints(betas[None])[0, 0]
    if suffix == ".npz":
        from .data.motion_frame import npz_frame
        rot, pel, f = npz_frame(path, frame, body)    # the file's pelvis (its own betas) carried over
        pose = matrix_to_rot6d(torch.as_tensor(rot)).float()
        pelvis = torch.as_tensor(pel, dtype=torch.float32)
    elif suffix == ".bvh":
        from .data.bvh_pose import bvh_pose, read_bvh
        from .data.motion_frame import frame_index
        m = read_bvh(path)
        f = frame_index(frame, m.n_frames, path)
        rest = body.rest_joints(betas[None])[0].double().numpy()
        rot, pel = bvh_pose(m, f, rest)
        pose = matrix_to_rot6d(torch.as_tensor(rot)).float()
        pelvis = torch.as_tensor(pel, dtype=torch.float32)
    else:
        raise InputError(f"start pose file '{path}': expected a {' or '.join(FILE_SUFFIXES)} motion file")
    if not torch.isfinite(pose).all() or not torch.isfinite(pelvis).all():
        raise InputError(f"start pose file '{path}': frame {f} holds NaN or infinite values")
    transl = _grounded(body, betas, pose, pelvis - j0)
    return SourcePose(pose, transl, f"{path.name} frame {f}")


def source_pose(spec: dict, body, betas: Tensor) -> SourcePose:
    """The pose ``spec`` names, where its source has it (library poses: pelvis over the origin,
    facing +Z). InputError naming what is wrong (missing or unreadable file, frame out of range,
    joints that cannot be mapped)."""
    betas = torch.as_tensor(betas, dtype=torch.float32).reshape(-1)
    if "library" in spec:
        pose, y = library_pose(spec["library"], body, betas)
        j0 = body.rest_joints(betas[None])[0, 0]
        return SourcePose(pose, torch.tensor([-float(j0[0]), y, -float(j0[2])]), spec["library"])
    if "pose" in spec:
        return SourcePose(torch.tensor(spec["pose"], dtype=torch.float32),
                          torch.tensor(spec["transl"], dtype=torch.float32), "inline pose")
    return _from_file(spec, body, betas)


def facing(pose: Tensor) -> float:
    """Heading (rad about +Y, 0 = +Z) of a pose's root: its forward axis on the floor."""
    r = rot6d_to_matrix(pose[0].double())
    return math.atan2(float(r[0, 2]), float(r[2, 2]))


def pose_root(sp: SourcePose, body, betas: Tensor) -> tuple[tuple[float, float], float]:
    """(x, z) of the pose's pelvis and its heading: ``human.position`` / ``heading`` taken from it."""
    j0 = body.rest_joints(torch.as_tensor(betas, dtype=torch.float32).reshape(1, -1))[0, 0]
    p = j0 + sp.transl
    return (float(p[0]), float(p[2])), facing(sp.pose)


def placed(sp: SourcePose, position: tuple[float, float], heading: float, j0: Tensor) -> tuple[Tensor, Tensor]:
    """The pose turned about +Y (about its pelvis) to face ``heading`` with its pelvis over
    ``position``: (55, 6), (3,). Exactly the source pose where it already stands so."""
    pose, transl = sp.pose.clone(), sp.transl.clone()
    turn = heading - facing(pose)
    turn = (turn + math.pi) % (2 * math.pi) - math.pi
    if abs(turn) > 1e-12:
        pose = turn_root(pose, turn)
    pel = j0.float() + transl
    if (float(pel[0]), float(pel[2])) != (float(position[0]), float(position[1])):
        transl[0] = float(position[0]) - float(j0[0])
        transl[2] = float(position[1]) - float(j0[2])
    return pose, transl


def start_key(scene: Scene, body, betas: Tensor) -> tuple[Tensor, Tensor] | None:
    """The approach's first key for ``scene``: pose (55, 6), root translation (3,); None for the
    default start (the gait bank walker's, chosen by the approach planner)."""
    spec = scene.human.start_pose
    if spec is None:
        return None
    sp = source_pose(spec, body, betas)
    j0 = body.rest_joints(torch.as_tensor(betas, dtype=torch.float32).reshape(1, -1))[0, 0]
    return placed(sp, scene.human.position, scene.human.heading, j0)


def inline_spec(pose: Tensor, transl: Tensor) -> dict:
    """A start-pose dict holding ``pose`` (55, 6) and ``transl`` (3,) exactly (float32 values)."""
    p = np.asarray(pose.detach().float().cpu().numpy(), dtype=np.float64)
    return {"pose": [tuple(float(x) for x in row) for row in p],
            "transl": tuple(float(x) for x in transl.detach().float().cpu())}


__all__ = ["SourcePose", "facing", "inline_spec", "parse_start_arg", "placed", "pose_root",
           "source_pose", "start_key"]

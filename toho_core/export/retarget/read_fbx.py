"""Read a rig's skeleton from an FBX file with ``ufbx``, in a child process.

Why a child process: the ``ufbx`` 0.0.5 bindings can crash the interpreter (see
:mod:`..fbx.probe`), and a user's file is untrusted input; a crash or a hang there must become a
clear error, not take the studio or the CLI down. The child (:mod:`.fbx_child`, run by path)
prints JSON: the file's unit and axes and, per bone,
its name, its parent bone and its rest (bind) transform in the file's frame. The parent
(:func:`read_fbx_skeleton`) converts that to our frame (+Y up, metres).

Bones are the nodes with a skeleton attribute (LimbNode, Limb, Root) and the nodes a skin cluster
binds to. Their rest transform is the skin cluster's bind matrix where there is one, else the
file's bind pose, else the node's transform at rest.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from ...errors import InputError
from .skeleton import TargetSkeleton, rigid

TIMEOUT_S = 120
CHILD = Path(__file__).with_name("fbx_child.py")
_AXIS = {"POSITIVE_X": (0, 1), "NEGATIVE_X": (0, -1), "POSITIVE_Y": (1, 1), "NEGATIVE_Y": (1, -1),
         "POSITIVE_Z": (2, 1), "NEGATIVE_Z": (2, -1)}
def axis_matrix(axes: list[str]) -> np.ndarray:
    """(3, 3) taking the file's (right, up, front) axes onto ours (+X, +Y, +Z)."""
    m = np.zeros((3, 3))
    for ours, name in enumerate(axes):
        if name not in _AXIS:
            raise InputError(f"the rig file's axes are unknown ({', '.join(axes)})")
        col, sign = _AXIS[name]
        m[ours, col] = sign
    if abs(abs(np.linalg.det(m)) - 1) > 1e-9:
        raise InputError(f"the rig file's axes ({', '.join(axes)}) are not three distinct axes")
    if np.linalg.det(m) < 0:
        raise InputError(f"the rig file uses left-handed axes ({', '.join(axes)}); re-export it "
                         "right-handed (every FBX exporter can)")
    return m


def to_our_frame(world: np.ndarray, axes: np.ndarray, unit_m: float) -> np.ndarray:
    """(B, 4, 4) transforms in a file's frame -> rigid transforms in ours (axes, then metres)."""
    c = np.eye(4)
    c[:3, :3] = axes * unit_m
    out = rigid(c @ world)
    out[:, :3, 3] = (c @ world)[:, :3, 3]
    return out


def read_fbx_skeleton(path: Path) -> TargetSkeleton:
    """The skeleton of an FBX rig in our frame (InputError: unreadable, crashed, no skeleton)."""
    try:
        r = subprocess.run([sys.executable, str(CHILD), str(path)], capture_output=True, text=True,
                           timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise InputError(f"reading the rig '{path.name}' took over {TIMEOUT_S} s; is it an FBX "
                         "file?") from None
    try:
        out = json.loads(r.stdout)
    except json.JSONDecodeError:
        out = {"error": f"the FBX reader stopped (exit code {r.returncode})"}
    if "error" in out:
        raise InputError(f"cannot read the rig '{path.name}' as FBX: {out['error']}")
    bones = out["bones"]
    if not bones:
        raise InputError(f"the rig '{path.name}' has no skeleton: none of its {out['nodes']} nodes "
                         "is a bone (LimbNode) or a skin cluster's bone; export it with its "
                         "armature")
    world = np.array([b["world"] for b in bones], dtype=np.float64)
    world = to_our_frame(world, axis_matrix(out["axes"]), float(out["unit_meters"]))
    return TargetSkeleton(tuple(b["name"] for b in bones), np.array([b["parent"] for b in bones]),
                          world, source=path.name)

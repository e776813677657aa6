"""Read a rig's skeleton from an FBX file with ``ufbx``, in a child process.

Why a child process: the ``ufbx`` 0.0.5 bindings can crash the interpreter (see
:mod:`..fbx.probe`), and a user's file is untrusted input; a crash or a hang there must become a
clear error, not take the studio or the CLI down. The child (``python -m
toho_core.export.retarget.read_fbx FILE``) prints JSON: the file's unit and axes and, per bone,
its name, its parent bone and its rest (bind) transform in the file's frame. The parent
(:func:`read_fbx_skeleton`) converts that to our frame (+Y up, metres).

Bones are the nodes with a skeleton attribute (LimbNode, Limb, Root) and the nodes a skin cluster
binds to. Their rest transform is the skin cluster's bind matrix where there is one, else the
file's bind pose, else the node's transform at rest.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from ...errors import InputError
from .skeleton import TargetSkeleton, rigid

TIMEOUT_S = 120
_AXIS = {"POSITIVE_X": (0, 1), "NEGATIVE_X": (0, -1), "POSITIVE_Y": (1, 1), "NEGATIVE_Y": (1, -1),
         "POSITIVE_Z": (2, 1), "NEGATIVE_Z": (2, -1)}
_KEEP: list = []


def _k(obj):
    """Hold every ufbx object fetched (the bindings' reference bug, see ..fbx.probe)."""
    _KEEP.append(obj)
    return obj


def _mat(m) -> list[list[float]]:
    out = np.eye(4)
    for c, col in enumerate((m.c0, m.c1, m.c2, m.c3)):
        out[:3, c] = (col.x, col.y, col.z)
    return out.tolist()


def _read(path: str) -> dict:
    """The child's work: the skeleton as ufbx sees it (file frame and units)."""
    import ufbx
    scene = _k(ufbx.load_file(path, ignore_geometry=True, ignore_animation=True))
    st = _k(scene.settings)
    axes = _k(st.axes)
    nodes = [_k(n) for n in _k(scene.nodes)]
    by_id = {n.typed_id: i for i, n in enumerate(nodes)}
    bind: dict[int, list] = {}
    for cl in _k(scene.skin_clusters):
        _k(cl)
        b = _k(cl.bone_node)
        if b is not None:
            bind.setdefault(by_id[b.typed_id], _mat(cl.bind_to_world))
    pose_bind: dict[int, list] = {}
    for pose in _k(scene.poses):
        _k(pose)
        if not pose.is_bind_pose:
            continue
        for bp in _k(pose.bone_poses):
            _k(bp)
            b = _k(bp.bone_node)
            if b is not None:
                pose_bind.setdefault(by_id[b.typed_id], _mat(bp.bone_to_world))
    is_bone = [n.attrib_type == ufbx.ElementType.BONE or i in bind for i, n in enumerate(nodes)]
    parent = []
    for n in nodes:
        p = _k(n.parent)
        parent.append(None if p is None else by_id[p.typed_id])
    bones: list[dict] = []
    index: dict[int, int] = {}
    order = sorted(range(len(nodes)), key=lambda i: int(nodes[i].node_depth))
    for i in order:
        if not is_bone[i]:
            continue
        p = parent[i]
        while p is not None and not is_bone[p]:
            p = parent[p]
        world = bind.get(i) or pose_bind.get(i) or _mat(nodes[i].node_to_world)
        index[i] = len(bones)
        bones.append({"name": nodes[i].name, "parent": -1 if p is None else index[p],
                      "world": world, "from": "cluster" if i in bind else
                      "bind pose" if i in pose_bind else "node"})
    return {"unit_meters": st.unit_meters, "axes": [axes.right.name, axes.up.name, axes.front.name],
            "bones": bones, "nodes": len(nodes)}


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
        r = subprocess.run([sys.executable, "-m", "toho_core.export.retarget.read_fbx", str(path)],
                           capture_output=True, text=True, timeout=TIMEOUT_S)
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


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    try:
        res, code = _read(args[0]), 0
    except Exception as e:  # noqa: BLE001 - report, do not crash: the parent reads JSON either way
        res, code = {"error": f"{type(e).__name__}: {e}"}, 1
    sys.stdout.write(json.dumps(res))
    sys.stdout.flush()
    os._exit(code)  # skip teardown: ufbx 0.0.5 may crash while freeing scenes


if __name__ == "__main__":
    main()

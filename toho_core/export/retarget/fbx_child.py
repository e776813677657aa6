"""The child process of :mod:`.read_fbx`: ``python fbx_child.py FILE`` prints the skeleton of an FBX
file as ufbx sees it (JSON on stdout: unit, axes, bones with parent and rest matrix, in the file's
frame).

Run by path, not as ``-m toho_core...``: it imports only the standard library and ``ufbx``, so it
starts in a fraction of a second (the package's ``__init__`` files pull in torch).
"""

from __future__ import annotations

import json
import os
import sys

# run by path, this folder is sys.path[0]: keep its modules (rig, align, ...) from shadowing others
if sys.path and os.path.abspath(sys.path[0]) == os.path.dirname(os.path.abspath(__file__)):
    sys.path.pop(0)
_KEEP: list = []


def _k(obj):
    """Hold every ufbx object fetched (the bindings' reference bug, see ..fbx.probe)."""
    _KEEP.append(obj)
    return obj


def _mat(m) -> list[list[float]]:
    cols = (m.c0, m.c1, m.c2, m.c3)
    return [[cols[c].x if r == 0 else cols[c].y if r == 1 else cols[c].z for c in range(4)]
            for r in range(3)] + [[0.0, 0.0, 0.0, 1.0]]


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

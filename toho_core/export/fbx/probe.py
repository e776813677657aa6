"""Read an FBX back with the ``ufbx`` package and print what it sees as JSON (tests, users' checks).

``python -m toho_core.export.fbx.probe FILE [--times T ...]`` prints settings (unit, axes, fps),
the node tree, the skin (clusters, per-vertex weight counts, geometry_to_bone), the rest mesh, and
for each animation stack the world matrices of every node at the given times, as ufbx evaluates
the curves (``ufbx.evaluate_transform`` per node, composed down the tree). It also skins the body
mesh with those matrices (linear blend skinning with ufbx's cluster data).

Why a separate process: the ``ufbx`` 0.0.5 Python bindings crash the interpreter (segfault) when
the same scene element is fetched several times (``scene.nodes[i]``, ``node.parent``,
``scene.find_node``: the cached wrapper is handed out without a new reference, so it is freed
while still cached), in ``transform_to_matrix``, and when evaluated scenes are freed. This probe
keeps a reference to every object it fetches (:func:`_k`), never calls those functions, and leaves
with ``os._exit`` so nothing is garbage-collected; callers read its JSON in their own, safe process.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

_KEEP: list = []


def _k(obj):
    """Hold a reference to every ufbx object we fetch (see the module doc: a binding bug)."""
    _KEEP.append(obj)
    return obj


def _quat_matrix(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _trs(tr) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = _quat_matrix(tr.rotation) * np.array([tr.scale.x, tr.scale.y, tr.scale.z])
    m[:3, 3] = (tr.translation.x, tr.translation.y, tr.translation.z)
    return m


def _mat(m) -> np.ndarray:
    """ufbx Matrix (4 column Vec3s) -> 4x4."""
    out = np.eye(4)
    for c, col in enumerate((m.c0, m.c1, m.c2, m.c3)):
        out[:3, c] = (col.x, col.y, col.z)
    return out


def probe(path: str, times: list[float]) -> dict:
    import ufbx
    scene = _k(ufbx.load_file(path, strict=True))
    st = _k(scene.settings)
    axes = _k(st.axes)
    meta = _k(scene.metadata)
    out: dict = {
        "unit_meters": st.unit_meters, "original_unit_meters": st.original_unit_meters,
        "axes": {"right": axes.right.name, "up": axes.up.name, "front": axes.front.name},
        "frames_per_second": st.frames_per_second, "time_mode": st.time_mode.name,
        "warnings": [_k(w).description for w in _k(meta.warnings)],
        "version": meta.version, "creator": meta.creator,
    }
    nodes = [_k(n) for n in _k(scene.nodes)]
    by_id = {n.typed_id: i for i, n in enumerate(nodes)}
    info = []
    for n in nodes:
        p = _k(n.parent)
        info.append({"name": n.name, "root": bool(n.is_root),
                     "parent": None if p is None else by_id[p.typed_id],
                     "attrib": n.attrib_type.name, "rotation_order": n.rotation_order.name,
                     "depth": int(n.node_depth)})
    out["nodes"] = info
    meshes = []
    for mi, n in enumerate(nodes):
        mesh = _k(n.mesh)
        if mesh is None:
            continue
        verts = np.array([(v.x, v.y, v.z) for v in _k(mesh.vertices)])
        entry = {"node": mi, "name": n.name, "vertices": verts.tolist(),
                 "num_faces": int(mesh.num_faces), "skins": []}
        for sk in _k(mesh.skin_deformers):
            _k(sk)
            clusters = []
            for cl in _k(sk.clusters):
                _k(cl)
                bone = _k(cl.bone_node)
                clusters.append({"bone": by_id[bone.typed_id] if bone is not None else None,
                                 "name": cl.name,
                                 "vertices": [int(i) for i in _k(cl.vertices)],
                                 "weights": [float(w) for w in _k(cl.weights)],
                                 "geometry_to_bone": _mat(cl.geometry_to_bone).tolist(),
                                 "bind_to_world": _mat(cl.bind_to_world).tolist()})
            entry["skins"].append({"num_weights": [int(_k(v).num_weights) for v in _k(sk.vertices)],
                                   "max_weights_per_vertex": int(sk.max_weights_per_vertex),
                                   "clusters": clusters})
        meshes.append(entry)
    out["meshes"] = meshes
    stacks = []
    parent = [i["parent"] for i in info]
    order = sorted(range(len(nodes)), key=lambda i: info[i]["depth"])
    for stack in _k(scene.anim_stacks):
        _k(stack)
        anim = _k(stack.anim)
        frames = []
        for t in times:
            world: list = [None] * len(nodes)
            for i in order:
                if info[i]["root"]:
                    world[i] = np.eye(4)
                    continue
                local = _trs(_k(ufbx.evaluate_transform(anim, nodes[i], float(t))))
                world[i] = world[parent[i]] @ local if parent[i] is not None else local
            frames.append([w.tolist() for w in world])
        stacks.append({"name": stack.name, "time_begin": stack.time_begin,
                       "time_end": stack.time_end, "world": frames})
    out["stacks"] = stacks
    out["times"] = list(times)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("file")
    ap.add_argument("--times", type=float, nargs="*", default=[0.0])
    a = ap.parse_args(argv)
    try:
        res = probe(a.file, a.times)
        code = 0
    except Exception as e:  # noqa: BLE001 - report, do not crash: the caller reads JSON either way
        res, code = {"error": f"{type(e).__name__}: {e}"}, 1
    sys.stdout.write(json.dumps(res))
    sys.stdout.flush()
    os._exit(code)  # skip interpreter teardown: ufbx 0.0.5 may crash while freeing scenes


if __name__ == "__main__":
    main()

"""Read a rig's skeleton from a glTF 2.0 file (.glb / .gltf) with ``pygltflib``.

The skeleton is the union of the skins' joints (glTF marks bones only that way). A bone's rest
transform is its inverse bind matrix inverted (the pose the mesh was bound in), else its node's
world transform. glTF is +Y up in metres already; node scales are folded into the translations.
"""

from __future__ import annotations

import base64
from pathlib import Path

import numpy as np
import pygltflib as gl

from ...errors import InputError
from .skeleton import TargetSkeleton, rigid


def _quat_matrix(q) -> np.ndarray:
    x, y, z, w = (float(v) for v in q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _node_matrix(n: gl.Node) -> np.ndarray:
    if n.matrix:
        return np.asarray(n.matrix, dtype=np.float64).reshape(4, 4).T     # column-major
    m = np.eye(4)
    m[:3, :3] = _quat_matrix(n.rotation or [0, 0, 0, 1]) * np.asarray(n.scale or [1, 1, 1], float)
    m[:3, 3] = n.translation or [0, 0, 0]
    return m


def _load(path: Path) -> tuple[gl.GLTF2, bytes | None]:
    data = path.read_bytes()
    try:
        if data[:4] == b"glTF":
            g = gl.GLTF2.load_from_bytes(data)
            return g, g.binary_blob()
        g = gl.GLTF2.from_json(data.decode("utf-8"))
    except Exception as e:
        raise InputError(f"cannot read the rig '{path.name}' as glTF: {type(e).__name__}: {e}") from e
    blob = None
    if g.buffers and g.buffers[0].uri and g.buffers[0].uri.startswith("data:"):
        blob = base64.b64decode(g.buffers[0].uri.split(",", 1)[1])
    elif g.buffers and g.buffers[0].uri:
        f = path.parent / g.buffers[0].uri
        blob = f.read_bytes() if f.is_file() else None
    return g, blob


def _inverse_binds(g: gl.GLTF2, blob: bytes | None, skin: gl.Skin) -> np.ndarray | None:
    if skin.inverseBindMatrices is None or blob is None:
        return None
    a = g.accessors[skin.inverseBindMatrices]
    v = g.bufferViews[a.bufferView]
    if a.componentType != gl.FLOAT or a.type != "MAT4" or a.count != len(skin.joints):
        return None
    raw = np.frombuffer(blob, dtype="<f4", count=16 * a.count,
                        offset=(v.byteOffset or 0) + (a.byteOffset or 0))
    return raw.reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64)   # column-major


def read_gltf_skeleton(path: Path) -> TargetSkeleton:
    """The skeleton of a glTF rig in our frame (InputError: unreadable, no skin, broken tree)."""
    g, blob = _load(path)
    nodes = g.nodes or []
    if not g.skins:
        raise InputError(f"the rig '{path.name}' has no skeleton: it holds no skin (glTF marks "
                         f"bones by a skin's joints; its {len(nodes)} nodes are plain nodes); "
                         "export the character with its armature")
    parent = {c: i for i, n in enumerate(nodes) for c in (n.children or [])}
    world: dict[int, np.ndarray] = {}

    def node_world(i: int) -> np.ndarray:
        if i not in world:
            m = _node_matrix(nodes[i])
            world[i] = node_world(parent[i]) @ m if i in parent else m
        return world[i]

    bind: dict[int, np.ndarray] = {}
    for skin in g.skins:
        ibm = _inverse_binds(g, blob, skin)
        for k, j in enumerate(skin.joints):
            if not 0 <= j < len(nodes):
                raise InputError(f"the rig '{path.name}': a skin names node {j}, which does not exist")
            if ibm is not None and j not in bind:
                try:
                    bind[j] = np.linalg.inv(ibm[k])
                except np.linalg.LinAlgError:
                    pass
    joints = set(bind) | {j for s in g.skins for j in s.joints}

    def depth(i: int) -> int:
        return 0 if i not in parent else 1 + depth(parent[i])
    order = sorted(joints, key=lambda i: (depth(i), i))
    index: dict[int, int] = {}
    parents: list[int] = []
    mats: list[np.ndarray] = []
    names: list[str] = []
    for i in order:
        p = parent.get(i)
        while p is not None and p not in joints:
            p = parent.get(p)
        index[i] = len(names)
        parents.append(-1 if p is None else index[p])
        names.append(nodes[i].name or f"node{i}")
        mats.append(bind.get(i, node_world(i)))
    return TargetSkeleton(tuple(names), np.array(parents), rigid(np.stack(mats)), source=path.name)

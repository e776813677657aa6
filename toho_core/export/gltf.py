"""glTF 2.0 (.glb / .gltf) writer: the body as a skinned mesh, the object as its own node, one
animation per take.

Conventions (glTF's own): +Y up, metres, right-handed; rotations are unit quaternions (x, y, z, w);
every animated node uses TRS; sampler times are seconds with LINEAR interpolation (the take is already
baked at its frames/fps, so a non-linear timing curve is in the keys themselves).

Content of one file:
- 55 joint nodes named after SMPL-X joints, parented like SMPL-X; rest translation of a joint = its
  shaped rest position minus its parent's (the pelvis: its world rest position J_rest[0]).
- ``body``: a mesh node (at the scene root, no transform, as glTF wants for skinned meshes) with the
  shaped rest mesh for the take's betas (``bake_shape=True``; ``False`` exports the template body
  with betas 0 and its skeleton), NORMAL, JOINTS_0 (u8) + WEIGHTS_0 (the 4 largest SMPL-X weights,
  renormalised) and a skin whose inverse bind matrices are the inverted rest joint transforms.
- the object as its own mesh node with its own translation/rotation animation.
- PBR materials: a skin tone for the body, a blue for the object.
- Animations: per take, the pelvis translation key is ``J_rest[0] + transl[t]`` (SMPL-X semantics,
  the pelvis sits directly under the scene root), one rotation channel per joint, object T and R.
  Several takes share the body and object nodes (same betas and object mesh required); otherwise
  export them as several files.
- ``root_motion=True`` (:mod:`.root_motion`): a ``root`` node at the scene root, the pelvis's parent,
  keyed with the floor projection of the pelvis and its heading; the pelvis keys its local track
  under it. The root is appended as the skin's last joint (identity inverse bind matrix: it rests
  at the origin), so JOINTS_0 and the other joints' bind matrices are those of the in-place file.
  Without it the file is byte for byte the in-place export.
- ``skeleton=`` a :class:`.retarget.TargetRig` (``export_take(..., rig=FILE)``): the takes retargeted
  onto a user's rig: its bones and rest pose, a skin listing them, no body mesh, the object as above.
Pose correctives (SMPL-X posedirs) have no glTF counterpart and are not exported.
"""

from __future__ import annotations

import base64
import json
import struct
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pygltflib as gl
import torch

from ..geometry.rotations import matrix_to_quaternion
from ..motion.take import Take
from .common import Tracks, continuous_quaternions, one_file_takes, unique_names
from .root_motion import ROOT_BONE, split_root_motion

if TYPE_CHECKING:
    from .retarget import BoundRig, SkeletonAnimation, TargetRig

BODY_COLOR = (0.80, 0.58, 0.47, 1.0)    # linear RGBA, a light skin tone
OBJECT_COLOR = (0.12, 0.40, 0.85, 1.0)  # a distinct blue

_FLOAT, _U8, _U16, _U32 = gl.FLOAT, gl.UNSIGNED_BYTE, gl.UNSIGNED_SHORT, gl.UNSIGNED_INT
_NP = {_FLOAT: np.float32, _U8: np.uint8, _U16: np.uint16, _U32: np.uint32}


class _Builder:
    """Accumulates one binary buffer and the accessors/bufferViews that point into it."""

    def __init__(self, doc: gl.GLTF2):
        self.doc = doc
        self.chunks: list[bytes] = []
        self.size = 0

    def add(self, data: np.ndarray, ctype: int, atype: str, target: int | None = None,
            minmax: bool = False, normalized: bool = False) -> int:
        """Append ``data`` (N, k) as one accessor in its own 4-byte aligned bufferView."""
        arr = np.ascontiguousarray(data, dtype=_NP[ctype])
        raw = arr.tobytes()
        pad = (-len(raw)) % 4
        view = gl.BufferView(buffer=0, byteOffset=self.size, byteLength=len(raw), target=target)
        self.chunks.append(raw + b"\x00" * pad)
        self.size += len(raw) + pad
        self.doc.bufferViews.append(view)
        count = arr.shape[0]
        acc = gl.Accessor(bufferView=len(self.doc.bufferViews) - 1, byteOffset=0, componentType=ctype,
                          count=int(count), type=atype, normalized=True if normalized else None)
        if minmax:
            flat = arr.reshape(count, -1)
            cast = float if ctype == _FLOAT else int
            acc.min = [cast(x) for x in flat.min(0)]
            acc.max = [cast(x) for x in flat.max(0)]
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1

    def blob(self) -> bytes:
        return b"".join(self.chunks)


def _material(name: str, rgba: tuple, metallic: float, roughness: float) -> gl.Material:
    return gl.Material(name=name, pbrMetallicRoughness=gl.PbrMetallicRoughness(
        baseColorFactor=list(rgba), metallicFactor=metallic, roughnessFactor=roughness),
        doubleSided=False)


def _f32_weights(w: np.ndarray) -> np.ndarray:
    """(V, 4) weights as float32 whose sum is 1 to float32 precision (validator: |sum-1| tiny)."""
    w32 = w.astype(np.float32)
    rest = w32[:, 1:].astype(np.float64).sum(1)
    w32[:, 0] = (1.0 - rest).astype(np.float32)  # slot 0 is the largest weight
    return w32


def _unit_f32(v: np.ndarray) -> np.ndarray:
    v = v.astype(np.float32)
    return v / np.linalg.norm(v.astype(np.float64), axis=-1, keepdims=True).astype(np.float32)


def build_document(takes: Sequence[Take], body, bake_shape: bool = True,
                   anim_names: Sequence[str] | None = None,
                   root_motion: bool = False,
                   skeleton: TargetRig | None = None) -> tuple[gl.GLTF2, bytes]:
    """The glTF document and its binary buffer for ``takes`` sharing one body and one object
    (``root_motion``: with a floor root bone above the pelvis, see the module doc; ``skeleton``:
    retargeted onto that rig, see :func:`_add_target_skeleton`)."""
    takes = list(takes)
    rig, names, tracks = one_file_takes(takes, body, bake_shape, anim_names, "glTF")
    if skeleton is not None:
        return _retargeted_document(takes, body, names, tracks, skeleton, root_motion)

    doc, b = _new_document(names, "baked" if bake_shape else "template (betas 0)")
    node_names = set(rig.joint_names) | ({ROOT_BONE} if root_motion else set())
    body_name, obj_name = unique_names(["body", takes[0].obj_name or "object"], node_names)

    # --- skeleton: 55 joint nodes at rest (pelvis at J_rest[0], others at their local offset)
    j0 = len(doc.nodes)
    for j, name in enumerate(rig.joint_names):
        doc.nodes.append(gl.Node(name=name, translation=[float(x) for x in rig.local_offsets[j]],
                                 rotation=[0.0, 0.0, 0.0, 1.0]))
    for j, p in enumerate(rig.parents):
        if p >= 0:
            doc.nodes[j0 + p].children.append(j0 + j)
    root_node = None
    if root_motion:  # the floor root bone at rest: the origin, no rotation; the pelvis under it
        root_node = len(doc.nodes)
        doc.nodes.append(gl.Node(name=ROOT_BONE, translation=[0.0, 0.0, 0.0],
                                 rotation=[0.0, 0.0, 0.0, 1.0], children=[j0]))
        doc.scenes[0].nodes.append(root_node)
    else:
        doc.scenes[0].nodes.append(j0)

    # --- skinned body mesh
    v = rig.vertices.astype(np.float32)
    idx_type = _U16 if len(v) < 65535 else _U32
    attrs = gl.Attributes(
        POSITION=b.add(v, _FLOAT, gl.VEC3, gl.ARRAY_BUFFER, minmax=True),
        NORMAL=b.add(_unit_f32(rig.normals), _FLOAT, gl.VEC3, gl.ARRAY_BUFFER),
        JOINTS_0=b.add(rig.joint_ids, _U8, gl.VEC4, gl.ARRAY_BUFFER),
        WEIGHTS_0=b.add(_f32_weights(rig.joint_weights), _FLOAT, gl.VEC4, gl.ARRAY_BUFFER))
    ind = b.add(rig.faces.reshape(-1), idx_type, gl.SCALAR, gl.ELEMENT_ARRAY_BUFFER)
    doc.meshes.append(gl.Mesh(name=body_name, primitives=[gl.Primitive(
        attributes=attrs, indices=ind, material=0, mode=gl.TRIANGLES)]))
    ibm = np.tile(np.eye(4), (len(rig.joint_names), 1, 1))
    ibm[:, :3, 3] = -rig.rest_joints               # inverse of the rest world transform (no rotation)
    skin_joints = list(range(j0, j0 + len(rig.joint_names)))
    if root_node is not None:   # last, so JOINTS_0 keeps its ids; it rests at the origin
        ibm = np.concatenate([ibm, np.eye(4)[None]])
        skin_joints.append(root_node)
    ibm_acc = b.add(np.transpose(ibm, (0, 2, 1)).reshape(-1, 16), _FLOAT, gl.MAT4)  # column-major
    doc.skins.append(gl.Skin(name="smplx", joints=skin_joints, inverseBindMatrices=ibm_acc,
                             skeleton=j0 if root_node is None else root_node))
    doc.nodes.append(gl.Node(name=body_name, mesh=0, skin=0))
    doc.scenes[0].nodes.append(len(doc.nodes) - 1)

    obj_node = _add_object(doc, b, tracks[0], obj_name)

    # --- one animation per take
    for tr in tracks:
        _add_animation(doc, b, tr, j0, obj_node, root_node)

    blob = b.blob()
    doc.buffers = [gl.Buffer(byteLength=len(blob))]
    return doc, blob


def _add_object(doc: gl.GLTF2, b: _Builder, tr0: Tracks, obj_name: str) -> int:
    """The object's mesh node, placed at the first take's frame 0 (material 1); its node index."""
    ov = tr0.obj_vertices.astype(np.float32)
    oattrs = gl.Attributes(POSITION=b.add(ov, _FLOAT, gl.VEC3, gl.ARRAY_BUFFER, minmax=True),
                           NORMAL=b.add(_unit_f32(tr0.obj_normals), _FLOAT, gl.VEC3, gl.ARRAY_BUFFER))
    oind = b.add(tr0.obj_faces.reshape(-1), _U16 if len(ov) < 65535 else _U32, gl.SCALAR,
                 gl.ELEMENT_ARRAY_BUFFER)
    doc.meshes.append(gl.Mesh(name=obj_name, primitives=[gl.Primitive(
        attributes=oattrs, indices=oind, material=1, mode=gl.TRIANGLES)]))
    obj_node = len(doc.nodes)
    doc.nodes.append(gl.Node(name=obj_name, mesh=len(doc.meshes) - 1, translation=[float(x) for x in tr0.obj_pos[0]],
                             rotation=[float(x) for x in _unit_f32(tr0.obj_quat[0])]))
    doc.scenes[0].nodes.append(obj_node)
    return obj_node


def _new_document(names: Sequence[str], shape: str) -> tuple[gl.GLTF2, _Builder]:
    doc = gl.GLTF2(asset=gl.Asset(version="2.0", generator="TOHO Studio glTF exporter"))
    doc.asset.extras = {"toho": {"up": "+Y", "units": "m", "body_faces": "+Z", "shape": shape,
                                 "takes": list(names)}}
    doc.scene = 0
    doc.scenes = [gl.Scene(name="TOHO", nodes=[])]
    doc.materials = [_material("skin", BODY_COLOR, 0.0, 0.65), _material("object", OBJECT_COLOR, 0.1, 0.4)]
    return doc, _Builder(doc)


def _retargeted_document(takes: list[Take], body, names: list[str], tracks: list[Tracks],
                         skeleton: TargetRig, root_motion: bool = False) -> tuple[gl.GLTF2, bytes]:
    """The takes on a user's rig: its bones (no mesh: the character's mesh is the user's), the
    object as in every file, one animation per take (``root_motion``: the rig's root bone keyed)."""
    bound = skeleton.bind(body, takes[0].betas)
    if root_motion:
        bound.root_bone()           # refuse before any work when the rig has no root bone
    doc, b = _new_document(names, f"retargeted onto {skeleton.path.name}")
    doc.asset.extras["toho"]["rig"] = {"file": skeleton.path.name, "preset": skeleton.mapping.preset,
                                       "scale": round(bound.align.scale, 6)}
    j0 = _add_target_skeleton(doc, b, bound)
    (obj_name,) = unique_names([takes[0].obj_name or "object"], set(bound.rest.names))
    obj_node = _add_object(doc, b, tracks[0], obj_name)
    for take, tr in zip(takes, tracks):
        _add_animation(doc, b, tr, j0, obj_node, anim_on=bound.animate(take, tr.name,
                                                                       root_motion=root_motion))
    blob = b.blob()
    doc.buffers = [gl.Buffer(byteLength=len(blob))]
    return doc, blob


def _add_target_skeleton(doc: gl.GLTF2, b: _Builder, bound: BoundRig) -> int:
    """The rig's bones at rest (its names, tree, local rest transforms in our frame) and a skin
    listing them (importers make an armature from a skin); the first bone's node index."""
    rest = bound.rest
    rot, pos = bound.rest_rot, bound.rest_pos
    quat = matrix_to_quaternion(torch.as_tensor(rot)).numpy()
    j0 = len(doc.nodes)
    for k, name in enumerate(rest.names):
        doc.nodes.append(gl.Node(name=name, translation=[float(x) for x in pos[k]],
                                 rotation=[float(x) for x in _unit_f32(quat[k])]))
    for k, p in enumerate(rest.parents):
        if p >= 0:
            doc.nodes[j0 + p].children.append(j0 + k)
        else:
            doc.scenes[0].nodes.append(j0 + k)
    ibm = np.linalg.inv(rest.rest_world)
    ibm_acc = b.add(np.transpose(ibm, (0, 2, 1)).reshape(-1, 16), _FLOAT, gl.MAT4)
    tops = [j0 + k for k, p in enumerate(rest.parents) if p < 0]
    doc.skins.append(gl.Skin(name="rig", joints=list(range(j0, j0 + rest.n_bones)),
                             inverseBindMatrices=ibm_acc, skeleton=tops[0] if len(tops) == 1 else None))
    return j0


def _add_animation(doc: gl.GLTF2, b: _Builder, tr: Tracks, j0: int, obj_node: int,
                   root_node: int | None = None, anim_on: SkeletonAnimation | None = None) -> None:
    """One take's channels: the joints (ours from ``tr``, or a rig's from ``anim_on``), the object."""
    times = tr.times.astype(np.float32)  # (T,) seconds; one frame gives a constant pose
    t_acc = b.add(times, _FLOAT, gl.SCALAR, minmax=True)
    anim = gl.Animation(name=tr.name, samplers=[], channels=[])

    def channel(node: int, path: str, values: np.ndarray, atype: str) -> None:
        anim.samplers.append(gl.AnimationSampler(input=t_acc, output=b.add(values, _FLOAT, atype),
                                                 interpolation="LINEAR"))
        anim.channels.append(gl.AnimationChannel(sampler=len(anim.samplers) - 1,
                                                 target=gl.AnimationChannelTarget(node=node, path=path)))

    quat = tr.quat
    if anim_on is not None:   # a retargeted rig: its hips' translation, every bone's rotation
        for k in anim_on.keyed_translation:
            channel(j0 + k, "translation", anim_on.pos[:, k], gl.VEC3)
        quat = continuous_quaternions(matrix_to_quaternion(torch.as_tensor(anim_on.rot)).numpy())
    elif root_node is None:
        channel(j0, "translation", tr.root_pos, gl.VEC3)
    else:  # the floor root carries the travel and heading; the pelvis keys the rest under it
        rm = split_root_motion(tr.root_pos, tr.rot[:, 0])
        channel(root_node, "translation", rm.root_pos, gl.VEC3)
        channel(root_node, "rotation", _unit_f32(rm.root_quat), gl.VEC4)
        channel(j0, "translation", rm.pelvis_pos, gl.VEC3)
        quat = quat.copy()
        quat[:, 0] = rm.pelvis_quat
    for j in range(quat.shape[1]):
        channel(j0 + j, "rotation", _unit_f32(quat[:, j]), gl.VEC4)
    channel(obj_node, "translation", tr.obj_pos, gl.VEC3)
    channel(obj_node, "rotation", _unit_f32(tr.obj_quat), gl.VEC4)
    doc.animations.append(anim)


def _json_bytes(doc: gl.GLTF2) -> bytes:
    return doc.gltf_to_json(separators=(",", ":"), indent=None).encode("utf-8")


def encode(takes: Sequence[Take], body, binary: bool = True, bake_shape: bool = True,
           anim_names: Sequence[str] | None = None, root_motion: bool = False,
           rig: TargetRig | None = None) -> bytes:
    """The bytes of a .glb (``binary``) or a self-contained .gltf (buffer as a data URI);
    ``rig``: the takes retargeted onto that skeleton (:mod:`.retarget`)."""
    doc, blob = build_document(takes, body, bake_shape, anim_names, root_motion, skeleton=rig)
    if not binary:
        doc.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        return _json_bytes(doc)
    js = _json_bytes(doc)
    js += b" " * ((-len(js)) % 4)
    blob += b"\x00" * ((-len(blob)) % 4)
    total = 12 + 8 + len(js) + 8 + len(blob)
    return b"".join([struct.pack("<4sII", b"glTF", 2, total),
                     struct.pack("<I4s", len(js), b"JSON"), js,
                     struct.pack("<I4s", len(blob), b"BIN\x00"), blob])


def read_json(data: bytes) -> dict:
    """The JSON part of .glb or .gltf bytes (for tests and tools)."""
    if data[:4] == b"glTF":
        n = struct.unpack_from("<I", data, 12)[0]
        return json.loads(data[20:20 + n])
    return json.loads(data)

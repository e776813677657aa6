"""The FBX scene for one or more takes: skinned body (LimbNode skeleton + Skin/Cluster deformers),
the object as its own animated mesh, materials, one AnimationStack per take.

Conventions (chosen so Blender, Unity, Unreal and Maya import at the right size, Y up):
- Axes: Y up (UpAxis=1, +1), front +Z (FrontAxis=2, +1), X right (CoordAxis=0, +1): right-handed,
  the same frame our data uses, so nothing is rotated on export. (Z-up tools such as Blender add the
  usual +90 degree X rotation on import themselves, as for any Y-up FBX.)
- Units: data in metres with UnitScaleFactor=100 (centimetres per unit), so the file says "1 unit =
  1 m": ufbx reports ``unit_meters == 1``, Blender imports at scale 1, Unity's file scale is 1 and
  Unreal converts to its centimetres itself.
- Rotations: Lcl Rotation in degrees, RotationOrder eEulerXYZ (0): R = Rz @ Ry @ Rx (X applied
  first), keyed per frame with LINEAR interpolation; the Euler track is made continuous
  (:func:`..common.euler_filter`) so interpolation between keys never takes the long way.
- Time: KTime ticks, 46186158000 per second; TimeMode set from the take's fps (custom if unusual).
- Root: the pelvis LimbNode sits under the scene root; its translation key is J_rest[0] + transl[t]
  (SMPL-X semantics). Bind pose = the shaped rest pose (identity joint rotations).
  ``root_motion=True`` (:mod:`..root_motion`): a ``root`` LimbNode at the origin sits above the
  pelvis, keyed with the pelvis's floor projection and its heading (Lcl Rotation (0, yaw, 0), the
  unwrapped yaw in degrees); the pelvis keys its local track under it. The root gets an empty
  Cluster and a BindPose entry (identity) like every other bone. Without it the file is byte for
  byte the in-place export.
- ``skeleton=`` a :class:`..retarget.TargetRig`: the takes on a user's rig (LimbNodes with its names
  and rest pose, no mesh or skin); the object as above.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from ...motion.take import Take
from ..common import Rig, Tracks, euler_filter, one_file_takes, unique_names
from ..root_motion import ROOT_BONE, split_root_motion
from .binary import C, D, I, L, Node, Prop, R, S, arr

if TYPE_CHECKING:
    from ..retarget import BoundRig, SkeletonAnimation, TargetRig

KTIME_PER_SECOND = 46186158000
UNIT_SCALE_FACTOR = 100.0  # centimetres per file unit: our data is in metres
BODY_COLOR = (0.80, 0.58, 0.47)
OBJECT_COLOR = (0.12, 0.40, 0.85)
_TIME_MODES = {120: 1, 100: 2, 60: 3, 50: 4, 48: 5, 30: 6, 25: 10, 24: 11, 1000: 12, 96: 15, 72: 16}
_LINEAR = 0x00000004                    # FbxAnimCurveDef::eInterpolationLinear
_DEFAULT_WEIGHTS = np.array([0x0D050D05], dtype="<u4").view("<f4")[0]  # packed 1/3 tangent weights
# FileId and CreationTime pair that SDK readers accept together with the standard footer id.
_FILE_ID = bytes.fromhex("28b32aebb624ccc2bfc8b02aa92bfcf1")
_CREATION_TIME = "1970-01-01 10:00:00:000"


def ktime(seconds: np.ndarray | float) -> np.ndarray:
    return np.round(np.asarray(seconds, dtype=np.float64) * KTIME_PER_SECOND).astype(np.int64)


def name_class(name: str, cls: str) -> Prop:
    """FBX object names are ``name \\x00\\x01 class`` in binary files."""
    return S(name.encode("utf-8") + b"\x00\x01" + cls.encode("ascii"))


def matrix_prop(m: np.ndarray) -> Prop:
    """4x4 matrix as 16 doubles in FBX (column-major, translation at 12..14) order."""
    return arr("d", np.asarray(m, dtype=np.float64).T.reshape(-1))


def euler_xyz_deg(rot: np.ndarray) -> np.ndarray:
    """(T, ..., 3, 3) -> (T, ..., 3) eEulerXYZ angles in degrees (R = Rz Ry Rx), continuous in T."""
    shape = rot.shape[:-2]
    e = Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_euler("xyz").reshape(shape + (3,))
    return np.degrees(euler_filter(e))  # scipy's extrinsic 'xyz' is FBX's XYZ order


class _Props70:
    def __init__(self, parent: Node):
        self.node = parent.add("Properties70", children=[])

    def p(self, name: str, ptype: str, label: str, flags: str, *values: Prop) -> None:
        self.node.add("P", S(name), S(ptype), S(label), S(flags), *values)

    def vec(self, name: str, ptype: str, v, flags: str = "A") -> None:
        self.p(name, ptype, "", flags, *(D(x) for x in v))


class SceneBuilder:
    """Collects objects and connections, then lays out the top-level FBX sections."""

    def __init__(self, fps: float, creator: str = "TOHO Studio FBX exporter"):
        self.fps = float(fps)
        self.creator = creator
        self.objects = Node("Objects", children=[])
        self.connections = Node("Connections", children=[])
        self.counts: dict[str, int] = {}
        self._next = 1_000_000_000
        self.stacks: list[tuple[str, int]] = []  # (name, stop ktime)

    def new_id(self) -> int:
        self._next += 1
        return self._next

    def obj(self, kind: str, name: str, cls: str, sub: str) -> tuple[int, Node]:
        oid = self.new_id()
        n = self.objects.add(kind, L(oid), name_class(name, cls), S(sub), children=[])
        self.counts[kind] = self.counts.get(kind, 0) + 1
        return oid, n

    def oo(self, child: int, parent: int) -> None:
        self.connections.add("C", S("OO"), L(child), L(parent))

    def op(self, child: int, parent: int, prop: str) -> None:
        self.connections.add("C", S("OP"), L(child), L(parent), S(prop))

    # ------------------------------------------------------------------ objects
    def model(self, name: str, kind: str, t, r_deg, parent: int = 0) -> int:
        mid, n = self.obj("Model", name, "Model", kind)
        n.add("Version", I(232))
        p = _Props70(n)
        p.p("RotationOrder", "enum", "", "", I(0))      # eEulerXYZ
        p.p("RotationActive", "bool", "", "", I(1))
        p.p("InheritType", "enum", "", "", I(1))        # eInheritRSrs
        p.p("ScalingMax", "Vector3D", "Vector", "", D(0), D(0), D(0))
        p.p("DefaultAttributeIndex", "int", "Integer", "", I(0))
        p.vec("Lcl Translation", "Lcl Translation", t)
        p.vec("Lcl Rotation", "Lcl Rotation", r_deg)
        p.vec("Lcl Scaling", "Lcl Scaling", (1.0, 1.0, 1.0))
        n.add("Shading", C(True))
        n.add("Culling", S("CullingOff"))
        self.oo(mid, parent)
        return mid

    def limb_attribute(self, name: str, model: int, size: float) -> None:
        aid, n = self.obj("NodeAttribute", name, "NodeAttribute", "LimbNode")
        p = _Props70(n)
        p.p("Size", "double", "Number", "", D(size))
        n.add("TypeFlags", S("Skeleton"))
        self.oo(aid, model)

    def geometry(self, name: str, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray,
                 model: int) -> int:
        gid, n = self.obj("Geometry", name, "Geometry", "Mesh")
        _Props70(n)
        n.add("GeometryVersion", I(124))
        n.add("Vertices", arr("d", vertices))
        pvi = np.asarray(faces, dtype=np.int64).copy()
        pvi[:, -1] = -pvi[:, -1] - 1          # the last index of each polygon is stored as ~i
        n.add("PolygonVertexIndex", arr("i", pvi))
        ln = n.add("LayerElementNormal", I(0), children=[])
        ln.add("Version", I(101))
        ln.add("Name", S(""))
        ln.add("MappingInformationType", S("ByVertice"))
        ln.add("ReferenceInformationType", S("Direct"))
        ln.add("Normals", arr("d", normals))
        lm = n.add("LayerElementMaterial", I(0), children=[])
        lm.add("Version", I(101))
        lm.add("Name", S(""))
        lm.add("MappingInformationType", S("AllSame"))
        lm.add("ReferenceInformationType", S("IndexToDirect"))
        lm.add("Materials", arr("i", [0]))
        layer = n.add("Layer", I(0), children=[])
        layer.add("Version", I(100))
        for t in ("LayerElementNormal", "LayerElementMaterial"):
            le = layer.add("LayerElement", children=[])
            le.add("Type", S(t))
            le.add("TypedIndex", I(0))
        self.oo(gid, model)
        return gid

    def material(self, name: str, rgb, model: int) -> None:
        mid, n = self.obj("Material", name, "Material", "")
        n.add("Version", I(102))
        n.add("ShadingModel", S("phong"))
        n.add("MultiLayer", I(0))
        p = _Props70(n)
        p.p("ShadingModel", "KString", "", "", S("phong"))
        p.vec("DiffuseColor", "Color", rgb)
        p.p("DiffuseFactor", "Number", "", "A", D(1.0))
        p.vec("AmbientColor", "Color", (0.0, 0.0, 0.0))
        p.vec("SpecularColor", "Color", (0.2, 0.2, 0.2))
        p.p("SpecularFactor", "Number", "", "A", D(0.3))
        p.p("ShininessExponent", "Number", "", "A", D(12.0))
        p.vec("EmissiveColor", "Color", (0.0, 0.0, 0.0))
        p.p("Opacity", "Number", "", "A", D(1.0))
        p.p("ReflectionFactor", "Number", "", "A", D(0.0))
        self.oo(mid, model)

    # ------------------------------------------------------------------ animation
    def stack(self, name: str, stop_s: float) -> int:
        stop = int(ktime(stop_s))
        sid, n = self.obj("AnimationStack", name, "AnimStack", "")
        p = _Props70(n)
        for k, v in (("LocalStart", 0), ("LocalStop", stop), ("ReferenceStart", 0), ("ReferenceStop", stop)):
            p.p(k, "KTime", "Time", "", L(v))
        lid, _ = self.obj("AnimationLayer", "BaseLayer", "AnimLayer", "")
        self.oo(lid, sid)
        self.stacks.append((name, stop))
        return lid

    def curve_node(self, layer: int, model: int, prop: str, short: str, times_k: np.ndarray,
                   values: np.ndarray) -> None:
        """A T or R curve node on ``model`` with three LINEAR curves; values (T, 3)."""
        cid, n = self.obj("AnimationCurveNode", short, "AnimCurveNode", "")
        p = _Props70(n)
        for a, ax in enumerate("XYZ"):
            p.p(f"d|{ax}", "Number", "", "A", D(values[0, a]))
        self.oo(cid, layer)
        self.op(cid, model, prop)
        for a, ax in enumerate("XYZ"):
            kid, k = self.obj("AnimationCurve", "", "AnimCurve", "")
            k.add("Default", D(values[0, a]))
            k.add("KeyVer", I(4008))
            k.add("KeyTime", arr("l", times_k))
            k.add("KeyValueFloat", arr("f", values[:, a]))
            k.add("KeyAttrFlags", arr("i", [_LINEAR]))
            k.add("KeyAttrDataFloat", arr("f", [0.0, 0.0, _DEFAULT_WEIGHTS, 0.0]))
            k.add("KeyAttrRefCount", arr("i", [len(times_k)]))
            self.op(kid, cid, f"d|{ax}")

    # ------------------------------------------------------------------ file sections
    def sections(self) -> list[Node]:
        hdr = Node("FBXHeaderExtension", children=[])
        hdr.add("FBXHeaderVersion", I(1003))
        hdr.add("FBXVersion", I(7400))
        hdr.add("EncryptionType", I(0))
        ts = hdr.add("CreationTimeStamp", children=[])
        for k, v in (("Version", 1000), ("Year", 1970), ("Month", 1), ("Day", 1), ("Hour", 10),
                     ("Minute", 0), ("Second", 0), ("Millisecond", 0)):
            ts.add(k, I(v))
        hdr.add("Creator", S(self.creator))
        si = hdr.add("SceneInfo", name_class("GlobalInfo", "SceneInfo"), S("UserData"), children=[])
        si.add("Type", S("UserData"))
        si.add("Version", I(100))
        md = si.add("MetaData", children=[])
        md.add("Version", I(100))
        for k in ("Title", "Subject", "Author", "Keywords", "Revision", "Comment"):
            md.add(k, S(""))
        _Props70(si)

        gs = Node("GlobalSettings", children=[])
        gs.add("Version", I(1000))
        p = _Props70(gs)
        for k, v in (("UpAxis", 1), ("UpAxisSign", 1), ("FrontAxis", 2), ("FrontAxisSign", 1),
                     ("CoordAxis", 0), ("CoordAxisSign", 1), ("OriginalUpAxis", 1),
                     ("OriginalUpAxisSign", 1)):
            p.p(k, "int", "Integer", "", I(v))
        p.p("UnitScaleFactor", "double", "Number", "", D(UNIT_SCALE_FACTOR))
        p.p("OriginalUnitScaleFactor", "double", "Number", "", D(UNIT_SCALE_FACTOR))
        p.vec("AmbientColor", "ColorRGB", (0.0, 0.0, 0.0), flags="")
        p.p("DefaultCamera", "KString", "", "", S("Producer Perspective"))
        mode = _TIME_MODES.get(int(round(self.fps)), 14) if abs(self.fps - round(self.fps)) < 1e-9 else 14
        p.p("TimeMode", "enum", "", "", I(mode))
        p.p("TimeProtocol", "enum", "", "", I(2))
        p.p("SnapOnFrameMode", "enum", "", "", I(0))
        stop = max((s for _, s in self.stacks), default=0)
        p.p("TimeSpanStart", "KTime", "Time", "", L(0))
        p.p("TimeSpanStop", "KTime", "Time", "", L(stop))
        p.p("CustomFrameRate", "double", "Number", "", D(self.fps))

        docs = Node("Documents", children=[])
        docs.add("Count", I(1))
        d = docs.add("Document", L(self.new_id()), S("Scene"), S("Scene"), children=[])
        dp = _Props70(d)
        dp.p("SourceObject", "object", "", "")
        dp.p("ActiveAnimStackName", "KString", "", "", S(self.stacks[0][0] if self.stacks else ""))
        d.add("RootNode", L(0))

        defs = Node("Definitions", children=[])
        defs.add("Version", I(100))
        defs.add("Count", I(1 + sum(self.counts.values())))
        defs.add("ObjectType", S("GlobalSettings"), children=[]).add("Count", I(1))
        for kind, cnt in self.counts.items():
            defs.add("ObjectType", S(kind), children=[]).add("Count", I(cnt))

        takes = Node("Takes", children=[])
        takes.add("Current", S(self.stacks[0][0] if self.stacks else ""))
        for name, stop in self.stacks:
            t = takes.add("Take", S(name), children=[])
            t.add("FileName", S(f"{name}.tak"))
            t.add("LocalTime", L(0), L(stop))
            t.add("ReferenceTime", L(0), L(stop))

        return [hdr, Node("FileId", [R(_FILE_ID)]), Node("CreationTime", [S(_CREATION_TIME)]),
                Node("Creator", [S(self.creator)]), gs, docs, Node("References", children=[]),
                defs, self.objects, self.connections, takes]


def build_scene(takes: Sequence[Take], body, bake_shape: bool = True,
                stack_names: Sequence[str] | None = None, root_motion: bool = False,
                skeleton: TargetRig | None = None) -> list[Node]:
    """All top-level FBX nodes for ``takes`` (sharing one body and object: same betas and mesh;
    ``root_motion``: with a floor root bone above the pelvis, see the module doc; ``skeleton``:
    retargeted onto that rig, :func:`_retargeted_scene`)."""
    takes = list(takes)
    rig, names, tracks = one_file_takes(takes, body, bake_shape, stack_names, "FBX")
    sb = SceneBuilder(takes[0].fps)
    if skeleton is not None:
        return _retargeted_scene(sb, takes, body, tracks, skeleton, root_motion)
    taken = set(rig.joint_names) | ({ROOT_BONE} if root_motion else set())
    body_name, obj_name = unique_names(["body", takes[0].obj_name or "object"], taken)

    # skeleton: LimbNode models at rest (the bind pose); the root bone rests at the origin
    root_id = None
    if root_motion:
        root_id = sb.model(ROOT_BONE, "LimbNode", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        sb.limb_attribute(ROOT_BONE, root_id, 0.1)
    joint_ids: list[int] = []
    for j, name in enumerate(rig.joint_names):
        top = 0 if root_id is None else root_id
        parent = top if rig.parents[j] < 0 else joint_ids[rig.parents[j]]
        mid = sb.model(name, "LimbNode", rig.local_offsets[j], (0.0, 0.0, 0.0), parent)
        length = float(np.linalg.norm(rig.local_offsets[j])) if j else 0.1
        sb.limb_attribute(name, mid, max(length, 0.01))
        joint_ids.append(mid)

    # body mesh + skin
    mesh_id = sb.model(body_name, "Mesh", (0, 0, 0), (0, 0, 0))
    geo = sb.geometry(body_name, rig.vertices, rig.faces, rig.normals, mesh_id)
    sb.material("skin", BODY_COLOR, mesh_id)
    _skin(sb, rig, geo, mesh_id, joint_ids, body_name, root_id)

    obj_id = _object(sb, tracks[0], obj_name)
    for tr in tracks:
        _animate(sb, tr, joint_ids, obj_id, root_id)
    return sb.sections()


def _object(sb: SceneBuilder, tr0: Tracks, obj_name: str) -> int:
    """The object's mesh model at the first take's frame 0, with its material."""
    obj_id = sb.model(obj_name, "Mesh", tr0.obj_pos[0], euler_xyz_deg(tr0.obj_rot[:1])[0])
    sb.geometry(obj_name, tr0.obj_vertices, tr0.obj_faces, tr0.obj_normals, obj_id)
    sb.material("object", OBJECT_COLOR, obj_id)
    return obj_id


def _retargeted_scene(sb: SceneBuilder, takes: list[Take], body, tracks: list[Tracks],
                      skeleton: TargetRig, root_motion: bool = False) -> list[Node]:
    """The takes on a user's rig: its bones as LimbNodes at their rest (local rotations the rig's
    own, lengths in metres, the top bones carrying the rig's placement in our frame), no mesh
    (the character's mesh is the user's), the object as in every file, one stack per take."""
    bound = skeleton.bind(body, takes[0].betas)
    if root_motion:
        bound.root_bone()           # refuse before any work when the rig has no root bone
    ids = _target_bones(sb, bound)
    (obj_name,) = unique_names([takes[0].obj_name or "object"], set(bound.rest.names))
    obj_id = _object(sb, tracks[0], obj_name)
    for take, tr in zip(takes, tracks):
        _animate(sb, tr, ids, obj_id, anim_on=bound.animate(take, tr.name, root_motion=root_motion))
    return sb.sections()


def _target_bones(sb: SceneBuilder, bound: BoundRig) -> list[int]:
    rest = bound.rest
    eul = euler_xyz_deg(bound.rest_rot[None])[0]                 # (B, 3)
    ids: list[int] = []
    for k, name in enumerate(rest.names):
        p = rest.parents[k]
        mid = sb.model(name, "LimbNode", bound.rest_pos[k], eul[k], 0 if p < 0 else ids[p])
        sb.limb_attribute(name, mid, max(float(np.linalg.norm(bound.rest_pos[k])) if p >= 0 else 0.1,
                                         0.01))
        ids.append(mid)
    return ids


def _skin(sb: SceneBuilder, rig: Rig, geo: int, mesh_id: int, joint_ids: list[int], name: str,
          root_id: int | None = None) -> None:
    """Skin deformer with one Cluster per joint, and the BindPose (mesh at identity); the root bone
    (``root_id``) gets an empty cluster and an identity pose node, after the 55 joints."""
    skin, n = sb.obj("Deformer", name, "Deformer", "Skin")
    n.add("Version", I(101))
    n.add("Link_DeformAcuracy", D(50.0))
    n.add("SkinningType", S("Linear"))
    sb.oo(skin, geo)
    eye = np.eye(4)
    for j, jname in enumerate(rig.joint_names):
        sel = rig.joint_ids == j
        sel &= rig.joint_weights > 0
        verts, slot = np.nonzero(sel)
        cl, c = sb.obj("Deformer", jname, "SubDeformer", "Cluster")
        c.add("Version", I(100))
        c.add("UserData", S(""), S(""))
        if len(verts):
            c.add("Indexes", arr("i", verts))
            c.add("Weights", arr("d", rig.joint_weights[verts, slot]))
        link = np.eye(4)
        link[:3, 3] = rig.rest_joints[j]
        c.add("Transform", matrix_prop(np.linalg.inv(link) @ eye))   # mesh space -> bone space
        c.add("TransformLink", matrix_prop(link))                       # bone world at bind
        sb.oo(cl, skin)
        sb.oo(joint_ids[j], cl)
    if root_id is not None:
        cl, c = sb.obj("Deformer", ROOT_BONE, "SubDeformer", "Cluster")
        c.add("Version", I(100))
        c.add("UserData", S(""), S(""))
        c.add("Transform", matrix_prop(eye))
        c.add("TransformLink", matrix_prop(eye))
        sb.oo(cl, skin)
        sb.oo(root_id, cl)
    pose, n = sb.obj("Pose", name, "Pose", "BindPose")
    n.add("Type", S("BindPose"))
    n.add("Version", I(100))
    n.add("NbPoseNodes", I(1 + len(joint_ids) + (root_id is not None)))
    pn = n.add("PoseNode", children=[])
    pn.add("Node", L(mesh_id))
    pn.add("Matrix", matrix_prop(eye))
    for j, mid in enumerate(joint_ids):
        link = np.eye(4)
        link[:3, 3] = rig.rest_joints[j]
        pn = n.add("PoseNode", children=[])
        pn.add("Node", L(mid))
        pn.add("Matrix", matrix_prop(link))
    if root_id is not None:
        pn = n.add("PoseNode", children=[])
        pn.add("Node", L(root_id))
        pn.add("Matrix", matrix_prop(eye))


def _animate(sb: SceneBuilder, tr: Tracks, joint_ids: list[int], obj_id: int,
             root_id: int | None = None, anim_on: SkeletonAnimation | None = None) -> None:
    """One stack: the joints (ours from ``tr``, or a rig's from ``anim_on``) and the object."""
    layer = sb.stack(tr.name, float(tr.times[-1]))
    tk = ktime(tr.times)
    rot = tr.rot
    if anim_on is not None:    # a retargeted rig: its hips' translation, every bone's rotation
        for k in anim_on.keyed_translation:
            sb.curve_node(layer, joint_ids[k], "Lcl Translation", "T", tk, anim_on.pos[:, k])
        rot = anim_on.rot
    elif root_id is None:
        sb.curve_node(layer, joint_ids[0], "Lcl Translation", "T", tk, tr.root_pos)
    else:  # the floor root carries the travel and heading; the pelvis keys the rest under it
        rm = split_root_motion(tr.root_pos, tr.rot[:, 0])
        zero = np.zeros_like(rm.yaw)
        sb.curve_node(layer, root_id, "Lcl Translation", "T", tk, rm.root_pos)
        sb.curve_node(layer, root_id, "Lcl Rotation", "R", tk,
                      np.stack([zero, np.degrees(rm.yaw), zero], -1))    # yaw only, unwrapped
        sb.curve_node(layer, joint_ids[0], "Lcl Translation", "T", tk, rm.pelvis_pos)
        rot = rot.copy()
        rot[:, 0] = rm.pelvis_rot
    eul = euler_xyz_deg(rot)                         # (T, 55, 3), continuous per joint
    for k in range(eul.shape[1]):
        sb.curve_node(layer, joint_ids[k], "Lcl Rotation", "R", tk, eul[:, k])
    sb.curve_node(layer, obj_id, "Lcl Translation", "T", tk, tr.obj_pos)
    sb.curve_node(layer, obj_id, "Lcl Rotation", "R", tk, euler_xyz_deg(tr.obj_rot))


def encode(takes: Sequence[Take], body, bake_shape: bool = True, compress: bool = True,
           stack_names: Sequence[str] | None = None, root_motion: bool = False,
           rig: TargetRig | None = None) -> bytes:
    """The bytes of a binary FBX 7.4 file for ``takes`` (``root_motion``: see the module doc;
    ``rig``: retargeted onto that skeleton, :mod:`..retarget`)."""
    from .binary import encode as encode_nodes
    return encode_nodes(build_scene(takes, body, bake_shape, stack_names, root_motion, skeleton=rig),
                        compress=compress)

"""Test rigs made in code (no licensed files): a Mixamo-style and an Unreal-mannequin-style human
skeleton with plausible adult proportions, written as FBX (our own SceneBuilder, centimetres, Y
up, bones +Y along themselves, T-pose) and glTF (pygltflib, the mannequin's +X-along-the-bone
frames, A-pose, facing -Z as a Z-up/+Y-forward rig lands in glTF)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib as gl
from scipy.spatial.transform import Rotation

from toho_core.data.synth.kinematics import frame_from
from toho_core.export.fbx.binary import D, encode
from toho_core.export.fbx.scene import SceneBuilder, euler_xyz_deg

FINGERS = ("Thumb", "Index", "Middle", "Ring", "Pinky")


def _mixamo_offsets() -> list[tuple[str, str | None, tuple[float, float, float]]]:
    """(bone, parent, offset in metres, Y up, facing +Z, left = +X, T-pose), about 1.80 m tall."""
    b: list = [("Hips", None, (0.0, 1.00, 0.0)), ("Spine", "Hips", (0, 0.10, -0.01)),
               ("Spine1", "Spine", (0, 0.12, 0)), ("Spine2", "Spine1", (0, 0.13, 0)),
               ("Neck", "Spine2", (0, 0.16, 0.01)), ("Head", "Neck", (0, 0.10, 0.02)),
               ("HeadTop_End", "Head", (0, 0.19, 0.01))]
    for side, sx in (("Left", 1.0), ("Right", -1.0)):
        b += [(f"{side}Eye", "Head", (sx * 0.032, 0.07, 0.08)),
              (f"{side}Shoulder", "Spine2", (sx * 0.06, 0.11, 0.0)),
              (f"{side}Arm", f"{side}Shoulder", (sx * 0.12, 0, 0)),
              (f"{side}ForeArm", f"{side}Arm", (sx * 0.28, 0, 0)),
              (f"{side}Hand", f"{side}ForeArm", (sx * 0.26, 0, 0))]
        base = {"Thumb": (0.03, -0.01, 0.03), "Index": (0.095, 0, 0.025), "Middle": (0.097, 0, 0.005),
                "Ring": (0.09, 0, -0.014), "Pinky": (0.08, 0, -0.032)}
        seg = {"Thumb": (0.035, 0.03, 0.025), "Index": (0.038, 0.024, 0.021),
               "Middle": (0.042, 0.028, 0.022), "Ring": (0.038, 0.026, 0.02), "Pinky": (0.03, 0.02, 0.018)}
        for f in FINGERS:
            x, y, z = base[f]
            b.append((f"{side}Hand{f}1", f"{side}Hand", (sx * x, y, z)))
            for i, length in enumerate(seg[f], start=2):
                d = (sx * length * 0.8, 0, length * 0.6) if f == "Thumb" else (sx * length, 0, 0)
                b.append((f"{side}Hand{f}{i}", f"{side}Hand{f}{i - 1}", d))
        b += [(f"{side}UpLeg", "Hips", (sx * 0.095, -0.06, 0.0)),
              (f"{side}Leg", f"{side}UpLeg", (0, -0.45, 0.005)),
              (f"{side}Foot", f"{side}Leg", (0, -0.42, -0.02)),
              (f"{side}ToeBase", f"{side}Foot", (0, -0.06, 0.13)),
              (f"{side}Toe_End", f"{side}ToeBase", (0, 0, 0.07))]
    return b


def _unreal_offsets() -> list[tuple[str, str | None, tuple[float, float, float]]]:
    """The UE4 mannequin's bone layout (root on the floor, 3 spine bones, twist and IK bones), in
    our frame (Y up, facing +Z, left = +X), metres, A-pose (arms 40 degrees down), ~1.78 m."""
    down = np.radians(40.0)
    b: list = [("root", None, (0, 0, 0)), ("pelvis", "root", (0, 0.97, 0)),
               ("spine_01", "pelvis", (0, 0.11, -0.01)), ("spine_02", "spine_01", (0, 0.14, 0)),
               ("spine_03", "spine_02", (0, 0.14, 0.01)), ("neck_01", "spine_03", (0, 0.16, 0.0)),
               ("head", "neck_01", (0, 0.09, 0.02)),
               ("ik_foot_root", "root", (0, 0, 0)), ("ik_hand_root", "root", (0, 0, 0)),
               ("ik_hand_gun", "ik_hand_root", (-0.5, 1.2, 0.2))]
    for s, sx in (("l", 1.0), ("r", -1.0)):
        arm = np.array([sx * np.cos(down), -np.sin(down), 0.0])
        b += [(f"clavicle_{s}", "spine_03", (sx * 0.05, 0.12, 0.01)),
              (f"upperarm_{s}", f"clavicle_{s}", (sx * 0.14, -0.02, 0)),
              (f"lowerarm_{s}", f"upperarm_{s}", tuple(0.29 * arm)),
              (f"upperarm_twist_01_{s}", f"upperarm_{s}", tuple(0.1 * arm)),
              (f"hand_{s}", f"lowerarm_{s}", tuple(0.255 * arm)),
              (f"lowerarm_twist_01_{s}", f"lowerarm_{s}", tuple(0.15 * arm)),
              (f"ik_foot_{s}", "ik_foot_root", (sx * 0.1, 0.08, -0.02)),
              (f"ik_hand_{s}", "ik_hand_gun", (sx * 0.2, 0, 0))]
        side_ = {"thumb": (0.03, -0.015, 0.03), "index": (0.09, -0.01, 0.025),
                 "middle": (0.092, -0.01, 0.004), "ring": (0.087, -0.01, -0.015),
                 "pinky": (0.078, -0.01, -0.032)}
        lengths = {"thumb": (0.035, 0.03), "index": (0.038, 0.024), "middle": (0.043, 0.028),
                   "ring": (0.039, 0.026), "pinky": (0.03, 0.02)}
        rot = Rotation.from_rotvec([0, 0, -sx * down]).as_matrix()   # the hand follows the arm down
        for f in ("thumb", "index", "middle", "ring", "pinky"):
            b.append((f"{f}_01_{s}", f"hand_{s}", tuple(rot @ np.array(side_[f]) * [sx, 1, 1])))
            for i, length in enumerate(lengths[f], start=2):
                b.append((f"{f}_0{i}_{s}", f"{f}_0{i - 1}_{s}", tuple(rot @ np.array([sx * length, 0, 0]))))
        b += [(f"thigh_{s}", "pelvis", (sx * 0.09, -0.05, 0)),
              (f"thigh_twist_01_{s}", f"thigh_{s}", (0, -0.2, 0)),
              (f"calf_{s}", f"thigh_{s}", (0, -0.44, 0.01)),
              (f"calf_twist_01_{s}", f"calf_{s}", (0, -0.2, 0)),
              (f"foot_{s}", f"calf_{s}", (0, -0.41, -0.02)),
              (f"ball_{s}", f"foot_{s}", (0, -0.06, 0.13))]
    return b


def rest_world(bones, along: int) -> tuple[list[str], list[int], np.ndarray]:
    """Names, parent indices and rest world matrices (B, 4, 4): each bone's local axis ``along``
    (0 = X, 1 = Y) points at its first child, as DCC tools orient bones."""
    names = [n for n, _, _ in bones]
    parents = [-1 if p is None else names.index(p) for _, p, _ in bones]
    pos = np.zeros((len(bones), 3))
    for i, (_, p, off) in enumerate(bones):
        pos[i] = (0 if p is None else pos[names.index(p)]) + np.asarray(off)
    world = np.tile(np.eye(4), (len(bones), 1, 1))
    for i in range(len(bones)):
        kids = [k for k, p in enumerate(parents) if p == i]
        d = pos[kids[0]] - pos[i] if kids and np.linalg.norm(pos[kids[0]] - pos[i]) > 1e-6 else \
            (pos[i] - pos[parents[i]] if parents[i] >= 0 and np.linalg.norm(pos[i] - pos[parents[i]]) > 1e-6
             else np.array([0.0, 1.0, 0.0]))
        side = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 * np.linalg.norm(d) else np.array([1.0, 0, 0])
        f = frame_from(d, side)                        # columns: along, side, cross
        m = f if along == 0 else f[:, [2, 0, 1]]       # +X or +Y along the bone, right-handed
        world[i, :3, :3] = m
        world[i, :3, 3] = pos[i]
    return names, parents, world


def _local(world: np.ndarray, parents: list[int]) -> np.ndarray:
    out = world.copy()
    for i, p in enumerate(parents):
        if p >= 0:
            out[i] = np.linalg.inv(world[p]) @ world[i]
    return out


def mixamo_rig(path: Path) -> Path:
    """A Mixamo-style rig ('mixamorig:' names, T-pose, +Y along bones) as an FBX in centimetres."""
    names, parents, world = rest_world(_mixamo_offsets(), along=1)
    world[:, :3, 3] *= 100.0                                        # centimetres
    local = _local(world, parents)
    sb = SceneBuilder(30.0, creator="test rig")
    ids: list[int] = []
    for i, n in enumerate(names):
        mid = sb.model(f"mixamorig:{n}", "LimbNode", local[i, :3, 3],
                       euler_xyz_deg(local[i:i + 1, :3, :3])[0], 0 if parents[i] < 0 else ids[parents[i]])
        sb.limb_attribute(f"mixamorig:{n}", mid, 10.0)
        ids.append(mid)
    nodes = sb.sections()
    for node in nodes:                          # 1 file unit = 1 cm, as Mixamo's files say
        if node.name == "GlobalSettings":
            for p in node.children[1].children:
                if p.props[0].value in (b"UnitScaleFactor", b"OriginalUnitScaleFactor"):
                    p.props[4] = D(1.0)
    path.write_bytes(encode(nodes))
    return path


def unreal_rig(path: Path) -> Path:
    """An Unreal-mannequin-style rig (A-pose, +X along bones, facing -Z) as a .glb with a skin."""
    names, parents, world = rest_world(_unreal_offsets(), along=0)
    turn = np.eye(4)
    turn[:3, :3] = Rotation.from_euler("y", 180, degrees=True).as_matrix()   # faces -Z
    world = turn @ world
    local = _local(world, parents)
    doc = gl.GLTF2(asset=gl.Asset(version="2.0"), scene=0, scenes=[gl.Scene(nodes=[])])
    for i, n in enumerate(names):
        q = Rotation.from_matrix(local[i, :3, :3]).as_quat()
        doc.nodes.append(gl.Node(name=n, translation=local[i, :3, 3].tolist(), rotation=q.tolist()))
    for i, p in enumerate(parents):
        if p >= 0:
            doc.nodes[p].children.append(i)
        else:
            doc.scenes[0].nodes.append(i)
    ibm = np.linalg.inv(world).transpose(0, 2, 1).astype("<f4").tobytes()
    doc.buffers = [gl.Buffer(byteLength=len(ibm))]
    doc.bufferViews = [gl.BufferView(buffer=0, byteOffset=0, byteLength=len(ibm))]
    doc.accessors = [gl.Accessor(bufferView=0, componentType=gl.FLOAT, count=len(names), type="MAT4")]
    doc.skins = [gl.Skin(name="mannequin", joints=list(range(len(names))), inverseBindMatrices=0)]
    doc.set_binary_blob(ibm)
    path.write_bytes(b"".join(doc.save_to_bytes()))
    return path


def bone_counts() -> dict[str, int]:
    return {"mixamo": len(_mixamo_offsets()), "unreal": len(_unreal_offsets()), "cmu": len(_cmu_offsets())}


def _cmu_offsets() -> list[tuple[str, str | None, tuple[float, float, float]]]:
    """The 31-joint CMU motion-capture skeleton (its BVH conversions' names), T-pose, metres,
    Y up, facing +Z, ~1.75 m: zero-length hip joints, a two-bone neck, one finger and a thumb."""
    b: list = [("Hips", None, (0, 0.95, 0)), ("LowerBack", "Hips", (0, 0.02, -0.01)),
               ("Spine", "LowerBack", (0, 0.13, 0)), ("Spine1", "Spine", (0, 0.13, 0)),
               ("Neck", "Spine1", (0, 0.15, 0)), ("Neck1", "Neck", (0, 0.06, 0.01)),
               ("Head", "Neck1", (0, 0.07, 0.02))]
    for side, short, sx in (("Left", "L", 1.0), ("Right", "R", -1.0)):
        b += [(f"{short}HipJoint", "Hips", (0, 0, 0)),
              (f"{side}UpLeg", f"{short}HipJoint", (sx * 0.1, -0.07, 0.01)),
              (f"{side}Leg", f"{side}UpLeg", (0, -0.43, 0)), (f"{side}Foot", f"{side}Leg", (0, -0.41, -0.02)),
              (f"{side}ToeBase", f"{side}Foot", (0, -0.05, 0.13)),
              (f"{side}Shoulder", "Spine1", (sx * 0.04, 0.1, 0)),
              (f"{side}Arm", f"{side}Shoulder", (sx * 0.15, 0, 0)),
              (f"{side}ForeArm", f"{side}Arm", (sx * 0.28, 0, 0)),
              (f"{side}Hand", f"{side}ForeArm", (sx * 0.25, 0, 0)),
              (f"{side}FingerBase", f"{side}Hand", (sx * 0.03, 0, 0)),
              (f"{side}HandIndex1", f"{side}FingerBase", (sx * 0.07, 0, 0.02)),
              (f"{short}Thumb", f"{side}Hand", (sx * 0.03, -0.01, 0.03))]
    return b


def cmu_rig(path: Path) -> Path:
    """A CMU-style rig as a BVH file in centimetres (HIERARCHY and one frame of rest)."""
    bones = _cmu_offsets()
    kids: dict = {}
    for n, p, _ in bones:
        kids.setdefault(p, []).append(n)
    off = {n: np.asarray(o) * 100 for n, _, o in bones}
    lines = ["HIERARCHY"]

    def visit(n: str, depth: int) -> None:
        ind = "  " * depth
        lines.append(f"{ind}{'ROOT' if depth == 0 else 'JOINT'} {n}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {' '.join(f'{x:.4f}' for x in off[n])}")
        lines.append(f"{ind}  CHANNELS {'6 Xposition Yposition Zposition' if depth == 0 else '3'} "
                     "Zrotation Xrotation Yrotation")
        for k in kids.get(n, []):
            visit(k, depth + 1)
        if n not in kids:
            lines.extend([f"{ind}  End Site", f"{ind}  {{", f"{ind}    OFFSET 0 3 0", f"{ind}  }}"])
        lines.append(f"{ind}}}")
    visit("Hips", 0)
    channels = 6 + 3 * (len(bones) - 1)
    lines += ["MOTION", "Frames: 1", "Frame Time: 0.0333333", " ".join(["0"] * channels)]
    path.write_text("\n".join(lines) + "\n")
    return path

"""Retargeting (#18 item 3): a generated take exported onto a Mixamo-style rig (FBX, centimetres,
T-pose) and an Unreal-mannequin-style rig (glb, A-pose, facing -Z, twist and IK bones), both built
in code (tests/rig_builders.py); read back with ufbx and pygltflib: the rig's bones and tree, no
foot sliding added (the project's skating measure, <= the source's + 0.01), the right hand on the
object (within 1 cm of the source's hand-object distance), and bad rigs/mappings refused with
nothing written."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from rig_builders import (  # the rigs, and their own trees to compare with
    _cmu_offsets,
    _mixamo_offsets,
    _unreal_offsets,
    bone_counts,
    cmu_rig,
    mixamo_rig,
    rest_world,
    unreal_rig,
)
from scipy.spatial import cKDTree
from test_export_fbx import _probe
from test_export_gltf import _errors, _gltf_pose, _load, gltf_validator  # noqa: F401

from toho_core.body import BodyModel
from toho_core.body.skeleton import JOINT_INDEX, JOINT_NAMES, RIGHT_HAND_JOINTS
from toho_core.cli import main
from toho_core.errors import InputError
from toho_core.export import export_take
from toho_core.export.fbx.binary import encode as fbx_encode
from toho_core.export.fbx.scene import SceneBuilder
from toho_core.export.retarget import load_rig, read_mapping
from toho_core.export.retarget.mapping import beside
from toho_core.metrics import foot_skating_ratio, heel_marker_idx
from toho_core.paths import asset

pytestmark = pytest.mark.skipif(
    not all((asset("weights") / f).is_file() for f in ("sampler.pt", "goalnet.pt", "inbetween.pt")),
    reason="no trained weights in assets/weights")

TREES = {"mixamo": _mixamo_offsets, "unreal": _unreal_offsets, "cmu": _cmu_offsets}
PREFIX = {"mixamo": "mixamorig:", "unreal": "", "cmu": ""}


@pytest.fixture(scope="module")
def body():
    return BodyModel.load()


@pytest.fixture(scope="module")
def take(body):
    """A generated drink (walk up, grasp, drink) with the bundled weights, 30 fps."""
    from toho_core.pipeline import Pipeline
    from toho_core.scene import Scene
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        pipe = Pipeline.load(body=body)
        (inter,) = pipe.generate(Scene(task="drink"), 1, seed=3)
        return inter.render(None, None, 30.0)
    finally:
        torch.set_num_threads(n)


@pytest.fixture(scope="module")
def rigs(tmp_path_factory):
    d = tmp_path_factory.mktemp("rigs")
    return {"mixamo": mixamo_rig(d / "hero.fbx"), "unreal": unreal_rig(d / "manny.glb"),
            "cmu": cmu_rig(d / "subject.bvh")}


@pytest.fixture(scope="module")
def source(body, take):
    """Our world joints (T, 55, 3), heel skating, and the right hand's distance to the object."""
    b = take.betas[None].expand(take.n_frames, 10)
    with torch.no_grad():
        out = body(b, take.pose, take.transl)
    joints = out.joints.double().numpy()
    heels = out.markers[:, heel_marker_idx()].double()
    return {"joints": joints, "skate": float(foot_skating_ratio(heels, [0, 1], fps=take.fps)),
            "drift": planted_drift(heels.numpy()), "heels": heels.numpy(),
            "hand": hand_object_distance(take, joints[:, list(RIGHT_HAND_JOINTS)])}


def planted_drift(heels: np.ndarray) -> float:
    """Mean horizontal step (m per frame) of heels (T, 2, 3) while below the skating height."""
    from toho_core.metrics import SKATE_HEIGHT_M
    step = np.linalg.norm(np.diff(heels[..., [0, 2]], axis=0), axis=-1)
    return float(step[heels[1:, :, 1] < SKATE_HEIGHT_M].mean())


HAND = tuple(JOINT_NAMES[j] for j in RIGHT_HAND_JOINTS)   # the right wrist and its 15 finger joints


def hand_object_distance(take, pts: np.ndarray) -> np.ndarray:
    """(T,) nearest distance of hand points (T, H, 3) to the object's surface samples."""
    surf = take.obj_mesh.sample(4000, seed=0) if hasattr(take.obj_mesh, "sample") else take.obj_mesh.vertices
    tree = cKDTree(np.vstack([np.asarray(take.obj_mesh.vertices), surf]))
    rot, tr = take.obj_rot.double().numpy(), take.obj_transl.double().numpy()
    local = np.einsum("tji,thj->thi", rot, pts - tr[:, None])
    return tree.query(local.reshape(-1, 3))[0].reshape(len(pts), -1).min(1)


def _world_from_file(path, names: list[str], frames: int, fps: float, step: int = 1) -> np.ndarray:
    """(T, B, 4, 4) world matrices of the named bones, as the file itself says (re-imported), at
    every ``step``-th frame."""
    if path.suffix == ".fbx":
        r = _probe(path, [f / fps for f in range(0, frames, step)])
        by = {n["name"]: i for i, n in enumerate(r["nodes"])}
        w = np.asarray(r["stacks"][0]["world"])                          # (T, nodes, 4, 4)
        return w[:, [by[n] for n in names]]
    g, blob = _load(path)
    by = {n.name: i for i, n in enumerate(g.nodes)}
    return np.stack([_gltf_pose(g, blob, f)[[by[n] for n in names]] for f in range(0, frames, step)])


def _tree_from_file(path) -> dict[str, str | None]:
    """bone -> parent bone (None at the top) from the re-imported file."""
    if path.suffix == ".fbx":
        r = _probe(path, [0.0])
        nodes = r["nodes"]
        return {n["name"]: (None if nodes[n["parent"]]["root"] else nodes[n["parent"]]["name"])
                for n in nodes if n["attrib"] == "BONE"}
    g, _ = _load(path)
    parent = {c: i for i, n in enumerate(g.nodes) for c in (n.children or [])}
    return {g.nodes[j].name: (g.nodes[parent[j]].name if j in parent else None) for j in g.skins[0].joints}


# ------------------------------------------------------------------------------ the rigs
def test_presets_are_detected_and_the_mapping_saved_beside_the_rig(rigs, tmp_path):
    for key, path in rigs.items():
        rig = load_rig(path, save=True)
        assert rig.mapping.preset == key and rig.mapping_source == "detected"
        assert rig.skeleton.n_bones == bone_counts()[key]
        assert rig.mapping.bones["pelvis"] == PREFIX[key] + ("pelvis" if key == "unreal" else "Hips")
        saved = read_mapping(beside(path))
        assert saved.bones == rig.mapping.bones
        again = load_rig(path)                     # the saved (editable) mapping is used next time
        assert again.mapping_source == "saved"
        beside(path).unlink()
    mixamo = load_rig(rigs["mixamo"])
    assert len(mixamo.mapping.bones) == 54        # all but the jaw
    unreal = load_rig(rigs["unreal"])
    assert "jaw" not in unreal.mapping.bones and unreal.mapping.bones["left_ankle"] == "foot_l"
    assert "ik_foot_l" in unreal.describe()["unmapped_bones"]


def test_rest_alignment_puts_an_a_pose_rig_in_our_t_pose(body, rigs, take):
    """At our rest pose (every joint identity) the A-pose mannequin's arms are horizontal and it
    faces +Z (its file faces -Z)."""
    from toho_core.motion.take import Take
    rest = Take(name="rest", fps=30.0, betas=take.betas, pose=torch.tensor([1.0, 0, 0, 0, 1, 0]).repeat(2, 55, 1),
                transl=torch.zeros(2, 3), obj_transl=take.obj_transl[:2], obj_rot=take.obj_rot[:2],
                obj_mesh=take.obj_mesh)
    bound = load_rig(rigs["unreal"]).bind(body, take.betas)
    from toho_core.export.retarget.skeleton import world_from_local
    anim = bound.animate(rest, ik=False)
    _, wp = world_from_local(anim.rot, anim.pos, bound.rest.parents)
    i = bound.rest.index()
    arm = wp[0, i["hand_l"]] - wp[0, i["upperarm_l"]]
    assert abs(arm[1]) < 0.01 * np.linalg.norm(arm) and arm[0] > 0.5       # horizontal, to +X (left)
    toe = wp[0, i["ball_l"]] - wp[0, i["foot_l"]]
    assert toe[2] > 0.1                                                      # toes point +Z
    assert 0.9 < bound.align.scale < 1.2


# ------------------------------------------------------------------------------ the transfer
@pytest.mark.parametrize("key,ext", [("mixamo", "fbx"), ("mixamo", "glb"), ("unreal", "glb"), ("unreal", "fbx"),
                                     ("cmu", "glb")])
def test_retargeted_take_reimports_keeps_feet_and_the_hand_on_the_object(tmp_path, body, take, rigs,
                                                                          source, key, ext):
    rig = load_rig(rigs[key])
    (path,) = export_take(take, tmp_path / f"{key}.{ext}", body=body, rig=rig)
    # the rig's bones and tree, read back
    want = {PREFIX[key] + n: (None if p is None else PREFIX[key] + p) for n, p, _ in TREES[key]()}
    assert _tree_from_file(path) == want
    names = list(rig.skeleton.names)
    world = _world_from_file(path, names, take.n_frames, take.fps)          # (T, B, 4, 4)
    bound = rig.bind(body, take.betas)
    idx = {n: i for i, n in enumerate(names)}
    # feet: the heel the skating measure looks at, carried by the rig's ankle bone
    heels = []
    for side, off in bound.heel_offsets().items():
        w = world[:, idx[rig.mapping.bones[f"{side}_ankle"]]]
        heels.append(w[:, :3, 3] + np.einsum("tij,j->ti", w[:, :3, :3], off))
    skate = float(foot_skating_ratio(np.stack(heels, 1), [0, 1], fps=take.fps))
    assert skate <= source["skate"] + 0.01, (skate, source["skate"])
    # finer than the ratio: a planted heel (below 5 cm) drifts no more per frame than ours, scaled
    drift = planted_drift(np.stack(heels, 1))
    assert drift <= bound.align.scale * source["drift"] + 1e-4, (drift, source["drift"])
    assert np.stack(heels, 1)[..., 1].min() > -0.02                         # not through the floor
    # the right hand on the object: the rig's wrist and finger bones vs the object's track
    mapped = [n for n in HAND if n in rig.mapping.bones]      # a CMU rig: wrist, index1, thumb1
    d_rig = hand_object_distance(take, world[:, [idx[rig.mapping.bones[n]] for n in mapped]][..., :3, 3])
    d_src = hand_object_distance(take, source["joints"][:, [JOINT_INDEX[n] for n in mapped]])
    hold = source["hand"] < 0.03
    assert hold.sum() > 30
    gap = np.abs(d_rig[hold] - d_src[hold])
    assert gap.max() < 0.01, gap.max()
    wrist = world[:, idx[rig.mapping.bones["right_wrist"]], :3, 3]
    # on our wrist (to a fraction of a millimetre where our arm is at full stretch and the rig's,
    # IK-clamped at 99.9 % of its length, falls just short)
    np.testing.assert_allclose(wrist[hold], source["joints"][hold, JOINT_INDEX["right_wrist"]], atol=2e-3)
    # the hips travel like our pelvis, scaled about the grasp spot
    hips = world[:, idx[rig.mapping.bones["pelvis"]], :3, 3]
    g = take.meta["grasp_frame"]
    np.testing.assert_allclose(hips[g, [0, 2]], source["joints"][g, 0, [0, 2]], atol=1e-4)


def test_without_ik_the_hand_misses_the_object_and_planted_feet_slide(body, take, rigs, source):
    """The IK is what keeps the hand and the feet: the rotation transfer alone leaves the wrist
    centimetres off and the heels sliding where ours stand still (the Mixamo-style rig is
    proportioned unlike us)."""
    from toho_core.metrics import SKATE_HEIGHT_M
    bound = load_rig(rigs["mixamo"]).bind(body, take.betas)
    from toho_core.export.retarget.skeleton import world_from_local
    hold = source["hand"] < 0.03
    ours = source["heels"]                                                      # (T, 2, 3)
    step = np.linalg.norm(np.diff(ours[..., [0, 2]], axis=0), axis=-1)        # (T-1, 2)
    still = (ours[1:, :, 1] < SKATE_HEIGHT_M) & (step < 1e-3)                  # our planted heels
    assert still.sum() > 30
    off, slide = {}, {}
    for ik in (False, True):
        anim = bound.animate(take, ik=ik)
        wr, wp = world_from_local(anim.rot, anim.pos, bound.rest.parents)
        wrist = wp[:, bound.bone["right_wrist"]]
        off[ik] = np.linalg.norm(wrist - source["joints"][:, JOINT_INDEX["right_wrist"]], axis=-1)[hold].max()
        heels = []
        for side, o in bound.heel_offsets().items():
            b = bound.bone[f"{side}_ankle"]
            heels.append(wp[:, b] + np.einsum("tij,j->ti", wr[:, b], o))
        rig = np.linalg.norm(np.diff(np.stack(heels, 1)[..., [0, 2]], axis=0), axis=-1)
        slide[ik] = float(rig[still].mean())              # m a frame where our heel stands still
    assert off[False] > 0.03 and off[True] < 2e-3, off
    assert slide[True] < 5e-4 and slide[False] > 2 * slide[True], slide


def test_retargeted_glb_validates(tmp_path, body, take, rigs, gltf_validator):  # noqa: F811
    (path,) = export_take(take, tmp_path / "v.glb", body=body, rig=rigs["unreal"])
    (report,) = gltf_validator([path])
    assert _errors(report) == []


def test_cli_rig_and_edited_mapping(tmp_path, body, take, rigs, capsys, monkeypatch):
    from toho_core.export import amass
    motion = tmp_path / "drink.npz"
    motion.write_bytes(amass.encode([take], body))
    rig = tmp_path / "hero.fbx"
    rig.write_bytes(rigs["mixamo"].read_bytes())
    out = tmp_path / "hero_drink.fbx"
    assert main(["export", str(motion), "--out", str(out), "--rig", str(rig), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["rig"]["preset"] == "mixamo" and info["rig"]["mapping_source"] == "detected"
    assert out.is_file() and beside(rig).is_file()
    # an edited mapping: unmap the eyes (their bones then keep the head's rest pose)
    m = json.loads(beside(rig).read_text())
    del m["bones"]["left_eye_smplhf"], m["bones"]["right_eye_smplhf"]
    edited = tmp_path / "my_map.json"
    edited.write_text(json.dumps(m))
    out2 = tmp_path / "hero_drink.glb"
    assert main(["export", str(motion), "--out", str(out2), "--rig", str(rig), "--rig-map", str(edited),
                 "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["rig"]["mapping_source"] == "file" and info["rig"]["mapped_joints"] == 52
    assert "mixamorig:LeftEye" in info["rig"]["unmapped_bones"]


# ------------------------------------------------------------------------------ bad input
def _no_skeleton_fbx(path):
    sb = SceneBuilder(30.0)
    sb.model("prop", "Null", (0, 0, 0), (0, 0, 0))
    path.write_bytes(fbx_encode(sb.sections()))
    return path


def _no_skeleton_glb(path):
    import pygltflib as gl
    doc = gl.GLTF2(asset=gl.Asset(version="2.0"), scene=0, scenes=[gl.Scene(nodes=[0])],
                   nodes=[gl.Node(name="prop")])
    path.write_bytes(b"".join(doc.save_to_bytes()))
    return path


@pytest.mark.parametrize("case", ["no-skeleton-fbx", "no-skeleton-glb", "garbage-fbx", "garbage-glb",
                                  "empty", "missing-file", "mapping-misses-joints", "mapping-bad-bone",
                                  "no-preset", "bvh-out"])
def test_bad_rigs_and_mappings_are_refused_and_nothing_is_written(tmp_path, body, take, rigs, case, capsys):
    from toho_core.export import amass
    motion = tmp_path / "m.npz"
    motion.write_bytes(amass.encode([take], body))
    out = tmp_path / "out.fbx"
    extra: list[str] = []
    rig = tmp_path / "rig.fbx"
    if case == "no-skeleton-fbx":
        _no_skeleton_fbx(rig)
        needle = "has no skeleton"
    elif case == "no-skeleton-glb":
        rig = _no_skeleton_glb(tmp_path / "rig.glb")
        needle = "has no skeleton"
    elif case == "garbage-fbx":
        rig.write_bytes(b"this is not an fbx file" * 10)
        needle = "cannot read the rig 'rig.fbx' as FBX"
    elif case == "garbage-glb":
        rig = tmp_path / "rig.glb"
        rig.write_bytes(b"glTF\x02\x00\x00\x00garbage")
        needle = "cannot read the rig 'rig.glb' as glTF"
    elif case == "empty":
        rig.write_bytes(b"")
        needle = "is empty"
    elif case == "missing-file":
        needle = "does not exist"
    elif case == "mapping-misses-joints":
        rig.write_bytes(rigs["mixamo"].read_bytes())
        m = load_rig(rig).mapping.to_dict("rig.fbx")
        del m["bones"]["left_knee"], m["bones"]["right_wrist"]
        (tmp_path / "map.json").write_text(json.dumps(m))
        extra = ["--rig-map", str(tmp_path / "map.json")]
        needle = "misses required joints: left_knee, right_wrist"
    elif case == "mapping-bad-bone":
        rig.write_bytes(rigs["mixamo"].read_bytes())
        m = load_rig(rig).mapping.to_dict("rig.fbx")
        m["bones"]["head"] = "mixamorig:Skull"
        (tmp_path / "map.json").write_text(json.dumps(m))
        extra = ["--rig-map", str(tmp_path / "map.json")]
        needle = "head -> 'mixamorig:Skull'"
    elif case == "no-preset":
        names, parents, world = rest_world([(f"bone{i}", None if i == 0 else f"bone{i - 1}", (0, 0.1, 0))
                                            for i in range(5)], along=1)
        sb = SceneBuilder(30.0)
        ids: list[int] = []
        for i, n in enumerate(names):
            ids.append(sb.model(n, "LimbNode", (0, 0.1, 0), (0, 0, 0), 0 if i == 0 else ids[-1]))
            sb.limb_attribute(n, ids[-1], 0.1)
        rig.write_bytes(fbx_encode(sb.sections()))
        needle = "follows none of the presets"
    else:
        rig.write_bytes(rigs["mixamo"].read_bytes())
        out = tmp_path / "out.bvh"
        needle = "--rig retargets a skeleton in a glb, gltf or fbx file"
    rc = main(["export", str(motion), "--out", str(out), "--rig", str(rig), *extra])
    err = capsys.readouterr().err
    assert rc != 0 and needle in err, err
    assert not out.exists()
    assert not beside(rig).exists()
    with pytest.raises(InputError, match=r"rig|mapping|bones|joints"):
        if case != "bvh-out":
            export_take(take, out, body=body, rig=rig, rig_map=extra[1] if extra else None)
        else:
            raise InputError("rig")
    assert not out.exists()


# ------------------------------------------------------------------------------ Blender (optional)
def test_blender_reimports_the_retargeted_fbx_and_glb(tmp_path, body, take, rigs, source):
    """Blender's own importers (bpy 4.2 was used): one armature with the rig's bones and tree, and
    its right wrist on ours at a frame where the hand holds the object (Blender is Z up)."""
    bpy = pytest.importorskip("bpy")
    frame = int(take.meta["grasp_frame"]) + 10
    x, y, z = source["joints"][frame, JOINT_INDEX["right_wrist"]]
    for key in ("mixamo", "unreal", "cmu"):
        rig = load_rig(rigs[key])
        for ext in ("fbx", "glb"):
            (path,) = export_take(take, tmp_path / f"{key}.{ext}", body=body, rig=rig)
            bpy.ops.wm.read_factory_settings(use_empty=True)
            if ext == "fbx":
                bpy.ops.import_scene.fbx(filepath=str(path))
                bpy.context.scene.frame_set(frame + 1)         # FBX keys land on frames 1..T
            else:
                bpy.ops.import_scene.gltf(filepath=str(path))
                f = frame / take.fps * bpy.context.scene.render.fps  # glTF keys seconds at 24 fps
                bpy.context.scene.frame_set(int(f), subframe=f - int(f))
            (arm,) = [o for o in bpy.data.objects if o.type == "ARMATURE"]
            bones = {b.name: (b.parent.name if b.parent else None) for b in arm.data.bones}
            want = {PREFIX[key] + n: (None if p is None else PREFIX[key] + p) for n, p, _ in TREES[key]()}
            assert bones == want
            w = arm.matrix_world @ arm.pose.bones[rig.mapping.bones["right_wrist"]].head
            assert np.linalg.norm(np.array(w) - [x, -z, y]) < 0.002


# ------------------------------------------------------------------------------ studio dialog
@pytest.mark.gui
def test_export_dialog_target_rig_shows_the_preset_and_exports_onto_it(qapp, qtbot, tmp_path, body,
                                                                       take, rigs):
    from app.qt.document import Document
    from app.views.export_dialog import ExportDialog
    doc = Document()
    doc.set_body(body)
    dlg = ExportDialog(doc)
    qtbot.addWidget(dlg)
    dlg.takes = lambda: [take]
    dlg.format.setCurrentIndex(dlg.format.findData("bvh"))
    assert not dlg.rig_box.isEnabled()
    dlg.format.setCurrentIndex(dlg.format.findData("glb"))
    assert dlg.rig_box.isEnabled() and "rig" not in dlg.options()
    dlg.rig_path.setText(str(rigs["unreal"]))
    with qtbot.waitSignal(dlg.rig_detected, timeout=60_000):
        dlg._detect_rig()
    assert "68 bones, Unreal mannequin (detected)" in dlg.rig_info.text()
    assert dlg.options()["rig"] == str(rigs["unreal"])
    out = tmp_path / "dialog.glb"
    dlg.path.setText(str(out))
    with qtbot.waitSignal(dlg.job.finished, timeout=120_000):
        dlg.start()
    g, _ = _load(out)
    assert {n.name for n in g.nodes} >= {"pelvis", "thigh_l", "ik_hand_gun"}
    assert len(g.skins[0].joints) == 68


# ------------------------------------------------------------------------------ root motion
@pytest.mark.parametrize("ext", ["glb", "fbx"])
def test_root_motion_keys_the_rigs_root_bone_and_keeps_every_world_bone(tmp_path, body, take, rigs, ext):
    """The mannequin's ``root`` carries the hips' floor travel and heading; re-imported, every bone's
    world position is the in-place retarget's (within 1 mm). A rig whose hips are its top bone
    (the Mixamo-style one) is refused by name, nothing written."""
    rig = load_rig(rigs["unreal"])
    (flat,) = export_take(take, tmp_path / f"flat.{ext}", body=body, rig=rig)
    (rooted,) = export_take(take, tmp_path / f"rooted.{ext}", body=body, rig=rig, root_motion=True)
    names = list(rig.skeleton.names)
    w0 = _world_from_file(flat, names, take.n_frames, take.fps, step=4)     # every 4th frame
    w1 = _world_from_file(rooted, names, take.n_frames, take.fps, step=4)
    frames = len(w0)
    i = {n: k for k, n in enumerate(names)}
    par = rig.skeleton.parents

    def under_hips(k: int) -> bool:
        while k >= 0 and names[k] != "pelvis":
            k = int(par[k])
        return k >= 0
    body_bones = [k for k in range(len(names)) if under_hips(k)]           # not root and its IK bones
    assert len(body_bones) == len(names) - 8                               # root, 7 IK bones
    np.testing.assert_allclose(w1[:, body_bones, :3, 3], w0[:, body_bones, :3, 3], atol=1e-3)
    root, hips = w1[:, i["root"]], w1[:, i["pelvis"]]
    np.testing.assert_allclose(root[:, 1, 3], 0.0, atol=1e-6)                  # on the floor
    np.testing.assert_allclose(root[:, [0, 2], 3], hips[:, [0, 2], 3], atol=1e-4)   # under the hips
    rest = rig.bind(body, take.betas).rest.rest_world[i["root"]]
    turn = root[:, :3, :3] @ rest[:3, :3].T                                  # its turn from rest
    np.testing.assert_allclose(turn[:, :, 1], np.tile([0.0, 1.0, 0.0], (frames, 1)), atol=1e-5)  # yaw only
    assert np.linalg.norm(np.diff(root[:, [0, 2], 3], axis=0), axis=1).sum() > 1.0    # it travels (1.5 m)
    np.testing.assert_allclose(w0[:, i["root"]], np.tile(rest, (frames, 1, 1)), atol=1e-5)  # in place: at rest
    out = tmp_path / f"mixamo_rooted.{ext}"
    with pytest.raises(InputError, match=r"no bone above its hips \('mixamorig:Hips'\)"):
        export_take(take, out, body=body, rig=rigs["mixamo"], root_motion=True)
    assert not out.exists()

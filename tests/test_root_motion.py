"""Root-motion export (#18 item 4): a ``root`` bone on the floor under the pelvis carries the
horizontal travel and the heading; re-imported (pygltflib, ufbx) the world joints are the source
take's within 1 mm, and without the option the files are the in-place export, byte for byte."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation
from test_export_fbx import _probe
from test_export_gltf import _accessor, _errors, _gltf_pose, _load, gltf_validator  # noqa: F401

from toho_core.batch.spec import read_spec
from toho_core.batch.take import export_files
from toho_core.body import JOINT_NAMES, save_body_npz
from toho_core.cli import main
from toho_core.export import export_take
from toho_core.export.demo import make_blended_fixture_body, make_demo_take
from toho_core.export.gltf import read_json
from toho_core.export.root_motion import ROOT_BONE, heading, split_root_motion, yaw_matrices

FRAMES = (0, 11, 23, 36, 47)


@pytest.fixture(scope="module")
def body():
    return make_blended_fixture_body()


@pytest.fixture(scope="module")
def take():
    """Walks ~0.8 m forward and sideways and turns ~200 degrees (past +-180: the unwrap matters)."""
    return make_demo_take(n_frames=48, fps=30.0, name="walk")


@pytest.fixture(scope="module")
def source(body, take):
    """The source take's world joints (T, 55, 3) and world pelvis position (T, 3)."""
    with torch.no_grad():
        out = body(take.betas[None].expand(take.n_frames, 10), take.pose, take.transl)
    j_rest = body.rest_joints(take.betas[None])[0].detach().double().numpy()
    return out, j_rest[0] + take.transl.double().numpy()


def _is_yaw(m: np.ndarray, atol: float = 1e-5) -> bool:
    """A rotation about +Y only: +Y maps to +Y."""
    return np.allclose(m[..., 1, :], [0, 1, 0], atol=atol) and np.allclose(m[..., :, 1], [0, 1, 0], atol=atol)


# ------------------------------------------------------------------------------ the split itself
def test_heading_is_exact_for_a_yaw_and_a_tilt_and_unwraps():
    yaw = np.linspace(-0.5, 7.0, 60)                        # more than a full turn
    tilt = Rotation.from_euler("x", 0.4 * np.sin(np.arange(60))[:, None]).as_matrix()     # lean fore/aft
    roll = Rotation.from_euler("z", 0.3 * np.cos(np.arange(60))[:, None]).as_matrix()     # lean sideways
    np.testing.assert_allclose(heading(yaw_matrices(yaw) @ tilt), yaw, atol=1e-12)
    np.testing.assert_allclose(heading(yaw_matrices(yaw) @ roll), yaw, atol=1e-12)
    # upside down about a horizontal axis has no heading: hold the previous frame's, never jump
    r = yaw_matrices(np.array([0.3, 0.4, 0.5, 0.6]))
    r[2] = Rotation.from_euler("x", np.pi).as_matrix()
    np.testing.assert_allclose(heading(r), [0.3, 0.4, 0.4, 0.6], atol=1e-12)
    r[0] = r[2]
    np.testing.assert_allclose(heading(r)[:2], [0.4, 0.4], atol=1e-12)   # leading: the first defined


def test_split_recomposes_the_pelvis_and_keeps_the_root_on_the_floor():
    g = np.random.default_rng(4)
    t = 50
    wobble = 0.4 * np.sin(0.2 * np.arange(t)[:, None] + g.uniform(0, 6, size=3))      # (T, 3) smooth
    rot = yaw_matrices(np.linspace(0, 5.0, t)) @ Rotation.from_rotvec(wobble).as_matrix()
    pos = np.c_[g.normal(size=t), 0.9 + 0.05 * g.normal(size=t), g.normal(size=t)]
    rm = split_root_motion(pos, rot)
    assert np.all(rm.root_pos[:, 1] == 0.0)
    np.testing.assert_array_equal(rm.root_pos[:, [0, 2]], pos[:, [0, 2]])
    assert _is_yaw(rm.root_rot, 1e-12)
    np.testing.assert_allclose(rm.root_rot @ rm.pelvis_rot, rot, atol=1e-12)
    np.testing.assert_allclose(rm.root_pos + np.einsum("tij,tj->ti", rm.root_rot, rm.pelvis_pos), pos,
                               atol=1e-12)
    np.testing.assert_allclose(rm.pelvis_pos[:, [0, 2]], 0.0, atol=1e-12)   # straight above the root
    assert np.abs(np.diff(rm.yaw)).max() < 0.5 and rm.yaw[-1] > 4.0      # continuous, not wrapped
    np.testing.assert_allclose(Rotation.from_quat(rm.root_quat).as_matrix(), rm.root_rot, atol=1e-12)
    np.testing.assert_allclose(Rotation.from_quat(rm.pelvis_quat).as_matrix(), rm.pelvis_rot, atol=1e-12)
    assert ((rm.root_quat[1:] * rm.root_quat[:-1]).sum(1) > 0).all()
    assert ((rm.pelvis_quat[1:] * rm.pelvis_quat[:-1]).sum(1) > 0).all()


# ------------------------------------------------------------------------------ glTF
def _tracks(g, blob, node: int) -> dict[str, np.ndarray]:
    anim = g.animations[0]
    return {ch.target.path: _accessor(g, blob, anim.samplers[ch.sampler].output).astype(float)
            for ch in anim.channels if ch.target.node == node}


@pytest.mark.parametrize("ext", ["glb", "gltf"])
def test_gltf_root_bone_carries_travel_and_heading_and_world_joints_match(tmp_path, body, take, source, ext):
    out, pelvis_world = source
    (flat,) = export_take(take, tmp_path / f"flat.{ext}", body=body)
    (rooted,) = export_take(take, tmp_path / f"rooted.{ext}", body=body, root_motion=True)
    g0, _ = _load(flat)
    g, blob = _load(rooted)
    names = [n.name for n in g.nodes]
    # one bone more, at the top: scene roots are root, body, object; the pelvis is the root's child
    assert len(g.skins[0].joints) == len(g0.skins[0].joints) + 1 == 56
    root, pelvis = names.index(ROOT_BONE), names.index("pelvis")
    assert g.skins[0].joints == [names.index(n) for n in JOINT_NAMES] + [root]
    assert g.skins[0].skeleton == root
    assert g.nodes[root].children == [pelvis] and root in g.scenes[0].nodes
    assert pelvis not in g.scenes[0].nodes and names.index("pelvis") in g0.scenes[0].nodes
    assert g.nodes[root].translation == [0.0, 0.0, 0.0] and g.nodes[root].rotation == [0, 0, 0, 1]
    ibm = _accessor(g, blob, g.skins[0].inverseBindMatrices).reshape(-1, 4, 4)
    np.testing.assert_array_equal(ibm[-1], np.eye(4))
    # the root's track: on the floor, under the pelvis, yaw only and continuous
    tr = _tracks(g, blob, root)
    assert np.all(tr["translation"][:, 1] == 0.0)
    np.testing.assert_allclose(tr["translation"][:, [0, 2]], pelvis_world[:, [0, 2]], atol=1e-6)
    q = tr["rotation"]
    np.testing.assert_allclose(q[:, [0, 2]], 0.0, atol=0)
    assert ((q[1:] * q[:-1]).sum(1) > 0).all()                       # no sign flip between keys
    yaw = 2 * np.arctan2(q[:, 1], q[:, 3])
    assert np.ptp(np.unwrap(yaw)) > np.radians(180)                   # the take really turns
    # the pelvis keeps only what is left: straight above the root, at the pelvis height
    pt = _tracks(g, blob, pelvis)["translation"]
    np.testing.assert_allclose(pt[:, [0, 2]], 0.0, atol=1e-6)
    np.testing.assert_allclose(pt[:, 1], pelvis_world[:, 1], atol=1e-6)
    # must show: world joints from the file's animation = the source take's, within 1 mm
    prim = g.meshes[g.nodes[names.index("body")].mesh].primitives[0]
    v = _accessor(g, blob, prim.attributes.POSITION).astype(float)
    jid = _accessor(g, blob, prim.attributes.JOINTS_0).astype(int)
    w = _accessor(g, blob, prim.attributes.WEIGHTS_0).astype(float)
    ibm_t = ibm.transpose(0, 2, 1)
    box = names.index("box")
    for f in FRAMES:
        world = _gltf_pose(g, blob, f)
        joints = world[g.skins[0].joints]
        assert np.abs(joints[:55, :3, 3] - out.joints[f].numpy()).max() < 1e-3, f
        np.testing.assert_allclose(joints[:55, :3, :3], out.transforms[f, :, :3, :3].numpy(), atol=1e-4)
        skin = joints @ ibm_t
        m = np.einsum("vk,vkrc->vrc", w, skin[jid])
        posed = np.einsum("vrc,vc->vr", m[:, :3, :3], v) + m[:, :3, 3]
        assert np.abs(posed - out.vertices[f].numpy()).max() < 1e-3
        np.testing.assert_allclose(world[box], take.object_matrices()[f], atol=1e-5)   # unaffected


def test_root_motion_gltf_validates_with_zero_errors(tmp_path, gltf_validator, body, take):  # noqa: F811
    other = make_demo_take(n_frames=12, fps=24.0, name="second", seed=3, betas=take.betas)
    files = export_take([take, other], tmp_path / "rm.glb", body=body, root_motion=True)
    files += export_take(take, tmp_path / "rm.gltf", body=body, root_motion=True, bake_shape=False)
    for f, rep in zip(files, gltf_validator(files)):
        assert rep["issues"]["numErrors"] == 0, (f.name, _errors(rep)[:5])
        assert rep["info"]["hasSkins"]
    assert read_json(files[0].read_bytes())["animations"][1]["name"] == "second"


def test_an_object_named_root_does_not_clash_with_the_bone(tmp_path, body, take):
    import dataclasses
    named = dataclasses.replace(take, obj_name="root")
    (path,) = export_take(named, tmp_path / "clash.glb", body=body, root_motion=True)
    names = [n["name"] for n in read_json(path.read_bytes())["nodes"]]
    assert names.count("root") == 1 and "root_2" in names
    (flat,) = export_take(named, tmp_path / "flat.glb", body=body)
    assert "root" in [n["name"] for n in read_json(flat.read_bytes())["nodes"]]   # in place: as before


# ------------------------------------------------------------------------------ FBX
def test_fbx_root_bone_carries_travel_and_heading_and_world_joints_match(tmp_path, body, take, source):
    out, pelvis_world = source
    (flat,) = export_take(take, tmp_path / "flat.fbx", body=body)
    (rooted,) = export_take(take, tmp_path / "rooted.fbx", body=body, root_motion=True)
    r0 = _probe(flat, [0.0])
    r = _probe(rooted, [f / take.fps for f in FRAMES])
    assert r["warnings"] == []
    bones = [n["name"] for n in r["nodes"] if n["attrib"] == "BONE"]
    assert len(bones) == len([n for n in r0["nodes"] if n["attrib"] == "BONE"]) + 1 == 56
    assert sorted(bones) == sorted([*JOINT_NAMES, ROOT_BONE])
    names = [n["name"] for n in r["nodes"]]
    root, pelvis = names.index(ROOT_BONE), names.index("pelvis")
    assert r["nodes"][r["nodes"][root]["parent"]]["root"]            # the root bone is at the top
    assert r["nodes"][pelvis]["parent"] == root
    (mesh,) = [m for m in r["meshes"] if m["name"] == "body"]
    clusters = mesh["skins"][0]["clusters"]
    assert {r["nodes"][c["bone"]]["name"] for c in clusters} == {*JOINT_NAMES, ROOT_BONE}
    rest = np.array(mesh["vertices"])
    idx = [names.index(n) for n in JOINT_NAMES]
    box = names.index("box")
    (stack,) = r["stacks"]
    yaws = []
    for k, f in enumerate(FRAMES):
        world = np.array(stack["world"][k])                           # (nodes, 4, 4)
        rw = world[root]
        assert abs(rw[1, 3]) < 1e-9                                   # on the floor
        np.testing.assert_allclose(rw[[0, 2], 3], pelvis_world[f, [0, 2]], atol=1e-5)
        assert _is_yaw(rw[:3, :3])
        yaws.append(np.arctan2(rw[0, 2], rw[0, 0]))
        # must show: world joints within 1 mm of the source take, and the skin follows
        err = np.abs(world[idx, :3, 3] - out.joints[f].numpy()).max()
        assert err < 1e-3, (f, err)
        assert np.abs(world[idx, :3, :3] - out.transforms[f, :, :3, :3].numpy()).max() < 1e-4
        posed = np.zeros_like(rest)
        for cl in clusters:
            if not cl["vertices"]:
                continue
            m = world[cl["bone"]] @ np.array(cl["geometry_to_bone"])
            vi = np.array(cl["vertices"])
            posed[vi] += np.array(cl["weights"])[:, None] * (rest[vi] @ m[:3, :3].T + m[:3, 3])
        assert np.abs(posed - out.vertices[f].numpy()).max() < 1e-3
        assert np.abs(world[box] - take.object_matrices()[f]).max() < 1e-3   # unaffected
    want = split_root_motion(pelvis_world, out.transforms[:, 0, :3, :3].double().numpy()).yaw
    np.testing.assert_allclose(np.unwrap(yaws), want[list(FRAMES)], atol=1e-5)


def test_fbx_root_rotation_keys_are_yaw_only_and_unwrapped(tmp_path, body, take):
    from toho_core.export.fbx import decode
    (path,) = export_take(take, tmp_path / "keys.fbx", body=body, root_motion=True)
    top = {n.name: n for n in decode(path.read_bytes())}
    objs = top["Objects"].children
    ids = {n.props[0].value: n for n in objs}
    root_model = next(n for n in objs if n.name == "Model" and n.props[1].value.split(b"\x00")[0] == b"root")
    conns = [c.props for c in top["Connections"].children]
    # the root's "Lcl Rotation" curve node and its three curves
    rnode = next(p[1].value for p in conns if p[0].value == b"OP" and p[2].value == root_model.props[0].value
                 and p[3].value == b"Lcl Rotation")
    curves = {p[3].value: ids[p[1].value] for p in conns if p[0].value == b"OP" and p[2].value == rnode}
    vals = {k: next(c for c in n.children if c.name == "KeyValueFloat").props[0].value
            for k, n in curves.items()}
    assert np.all(vals[b"d|X"] == 0) and np.all(vals[b"d|Z"] == 0)
    y = vals[b"d|Y"]
    assert np.abs(np.diff(y)).max() < 20 and np.ptp(y) > 180        # degrees, continuous past 180


# ------------------------------------------------------------------------------ default = today's bytes
@pytest.mark.parametrize("ext", ["glb", "gltf", "fbx"])
def test_without_the_option_the_file_is_the_in_place_export(tmp_path, body, take, ext):
    (default,) = export_take(take, tmp_path / f"default.{ext}", body=body)
    (off,) = export_take(take, tmp_path / f"off.{ext}", body=body, root_motion=False)
    (on,) = export_take(take, tmp_path / f"on.{ext}", body=body, root_motion=True)
    assert default.read_bytes() == off.read_bytes()
    assert on.read_bytes() != off.read_bytes()
    if ext != "fbx":
        nodes = [n["name"] for n in read_json(default.read_bytes())["nodes"]]
        assert ROOT_BONE not in nodes and len(nodes) == 55 + 2


def test_bvh_and_npz_do_not_take_the_option(tmp_path, body, take):
    from toho_core.errors import InputError
    for ext in ("bvh", "npz"):
        with pytest.raises(InputError, match="root_motion"):
            export_take(take, tmp_path / f"x.{ext}", body=body, root_motion=True)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------ CLI and batch
def test_cli_root_motion_flag(tmp_path, body, take, capsys):
    (motion,) = export_take(take, tmp_path / "motion.npz", body=body)
    save_body_npz(body.data, tmp_path / "body.npz")
    common = ["--body-npz", str(tmp_path / "body.npz")]
    assert main(["export", str(motion), "--out", str(tmp_path / "rm.glb"), "--root-motion", *common]) == 0
    assert main(["export", str(motion), "--out", str(tmp_path / "flat.glb"), *common]) == 0
    rooted = read_json((tmp_path / "rm.glb").read_bytes())
    flat = read_json((tmp_path / "flat.glb").read_bytes())
    assert ROOT_BONE in [n["name"] for n in rooted["nodes"]]
    assert ROOT_BONE not in [n["name"] for n in flat["nodes"]]
    assert main(["export", str(motion), "--out", str(tmp_path / "rm.fbx"), "--root-motion", *common]) == 0
    capsys.readouterr()
    assert main(["export", str(motion), "--out", str(tmp_path / "rm.bvh"), "--root-motion", *common]) == 2
    assert "--root-motion" in capsys.readouterr().err
    assert not (tmp_path / "rm.bvh").exists()


def test_batch_spec_root_motion_reaches_the_skinned_formats(tmp_path, body, take):
    spec = tmp_path / "s.jsonl"
    lines = [{"task": "lift", "root_motion": True, "formats": ["glb", "fbx", "npz"]},
             {"task": "lift", "formats": ["glb", "fbx", "npz"]},
             {"task": "lift", "root_motion": "yes"},
             {"task": "lift", "root_motion": True, "formats": ["bvh"]}]
    spec.write_text("\n".join(json.dumps(x) for x in lines))
    a, b, bad, none = read_spec(spec)
    assert a.root_motion and not b.root_motion and a.error is None and b.error is None
    assert "true or false" in bad.error and "has none of them" in none.error
    grid = tmp_path / "g.json"
    grid.write_text(json.dumps({"tasks": ["lift"], "root_motion": True}))
    assert read_spec(grid)[0].root_motion
    # the take's files: glb/fbx with the root bone, npz as always
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    files = export_files([take], tmp_path / "a", a, body)
    assert files == ["take.glb", "take.fbx", "take.npz"]
    export_files([take], tmp_path / "b", b, body)
    assert ROOT_BONE in [n["name"] for n in read_json((tmp_path / "a" / "take.glb").read_bytes())["nodes"]]
    assert (tmp_path / "a" / "take.fbx").read_bytes() != (tmp_path / "b" / "take.fbx").read_bytes()
    assert (tmp_path / "a" / "take.npz").read_bytes() == (tmp_path / "b" / "take.npz").read_bytes()
    (flat,) = export_take(take, tmp_path / "flat.glb", body=body)
    assert (tmp_path / "b" / "take.glb").read_bytes() == flat.read_bytes()


# ------------------------------------------------------------------------------ studio dialog
@pytest.mark.gui
def test_export_dialog_checkbox_exports_root_motion(qapp, qtbot, tmp_path, body, take):
    from app.qt.document import Document
    from app.views.export_dialog import ExportDialog
    doc = Document()
    doc.set_body(body)
    dlg = ExportDialog(doc)
    qtbot.addWidget(dlg)
    dlg.takes = lambda: [take]
    assert dlg.root_motion.text() == "Root motion (root bone under the pelvis)"
    assert not dlg.root_motion.isChecked()
    dlg.format.setCurrentIndex(dlg.format.findData("bvh"))
    assert not dlg.root_motion.isEnabled() and "root_motion" not in dlg.options()
    dlg.format.setCurrentIndex(dlg.format.findData("fbx"))
    assert dlg.root_motion.isEnabled() and dlg.options()["root_motion"] is False
    dlg.root_motion.setChecked(True)
    dlg.format.setCurrentIndex(dlg.format.findData("glb"))
    assert dlg.options()["root_motion"] is True
    out = tmp_path / "dialog.glb"
    dlg.path.setText(str(out))
    with qtbot.waitSignal(dlg.job.finished, timeout=120_000):
        dlg.start()
    g = read_json(out.read_bytes())
    names = [n["name"] for n in g["nodes"]]
    assert names[g["skins"][0]["skeleton"]] == ROOT_BONE
    assert g["nodes"][names.index(ROOT_BONE)]["children"] == [names.index("pelvis")]

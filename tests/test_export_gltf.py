"""glTF export: Khronos validator (zero errors), pygltflib round trip, skinning and FK vs our body."""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest
import torch

from toho_core.body import JOINT_NAMES
from toho_core.export import export_take
from toho_core.export.demo import make_blended_fixture_body, make_demo_take
from toho_core.export.gltf import encode
from toho_core.geometry.rotations import matrix_to_quaternion, quaternion_to_matrix, rot6d_to_matrix

ROOT = Path(__file__).resolve().parents[1]
VALIDATOR_DIR = ROOT / "tools" / "gltf_validator"


# ------------------------------------------------------------------------------ the validator
@pytest.fixture(scope="session")
def gltf_validator():
    """validate(paths) -> reports, with the npm package installed on first use.

    Fails (never skips) without node/npm: the zero-error bar has to be checked, not assumed.
    """
    node, npm = shutil.which("node"), shutil.which("npm")
    if not node or not npm:
        pytest.fail("node and npm are required to run the Khronos glTF-Validator "
                    "(install Node.js >= 18, then `cd tools/gltf_validator && npm ci`)")
    if not (VALIDATOR_DIR / "node_modules" / "gltf-validator").is_dir():
        cmd = [npm, "ci" if (VALIDATOR_DIR / "package-lock.json").exists() else "install",
               "--no-audit", "--no-fund"]
        r = subprocess.run(cmd, cwd=VALIDATOR_DIR, capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            pytest.fail(f"could not install gltf-validator with {' '.join(cmd)}:\n{r.stderr[-2000:]}")

    def validate(paths: list[Path]) -> list[dict]:
        r = subprocess.run([node, str(VALIDATOR_DIR / "validate.mjs"), *map(str, paths)],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"validator failed to run: {r.stderr[-2000:]} {r.stdout[-2000:]}"
        out = json.loads(r.stdout)
        assert [o["file"] for o in out] == [str(p) for p in paths]
        return [o["report"] for o in out]
    return validate


def _errors(report: dict) -> list[dict]:
    return [m for m in report["issues"]["messages"] if m["severity"] == 0]


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def body():
    return make_blended_fixture_body()


@pytest.fixture(scope="module")
def take():
    return make_demo_take(n_frames=36, fps=30.0, name="reach and lift")


def _load(path: Path) -> tuple[pygltflib.GLTF2, bytes]:
    data = path.read_bytes()
    if data[:4] == b"glTF":
        g = pygltflib.GLTF2.load_from_bytes(data)
        return g, g.binary_blob()
    g = pygltflib.GLTF2.from_json(data.decode("utf-8"))
    uri = g.buffers[0].uri
    assert uri.startswith("data:application/octet-stream;base64,")
    return g, base64.b64decode(uri.split(",", 1)[1])


_NP = {pygltflib.FLOAT: np.float32, pygltflib.UNSIGNED_BYTE: np.uint8,
       pygltflib.UNSIGNED_SHORT: np.uint16, pygltflib.UNSIGNED_INT: np.uint32}
_WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def _accessor(g: pygltflib.GLTF2, blob: bytes, i: int) -> np.ndarray:
    a = g.accessors[i]
    v = g.bufferViews[a.bufferView]
    assert v.byteStride in (None, 0)
    dt = _NP[a.componentType]
    n = a.count * _WIDTH[a.type]
    arr = np.frombuffer(blob, dtype=dt, count=n, offset=(v.byteOffset or 0) + (a.byteOffset or 0))
    return arr.reshape(a.count, -1) if _WIDTH[a.type] > 1 else arr


def _forward(body, take):
    t = take.n_frames
    with torch.no_grad():
        return body(take.betas[None].expand(t, 10), take.pose, take.transl)


# ------------------------------------------------------------------------------ tests
def test_every_gltf_we_write_validates_with_zero_errors(tmp_path, gltf_validator, body, take,
                                                        fixture_body):
    other = make_demo_take(n_frames=12, fps=24.0, name="variant 2", seed=3, betas=take.betas)
    single = make_demo_take(n_frames=1, name="still", betas=take.betas)
    files = []
    files += export_take(take, tmp_path / "one.glb", body=body)
    files += export_take(take, tmp_path / "one.gltf", body=body)
    files += export_take([take, other], tmp_path / "two_anims.glb", body=body)
    files += export_take([take, other], tmp_path / "files.glb", body=body, multiple="files")
    files += export_take(take, tmp_path / "template.glb", body=body, bake_shape=False)
    files += export_take(single, tmp_path / "still.gltf", body=body)
    files += export_take(take, tmp_path / "rigid_fixture.glb", body=fixture_body)
    assert len(files) == 8
    reports = gltf_validator(files)
    for f, rep in zip(files, reports):
        assert rep["issues"]["numErrors"] == 0, (f.name, _errors(rep)[:5])
        assert rep["info"]["hasSkins"] and rep["info"]["animationCount"] >= 1
        assert rep["info"]["materialCount"] == 2
    assert reports[2]["info"]["animationCount"] == 2


def test_validator_catches_a_broken_file(tmp_path, gltf_validator, body, take):
    """Negative control: the harness must report errors when there are some."""
    data = json.loads(encode([take], body, binary=False))
    data["animations"][0]["channels"][0]["target"]["node"] = 10_000   # dangling node
    data["accessors"][0]["max"] = [9.0, 9.0, 9.0]                      # wrong bounds
    bad = tmp_path / "bad.gltf"
    bad.write_text(json.dumps(data))
    (rep,) = gltf_validator([bad])
    codes = {m["code"] for m in _errors(rep)}
    assert rep["issues"]["numErrors"] >= 2, codes
    assert "ACCESSOR_MAX_MISMATCH" in codes


def test_round_trip_rotations_translations_and_structure(tmp_path, body, take):
    (path,) = export_take(take, tmp_path / "rt.glb", body=body)
    g, blob = _load(path)
    names = [n.name for n in g.nodes]
    assert g.skins[0].joints == [names.index(n) for n in JOINT_NAMES]
    # hierarchy: the parents of the 55 joint nodes are SMPL-X's
    parent_of = {c: i for i, n in enumerate(g.nodes) for c in (n.children or [])}
    par = body.parents.tolist()
    for j, name in enumerate(JOINT_NAMES):
        node = names.index(name)
        if par[j] < 0:
            assert node not in parent_of and node in g.scenes[0].nodes
        else:
            assert parent_of[node] == names.index(JOINT_NAMES[par[j]])
    (anim,) = g.animations
    assert anim.name == "reach_and_lift"
    times = None
    want_q = matrix_to_quaternion(rot6d_to_matrix(take.pose.double())).numpy()      # (T, 55, 4)
    j_rest = body.rest_joints(take.betas[None])[0].detach().double().numpy()
    seen = set()
    for ch in anim.channels:
        s = anim.samplers[ch.sampler]
        assert s.interpolation == "LINEAR"
        t = _accessor(g, blob, s.input)
        times = t if times is None else times
        np.testing.assert_allclose(t, np.arange(take.n_frames) / take.fps, atol=1e-6)
        v = _accessor(g, blob, s.output).astype(np.float64)
        name = g.nodes[ch.target.node].name
        seen.add((name, ch.target.path))
        if name in JOINT_NAMES and ch.target.path == "rotation":
            q = want_q[:, JOINT_NAMES.index(name)]
            err = np.minimum(np.abs(v - q).max(1), np.abs(v + q).max(1))            # sign-free
            assert err.max() < 1e-5, (name, err.max())
            np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-6)
        elif name == "pelvis":
            assert ch.target.path == "translation"
            np.testing.assert_allclose(v, j_rest[0] + take.transl.double().numpy(), atol=1e-5)
        elif name == "box":
            want = take.obj_transl.double().numpy() if ch.target.path == "translation" else \
                matrix_to_quaternion(take.obj_rot.double()).numpy()
            err = np.abs(v - want) if ch.target.path == "translation" else \
                np.minimum(np.abs(v - want), np.abs(v + want))
            assert err.max() < 1e-5
        else:
            pytest.fail(f"unexpected channel {name}.{ch.target.path}")
    assert len(seen) == 55 + 1 + 2


def _gltf_pose(g, blob, frame: int) -> np.ndarray:
    """World matrices of every node at ``frame`` from the glTF data alone (TRS + animation)."""
    trs = {i: {"t": np.array(n.translation or [0, 0, 0], float),
               "r": np.array(n.rotation or [0, 0, 0, 1], float)} for i, n in enumerate(g.nodes)}
    anim = g.animations[0]
    for ch in anim.channels:
        v = _accessor(g, blob, anim.samplers[ch.sampler].output)[frame].astype(float)
        trs[ch.target.node]["t" if ch.target.path == "translation" else "r"] = v
    world = {}

    def visit(i, parent):
        m = np.eye(4)
        m[:3, :3] = quaternion_to_matrix(torch.as_tensor(trs[i]["r"])).numpy()
        m[:3, 3] = trs[i]["t"]
        world[i] = parent @ m
        for c in g.nodes[i].children or []:
            visit(c, world[i])
    for r in g.scenes[0].nodes:
        visit(r, np.eye(4))
    return np.stack([world[i] for i in range(len(g.nodes))])


def test_skinned_mesh_matches_our_body_at_sampled_frames(tmp_path, body, take):
    """Joint FK and linear blend skinning from the file's data reproduce body.forward."""
    (path,) = export_take(take, tmp_path / "skin.gltf", body=body)
    g, blob = _load(path)
    out = _forward(body, take)
    prim = g.meshes[g.nodes[[n.name for n in g.nodes].index("body")].mesh].primitives[0]
    v = _accessor(g, blob, prim.attributes.POSITION).astype(float)
    jid = _accessor(g, blob, prim.attributes.JOINTS_0).astype(int)
    w = _accessor(g, blob, prim.attributes.WEIGHTS_0).astype(float)
    nrm = _accessor(g, blob, prim.attributes.NORMAL).astype(float)
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-6)
    assert (w > 0).sum(1).max() == 3                      # the blended body uses 3 influences
    ibm = _accessor(g, blob, g.skins[0].inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    joints = g.skins[0].joints
    for f in (0, 9, 20, 35):
        world = _gltf_pose(g, blob, f)
        np.testing.assert_allclose(world[joints][:, :3, 3], out.joints[f].numpy(), atol=1e-5)
        skin = world[joints] @ ibm                                              # (55, 4, 4)
        m = np.einsum("vk,vkrc->vrc", w, skin[jid])
        posed = np.einsum("vrc,vc->vr", m[:, :3, :3], v) + m[:, :3, 3]
        np.testing.assert_allclose(posed, out.vertices[f].numpy(), atol=1e-5)
        obj = world[[n.name for n in g.nodes].index("box")]
        np.testing.assert_allclose(obj, take.object_matrices()[f], atol=1e-5)


def test_shape_is_baked_into_the_rest_mesh(tmp_path, body, take):
    shaped = _load(export_take(take, tmp_path / "s.glb", body=body)[0])
    template = _load(export_take(take, tmp_path / "t.glb", body=body, bake_shape=False)[0])
    pos = [_accessor(g, b, g.meshes[0].primitives[0].attributes.POSITION) for g, b in (shaped, template)]
    want = body.shaped_vertices(take.betas[None])[0].detach().numpy()
    np.testing.assert_allclose(pos[0], want, atol=1e-6)
    np.testing.assert_allclose(pos[1], body.smplx.v_template.numpy(), atol=1e-6)
    assert np.abs(pos[0] - pos[1]).max() > 1e-3                       # betas really changed it
    assert shaped[0].asset.extras["toho"]["shape"] == "baked"


def test_materials_and_trimesh_load(tmp_path, body, take):
    import trimesh
    (path,) = export_take(take, tmp_path / "look.glb", body=body)
    g, _ = _load(path)
    colors = [m.pbrMetallicRoughness.baseColorFactor for m in g.materials]
    assert len(colors) == 2 and np.abs(np.subtract(*colors)).max() > 0.3       # not grey on grey
    scene = trimesh.load(path)
    geoms = dict(scene.geometry)
    assert set(geoms) == {"body", "box"}
    assert len(geoms["body"].vertices) == body.num_vertices
    assert len(geoms["body"].faces) == len(body.faces)
    assert geoms["box"].is_watertight and geoms["body"].is_winding_consistent
    height = geoms["body"].bounds[1, 1] - geoms["body"].bounds[0, 1]
    assert 1.0 < height < 2.5                                                # metres, Y up


def test_several_takes_need_a_shared_body_for_one_file(tmp_path, body, take):
    other = make_demo_take(n_frames=10, name="other shape", seed=5)          # different betas
    from toho_core.errors import InputError
    with pytest.raises(InputError, match="different body shapes"):
        export_take([take, other], tmp_path / "x.glb", body=body, multiple="one")
    assert list(tmp_path.iterdir()) == []
    paths = export_take([take, other], tmp_path / "x.glb", body=body, multiple="files")
    assert [p.name for p in paths] == ["x_reach_and_lift.glb", "x_other_shape.glb"]

"""FBX export: our binary encoder, and the file read back by ufbx (names, tree, skin, animation,
units, axes) against our own forward kinematics and skinning."""

from __future__ import annotations

import json
import struct
import subprocess
import sys

import numpy as np
import pytest
import torch

from toho_core.body import JOINT_NAMES
from toho_core.export import export_take
from toho_core.export.demo import make_blended_fixture_body, make_demo_take
from toho_core.export.fbx import KTIME_PER_SECOND, decode
from toho_core.export.fbx.binary import (
    FOOTER_MAGIC,
    HEADER_MAGIC,
    NULL_RECORD,
    C,
    D,
    F,
    I,
    L,
    Node,
    R,
    S,
    Y,
    arr,
    encode,
)


@pytest.fixture(scope="module")
def body():
    return make_blended_fixture_body()


@pytest.fixture(scope="module")
def take():
    return make_demo_take(n_frames=48, fps=30.0, name="lift")


def _probe(path, times) -> dict:
    """ufbx's view of the file, read in a child process (ufbx 0.0.5's bindings can segfault)."""
    r = subprocess.run([sys.executable, "-m", "toho_core.export.fbx.probe", str(path), "--times",
                        *map(str, times)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, f"ufbx probe failed ({r.returncode}): {r.stdout[-1000:]} {r.stderr[-2000:]}"
    return json.loads(r.stdout)


# ------------------------------------------------------------------------------ encoder
def test_encoder_layout_and_property_round_trip():
    root = Node("Root", [I(-7), L(2**40), D(0.25), F(1.5), Y(-3), C(True), S("a\x00\x01b"), R(b"\x01\x02")])
    kid = root.add("Arrays", arr("d", np.linspace(0, 1, 500)), arr("i", [1, -2, 3]),
                   arr("l", [2**40]), arr("f", [0.5]), arr("b", [True, False]))
    kid.add("Leaf", S("x"))
    root.add("Empty", children=[])
    data = encode([root, Node("Second", [I(1)])], compress=True)
    assert data.startswith(HEADER_MAGIC) and len(HEADER_MAGIC) == 23
    assert struct.unpack_from("<I", data, 23)[0] == 7400
    assert data.endswith(FOOTER_MAGIC)
    assert struct.unpack_from("<I", data, len(data) - 16 - 120 - 4)[0] == 7400
    # the first record's EndOffset points at the next record
    end = struct.unpack_from("<I", data, 27)[0]
    assert data[end + 13:end + 13 + 6] == b"Second"
    back = decode(data)
    assert [n.name for n in back] == ["Root", "Second"]
    r = back[0]
    assert [p.code for p in r.props] == list("ILDFYCSR")
    assert [p.value for p in r.props[:6]] == [-7, 2**40, 0.25, 1.5, -3, True]
    assert r.props[6].value == b"a\x00\x01b" and r.props[7].value == b"\x01\x02"
    a = r.children[0]
    np.testing.assert_array_equal(a.props[0].value, np.linspace(0, 1, 500))
    assert a.props[1].value.tolist() == [1, -2, 3] and a.props[2].value.tolist() == [2**40]
    assert a.props[4].value.tolist() == [1, 0]
    assert a.children[0].name == "Leaf" and a.children[0].children is None
    assert r.children[1].name == "Empty" and r.children[1].children == []
    # the big double array went through zlib (encoding 1) and is much smaller than raw
    assert len(data) < 500 * 8


def test_encoder_uncompressed_and_null_records():
    n = Node("N", [arr("d", np.arange(100.0))], children=[])
    data = encode([n], compress=False)
    p = 27 + 13 + 1
    assert data[p:p + 1] == b"d"
    count, enc, ln = struct.unpack_from("<III", data, p + 1)
    assert (count, enc, ln) == (100, 0, 800)
    # the empty nested list is closed by a null record, then the top-level null record follows
    end = struct.unpack_from("<I", data, 27)[0]
    assert data[end - 13:end] == NULL_RECORD and data[end:end + 13] == NULL_RECORD
    assert decode(data)[0].props[0].value.tolist() == list(range(100))


def test_scene_sections_and_settings(tmp_path, body, take):
    (path,) = export_take(take, tmp_path / "s.fbx", body=body)
    top = {n.name: n for n in decode(path.read_bytes())}
    for k in ("FBXHeaderExtension", "GlobalSettings", "Documents", "Definitions", "Objects",
              "Connections", "Takes"):
        assert k in top
    props = {p.props[0].value.decode(): p.props[4:] for p in top["GlobalSettings"].children[1].children}
    assert props["UpAxis"][0].value == 1 and props["UpAxisSign"][0].value == 1
    assert props["FrontAxis"][0].value == 2 and props["CoordAxis"][0].value == 0
    assert props["UnitScaleFactor"][0].value == 100.0
    kinds = [n.name for n in top["Objects"].children]
    assert kinds.count("AnimationStack") == 1
    assert kinds.count("AnimationCurve") == 3 * (55 + 1 + 2)     # R per joint, pelvis T, object T+R
    curve = next(n for n in top["Objects"].children if n.name == "AnimationCurve")
    kt = next(c for c in curve.children if c.name == "KeyTime").props[0].value
    np.testing.assert_array_equal(kt, np.round(np.arange(48) / 30.0 * KTIME_PER_SECOND).astype(np.int64))


def test_ufbx_reads_names_tree_skin_units_and_axes(tmp_path, body, take):
    (path,) = export_take(take, tmp_path / "read.fbx", body=body)
    r = _probe(path, [0.0])
    assert r["version"] == 7400 and r["warnings"] == []
    assert r["unit_meters"] == pytest.approx(1.0)
    assert r["axes"] == {"right": "POSITIVE_X", "up": "POSITIVE_Y", "front": "POSITIVE_Z"}
    assert r["frames_per_second"] == pytest.approx(30.0)
    names = [n["name"] for n in r["nodes"]]
    bones = [n for n in r["nodes"] if n["attrib"] == "BONE"]
    assert sorted(n["name"] for n in bones) == sorted(JOINT_NAMES)
    par = body.parents.tolist()
    for j, name in enumerate(JOINT_NAMES):
        node = r["nodes"][names.index(name)]
        assert node["rotation_order"] == "XYZ"
        parent = r["nodes"][node["parent"]]
        if par[j] < 0:
            assert parent["root"]
        else:
            assert parent["name"] == JOINT_NAMES[par[j]]
    (mesh,) = [m for m in r["meshes"] if m["name"] == "body"]
    assert len(mesh["vertices"]) == body.num_vertices and mesh["num_faces"] == len(body.faces)
    np.testing.assert_allclose(mesh["vertices"], body.shaped_vertices(take.betas[None])[0].detach(),
                               atol=1e-6)
    (skin,) = mesh["skins"]
    assert min(skin["num_weights"]) >= 1                        # every vertex is skinned
    assert skin["max_weights_per_vertex"] == 3
    wsum = np.zeros(body.num_vertices)
    for cl in skin["clusters"]:
        np.add.at(wsum, cl["vertices"], cl["weights"])
    np.testing.assert_allclose(wsum, 1.0, atol=1e-9)
    assert {r["nodes"][c["bone"]]["name"] for c in skin["clusters"]} == set(JOINT_NAMES)
    (obj,) = [m for m in r["meshes"] if m["name"] == "box"]
    assert obj["skins"] == [] and len(obj["vertices"]) == 8


def test_ufbx_animation_matches_our_forward_kinematics(tmp_path, body, take):
    """At 5 sampled times: joint world positions, the object pose and the skinned vertices."""
    (path,) = export_take(take, tmp_path / "anim.fbx", body=body)
    frames = [0, 11, 23, 36, 47]
    r = _probe(path, [f / take.fps for f in frames])
    (stack,) = r["stacks"]
    assert stack["name"] == "lift"
    assert stack["time_end"] == pytest.approx(47 / 30.0)
    names = [n["name"] for n in r["nodes"]]
    idx = [names.index(n) for n in JOINT_NAMES]
    obj = names.index("box")
    with torch.no_grad():
        out = body(take.betas[None].expand(take.n_frames, 10), take.pose, take.transl)
    (mesh,) = [m for m in r["meshes"] if m["name"] == "body"]
    rest = np.array(mesh["vertices"])
    clusters = mesh["skins"][0]["clusters"]
    for k, f in enumerate(frames):
        world = np.array(stack["world"][k])                                 # (nodes, 4, 4)
        err = np.abs(world[idx, :3, 3] - out.joints[f].numpy()).max()
        assert err < 1e-3, (f, err)                                         # 1 mm
        rot_err = np.abs(world[idx, :3, :3] - out.transforms[f, :, :3, :3].numpy()).max()
        assert rot_err < 1e-4
        assert np.abs(world[obj] - take.object_matrices()[f]).max() < 1e-3
        posed = np.zeros_like(rest)
        for cl in clusters:
            if not cl["vertices"]:
                continue
            m = world[cl["bone"]] @ np.array(cl["geometry_to_bone"])
            vi = np.array(cl["vertices"])
            posed[vi] += np.array(cl["weights"])[:, None] * (rest[vi] @ m[:3, :3].T + m[:3, 3])
        assert np.abs(posed - out.vertices[f].numpy()).max() < 1e-3


def test_several_takes_become_several_stacks(tmp_path, body, take):
    other = make_demo_take(n_frames=20, fps=30.0, name="lift", seed=9, betas=take.betas)
    (path,) = export_take([take, other], tmp_path / "two.fbx", body=body)
    r = _probe(path, [5 / 30.0])
    assert [s["name"] for s in r["stacks"]] == ["lift", "lift_2"]
    names = [n["name"] for n in r["nodes"]]
    idx = [names.index(n) for n in JOINT_NAMES]
    with torch.no_grad():
        out = body(other.betas[None].expand(20, 10), other.pose, other.transl)
    world = np.array(r["stacks"][1]["world"][0])
    assert np.abs(world[idx, :3, 3] - out.joints[5].numpy()).max() < 1e-3


def test_euler_track_stays_continuous(tmp_path, body):
    """The root turns ~200 degrees: keyed Euler angles must not jump by ~360 between frames."""
    take = make_demo_take(n_frames=60, name="turn")
    (path,) = export_take(take, tmp_path / "turn.fbx", body=body)
    objs = next(n for n in decode(path.read_bytes()) if n.name == "Objects").children
    curves = [n for n in objs if n.name == "AnimationCurve"]
    for c in curves:
        v = next(ch for ch in c.children if ch.name == "KeyValueFloat").props[0].value
        assert np.abs(np.diff(v)).max() < 60.0                      # degrees per frame (or m)

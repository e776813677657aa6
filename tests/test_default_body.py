"""The shipped default body (assets/body/default_body.npz): the issue's acceptance checks.

Runs on the npz alone (no anny). Each test measures the property on the model as the product uses it
(BodyModel over the loaded npz), so a rebuilt or hand-edited body that breaks it fails here.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
import torch

from toho_core.body import JOINT_NAMES, PARENTS, BodyModel, load_body_npz, marker_names
from toho_core.body.data import default_body_path, load_default_body
from toho_core.body.markers import MARKER_ANCHORS, RIGHT_FINGERTIPS
from toho_core.geometry.rotations import axis_angle_to_rot6d

J = {n: i for i, n in enumerate(JOINT_NAMES)}
M = {n: i for i, n in enumerate(marker_names())}
Z10 = torch.zeros(1, 10)


@pytest.fixture(scope="module")
def body() -> BodyModel:
    assert default_body_path().is_file(), "assets/body/default_body.npz is not shipped"
    return BodyModel(load_body_npz(default_body_path()))


@pytest.fixture(scope="module")
def rest(body):
    """Rest vertices (V,3), joints (55,3), markers (99,3) at betas 0 (numpy)."""
    v = body.shaped_vertices(Z10)[0].numpy()
    return v, body.rest_joints(Z10)[0].numpy(), v[body.data.marker_vertices]


def _pose(aa: dict[str, tuple[float, float, float]]) -> torch.Tensor:
    a = torch.zeros(55, 3)
    for name, value in aa.items():
        a[J[name]] = torch.tensor(value)
    return axis_angle_to_rot6d(a)[None]


def _forward(body, pose):
    with torch.no_grad():
        return body(Z10, pose, torch.zeros(1, 3))


# ----------------------------------------------------------------------------- file and loading

def test_loads_without_anny_and_is_small(monkeypatch):
    monkeypatch.setitem(sys.modules, "anny", None)  # any `import anny` now raises ImportError
    data = load_default_body()
    assert data.name == "default" and data.num_vertices > 5000
    BodyModel(data)
    assert default_body_path().stat().st_size < 10e6
    with np.load(default_body_path()) as z:
        assert "posedirs" not in z.files


def test_layout_is_smplx(body):
    d = body.data
    np.testing.assert_array_equal(d.parents, np.array(PARENTS))
    assert d.J_regressor.shape == (55, d.num_vertices) and d.weights.shape == (d.num_vertices, 55)
    assert d.shapedirs.shape == (d.num_vertices, 3, 10) and len(d.marker_vertices) == 99
    assert d.faces.min() >= 0 and d.faces.max() < d.num_vertices
    np.testing.assert_allclose(d.J_regressor.sum(1), 1.0, atol=1e-4)


def test_skinning_weights_sum_to_one(body):
    w = body.data.weights
    assert w.min() >= 0.0
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-5)


# ----------------------------------------------------------------------------- rest pose

def test_height_and_feet_on_the_floor(body, rest):
    v, j, _ = rest
    assert 1.55 <= float(body.height()[0]) <= 1.90
    assert abs(v[:, 1].min()) < 0.01
    assert abs(float(body.floor_offset(Z10)[0])) < 0.01
    # the lowest points are the soles: vertices skinned to the feet, not a stray vertex elsewhere
    feet = np.isin(body.data.weights.argmax(1), [J[n] for n in ("left_ankle", "right_ankle",
                                                               "left_foot", "right_foot")])
    assert abs(v[feet, 1].min()) < 0.01 and v[~feet, 1].min() > 0.03


def test_axes_up_forward_left(rest):
    v, j, mk = rest
    assert j[J["head"], 1] > j[J["pelvis"], 1] > j[J["left_knee"], 1] > j[J["left_ankle"], 1]
    assert mk[M["LTOE"], 2] > mk[M["LHEL"], 2] + 0.15  # feet point forward (+Z)
    assert mk[M["STRN"], 2] > mk[M["T10"], 2] and mk[M["MFWT"], 2] > mk[M["MBWT"], 2]
    assert j[J["left_shoulder"], 0] > 0.1 and j[J["right_shoulder"], 0] < -0.1
    assert abs(j[J["pelvis"], 0]) < 0.01 and abs(j[J["pelvis"], 2]) < 0.02


@pytest.mark.parametrize("side,sign", [("left", 1.0), ("right", -1.0)])
def test_arms_horizontal_palms_down_fingers_straight(rest, side, sign):
    v, j, mk = rest
    d = j[J[f"{side}_wrist"]] - j[J[f"{side}_shoulder"]]
    ang = np.degrees(np.arccos(sign * d[0] / np.linalg.norm(d)))  # angle to +-X
    assert ang < 10.0
    e = j[J[f"{side}_elbow"]]
    assert sign * j[J[f"{side}_shoulder"], 0] < sign * e[0] < sign * j[J[f"{side}_wrist"], 0]
    s = side[0].upper()
    assert mk[M[f"{s}IHAND"], 1] < j[J[f"{side}_wrist"], 1] < mk[M[f"{s}OHAND"], 1]  # palm down
    assert mk[M[f"{s}THM4"], 2] > j[J[f"{side}_wrist"], 2] + 0.03  # thumb forward
    for f in ("index", "middle", "ring", "pinky"):  # straight fingers along the arm
        t = j[J[f"{side}_{f}3"]] - j[J[f"{side}_{f}1"]]
        assert np.degrees(np.arccos(sign * t[0] / np.linalg.norm(t))) < 25.0
        assert abs(j[J[f"{side}_{f}3"], 1] - j[J[f"{side}_{f}1"], 1]) < 0.01


def test_joints_are_anatomical(body, rest):
    v, j, _ = rest
    h = float(body.height()[0])
    for side in ("left", "right"):
        hip, knee, ankle = (j[J[f"{side}_{n}"]] for n in ("hip", "knee", "ankle"))
        assert 0.45 * h < hip[1] < 0.56 * h and 0.22 * h < knee[1] < 0.33 * h
        assert 0.03 < ankle[1] < 0.10
        assert 0.35 < (hip[1] - knee[1]) / (hip[1] - ankle[1]) < 0.6  # knee mid-leg
        sh, el, wr = (j[J[f"{side}_{n}"]] for n in ("shoulder", "elbow", "wrist"))
        assert 0.78 * h < sh[1] < 0.86 * h
        assert 0.4 < np.linalg.norm(el - sh) / np.linalg.norm(wr - sh) < 0.6
        # limb joints lie inside their limb's cross-section
        w = body.data.weights.argmax(1)
        for name, axis in (("knee", 1), ("ankle", 1), ("hip", 1), ("elbow", 0), ("wrist", 0)):
            jj = J[f"{side}_{name}"]
            own = np.isin(w, [jj, PARENTS[jj]])
            sl = own & (np.abs(v[:, axis] - j[jj, axis]) < 0.01)
            for ax in {0, 1, 2} - {axis}:
                assert v[sl, ax].min() < j[jj, ax] < v[sl, ax].max(), (side, name, ax)
        # finger knuckles: MCP joints across the hand, close to the skin, beyond the wrist
        for f in ("index", "middle", "ring", "pinky"):
            k = j[J[f"{side}_{f}1"]]
            assert 0.07 < np.linalg.norm(k - wr) < 0.13
            assert np.linalg.norm(v - k, axis=1).min() < 0.015
    assert j[J["neck"], 1] > j[J["spine3"], 1] > j[J["spine2"], 1] > j[J["spine1"], 1] \
        > j[J["pelvis"], 1]


# ----------------------------------------------------------------------------- shape space

def test_each_coefficient_changes_the_body(body):
    base = body.shaped_vertices(Z10)[0]
    for k in range(10):
        b = torch.zeros(2, 10)
        b[0, k], b[1, k] = -2.0, 2.0
        v = body.shaped_vertices(b)
        moved = (v - base).norm(dim=-1).amax(-1)
        assert float(moved.min()) > 0.003, f"beta {k} moves no vertex more than 3 mm at +-2"
        assert float(moved.max()) < 0.30, f"beta {k} at +-2 moves a vertex more than 30 cm"
        assert torch.all((body.height(b) > 1.35) & (body.height(b) < 2.10))
    sd = body.data.shapedirs.reshape(-1, 10)
    gram = (sd.T @ sd) / np.outer(np.linalg.norm(sd, axis=0), np.linalg.norm(sd, axis=0))
    assert np.abs(gram - np.eye(10)).max() < 0.05  # ten different directions, not one repeated


def test_height_is_monotone_in_some_coefficient(body):
    grid = torch.linspace(-2, 2, 9)
    monotone = []
    for k in range(10):
        b = torch.zeros(9, 10)
        b[:, k] = grid
        h = body.height(b).numpy()
        if np.all(np.diff(h) > 1e-3) or np.all(np.diff(h) < -1e-3):
            monotone.append((k, abs(h[-1] - h[0])))
    assert monotone and max(r for _, r in monotone) > 0.15  # and it spans a real height range


# ----------------------------------------------------------------------------- markers

def test_markers_on_the_surface_and_outward(body, rest):
    import trimesh
    v, j, mk = rest
    mesh = trimesh.Trimesh(v, body.data.faces, process=False)
    ids = body.data.marker_vertices
    assert np.isin(ids, body.data.faces).all()  # vertices of the mesh's faces, not stray points
    _, dist, _ = trimesh.proximity.closest_point(mesh, mk)
    assert dist.max() < 0.02
    # on the outer skin, facing away from the joint that carries it (not inside mouth or eye)
    nrm = np.asarray(mesh.vertex_normals)[ids]
    for i, name in enumerate(marker_names()):
        jname = MARKER_ANCHORS[name][0]
        out = mk[i] - j[J[jname]]
        assert nrm[i] @ out / np.linalg.norm(out) > 0.0, name
    assert len(set(ids.tolist())) == 99  # 99 distinct spots


def test_marker_sides(rest):
    _, _, mk = rest
    for i, name in enumerate(marker_names()):
        if name in ("C7", "CLAV", "STRN", "T10", "MBWT", "MFWT", "ARIEL") or name[:3] in ("MTH", "CHN"):
            assert abs(mk[i, 0]) < 0.035, name
        elif name[0] == "R":
            assert mk[i, 0] < 0.0, name
            assert abs(mk[i, 0] + mk[M["L" + name[1:]], 0]) < 0.02, name  # mirror of its left twin
        else:
            assert name[0] == "L" and mk[i, 0] > 0.0, name


@pytest.mark.parametrize("s,side", [("R", "right"), ("L", "left")])
def test_fingertips_heels_toes_palm(body, rest, s, side):
    v, j, mk = rest
    wr = j[J[f"{side}_wrist"]]
    dist = lambda n: np.linalg.norm(mk[M[s + n]] - wr)
    w = body.data.weights.argmax(1)
    for short, f in (("IDX", "index"), ("MID", "middle"), ("RNG", "ring"), ("PNK", "pinky"),
                     ("THM", "thumb")):
        seq = (2, 3, 4) if short == "THM" else (1, 2, 3)
        assert dist(f"{short}{seq[0]}") < dist(f"{short}{seq[1]}") < dist(f"{short}{seq[2]}")
        finger = np.isin(w, [J[f"{side}_{f}{i}"] for i in (1, 2, 3)])
        tip = mk[M[f"{s}{short}{seq[2]}"]]
        assert np.linalg.norm(v[finger] - wr, axis=1).max() - np.linalg.norm(tip - wr) < 0.004
    assert set(RIGHT_FINGERTIPS) == {"RTHM4", "RIDX3", "RMID3", "RRNG3", "RPNK3"}
    # palm: between the wrist and the knuckles, on the palm (lower) side
    p = mk[M[f"{s}IHAND"]]
    k = j[J[f"{side}_middle1"]]
    assert min(wr[0], k[0]) < p[0] < max(wr[0], k[0]) and p[1] < wr[1]
    # heel at the back-bottom of the foot, toes in front, MT1 medial / MT5 lateral
    ank = j[J[f"{side}_ankle"]]
    hel, toe = mk[M[f"{s}HEL"]], mk[M[f"{s}TOE"]]
    assert hel[2] < ank[2] - 0.03 and hel[1] < ank[1] - 0.03 and hel[1] < 0.05
    assert toe[2] > j[J[f"{side}_foot"], 2] + 0.03 and toe[1] < 0.05
    assert abs(mk[M[f"{s}MT1"], 0]) < abs(mk[M[f"{s}MT5"], 0])


def test_markers_fast_path_matches_forward(body):
    g = torch.Generator().manual_seed(3)
    betas = torch.randn(2, 10, generator=g)
    pose = axis_angle_to_rot6d(0.3 * torch.randn(2, 55, 3, generator=g))
    t = torch.randn(2, 3, generator=g)
    with torch.no_grad():
        out = body(betas, pose, t)
        assert torch.allclose(body.markers(betas, pose, t), out.markers, atol=1e-5)


# ----------------------------------------------------------------------------- posing

def test_elbow_bend_moves_the_forearm_forward(body, rest):
    v0, j0, _ = rest
    # SMPL-X convention: bending the right elbow 90 deg about +Y swings the forearm to +Z
    out = _forward(body, _pose({"right_elbow": (0.0, np.pi / 2, 0.0),
                                "left_elbow": (0.0, -np.pi / 2, 0.0)}))
    j, v = out.joints[0].numpy(), out.vertices[0].numpy()
    for side in ("left", "right"):
        el, wr = j[J[f"{side}_elbow"]], j[J[f"{side}_wrist"]]
        fore = np.linalg.norm(j0[J[f"{side}_wrist"]] - j0[J[f"{side}_elbow"]])
        assert wr[2] - el[2] > 0.9 * fore and abs(wr[0] - el[0]) < 0.05 and abs(wr[1] - el[1]) < 0.05
    hand = np.isin(body.data.weights.argmax(1), [J["right_wrist"]] + list(range(40, 55)))
    assert (v[hand, 2] - v0[hand, 2]).mean() > 0.15  # the hand went forward with the forearm
    torso = body.data.weights[:, [J["spine1"], J["spine2"], J["pelvis"]]].sum(1) > 0.99
    assert np.abs(v[torso] - v0[torso]).max() < 1e-4  # and nothing else moved
    assert np.linalg.norm(v - v0, axis=1).max() < 1.0


def test_walking_reaching_pose_keeps_the_mesh_sane(body, rest):
    v0, _, _ = rest
    pose = {"left_hip": (-0.55, 0, 0), "left_knee": (0.35, 0, 0), "right_hip": (0.35, 0, 0),
            "right_knee": (0.6, 0, 0), "right_ankle": (0.3, 0, 0), "spine2": (0.1, -0.15, 0),
            "left_shoulder": (0, 0, -1.2), "right_shoulder": (0, 1.2, 0.35),
            "right_elbow": (0, 0.5, 0), "head": (0.2, -0.2, 0)}
    for f in ("index", "middle", "ring", "pinky"):
        for i in (1, 2, 3):
            pose[f"right_{f}{i}"] = (0, 0, 0.8)  # curl (fingertips down, to the palm)
    out = _forward(body, _pose(pose))
    v = out.vertices[0].numpy()
    assert np.isfinite(v).all()
    assert np.linalg.norm(v - v0, axis=1).max() < 1.0  # relative to the (fixed) root
    # no spikes: every edge keeps a sane length (bad weights stretch edges far more)
    f = body.data.faces
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    ratio = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1) / \
        np.maximum(np.linalg.norm(v0[e[:, 0]] - v0[e[:, 1]], axis=1), 1e-6)
    assert ratio.max() < 3.5
    # the curled right fingertips went down, below the knuckles
    j = out.joints[0].numpy()
    tip = out.markers[0, M["RMID3"]].numpy()
    assert tip[1] < j[J["right_middle1"], 1] - 0.02
    # the reaching right hand is in front of the chest
    assert j[J["right_wrist"], 2] > j[J["spine3"], 2] + 0.25

import numpy as np
import pytest
import torch

from toho_core.body import (
    JOINT_NAMES,
    PARENTS,
    BodyModel,
    load_body_npz,
    load_smplx,
    make_fixture_body,
    marker_names,
    save_body_npz,
)
from toho_core.errors import InputError, UnsafeFileError
from toho_core.geometry import identity_rot6d, rot6d_to_axis_angle


def test_skeleton_is_smplx():
    assert len(JOINT_NAMES) == 55 and JOINT_NAMES[21] == "right_wrist"
    assert PARENTS[0] == -1 and all(p < i for i, p in enumerate(PARENTS) if i)
    assert JOINT_NAMES[40] == "right_index1" and PARENTS[40] == 21


def test_forward_shapes_and_markers_fast_path(fixture_body):
    b = 3
    g = torch.Generator().manual_seed(0)
    betas, pose, t = torch.randn(b, 10, generator=g), torch.randn(b, 55, 6, generator=g), torch.randn(b, 3, generator=g)
    out = fixture_body(betas, pose, t)
    assert out.vertices.shape == (b, fixture_body.num_vertices, 3)
    assert out.joints.shape == (b, 55, 3) and out.markers.shape == (b, 99, 3)
    assert torch.allclose(fixture_body.markers(betas, pose, t), out.markers, atol=1e-6)
    assert torch.allclose(fixture_body.joints(betas, pose, t), out.joints, atol=1e-6)


def test_matches_smplx_own_forward(fixture_body):
    b = 2
    g = torch.Generator().manual_seed(1)
    betas, pose, t = torch.randn(b, 10, generator=g), torch.randn(b, 55, 6, generator=g), torch.randn(b, 3, generator=g)
    ours = fixture_body(betas, pose, t)
    aa = rot6d_to_axis_angle(pose)
    f = lambda i, j: aa[:, i:j].reshape(b, -1)
    ref = fixture_body.smplx(betas=betas, global_orient=f(0, 1), body_pose=f(1, 22), jaw_pose=f(22, 23),
                             leye_pose=f(23, 24), reye_pose=f(24, 25), left_hand_pose=f(25, 40),
                             right_hand_pose=f(40, 55), transl=t, expression=torch.zeros(b, 10))
    assert torch.allclose(ref.vertices, ours.vertices, atol=1e-5)
    assert torch.allclose(ref.joints[:, :55], ours.joints, atol=1e-5)


def test_rest_pose_identity_leaves_template(fixture_body):
    out = fixture_body(torch.zeros(1, 10), identity_rot6d(1, 55), torch.zeros(1, 3))
    assert torch.allclose(out.vertices[0], fixture_body.smplx.v_template, atol=1e-6)
    assert abs(float(fixture_body.floor_offset(torch.zeros(1, 10)))) < 1e-6


def test_bad_pose_shape_is_clear(fixture_body):
    with pytest.raises(InputError, match=r"pose must be \(B, 55, 6\)"):
        fixture_body(torch.zeros(1, 10), torch.zeros(1, 52, 6), torch.zeros(1, 3))


def test_own_npz_round_trip(tmp_path):
    data = make_fixture_body()
    save_body_npz(data, tmp_path / "b.npz")
    back = load_body_npz(tmp_path / "b.npz")
    assert back.model_id() == data.model_id()
    np.testing.assert_array_equal(back.marker_vertices, data.marker_vertices)


def _fake_smplx_dir(tmp_path, drop=None, bad_shape=None):
    """An SMPL-X-shaped file with random contents (real layout, not real data)."""
    v = 10475
    rng = np.random.default_rng(0)
    arrays = dict(v_template=rng.normal(size=(v, 3)).astype(np.float32), f=np.zeros((20908, 3), np.int32),
                  shapedirs=np.zeros((v, 3, 400), np.float32), posedirs=np.zeros((v, 3, 486), np.float32),
                  J_regressor=np.full((55, v), 1.0 / v, np.float32), weights=np.full((v, 55), 1 / 55, np.float32),
                  kintree_table=np.stack([np.array(PARENTS), np.arange(55)]))
    if drop:
        arrays.pop(drop)
    if bad_shape:
        arrays[bad_shape] = arrays[bad_shape][:, :2]
    np.savez(tmp_path / "SMPLX_NEUTRAL.npz", **arrays)
    return tmp_path


def test_real_smplx_layout_loads(tmp_path):
    data = load_smplx(_fake_smplx_dir(tmp_path))
    assert data.num_vertices == 10475 and data.shapedirs.shape == (10475, 3, 10)
    body = BodyModel(data)
    out = body(torch.zeros(1, 10), identity_rot6d(1, 55), torch.zeros(1, 3))
    assert out.vertices.shape == (1, 10475, 3)


def test_missing_dir_and_key_and_shape_errors(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_smplx(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match=r"incomplete: no SMPLX_NEUTRAL\.npz"):
        load_smplx(tmp_path / "empty")
    d = tmp_path / "a"
    d.mkdir()
    with pytest.raises(InputError, match=r"missing keys \['weights'\]"):
        load_smplx(_fake_smplx_dir(d, drop="weights"))
    d = tmp_path / "b"
    d.mkdir()
    with pytest.raises(InputError, match="'v_template' has shape"):
        load_smplx(_fake_smplx_dir(d, bad_shape="v_template"))


def test_pickles_are_refused(tmp_path):
    np.savez(tmp_path / "SMPLX_NEUTRAL.npz", v_template=np.array([{"a": 1}], dtype=object))
    with pytest.raises(UnsafeFileError, match="pickled"):
        load_smplx(tmp_path)
    (tmp_path / "SMPLX_NEUTRAL.npz").unlink()
    (tmp_path / "SMPLX_NEUTRAL.pkl").write_bytes(b"not really")
    with pytest.raises(UnsafeFileError, match=r"use the SMPL-X \.npz release") as e:
        load_smplx(tmp_path)
    assert "trust" not in str(e.value)   # an error never suggests weakening the safety check


def test_marker_layout():
    """99 markers, the feet last, and each foot marker where its name says on the bundled body at
    rest (+Y up, facing +Z, its left at +X): heels on the floor behind the toes, left ones left."""
    from toho_core.body import BodyModel
    names = marker_names()
    assert len(names) == 99 and names[-8:] == ("LHEL", "RHEL", "LMT1", "LMT5", "LTOE", "RMT1", "RMT5", "RTOE")
    body = BodyModel.load()
    b = torch.zeros(1, 10)
    with torch.no_grad():
        m = body.markers(b, identity_rot6d(1, 55), torch.zeros(1, 3))[0]        # (99, 3)
    at = {n: m[i] for i, n in enumerate(names)}
    floor = -float(body.floor_offset(b)[0])
    for side, sign in (("L", 1.0), ("R", -1.0)):
        heel, toe = at[side + "HEL"], at[side + "TOE"]
        assert sign * float(heel[0]) > 0.03 and sign * float(toe[0]) > 0.03     # on its own side
        assert float(toe[2]) > float(heel[2]) + 0.1                             # toes in front
        assert float(heel[1]) - floor < 0.06                                    # heel at the floor
    assert float(at["LFHD"][1]) > float(at["LHEL"][1]) + 1.4                     # the head on top

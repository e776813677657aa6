"""BVH (read back with bvhio) and AMASS-style npz (read back through the body layer)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from toho_core.body import JOINT_NAMES
from toho_core.errors import InputError, UnsafeFileError
from toho_core.export import export_take, load_amass_npz
from toho_core.export.demo import make_blended_fixture_body, make_demo_take
from toho_core.geometry.rotations import axis_angle_to_matrix, rot6d_to_matrix


@pytest.fixture(scope="module")
def body():
    return make_blended_fixture_body()


@pytest.fixture(scope="module")
def take():
    return make_demo_take(n_frames=40, fps=30.0, name="pass")


def _forward(body, take):
    with torch.no_grad():
        return body(take.betas[None].expand(take.n_frames, 10), take.pose, take.transl)


# ------------------------------------------------------------------------------ BVH
@pytest.mark.parametrize("unit,scale", [("m", 1.0), ("cm", 100.0)])
def test_bvh_read_back_with_bvhio_matches_our_fk(tmp_path, body, take, unit, scale):
    import bvhio
    (path,) = export_take(take, tmp_path / f"walk_{unit}.bvh", body=body, unit=unit)
    root = bvhio.readAsHierarchy(str(path))
    joints = {j.Name: j for j, *_ in root.layout()}
    assert set(joints) == set(JOINT_NAMES)
    par = body.parents.tolist()
    for j, name in enumerate(JOINT_NAMES):
        parent = joints[name].Parent
        if par[j] < 0:
            assert parent is None or parent.Name not in joints
        else:
            assert parent.Name == JOINT_NAMES[par[j]]
    out = _forward(body, take)
    for f in (0, 7, 19, 28, 39):
        root.loadPose(f)
        pos = np.array([list(joints[n].PositionWorld) for n in JOINT_NAMES]) / scale
        err = np.abs(pos - out.joints[f].numpy()).max()
        assert err < 1e-3, (f, err)                                          # 1 mm


def test_bvh_header(tmp_path, body, take):
    (path,) = export_take(take, tmp_path / "h.bvh", body=body)
    text = path.read_text()
    assert text.startswith("HIERARCHY\nROOT pelvis\n")
    assert "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation" in text
    assert text.count("CHANNELS 3 Zrotation Yrotation Xrotation") == 54
    assert f"Frames: {take.n_frames}\n" in text and "Frame Time: 0.03333333\n" in text
    lines = text.split("MOTION\n")[1].strip().splitlines()[2:]
    assert len(lines) == take.n_frames and all(len(ln.split()) == 6 + 54 * 3 for ln in lines)


def test_bvh_takes_become_files(tmp_path, body, take):
    other = make_demo_take(n_frames=5, name="pass", seed=2)
    paths = export_take([take, other], tmp_path / "v.bvh", body=body)
    assert [p.name for p in paths] == ["v_pass.bvh", "v_pass_2.bvh"]
    with pytest.raises(InputError, match="one take"):
        export_take([take, other], tmp_path / "w.bvh", body=body, multiple="one")
    with pytest.raises(InputError, match="unit"):
        export_take(take, tmp_path / "u.bvh", body=body, unit="inch")


# ------------------------------------------------------------------------------ npz
def test_npz_keys_and_plain_arrays(tmp_path, body, take):
    (path,) = export_take(take, tmp_path / "m.npz", body=body, gender="female")
    with np.load(path, allow_pickle=False) as z:
        a = {k: z[k] for k in z.files}
    t = take.n_frames
    assert a["poses"].shape == (t, 165) and a["trans"].shape == (t, 3) and a["betas"].shape == (10,)
    assert str(a["gender"]) == "female" and str(a["surface_model_type"]) == "smplx"
    assert float(a["mocap_framerate"]) == 30.0 == float(a["mocap_frame_rate"])
    assert a["obj_trans"].shape == (t, 3) and a["obj_root_orient"].shape == (t, 3)
    assert str(a["obj_name"]) == "box" and str(a["up_axis"]) == "y"
    np.testing.assert_array_equal(a["root_orient"], a["poses"][:, :3])
    np.testing.assert_array_equal(a["pose_hand"], a["poses"][:, 75:])
    # poses are the take's rotations as axis-angle in SMPL-X joint order
    rot = axis_angle_to_matrix(torch.as_tensor(a["poses"].reshape(t, 55, 3)))
    np.testing.assert_allclose(rot.numpy(), rot6d_to_matrix(take.pose.double()).numpy(), atol=1e-6)
    np.testing.assert_allclose(a["trans"], take.transl.double().numpy(), atol=1e-7)
    obj = axis_angle_to_matrix(torch.as_tensor(a["obj_root_orient"]))
    np.testing.assert_allclose(obj.numpy(), take.obj_rot.double().numpy(), atol=1e-6)
    assert all(v.dtype != object for v in a.values())


@pytest.mark.parametrize("up", ["y", "z"])
def test_npz_round_trip_reproduces_the_motion(tmp_path, body, take, up):
    (path,) = export_take(take, tmp_path / f"rt_{up}.npz", body=body, up=up)
    back = load_amass_npz(path, body=body)
    assert back.n_frames == take.n_frames and back.fps == take.fps and back.name == "pass"
    back.validate()
    a, b = _forward(body, take), _forward(body, back)
    assert (a.vertices - b.vertices).abs().max() < 1e-5
    assert (a.joints - b.joints).abs().max() < 1e-5
    np.testing.assert_allclose(back.object_matrices(), take.object_matrices(), atol=1e-5)
    np.testing.assert_allclose(back.obj_mesh.vertices, take.obj_mesh.vertices)
    if up == "z":  # in the stored Z-up world the pelvis (J_rest[0] + trans) is high on z
        with np.load(path) as z:
            pelvis = body.rest_joints(take.betas[None])[0, 0].detach().numpy() + z["trans"]
        np.testing.assert_allclose(pelvis[:, 2], a.joints[:, 0, 1].numpy(), atol=1e-5)
        np.testing.assert_allclose(pelvis[:, 1], -a.joints[:, 0, 2].numpy(), atol=1e-5)


def test_npz_loader_reads_smplh_and_refuses_pickles(tmp_path, body):
    t = 6
    poses = np.zeros((t, 156))
    poses[:, 3 * 18 + 1] = 0.5                                    # left elbow bends
    np.savez(tmp_path / "smplh.npz", poses=poses, trans=np.zeros((t, 3)), betas=np.zeros(16),
             mocap_framerate=np.array(60.0), gender=np.array("male"))
    take = load_amass_npz(tmp_path / "smplh.npz", body=body, up="y")
    assert take.n_frames == t and take.fps == 60.0 and take.meta["placeholder_object"]
    rot = rot6d_to_matrix(take.pose)
    assert torch.allclose(rot[:, 18], axis_angle_to_matrix(torch.tensor([0.0, 0.5, 0.0])), atol=1e-6)
    assert torch.allclose(rot[:, 22:25], torch.eye(3).expand(t, 3, 3, 3), atol=1e-6)   # jaw, eyes
    np.savez(tmp_path / "evil.npz", poses=np.array([{"x": 1}], dtype=object), trans=np.zeros((1, 3)))
    with pytest.raises(UnsafeFileError):
        load_amass_npz(tmp_path / "evil.npz", body=body)
    np.savez(tmp_path / "nofps.npz", poses=np.zeros((2, 165)), trans=np.zeros((2, 3)))
    with pytest.raises(InputError, match="frame rate"):
        load_amass_npz(tmp_path / "nofps.npz", body=body)
    np.savez(tmp_path / "smpl.npz", poses=np.zeros((2, 72)), trans=np.zeros((2, 3)),
             mocap_framerate=np.array(30.0))
    with pytest.raises(InputError, match="165"):
        load_amass_npz(tmp_path / "smpl.npz", body=body)
    np.savez(tmp_path / "zup.npz", poses=np.zeros((2, 165)), trans=np.zeros((2, 3)),
             mocap_framerate=np.array(30.0))
    with pytest.raises(InputError, match="Z-up"):
        load_amass_npz(tmp_path / "zup.npz")                      # AMASS world without a body

"""GRAB-layout reader: a fixture file with every GRAB key, axes, fps, pelvis correction, errors."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from toho_core.body.safe_pickle import load_npz_restricted, restricted_loads
from toho_core.data.grab import (
    GRAB_FPS,
    REQUIRED_KEYS,
    ZUP_TO_YUP,
    grab_files,
    load_grab_sequence,
    read_grab_npz,
    resample,
    window_starts,
    write_grab_npz,
    yup_to_zup_body,
    zup_to_yup_body,
)
from toho_core.data.intents import UnmappableIntent, map_intent
from toho_core.data.splits import GRAB_TEST_OBJECTS, is_test_subject, split_indices
from toho_core.errors import InputError, UnsafeFileError

T = 16  # frames at 120 fps -> 4 at 30 fps


def _smooth(rng, t, w, scale=0.3):
    base = rng.normal(0, scale, (1, w))
    return base + np.linspace(0, 1, t)[:, None] * rng.normal(0, 0.05, (1, w))


def make_grab_fixture(root: Path, intent: str = "drink", obj: str = "mug", subject: str = "s9",
                      pca: bool = True, fullpose: bool = True, seed: int = 0) -> Path:
    """A tiny sequence in GRAB's own layout (Z-up, 120 fps, axis-angle, PCA hands) with meshes."""
    rng = np.random.default_rng(seed)
    (root / "tools" / "object_meshes" / "contact_meshes").mkdir(parents=True, exist_ok=True)
    (root / "tools" / "subject_meshes" / "female").mkdir(parents=True, exist_ok=True)
    (root / "tools" / "table_meshes").mkdir(parents=True, exist_ok=True)
    (root / "grab" / subject).mkdir(parents=True, exist_ok=True)
    mesh = trimesh.creation.cylinder(radius=0.04, height=0.1)
    mesh.export(root / "tools" / "object_meshes" / "contact_meshes" / f"{obj}.ply")
    trimesh.creation.box(extents=(1.0, 0.6, 0.03)).export(root / "tools" / "table_meshes" / "table.ply")
    trimesh.creation.icosphere(1, 0.5).export(root / "tools" / "subject_meshes" / "female" / f"{subject}.ply")
    betas = rng.normal(0, 0.5, (1, 10)).astype(np.float32)
    np.save(root / "tools" / "subject_meshes" / "female" / f"{subject}_betas.npy", betas)
    go, bp = _smooth(rng, T, 3), _smooth(rng, T, 63, 0.2)
    jaw, le, re = _smooth(rng, T, 3, 0.05), _smooth(rng, T, 3, 0.05), _smooth(rng, T, 3, 0.05)
    comps_l, comps_r = rng.normal(0, 0.3, (45, 45)), rng.normal(0, 0.3, (45, 45))
    mean_l, mean_r = rng.normal(0, 0.1, 45), rng.normal(0, 0.1, 45)
    if pca:
        lh, rh = _smooth(rng, T, 24, 0.5), _smooth(rng, T, 24, 0.5)
        full_l, full_r = lh @ comps_l[:24] + mean_l, rh @ comps_r[:24] + mean_r
    else:
        lh, rh = _smooth(rng, T, 45, 0.2), _smooth(rng, T, 45, 0.2)
        full_l, full_r = lh, rh
    fp = np.concatenate([go, bp, jaw, le, re, full_l, full_r], 1)
    transl = np.stack([np.linspace(0.1, 0.3, T), np.linspace(-0.5, -0.4, T), np.full(T, 0.02)], 1)
    contact_obj = np.zeros((T, len(mesh.vertices)), np.int8)
    contact_obj[6:, :5] = 44   # right middle1 (SMPL-X joint 43) touches from frame 6 on
    body_params = {"transl": transl, "global_orient": go, "body_pose": bp, "jaw_pose": jaw,
                   "leye_pose": le, "reye_pose": re, "left_hand_pose": lh, "right_hand_pose": rh,
                   "expression": np.zeros((T, 10))}
    if fullpose:
        body_params["fullpose"] = fp
    hand = lambda: {"global_orient": go, "hand_pose": rh, "transl": transl, "fullpose": fp[:, :48]}
    rec = {
        "gender": "female", "sbj_id": subject, "obj_name": obj, "motion_intent": intent,
        "framerate": np.float32(GRAB_FPS), "n_frames": np.int64(T),
        "body": {"params": body_params, "vtemp": f"tools/subject_meshes/female/{subject}.ply"},
        "lhand": {"params": hand(), "vtemp": f"tools/subject_meshes/female/{subject}_lhand.ply"},
        "rhand": {"params": hand(), "vtemp": f"tools/subject_meshes/female/{subject}_rhand.ply"},
        "object": {"params": {"transl": np.tile([0.5, 0.0, 0.85], (T, 1)) + np.linspace(0, 0.1, T)[:, None],
                              "global_orient": _smooth(rng, T, 3, 0.4)},
                   "object_mesh": f"tools/object_meshes/contact_meshes/{obj}.ply"},
        "table": {"params": {"transl": np.tile([0.5, 0.0, 0.8], (T, 1)), "global_orient": np.zeros((T, 3))},
                  "table_mesh": "tools/table_meshes/table.ply"},
        "contact": {"body": np.zeros((T, 50), np.int8), "object": contact_obj},
    }
    path = root / "grab" / subject / f"{obj}_{intent}_1.npz"
    write_grab_npz(path, rec)
    comps = {"left": comps_l, "right": comps_r, "left_mean": mean_l, "right_mean": mean_r,
             "flat_hand_mean": False}
    return path, rec, comps


@pytest.fixture()
def grab_file(tmp_path):
    return make_grab_fixture(tmp_path)


def test_fixture_has_every_grab_key(grab_file):
    path, rec, _ = grab_file
    raw = read_grab_npz(path)
    for k in REQUIRED_KEYS:
        cur = raw
        for part in k.split("."):
            cur = cur[part]
    assert set(raw["body"]["params"]) >= {"fullpose", "expression"}


def test_loads_shapes_fps_axes(grab_file, fixture_body):
    path, rec, comps = grab_file
    seq = load_grab_sequence(path, fixture_body, hand_components=comps)
    n = T // 4
    assert seq.fps == 30.0 and seq.n_frames == n
    assert seq.pose.shape == (n, 55, 6) and seq.transl.shape == (n, 3)
    assert seq.obj_transl.shape == (n, 3) and seq.obj_rot6d.shape == (n, 6) and seq.betas.shape == (10,)
    assert seq.task == "drink" and seq.subject == "s9" and seq.object_name == "mug"
    # Z-up -> Y-up: GRAB's object height (z) becomes our y, GRAB's +y becomes our -z
    o = np.asarray(rec["object"]["params"]["transl"])[::4]
    np.testing.assert_allclose(seq.obj_transl[:, 1], o[:, 2], atol=1e-5)
    np.testing.assert_allclose(seq.obj_transl[:, 2], -o[:, 1], atol=1e-5)
    # table height from its mesh (top of a 3 cm slab centred at z = 0.8)
    assert abs(seq.table["height"] - 0.815) < 1e-4
    # grasp frame from the right-hand contact labels (frame 6 at 120 fps -> 2 at 30 fps)
    assert seq.grasp_frame == 2
    assert len(seq.obj_mesh.faces) > 0


def test_pelvis_correction_puts_every_joint_where_grab_had_it(grab_file, fixture_body):
    """All joints of the loaded (Y-up) body == the GRAB (Z-up) body's joints rotated by A."""
    path, rec, comps = grab_file
    seq = load_grab_sequence(path, fixture_body, hand_components=comps)
    from toho_core.data.grab import full_pose_aa
    from toho_core.geometry.rotations import axis_angle_to_matrix
    raw = read_grab_npz(path)
    aa = full_pose_aa(raw, Path(path), comps)[::4]
    b = torch.as_tensor(seq.betas)[None].expand(len(aa), -1)
    with torch.no_grad():
        j_z = fixture_body.joints(b, axis_angle_to_matrix(torch.as_tensor(aa, dtype=torch.float32)),
                                  torch.as_tensor(np.asarray(rec["body"]["params"]["transl"])[::4],
                                                  dtype=torch.float32))
        j_y = fixture_body.joints(b, torch.as_tensor(seq.pose), torch.as_tensor(seq.transl))
    want = j_z.numpy() @ ZUP_TO_YUP.T
    np.testing.assert_allclose(j_y.numpy(), want, atol=2e-5)
    # and a naive translation (A t, no pelvis term) would be far off: the correction matters
    naive = np.asarray(rec["body"]["params"]["transl"])[::4] @ ZUP_TO_YUP.T
    assert np.abs(naive - seq.transl).max() > 0.1


def test_zup_yup_round_trip():
    rng = np.random.default_rng(1)
    aa, t, j0 = rng.normal(0, 1, (5, 3)), rng.normal(0, 1, (5, 3)), rng.normal(0, 0.5, 3)
    a2, t2 = zup_to_yup_body(*yup_to_zup_body(aa, t, j0), j0)
    from scipy.spatial.transform import Rotation
    np.testing.assert_allclose(Rotation.from_rotvec(a2).as_matrix(), Rotation.from_rotvec(aa).as_matrix(),
                               atol=1e-9)
    np.testing.assert_allclose(t2, t, atol=1e-12)


def test_pca_hands_decoded_with_components_or_fullpose_else_refused(tmp_path, fixture_body):
    path, rec, comps = make_grab_fixture(tmp_path / "a", pca=True, fullpose=True)
    with_c = load_grab_sequence(path, fixture_body, hand_components=comps)
    with_fp = load_grab_sequence(path, fixture_body)
    np.testing.assert_allclose(with_c.pose, with_fp.pose, atol=1e-5)
    path2, _, _ = make_grab_fixture(tmp_path / "b", pca=True, fullpose=False)
    with pytest.raises(InputError, match=r"PCA hand coefficients.*SMPL-X hand components"):
        load_grab_sequence(path2, fixture_body)
    path3, _, _ = make_grab_fixture(tmp_path / "c", pca=False, fullpose=False)
    path4, _, _ = make_grab_fixture(tmp_path / "d", pca=False, fullpose=True)  # same draws + fullpose
    from_hands, from_full = load_grab_sequence(path3, fixture_body), load_grab_sequence(path4, fixture_body)
    assert from_hands.pose.shape[1] == 55
    np.testing.assert_allclose(from_hands.pose, from_full.pose, atol=1e-6)   # the hands read in place
    assert np.abs(from_hands.pose[:, 40:] - from_hands.pose[:1, 40:]).max() > 1e-3  # and they move


def test_missing_key_is_named(tmp_path, fixture_body):
    path, rec, _ = make_grab_fixture(tmp_path)
    del rec["object"]["params"]["global_orient"]
    write_grab_npz(path, rec)
    with pytest.raises(InputError, match=r"missing key 'object\.params\.global_orient'"):
        load_grab_sequence(path, fixture_body)
    path2, rec2, _ = make_grab_fixture(tmp_path / "x")
    del rec2["framerate"]
    write_grab_npz(path2, rec2)
    with pytest.raises(InputError, match="missing key 'framerate'"):
        read_grab_npz(path2)


def test_bad_shape_is_named(tmp_path, fixture_body):
    path, rec, comps = make_grab_fixture(tmp_path)
    rec["body"]["params"]["transl"] = np.zeros((T, 2))
    write_grab_npz(path, rec)
    with pytest.raises(InputError, match=r"'body\.params\.transl' has shape \(16, 2\), expected \(16, 3\)"):
        load_grab_sequence(path, fixture_body, hand_components=comps)


def test_truncated_file_names_the_cut_entry(grab_file):
    path, _, _ = grab_file
    data = Path(path).read_bytes()
    Path(path).write_bytes(data[: int(len(data) * 0.6)])
    with pytest.raises(InputError, match=r"truncated: entry '.+' is cut off"):
        read_grab_npz(path)
    Path(path).write_bytes(b"not a zip at all")
    with pytest.raises(InputError, match=r"not a readable \.npz"):
        read_grab_npz(path)


class _Evil:
    def __reduce__(self):
        return (print, ("this must never run",))


def test_restricted_unpickler_refuses_code(tmp_path, capsys):
    with pytest.raises(UnsafeFileError, match=r"builtins\.print"):
        restricted_loads(pickle.dumps(_Evil()))
    np.savez(tmp_path / "evil.npz", body=np.array({"a": _Evil()}, dtype=object))
    with pytest.raises(UnsafeFileError, match="entry 'body'"):
        load_npz_restricted(tmp_path / "evil.npz")
    assert "must never run" not in capsys.readouterr().out
    ok = restricted_loads(pickle.dumps({"a": np.arange(3), "b": [1, 2.5, "x"], "c": (np.float32(2),)}))
    assert ok["b"] == [1, 2.5, "x"] and ok["a"].tolist() == [0, 1, 2]


def test_intent_mapping_and_unmappable(tmp_path, fixture_body):
    assert map_intent("takepicture") == "inspect" and map_intent("see") == "inspect"
    assert map_intent("toast") == "pass" and map_intent("eat") == "drink"
    assert map_intent("pour") == "pour" and map_intent("offhand") == "offhand"
    assert map_intent("lift") == "lift" and map_intent("pass_1") == "pass"
    assert map_intent("chop") is None and map_intent("call") is None
    path, _, comps = make_grab_fixture(tmp_path, intent="chop", obj="knife")
    with pytest.raises(UnmappableIntent, match="'chop' has no task"):
        load_grab_sequence(path, fixture_body, hand_components=comps)


def test_resample_and_windows():
    rng = np.random.default_rng(0)
    aa = rng.normal(0, 0.3, (121, 4, 3))
    v = rng.normal(0, 1, (121, 3))
    a30, (v30,), step = resample(aa, [v], 120.0, 30.0)
    assert step == 4 and a30.shape == (31, 4, 3)
    np.testing.assert_allclose(v30, v[::4])
    a20, (v20,), step = resample(aa, [v], 50.0, 30.0)  # non-integer ratio: interpolated
    assert abs(step - 5 / 3) < 1e-9 and len(a20) == int((121 - 1) / step) + 1
    np.testing.assert_allclose(v20[3], v[5])          # 3 * 5/3 = frame 5 exactly
    assert window_starts(100) == [0, 16, 32]
    assert window_starts(63) == []
    assert window_starts(64) == [0]


def test_splits():
    objs = ["mug", "bottle", "wineglass", "box"]
    subs = ["s1", "s9", "s10", "s19"]
    assert split_indices(objs, subs, "object") == ([1, 3], [0, 2])
    assert split_indices(objs, subs, "subject") == ([0], [1, 2, 3])
    assert split_indices(objs, subs, "subject", test_subjects=["s1"]) == ([1, 2, 3], [0])
    assert "fryingpan" in GRAB_TEST_OBJECTS
    assert [is_test_subject(f"s{i}") for i in range(1, 11)] == [False] * 8 + [True, True]


def test_grab_files_finds_subject_folders(tmp_path):
    make_grab_fixture(tmp_path, subject="s2")
    make_grab_fixture(tmp_path, subject="s10", obj="cup")
    files = grab_files(tmp_path)
    assert [f.parent.name for f in files] == ["s2", "s10"]

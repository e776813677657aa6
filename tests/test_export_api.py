"""export_take: dispatch, bad input -> clear InputError with nothing left behind, odd names,
resampling, and the ``toho export`` command."""

from __future__ import annotations

import dataclasses
import json
import os
import stat

import numpy as np
import pytest
import torch

from toho_core.body import save_body_npz
from toho_core.cli import main
from toho_core.errors import InputError
from toho_core.export import FORMATS, export_take, load_amass_npz, load_takes, resample_take
from toho_core.export.common import sanitize_name, top_influences, unique_names
from toho_core.export.demo import make_blended_fixture_body, make_demo_take
from toho_core.export.fbx import decode
from toho_core.export.gltf import read_json


@pytest.fixture(scope="module")
def body():
    return make_blended_fixture_body()


@pytest.fixture(scope="module")
def take():
    return make_demo_take(n_frames=20, fps=30.0, name="lift")


def _listing(d) -> list[str]:
    return sorted(p.name for p in d.iterdir())


# ------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("fmt", FORMATS)
def test_empty_take_is_refused_and_nothing_written(tmp_path, body, take, fmt):
    empty = dataclasses.replace(take, pose=take.pose[:0], transl=take.transl[:0],
                                obj_transl=take.obj_transl[:0], obj_rot=take.obj_rot[:0])
    with pytest.raises(InputError, match="empty"):
        export_take(empty, tmp_path / f"e.{fmt}", body=body)
    with pytest.raises(InputError, match="nothing to export"):
        export_take([], tmp_path / f"e.{fmt}", body=body)
    assert _listing(tmp_path) == []


@pytest.mark.parametrize("fmt", FORMATS)
def test_nan_frames_are_refused_and_nothing_written(tmp_path, body, take, fmt):
    pose = take.pose.clone()
    pose[7, 3, 2] = float("nan")
    bad = dataclasses.replace(take, pose=pose)
    with pytest.raises(InputError, match=r"NaN.*frames \[7\]"):
        export_take(bad, tmp_path / f"n.{fmt}", body=body)
    obj = take.obj_transl.clone()
    obj[3] = float("inf")
    with pytest.raises(InputError, match="obj_transl"):
        export_take(dataclasses.replace(take, obj_transl=obj), tmp_path / f"n.{fmt}", body=body)
    assert _listing(tmp_path) == []


def test_broken_object_mesh_is_refused(tmp_path, body, take):
    import trimesh
    v = np.array(take.obj_mesh.vertices)
    v[0, 0] = np.nan
    bad = dataclasses.replace(take, obj_mesh=trimesh.Trimesh(v, take.obj_mesh.faces, process=False))
    for fmt in FORMATS:
        with pytest.raises(InputError, match="object mesh"):
            export_take(bad, tmp_path / f"o.{fmt}", body=body)
    assert _listing(tmp_path) == []


def test_bad_paths_are_refused(tmp_path, body, take):
    with pytest.raises(InputError, match="does not exist"):
        export_take(take, tmp_path / "no" / "such" / "x.glb", body=body)
    with pytest.raises(InputError, match="control characters"):
        export_take(take, str(tmp_path / "a\x00b.glb"), body=body)
    with pytest.raises(InputError, match="folder"):
        export_take(take, tmp_path, format="glb", body=body)
    with pytest.raises(InputError, match="export format"):
        export_take(take, tmp_path / "x.obj", body=body)
    with pytest.raises(InputError, match="does not take option"):
        export_take(take, tmp_path / "x.glb", body=body, unit="cm")
    assert _listing(tmp_path) == []


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc")
def test_unwritable_folder_is_refused(tmp_path, body, take):
    """/proc takes no new files from anyone, root included (its permission bits say writable to
    root: only a real attempt tells); a folder without write permission, for a non-root user."""
    with pytest.raises(InputError, match="folder '/proc' is not writable"):
        export_take(take, "/proc/x.fbx", body=body)
    assert not os.path.exists("/proc/x.fbx")
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
        try:
            with pytest.raises(InputError, match="not writable"):
                export_take(take, ro / "x.fbx", body=body)
            assert _listing(ro) == []
        finally:
            ro.chmod(stat.S_IRWXU)


def test_unwritable_target_fails_cleanly(tmp_path, body, take):
    """Works as root too: the target name is taken by a folder, so the final rename fails."""
    (tmp_path / "x.glb").mkdir()
    (tmp_path / "x.glb" / "keep").write_text("x")
    with pytest.raises(InputError):
        export_take(take, tmp_path / "x.glb", body=body)
    assert _listing(tmp_path) == ["x.glb"] and _listing(tmp_path / "x.glb") == ["keep"]


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux procfs")
def test_unwritable_filesystem_is_refused(body, take):
    """procfs refuses new files even for root: the OSError becomes a clear InputError."""
    with pytest.raises(InputError, match=r"cannot write /proc/toho_export_test\.glb"):
        export_take(take, "/proc/toho_export_test.glb", body=body)
    assert not os.path.exists("/proc/toho_export_test.glb")


def test_failure_mid_way_leaves_no_partial_files(tmp_path, body, take, monkeypatch):
    """Several files: if the second write fails, the first (new) file is removed again."""
    import toho_core.export as ex
    real = ex.atomic_write_bytes
    calls = []

    def flaky(path, data):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(path, data)
    monkeypatch.setattr(ex, "atomic_write_bytes", flaky)
    other = make_demo_take(n_frames=5, name="b", betas=take.betas)
    with pytest.raises(InputError, match="No space left"):
        export_take([take, other], tmp_path / "v.bvh", body=body)
    assert len(calls) == 2 and _listing(tmp_path) == []


def test_atomic_write_leaves_the_old_file_on_error(tmp_path, body, take, monkeypatch):
    (path,) = export_take(take, tmp_path / "keep.glb", body=body)
    before = path.read_bytes()
    import toho_core.export.gltf as g

    def boom(*a, **k):
        raise RuntimeError("encoder bug")
    monkeypatch.setattr(g, "encode", boom)
    with pytest.raises(RuntimeError):
        export_take(take, path, body=body)
    assert path.read_bytes() == before and _listing(tmp_path) == ["keep.glb"]


# ------------------------------------------------------------------------------ names
def test_sanitize_names():
    assert sanitize_name("walk ü/02\n{x}") == "walk_u_02_x"
    assert sanitize_name("\x00\x01") == "item" and sanitize_name("3d") == "_3d"
    assert unique_names(["a b", "a_b", "a-b"]) == ["a_b", "a_b_2", "a-b"]


def test_odd_names_are_sanitized_in_every_format(tmp_path, body, take):
    odd = dataclasses.replace(take, name="lift {1}\x00\x01 ü\n", obj_name="mug\x00\x01Model \t#2")
    for fmt in FORMATS:
        (p,) = export_take(odd, tmp_path / f"odd.{fmt}", body=body)
        data = p.read_bytes()
        if fmt in ("glb", "gltf"):
            doc = read_json(data)
            assert doc["animations"][0]["name"] == "lift_1_u"
            assert "mug_Model_2" in [n["name"] for n in doc["nodes"]]
        elif fmt == "fbx":
            objs = next(n for n in decode(data) if n.name == "Objects").children
            names = {o.props[1].value for o in objs}
            assert b"lift_1_u\x00\x01AnimStack" in names and b"mug_Model_2\x00\x01Model" in names
            assert all(v.count(b"\x00\x01") == 1 for v in names)    # one separator each
        elif fmt == "bvh":
            text = data.decode("ascii")
            assert "\x00" not in text and "{1}" not in text
        else:
            back = load_amass_npz(p, body=body)
            assert back.name == odd.name and back.obj_name == odd.obj_name   # data, kept verbatim


def test_top_influences_keeps_four_largest_and_renormalises():
    w = np.array([[0.1, 0.3, 0.05, 0.2, 0.25, 0.1], [0, 0, 0, 0, 0, 0], [0, 0, 1.0, 0, 0, 0]])
    ids, ww = top_influences(w)
    assert ids[0].tolist() == [1, 4, 3, 0] and ww[0].sum() == pytest.approx(1.0)
    np.testing.assert_allclose(ww[0], np.array([0.3, 0.25, 0.2, 0.1]) / 0.85)
    assert ids[1].tolist() == [0, 0, 0, 0] and ww[1].tolist() == [1, 0, 0, 0]   # unweighted -> pelvis
    assert ids[2].tolist() == [2, 0, 0, 0] and ww[2].tolist() == [1, 0, 0, 0]


# ------------------------------------------------------------------------------ resampling
def test_resample_by_fps_keeps_duration_and_source_frames(body, take):
    r = resample_take(take, fps=60.0)
    assert r.n_frames == 2 * take.n_frames - 1 and r.fps == 60.0
    assert r.duration == pytest.approx(take.duration)
    torch.testing.assert_close(r.transl[::2], take.transl, atol=1e-6, rtol=0)
    with torch.no_grad():
        a = body.joints(take.betas[None].expand(20, 10), take.pose, take.transl)
        b = body.joints(r.betas[None].expand(r.n_frames, 10), r.pose, r.transl)
    assert (a - b[::2]).abs().max() < 1e-5
    # in-between frames lie between their neighbours (slerp, not a jump)
    mid = b[1::2]
    assert ((mid - a[:-1]).norm(dim=-1) <= (a[1:] - a[:-1]).norm(dim=-1) + 1e-5).all()


def test_resample_by_frames_and_both(take):
    r = resample_take(take, n_frames=39)
    assert r.n_frames == 39 and r.fps == pytest.approx(38 / take.duration)
    both = resample_take(take, n_frames=10, fps=24.0)
    assert both.n_frames == 10 and both.fps == 24.0
    torch.testing.assert_close(both.transl[-1], take.transl[-1], atol=1e-6, rtol=0)
    with pytest.raises(InputError):
        resample_take(take, n_frames=0)
    with pytest.raises(InputError):
        resample_take(take, fps=-1.0)


# ------------------------------------------------------------------------------ CLI
@pytest.fixture()
def motion(tmp_path, body, take):
    (p,) = export_take(take, tmp_path / "motion.npz", body=body)
    save_body_npz(body.data, tmp_path / "body.npz")
    return p


@pytest.mark.parametrize("fmt", FORMATS)
def test_cli_exports_each_format(tmp_path, motion, fmt, capsys):
    out = tmp_path / f"cli_out.{fmt}"
    rc = main(["export", str(motion), "--out", str(out), "--body-npz", str(tmp_path / "body.npz"),
               "--fps", "15", "--json"])
    assert rc == 0
    info = json.loads(capsys.readouterr().out)
    assert info["format"] == fmt and info["files"] == [str(out)] and out.stat().st_size > 0
    assert info["takes"] == [{"name": "lift", "frames": 10, "fps": 15.0}]


def test_cli_resamples_frames_and_reports_errors(tmp_path, motion, body, capsys):
    out = tmp_path / "f.npz"
    assert main(["export", str(motion), "--format", "npz", "--out", str(out), "--body-npz",
                 str(tmp_path / "body.npz"), "--frames", "7"]) == 0
    assert load_amass_npz(out, body=body).n_frames == 7
    capsys.readouterr()
    assert main(["export", str(motion), "--out", str(tmp_path / "nope" / "x.glb"),
                 "--body-npz", str(tmp_path / "body.npz")]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "scene.toho.json").write_text("{}")
    assert main(["export", str(tmp_path / "scene.toho.json"), "--out", str(tmp_path / "x.glb"),
                 "--body-npz", str(tmp_path / "body.npz")]) == 2
    assert "not a TOHO Studio scene" in capsys.readouterr().err   # read before any network loads
    assert not (tmp_path / "x.glb").exists()


def test_load_takes_dispatch(tmp_path, motion, body):
    (t,) = load_takes(motion, body=body, n_frames=5)
    assert t.n_frames == 5
    scene = tmp_path / "s.toho.json"
    scene.write_text("{}")
    with pytest.raises(InputError, match="not a TOHO Studio scene"):
        load_takes(scene, body=body)
    with pytest.raises(InputError, match="--variant"):
        load_takes(motion, body=body, variant="v2")
    with pytest.raises(InputError, match="cannot export from"):
        load_takes(tmp_path / "x.fbx", body=body)


def test_progress_callback(tmp_path, body, take):
    seen = []
    other = make_demo_take(n_frames=4, name="b", betas=take.betas)
    export_take([take, other], tmp_path / "p.npz", body=body, progress=lambda f, s: seen.append((f, s)))
    fr = [f for f, _ in seen]
    assert fr == sorted(fr) and fr[0] == 0.0 and fr[-1] == 1.0 and seen[-1][1] == "done"
    assert len(seen) == 4                                   # 2 encodes, writing, done


def test_format_options_list_what_export_take_accepts():
    from toho_core.export import FORMATS, format_options
    assert format_options("fbx") == {"bake_shape", "compress", "root_motion", "rig", "rig_map"}
    assert all(format_options(f) for f in FORMATS)
    with pytest.raises(InputError, match="unknown export format 'obj'"):
        format_options("obj")

"""Start poses (issue #18 item 2): the shipped library, the scene field, the approach starting from
it, frames of take / AMASS-style .npz and BVH files, and the bad inputs (nothing written)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from toho_core.body.pose_library import POSE_NAMES, library_pose
from toho_core.errors import InputError
from toho_core.export import export_take
from toho_core.geometry.rotations import rot6d_to_matrix
from toho_core.scene import START_POSE_LIBRARY, Scene
from toho_core.start_pose import parse_start_arg, placed, pose_root, source_pose, start_key


@pytest.fixture(scope="module")
def pipe():
    from toho_core.pipeline import Pipeline
    return Pipeline.load()


@pytest.fixture(scope="module")
def drink(pipe):
    """A default drink (default start), rendered: the source of the file tests."""
    (inter,) = pipe.generate(Scene(task="drink"), 1, 3)
    return inter.render(n_frames=40)


def _angle_deg(a6: torch.Tensor, b6: torch.Tensor) -> torch.Tensor:
    """(..., 6) x2 -> (...) rotation angle between them (deg)."""
    r = rot6d_to_matrix(a6.double()).transpose(-1, -2) @ rot6d_to_matrix(b6.double())
    c = ((r.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1)
    return torch.rad2deg(torch.arccos(c))


# ------------------------------------------------------------------ the library
def test_library_names_match_the_scene_vocabulary():
    assert POSE_NAMES == START_POSE_LIBRARY


@pytest.mark.parametrize("name", POSE_NAMES)
def test_library_pose_is_plausible(pipe, name):
    """Within the quality suite's anatomy limits, both soles on the floor, nothing under it."""
    from toho_core.motion.take import Take
    from toho_core.quality.anatomy import anatomy
    from toho_core.quality.kinematics import take_kinematics
    body = pipe.body
    betas = torch.zeros(10)
    pose, y = library_pose(name, body, betas)
    transl = torch.tensor([0.0, y, 0.0])
    v = body(betas[None], pose[None], transl[None]).vertices[0]
    assert float(v[:, 1].min()) > -1e-4                          # nothing under the floor
    w = body.smplx.lbs_weights
    for side in ("left", "right"):
        from toho_core.body.skeleton import JOINT_INDEX as J
        feet = w[:, [J[f"{side}_ankle"], J[f"{side}_foot"]]].sum(1) > 0.5
        assert float(v[feet, 1].min()) < 0.015, f"{name}: the {side} sole is off the floor"
    import trimesh
    take = Take(name, 30.0, betas, pose[None].expand(2, 55, 6).clone(), transl[None].expand(2, 3).clone(),
                torch.zeros(2, 3), torch.eye(3).expand(2, 3, 3).clone(),
                trimesh.creation.box(extents=(0.01, 0.01, 0.01)), meta={"grasp_frame": 2})
    res = anatomy(take_kinematics(take, body), body.rest_joints(betas[None])[0].double().numpy())
    assert res["pass"], (name, res["worst"])


def test_library_stand_is_the_pipelines_standing_pose(pipe):
    from toho_core.pipeline import standing_pose
    pose, _ = library_pose("stand", pipe.body, torch.zeros(10))
    assert torch.equal(pose, standing_pose(0.0))


# ------------------------------------------------------------------ the scene field
def test_default_scene_file_has_no_start_pose_and_old_files_read():
    d = Scene().to_dict()
    assert "start_pose" not in d["human"]
    assert Scene.from_dict(d).human.start_pose is None


def test_start_pose_round_trips_and_is_checked():
    s = Scene()
    s.human.start_pose = {"library": "arms-crossed"}
    d = s.to_dict()
    assert d["human"]["start_pose"] == {"library": "arms-crossed"}
    assert Scene.from_dict(d).human.start_pose == {"library": "arms-crossed"}
    f = Scene.from_dict({"human": {"start_pose": {"file": "walk.bvh"}}})
    assert f.human.start_pose == {"file": "walk.bvh", "frame": -1}
    for bad, words in [({"library": "dab"}, "unknown pose 'dab'"), ({"file": "a.npz", "library": "stand"},
                       "exactly one of"), ({"library": "stand", "x": 1}, "unexpected fields: x"),
                       ({"pose": [[1, 0, 0, 0, 1, 0]] * 54, "transl": [0, 0, 0]}, "55 rows"),
                       ({"pose": [[0, 0, 0, 0, 1, 0]] * 55, "transl": [0, 0, 0]}, "not a 6D rotation"),
                       ("stand", "must be null or a JSON object")]:
        with pytest.raises(InputError, match=words):
            Scene.from_dict({"human": {"start_pose": bad}})


def test_plan_key_does_not_depend_on_the_start_pose():
    """Stages 1-2 (grasps) do not see the start: choosing a start pose keeps the saved plans."""
    from toho_core.variant import Variant, plan_key
    s = Scene()
    v = Variant(3, [0.0] * 16, [0.0] * 6)
    k = plan_key(s, v)
    s.human.start_pose = {"library": "relaxed"}
    assert plan_key(s, v) == k


def test_parse_start_arg():
    assert parse_start_arg("relaxed") == {"library": "relaxed"}
    assert parse_start_arg("take.npz") == {"file": "take.npz", "frame": -1}
    assert parse_start_arg("mocap.bvh:12") == {"file": "mocap.bvh", "frame": 12}
    assert parse_start_arg("take.npz:-5") == {"file": "take.npz", "frame": -5}
    with pytest.raises(InputError, match="not a library pose"):
        parse_start_arg("dance")


# ------------------------------------------------------------------ generation from it
def test_approach_starts_from_the_library_pose(pipe):
    s = Scene(task="drink")
    s.human.start_pose = {"library": "hands-on-hips"}
    s.human.position, s.human.heading = (0.4, -2.1), 0.3
    (inter,) = pipe.generate(s, 1, 3)
    take = inter.render(n_frames=60, plant_feet=False)
    key_pose, key_transl = start_key(s, pipe.body, torch.zeros(10))
    assert float(_angle_deg(take.pose[0], key_pose).max()) < 0.05
    assert torch.allclose(take.transl[0].float(), key_transl, atol=1e-4)
    j0 = pipe.body.rest_joints(torch.zeros(1, 10))[0, 0]
    pel = j0 + take.transl[0].float()
    assert abs(float(pel[0]) - 0.4) < 1e-4 and abs(float(pel[2]) + 2.1) < 1e-4
    f = rot6d_to_matrix(take.pose[0, 0].double())[:, 2]
    assert abs(math.atan2(float(f[0]), float(f[2])) - 0.3) < 1e-4
    assert inter.meta["approach"]["settle_s"] > 0
    # the grasps are the default start's (the start pose only changes the walk)
    d = Scene(task="drink")
    d.human.position, d.human.heading = s.human.position, s.human.heading
    (default,) = pipe.generate(d, 1, 3)
    assert torch.equal(inter.plan.grasp_pose, default.plan.grasp_pose)


def test_placed_is_exact_where_the_pose_already_stands(pipe, drink):
    from toho_core.start_pose import inline_spec
    betas = drink.betas.float()
    spec = inline_spec(drink.pose[-1], drink.transl[-1])
    sp = source_pose(spec, pipe.body, betas)
    pos, heading = pose_root(sp, pipe.body, betas)
    pose, transl = placed(sp, pos, heading, pipe.body.rest_joints(betas[None])[0, 0])
    assert torch.equal(pose, drink.pose[-1].float()) and torch.equal(transl, drink.transl[-1].float())


# ------------------------------------------------------------------ files
@pytest.mark.parametrize("up", ["y", "z"])
def test_take_npz_frame_as_start(tmp_path, pipe, drink, up):
    """Our take file and an AMASS-world (Z-up) copy: the same frame, on the same floor spot."""
    (path,) = export_take(drink, tmp_path / "drink.npz", body=pipe.body, up=up)
    betas = torch.zeros(10)
    for frame in (-1, 10):
        sp = source_pose({"file": str(path), "frame": frame}, pipe.body, betas)
        assert float(_angle_deg(sp.pose, drink.pose[frame]).max()) < 2e-3
        # the same floor spot, set on the floor (its lowest vertex at y = 0)
        assert torch.allclose(sp.transl[[0, 2]], drink.transl[frame, [0, 2]].float(), atol=1e-5)
        v = pipe.body(betas[None], sp.pose[None], sp.transl[None]).vertices[0]
        assert abs(float(v[:, 1].min())) < 1e-5


def test_generate_cli_starts_where_the_file_ends(tmp_path, pipe, drink):
    """``toho generate --start-pose take.npz``: position and heading from the last frame's root."""
    from toho_core.cli import main
    from toho_core.export import load_amass_npz
    (src,) = export_take(drink, tmp_path / "drink.npz", body=pipe.body)
    out = tmp_path / "next.npz"
    assert main(["generate", "--task", "pour", "--start-pose", f"{src}:-1", "--frames", "30",
                 "--out", str(out)]) == 0
    nxt = load_amass_npz(out, pipe.body)
    assert float(_angle_deg(nxt.pose[0], drink.pose[-1]).max()) < 0.05
    assert torch.allclose(nxt.transl[0, [0, 2]], drink.transl[-1, [0, 2]].float(), atol=1e-4)


def _rename(text: str, names: dict[str, str]) -> str:
    import re
    return re.sub(r"\b(ROOT|JOINT) (\S+)", lambda m: f"{m.group(1)} {names.get(m.group(2), m.group(2))}", text)


MIXAMO = {"pelvis": "mixamorig:Hips", "left_hip": "mixamorig:LeftUpLeg", "right_hip": "mixamorig:RightUpLeg",
          "spine1": "mixamorig:Spine", "spine2": "mixamorig:Spine1", "spine3": "mixamorig:Spine2",
          "left_knee": "mixamorig:LeftLeg", "right_knee": "mixamorig:RightLeg",
          "left_ankle": "mixamorig:LeftFoot", "right_ankle": "mixamorig:RightFoot",
          "left_foot": "mixamorig:LeftToeBase", "right_foot": "mixamorig:RightToeBase",
          "neck": "mixamorig:Neck", "head": "mixamorig:Head", "left_collar": "mixamorig:LeftShoulder",
          "right_collar": "mixamorig:RightShoulder", "left_shoulder": "mixamorig:LeftArm",
          "right_shoulder": "mixamorig:RightArm", "left_elbow": "mixamorig:LeftForeArm",
          "right_elbow": "mixamorig:RightForeArm", "left_wrist": "mixamorig:LeftHand",
          "right_wrist": "mixamorig:RightHand"}


@pytest.mark.parametrize("names", ["ours", "mixamo", "zup"])
def test_bvh_frame_as_start(tmp_path, pipe, drink, names):
    """Our own BVH export read back (exact names), the same file with Mixamo's joint names, and
    a Z-up copy: the body joints come back as the take had them."""
    (path,) = export_take(drink, tmp_path / "drink.bvh", body=pipe.body, unit="cm")
    text = path.read_text()
    if names == "mixamo":
        text = _rename(text, MIXAMO)
    if names == "zup":   # the rest offsets and root positions of a Z-up world: (x, y, z) -> (x, -z, y)
        from toho_core.data.bvh_pose import read_bvh
        text = _zup(read_bvh(path), text)
    p2 = tmp_path / f"{names}.bvh"
    p2.write_text(text)
    sp = source_pose({"file": str(p2), "frame": 25}, pipe.body, torch.zeros(10))
    body_joints = list(range(22))
    tol = 0.05 if names == "ours" else 1.0
    if names != "zup":
        assert float(_angle_deg(sp.pose[body_joints], drink.pose[25, body_joints]).max()) < tol
    j = pipe.body.joints(torch.zeros(1, 10), sp.pose[None], sp.transl[None])[0]
    ref = pipe.body.joints(torch.zeros(1, 10), drink.pose[25:26].float(), drink.transl[25:26].float())[0]
    ref = ref - ref[0] + j[0]                     # compare the posture (the file is re-floored)
    assert float((j[body_joints] - ref[body_joints]).norm(dim=-1).max()) < 0.01
    assert abs(float(j[0, 0] - ref[0, 0])) < 1e-6


def _zup(m, text: str) -> str:
    """``text`` (one of our BVH files) with its world turned Z-up by q: offsets and the root
    position rotated, every joint's rotation conjugated (q R q^T, as Euler ZYX again)."""
    from scipy.spatial.transform import Rotation
    q = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    head, _, _ = text.partition("MOTION")
    lines = []
    for line in head.splitlines():
        s = line.strip().split()
        if s and s[0] == "OFFSET":
            v = q @ np.array([float(x) for x in s[1:4]])
            line = line[:len(line) - len(line.lstrip())] + "OFFSET " + " ".join(f"{x:.6f}" for x in v)
        lines.append(line)
    mot = m.motion.copy()
    mot[:, :3] = mot[:, :3] @ q.T
    t = len(mot)
    r = Rotation.from_euler("ZYX", mot[:, 3:].reshape(-1, 3), degrees=True).as_matrix()
    mot[:, 3:] = Rotation.from_matrix(q @ r @ q.T).as_euler("ZYX", degrees=True).reshape(t, -1)
    body = "\n".join(" ".join(f"{x:.6f}" for x in row) for row in mot)
    return "\n".join(lines) + f"\nMOTION\nFrames: {len(mot)}\nFrame Time: {m.frame_time:.8f}\n{body}\n"


# ------------------------------------------------------------------ bad input
def test_bad_pose_files_are_clear_errors(tmp_path, pipe, drink):
    betas = torch.zeros(10)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"this is not a zip archive")
    with pytest.raises(InputError, match=r"junk\.npz"):
        source_pose({"file": str(junk), "frame": -1}, pipe.body, betas)
    (npz,) = export_take(drink, tmp_path / "d.npz", body=pipe.body)
    with pytest.raises(InputError, match="frame 40 is out of range: it has 40 frames"):
        source_pose({"file": str(npz), "frame": 40}, pipe.body, betas)
    with pytest.raises(InputError, match="does not exist"):
        source_pose({"file": str(tmp_path / "none.bvh"), "frame": 0}, pipe.body, betas)
    robot = tmp_path / "robot.bvh"
    robot.write_text("HIERARCHY\nROOT base\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition "
                     "Zrotation Yrotation Xrotation\n JOINT arm\n {\n  OFFSET 0 1 0\n  CHANNELS 3 Zrotation "
                     "Yrotation Xrotation\n  End Site\n  {\n   OFFSET 0 1 0\n  }\n }\n}\nMOTION\nFrames: 1\n"
                     "Frame Time: 0.033\n0 0 0 0 0 0 0 0 0\n")
    with pytest.raises(InputError, match="cannot map its joints onto the SMPL-X skeleton: nothing for "
                       "pelvis, left_hip"):
        source_pose({"file": str(robot), "frame": 0}, pipe.body, betas)
    bad = tmp_path / "cut.bvh"
    bad.write_text(robot.read_text().replace("0 0 0 0 0 0 0 0 0", "0 0 0"))
    with pytest.raises(InputError, match="expected 1 frames x 9 channels"):
        source_pose({"file": str(bad), "frame": 0}, pipe.body, betas)


def test_generate_cli_bad_start_pose_writes_nothing(tmp_path, capsys):
    from toho_core.cli import main
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"\x00" * 64)
    out = tmp_path / "x.glb"
    assert main(["generate", "--task", "drink", "--start-pose", str(junk), "--out", str(out)]) != 0
    assert "junk.npz" in capsys.readouterr().err
    assert not out.exists()
    assert main(["generate", "--task", "drink", "--start-pose", "moonwalk", "--out", str(out)]) != 0
    assert "not a library pose" in capsys.readouterr().err
    assert not out.exists()


# ------------------------------------------------------------------ the studio's document model
def test_studio_start_pose_is_an_undoable_saved_edit(tmp_path, pipe, drink):
    """The human panel's chooser goes through the document: undo/redo, the start ghost shows the
    chosen pose, a file's frame moves the start to where it stands, a bad file changes nothing,
    save and reopen keep it."""
    from app.model import DocumentModel, files
    doc = DocumentModel()
    doc.set_body(pipe.body)
    ghost0 = doc.start_pose()
    doc.set_start_pose({"library": "arms-crossed"})
    assert doc.scene.human.start_pose == {"library": "arms-crossed"}
    pose, transl = doc.start_pose()
    key = start_key(doc.scene, pipe.body, torch.zeros(10))
    assert np.allclose(pose, key[0].numpy()) and np.allclose(transl, key[1].numpy())
    assert not np.allclose(pose, ghost0[0])
    doc.undo_stack.undo()
    assert doc.scene.human.start_pose is None and np.allclose(doc.start_pose()[0], ghost0[0])
    doc.undo_stack.redo()
    assert doc.scene.human.start_pose == {"library": "arms-crossed"}
    (npz,) = export_take(drink, tmp_path / "d.npz", body=pipe.body)
    doc.set_start_pose({"file": str(npz), "frame": -1})
    j0 = pipe.body.rest_joints(torch.zeros(1, 10))[0, 0]
    pel = j0 + drink.transl[-1].float()
    assert doc.scene.human.position == pytest.approx((float(pel[0]), float(pel[2])), abs=1e-5)
    before = doc.scene.to_dict()
    junk = tmp_path / "junk.bvh"
    junk.write_text("not a bvh")
    with pytest.raises(InputError, match="not a BVH file"):
        doc.set_start_pose({"file": str(junk), "frame": 0})
    with pytest.raises(InputError, match="unknown pose"):
        doc.set_start_pose({"library": "headstand"})
    assert doc.scene.to_dict() == before
    p = files.save_document(doc, tmp_path / "s.toho.json")
    doc2 = DocumentModel()
    doc2.set_body(pipe.body)
    files.open_document(doc2, p)
    assert doc2.scene.human.start_pose == {"file": str(npz), "frame": -1}
    assert np.allclose(doc2.start_pose()[0], doc.start_pose()[0])


@pytest.mark.gui
def test_human_panel_start_pose_chooser(qtbot, tmp_path, pipe, drink):
    """The Scene tab's Start pose box: a library pose, then a file's frame (the dialog's choice),
    each one undo step; the box follows undo."""
    from app.qt.document import Document
    from app.views.panels import ScenePanel
    doc = Document()
    doc.set_body(pipe.body)
    panel = ScenePanel(doc)
    qtbot.addWidget(panel)
    box = panel.start_pose
    assert box.currentData() is None and not panel.start_frame.isEnabled()
    box.setCurrentIndex(box.findData("weight-left"))
    box.activated.emit(box.currentIndex())
    assert doc.scene.human.start_pose == {"library": "weight-left"}
    (npz,) = export_take(drink, tmp_path / "d.npz", body=pipe.body)
    panel.choose_start_file(str(npz), -1)
    assert doc.scene.human.start_pose == {"file": str(npz), "frame": -1}
    assert box.currentData() == "file" and panel.start_frame.isEnabled()
    assert panel.start_file.text() == "d.npz"
    panel.start_frame.setValue(5)
    assert doc.scene.human.start_pose == {"file": str(npz), "frame": 5}
    doc.undo_stack.undo()
    doc.undo_stack.undo()
    assert box.currentData() == "weight-left" and not panel.start_frame.isEnabled()
    errors = []
    panel.errorOccurred.connect(lambda title, e: errors.append(str(e)))
    panel.choose_start_file(str(npz), 99)
    assert errors and "out of range" in errors[0]
    assert doc.scene.human.start_pose == {"library": "weight-left"}

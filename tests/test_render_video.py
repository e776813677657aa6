"""Preview videos (``toho render``, ``app.video``): MP4 and GIF files decoded back (frame count,
size), the text box drawn and counting, the cameras placed by the body's heading, bad input
refused with nothing written, cancel, a missing renderer named, the plugin stubs of the CLI.

Takes are made in code (no network run) on the fixture body and filmed at a few dozen pixels; the
scene-file test regenerates a scene with the bundled weights, as ``toho export`` does.
"""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import imageio.v3 as iio  # the test extra's: decodes what was written
import numpy as np
import pytest
import torch
import trimesh

from app import video
from toho_core.cli import main
from toho_core.errors import Cancelled, InputError
from toho_core.geometry.rotations import matrix_to_rot6d
from toho_core.motion.take import Take
from toho_core.paths import asset

SIZE = (96, 64)


def make_take(n: int = 8, moving: bool = True, fps: float = 30.0, yaw: float = 0.0) -> Take:
    """A take made in code: the body at rest turned by ``yaw`` about +Y, walking 2 cm a frame
    along +Z (or standing still), a 6 cm box in front of it at hand height."""
    pose = torch.zeros(n, 55, 6)
    pose[:] = matrix_to_rot6d(torch.eye(3))
    c, s = np.cos(yaw), np.sin(yaw)
    pose[:, 0] = matrix_to_rot6d(torch.tensor([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=torch.float32))
    transl = torch.zeros(n, 3)
    transl[:, 1] = 0.9
    if moving:
        transl[:, 2] = torch.arange(n) * 0.02
    obj_t = transl + torch.tensor([0.0, 0.1, 0.3])
    return Take(name="variant 1", fps=fps, betas=torch.zeros(10), pose=pose, transl=transl,
                obj_transl=obj_t, obj_rot=torch.eye(3).expand(n, 3, 3).clone(),
                obj_mesh=trimesh.creation.box(extents=(0.06, 0.06, 0.06)), obj_name="box",
                meta={"task": "drink"})


def _files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# ------------------------------------------------------------------ files decoded back
def test_mp4_decodes_to_every_frame_at_the_size(fixture_body, tmp_path):
    take = make_take(9)
    out = tmp_path / "preview.mp4"
    ticks: list[tuple[int, int]] = []
    paths = video.render_video([take], out, fixture_body, video.VideoOptions("side", SIZE),
                               progress=lambda d, t: ticks.append((d, t)))
    assert paths == [out] and _files(tmp_path) == ["preview.mp4"]   # no temporary file left
    frames = iio.imread(out, index=None)
    assert frames.shape == (9, SIZE[1], SIZE[0], 3)
    meta = iio.immeta(out, plugin="FFMPEG")
    assert meta["codec"] == "h264" and meta["fps"] == pytest.approx(30.0)
    assert ticks[-1] == (9, 9) and len(ticks) == 9


def test_gif_decodes_loops_and_keeps_the_frame_rate(fixture_body, tmp_path):
    out = tmp_path / "preview.gif"
    video.render_video([make_take(6, fps=20.0)], out, fixture_body, video.VideoOptions("orbit", SIZE))
    frames = iio.imread(out, index=None)
    assert frames.shape == (6, SIZE[1], SIZE[0], 3)
    meta = iio.immeta(out, index=0)
    assert meta["loop"] == 0 and meta["duration"] == 50


def test_default_sizes_per_format(fixture_body, tmp_path):
    out = tmp_path / "d.gif"
    video.render_video([make_take(2)], out, fixture_body, video.VideoOptions("front"))
    assert iio.imread(out, index=None).shape[1:3] == video.DEFAULT_SIZE["gif"][::-1]


def test_several_takes_write_one_file_each(fixture_body, tmp_path):
    a, b = make_take(3), make_take(4)
    b.name = "variant 2"
    paths = video.render_video([a, b], tmp_path / "v.mp4", fixture_body, video.VideoOptions(size=SIZE))
    assert [p.name for p in paths] == ["v_variant_1.mp4", "v_variant_2.mp4"]
    assert [iio.imread(p, index=None).shape[0] for p in paths] == [3, 4]


# ------------------------------------------------------------------ what is drawn
def _text_box(frame: np.ndarray) -> np.ndarray:
    """The upper-left corner the text box is drawn in (two lines, a third of the height)."""
    return frame[: frame.shape[0] // 3, : 2 * frame.shape[1] // 3]


def test_frame_counter_is_drawn_and_counts(fixture_body):
    """A body standing still, a fixed camera: only the text box may change between frames, and it
    must (the counter); without text nothing changes at all."""
    take = make_take(8, moving=False)
    opts = video.VideoOptions("side", (160, 96))
    frames = list(video.render_frames(take, fixture_body, opts))
    first, last = frames[0].astype(int), frames[-1].astype(int)
    box = np.zeros(first.shape[:2], bool)
    _text_box(box)[:] = True
    changed = np.abs(first - last).sum(-1) > 0
    assert changed[box].sum() > 20            # the counter's digits (and the time) differ
    assert not changed[~box].any()            # nothing else moved
    # the box is drawn: light and framed, with dark text on it
    tb = _text_box(frames[0])
    assert (tb.min(-1) < 110).sum() > 20
    plain = list(video.render_frames(take, fixture_body, video.VideoOptions("side", (160, 96), text=False)))
    assert all(np.array_equal(plain[0], f) for f in plain[1:])
    assert not np.array_equal(_text_box(plain[0]), _text_box(frames[0]))


def test_orbit_turns_around_a_still_body(fixture_body):
    take = make_take(8, moving=False)
    frames = list(video.render_frames(take, fixture_body, video.VideoOptions("orbit", SIZE, text=False)))
    assert not np.array_equal(frames[0], frames[4])


@pytest.mark.parametrize("yaw", [0.0, np.pi / 2])
def test_cameras_stand_where_their_names_say(fixture_body, yaw):
    """Facing +Z (yaw 0) the body's right is -X: the side camera stands there, the front camera
    at +Z; turned 90 degrees both turn with it. The hand camera looks at the right wrist."""
    take = make_take(6, moving=False, yaw=yaw)
    joints = video.all_joints(take, fixture_body)
    fwd = np.array([np.sin(yaw), 0.0, np.cos(yaw)])
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    for cam, want in (("side", right), ("front", fwd)):
        eye, focus = video.camera_track(take, joints, cam, SIZE)
        d = (eye[0] - focus[0]) * [1, 0, 1]
        assert d @ want / np.linalg.norm(d) > 0.99, cam
        assert np.allclose(eye, eye[0]) and eye[0, 1] > focus[0, 1]   # fixed, looking down
    eye, focus = video.camera_track(take, joints, "hand", SIZE)
    np.testing.assert_allclose(focus, joints[:, video.RIGHT_WRIST], atol=1e-5)
    assert np.linalg.norm(eye - focus, axis=1) == pytest.approx(video.HAND_DISTANCE_M)
    eye, focus = video.camera_track(take, joints, "orbit", SIZE)
    assert np.ptp(np.linalg.norm(eye - focus, axis=1)) < 1e-9 and np.ptp(eye[:, 0]) > 0.5


def test_fixed_cameras_frame_the_whole_take(fixture_body):
    """Every joint of every frame, projected, lands inside the picture."""
    take = make_take(30)
    joints = video.all_joints(take, fixture_body)
    for cam in ("side", "front"):
        eye, focus = video.camera_track(take, joints, cam, SIZE)
        back = (eye[0] - focus[0]) / np.linalg.norm(eye[0] - focus[0])
        r = np.cross([0, 1, 0], back)
        r /= np.linalg.norm(r)
        u = np.cross(back, r)
        rel = joints.reshape(-1, 3) - eye[0]
        depth = -(rel @ back)
        tv = np.tan(np.radians(video.VIEW_ANGLE_DEG) / 2)
        assert (np.abs(rel @ u) / depth <= tv).all()
        assert (np.abs(rel @ r) / depth <= tv * SIZE[0] / SIZE[1]).all()


# ------------------------------------------------------------------ bad input, cancel
def test_bad_requests_fail_before_anything_is_written(fixture_body, tmp_path):
    take = make_take(3)
    cases = [("x.avi", video.VideoOptions()), ("x.mp4", video.VideoOptions(camera="top")),
             ("x.mp4", video.VideoOptions(size=(95, 64))), ("x.gif", video.VideoOptions(size=(8, 8)))]
    for name, opts in cases:
        with pytest.raises(InputError):
            video.render_video([take], tmp_path / name, fixture_body, opts)
    with pytest.raises(InputError, match="folder"):
        video.render_video([take], tmp_path / "nope" / "x.mp4", fixture_body, video.VideoOptions(size=SIZE))
    bad = make_take(3)
    bad.transl[1, 0] = float("nan")
    with pytest.raises(InputError, match="NaN"):
        video.render_video([take, bad], tmp_path / "x.mp4", fixture_body, video.VideoOptions(size=SIZE))
    assert _files(tmp_path) == []


def test_sizes_parse_or_say_why():
    assert video.parse_size("320x180") == (320, 180) and video.parse_size(" 64X48 ") == (64, 48)
    for bad, why in (("320", "WIDTHxHEIGHT"), ("axb", "WIDTHxHEIGHT"), ("321x180", "even"),
                     ("16x16", "from 32"), ("8192x64", "to 4096")):
        with pytest.raises(InputError, match=why):
            video.parse_size(bad)


def test_cancel_stops_and_leaves_nothing(fixture_body, tmp_path):
    stop = threading.Event()

    def progress(done: int, total: int) -> None:
        if done == 2:
            stop.set()
    for name in ("c.mp4", "c.gif"):
        with pytest.raises(Cancelled):
            video.render_video([make_take(10)], tmp_path / name, fixture_body, video.VideoOptions(size=SIZE),
                               progress=progress, cancel=stop)
        stop.clear()
    assert _files(tmp_path) == []


def test_a_failure_in_a_later_take_leaves_no_file(fixture_body, tmp_path, monkeypatch):
    a, b = make_take(3), make_take(3)
    b.name = "b"
    real = video.render_frames

    def second_fails(take, *args, **kw):
        if take is b:
            raise RuntimeError("the GPU fell over")
        return real(take, *args, **kw)
    monkeypatch.setattr(video, "render_frames", second_fails)
    with pytest.raises(RuntimeError):
        video.render_video([a, b], tmp_path / "v.mp4", fixture_body, video.VideoOptions(size=SIZE))
    assert _files(tmp_path) == []


# ------------------------------------------------------------------ the CLI
@pytest.fixture(scope="module")
def take_npz(tmp_path_factory):
    from toho_core.body import BodyModel
    from toho_core.export import export_take
    path = tmp_path_factory.mktemp("npz") / "take.npz"
    export_take([make_take(5)], path, format="npz", body=BodyModel.load())
    return path


def test_cli_renders_a_motion_file(take_npz, tmp_path, capsys):
    out = tmp_path / "t.mp4"
    assert main(["render", str(take_npz), "--out", str(out), "--size", "64x48", "--camera", "hand",
                 "--no-progress"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert iio.imread(out, index=None).shape == (5, 48, 64, 3)
    out = tmp_path / "t.gif"
    assert main(["render", str(take_npz), "--out", str(out), "--size", "64x48", "--frames", "3"]) == 0
    assert iio.imread(out, index=None).shape == (3, 48, 64, 3)


def test_cli_bad_input_names_the_problem(take_npz, tmp_path, capsys):
    out = tmp_path / "o.mp4"
    cases = [(["render", str(tmp_path / "missing.npz"), "--out", str(out)], "no such file"),
             (["render", str(take_npz), "--out", str(out), "--camera", "top"], "unknown camera 'top'"),
             (["render", str(take_npz), "--out", str(out), "--size", "99x50"], "even"),
             (["render", str(take_npz), "--out", str(out), "--size", "big"], "WIDTHxHEIGHT"),
             (["render", str(take_npz), "--out", str(tmp_path / "o.avi")], ".mp4 or a .gif"),
             (["render", str(take_npz), "--out", "/proc/toho-render-test.mp4"], "not writable"),
             (["render", str(take_npz), "--out", str(tmp_path / "no" / "o.mp4")], "does not exist"),
             (["render", str(take_npz), "--out", str(out), "--variant", "v2"], "--variant only applies")]
    for argv, why in cases:
        assert main(argv) == 2, argv
        assert why in capsys.readouterr().err, argv
    assert _files(tmp_path) == []


def test_cli_without_pyvista_says_what_to_install(take_npz, tmp_path, monkeypatch, capsys):
    import sys
    monkeypatch.setitem(sys.modules, "pyvista", None)   # import pyvista -> ImportError
    assert main(["render", str(take_npz), "--out", str(tmp_path / "o.mp4")]) == 2
    err = capsys.readouterr().err
    assert "pyvista" in err and "pip install" in err
    assert _files(tmp_path) == []


def test_cli_without_ffmpeg_or_when_the_encoder_dies_says_so(take_npz, tmp_path, monkeypatch, capsys):
    import imageio_ffmpeg

    def no_exe():
        raise RuntimeError("No ffmpeg exe could be found")
    with monkeypatch.context() as m:
        m.setattr(imageio_ffmpeg, "get_ffmpeg_exe", no_exe)
        assert main(["render", str(take_npz), "--out", str(tmp_path / "o.mp4")]) == 2
        assert "needs an ffmpeg binary" in capsys.readouterr().err

    def pipe_breaks(self, frame):
        raise BrokenPipeError(32, "Broken pipe")
    monkeypatch.setattr(video._Mp4, "add", pipe_breaks)
    assert main(["render", str(take_npz), "--out", str(tmp_path / "o.mp4"), "--size", "64x48"]) == 2
    assert "could not write" in capsys.readouterr().err
    assert _files(tmp_path) == []


def test_cli_plugin_that_cannot_load_or_is_missing_becomes_a_stub(monkeypatch, capsys):
    import importlib.metadata as md

    from toho_core import cli

    class Broken:
        name, value = "render", "app.gone:add_parser"

        def load(self):
            raise ImportError("No module named 'app.gone'")
    monkeypatch.setattr(md, "entry_points", lambda group=None: [Broken()])
    assert cli.main(["render", "x.npz", "--out", "y.mp4"]) == 2
    err = capsys.readouterr().err
    assert "not available here" in err and "app.gone" in err and "toho-studio[gui]" in err
    monkeypatch.setattr(md, "entry_points", lambda group=None: [])
    assert cli.main(["render", "x.npz"]) == 2
    assert "toho-studio[gui]" in capsys.readouterr().err
    # a plugin never shadows a core command
    class Shadow(Broken):
        name = "export"
    monkeypatch.setattr(md, "entry_points", lambda group=None: [Shadow()])
    assert "export" in cli.build_parser()._subparsers._group_actions[0].choices   # the core's


def test_the_render_plugin_is_registered():
    from importlib.metadata import entry_points
    eps = {e.name: e.value for e in entry_points(group="toho.commands")}
    assert eps.get("render") == "app.render_cli:add_parser"


@pytest.mark.skipif(not all((asset("weights") / f).is_file() for f in ("sampler.pt", "goalnet.pt", "inbetween.pt")),
                    reason="no trained weights in assets/weights")
def test_cli_renders_every_variant_of_a_scene(tmp_path, capsys):
    """A scene saved as the studio saves it, regenerated from its plans (the one regeneration
    path), one file per variant with --variant all, at --frames."""
    from toho_core import scenefile as sf
    from toho_core.motion.timing import TimingCurve
    from toho_core.pipeline import Pipeline
    from toho_core.scene import Scene
    pipe = Pipeline.load()
    scene = Scene(task="lift")
    specs = pipe.sample_variants(scene, 2, 3)
    vs = [sf.Variant(uid=f"u{i}", name=f"Variant {i + 1}", colour="#3182bd", seed=s.seed,
                     latent=s.latent, final_obj_pose=s.final_obj_pose) for i, s in enumerate(specs)]
    for v in vs:
        v.plan = pipe.generate_variant(scene, v, name=v.name).plan
    doc = sf.scene_file_dict(scene, vs, chosen="u1", current="u0", timing=TimingCurve.preset("uniform"),
                             n_frames=40, fps=24.0, sample_seed=3, body=pipe.body.model_id())
    path = tmp_path / "lift.toho.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "out" / "lift.mp4"
    out.parent.mkdir()
    assert main(["render", str(path), "--out", str(out), "--variant", "all", "--frames", "4",
                 "--size", "64x48", "--no-progress"]) == 0
    files = sorted(out.parent.iterdir())
    assert [p.name for p in files] == ["lift_Variant_1.mp4", "lift_Variant_2.mp4"]
    for p in files:
        assert iio.imread(p, index=None).shape == (4, 48, 64, 3)
    assert main(["render", str(path), "--out", str(tmp_path / "one.gif"), "--frames", "3",
                 "--fps", "24", "--size", "64x48"]) == 0   # default: the chosen variant
    assert iio.imread(tmp_path / "one.gif", index=None).shape[0] == 3
    assert main(["render", str(path), "--out", str(tmp_path / "x.mp4"), "--variant", "nope"]) == 2
    assert "no variant 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "x.mp4").exists() and not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


# ------------------------------------------------------------------ the studio's export dialog
@pytest.mark.gui
def test_export_dialog_renders_a_preview_video_and_cancels(qtbot, tmp_path, monkeypatch):
    """File > Export, format mp4: the current take rendered in the video process with progress,
    the file decoded back at the take's frame count and the chosen size; a cancelled GIF render
    writes nothing; the other formats keep their options."""
    from PySide6.QtCore import Qt
    from test_app_gui import TINY, _close_boxes, _make_window
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    w = _make_window(qtbot, tmp_path, TINY)
    with qtbot.waitSignal(w.generator.allDone, timeout=180_000):
        w.sample(1)
    take = w.doc.take(w.doc.current_uid)
    w.export()
    dlg = w.export_dialog
    dlg.format.setCurrentIndex(dlg.format.findData("mp4"))
    assert dlg.camera.isEnabled() and dlg.video_size.isEnabled() and dlg.export_btn.text() == "Render video"
    assert not dlg.bake_shape.isEnabled() and not dlg.multiple.isEnabled()
    dlg.r_current.setChecked(True)
    dlg.camera.setCurrentIndex(dlg.camera.findData("front"))
    dlg.video_size.setCurrentIndex(dlg.video_size.findData("480x270"))
    out = tmp_path / "videos" / "preview.mp4"
    out.parent.mkdir()
    dlg.path.setText(str(out))
    seen: list[float] = []
    dlg.video_job.progress.connect(lambda f, stage: seen.append(f))
    with qtbot.waitSignal(dlg.video_job.finished, timeout=120_000):
        qtbot.mouseClick(dlg.export_btn, Qt.MouseButton.LeftButton)
        assert dlg.cancel_btn.isVisible() and not dlg.export_btn.isEnabled()
    assert not _close_boxes()
    assert seen and seen[-1] == pytest.approx(1.0) and any(0 < f < 1 for f in seen)
    assert dlg.status.text() == f"Exported to {out}" and not dlg.cancel_btn.isVisible()
    assert iio.imread(out, index=None).shape == (take.n_frames, 270, 480, 3)
    assert _files(out.parent) == ["preview.mp4"]
    # a GIF render cancelled at once: nothing written, the dialog ready again
    gif = tmp_path / "videos" / "cancelled.gif"
    dlg.format.setCurrentIndex(dlg.format.findData("gif"))
    dlg.path.setText(str(gif))
    with qtbot.waitSignal(dlg.video_job.cancelled, timeout=120_000):
        qtbot.mouseClick(dlg.export_btn, Qt.MouseButton.LeftButton)
        qtbot.mouseClick(dlg.cancel_btn, Qt.MouseButton.LeftButton)
    assert "nothing was written" in dlg.status.text() and dlg.export_btn.isEnabled()
    assert _files(out.parent) == ["preview.mp4"]
    # back to a motion format: its options again, the video's off
    dlg.format.setCurrentIndex(dlg.format.findData("glb"))
    assert dlg.bake_shape.isEnabled() and dlg.multiple.isEnabled() and not dlg.camera.isEnabled()
    assert dlg.export_btn.text() == "Export" and dlg.path.text().endswith("cancelled.glb")
    dlg.close()

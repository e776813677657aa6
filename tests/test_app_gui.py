"""The studio window driven like a user would (pytest-qt under Xvfb), on the real pipeline code.

The pipeline is ``toho_core.pipeline.Pipeline`` with small untrained networks on the fixture body
(real sampler, goal net, grasp refinement, INR and Interaction); ``test_bundled_weights_*`` runs
``Pipeline.load()`` on the shipped weights when they are there. No test sleeps blindly: every wait
is on a signal or a condition (qtbot.waitSignal / waitUntil).
"""

from __future__ import annotations

import json
import math
import os
import stat

import numpy as np
import pytest
import torch
from PySide6.QtCore import QMimeData, QPoint, QPointF, QSettings, Qt, QUrl
from PySide6.QtGui import QDragEnterEvent, QDropEvent
from PySide6.QtWidgets import QApplication
from test_app_fakes import bundled_weights_available, tiny_real_pipeline

from app.genproc import Recipe
from app.main_window import MainWindow
from app.views.dialogs import open_boxes

pytestmark = pytest.mark.gui   # without a display these fail with the reason (conftest.py)
GEN_TIMEOUT = 180_000


def _fit(w: MainWindow) -> None:
    """Fit the window on the test display (pytest-xvfb's default screen is 800x600)."""
    geo = QApplication.primaryScreen().availableGeometry()
    w.resize(min(1280, geo.width()), min(800, geo.height()))
    w.move(geo.topLeft())
    if geo.width() < 1100:  # make room for the viewport: variants below the set-up panel
        w.tabifyDockWidget(w.setup_dock, w.variants_dock)


def _make_window(qtbot, tmp_path, loader, name: str = "w", process: bool = False) -> MainWindow:
    s = QSettings(str(tmp_path / f"{name}-settings.ini"), QSettings.Format.IniFormat)
    w = MainWindow(loader=loader, qsettings=s, autosave_s=3600, confirm_close=False,
                   generate_in_process=process)
    qtbot.addWidget(w)
    _fit(w)
    w.show()
    qtbot.waitExposed(w)
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=5000)   # window shortcuts need the active window
    with qtbot.waitSignal(w.host.ready, timeout=60_000):
        w.start_pipeline()
    return w


TINY = Recipe("test_app_fakes", "tiny_fixture_pipeline")
BUNDLED = Recipe("app.genproc", "load_pipeline")


@pytest.fixture
def win(qtbot, tmp_path, monkeypatch, request):
    """The window on the real pipeline. The main story uses ``Pipeline.load()`` on the bundled
    weights when they are there (else the tiny untrained networks on the fixture body) and
    generates in the child process, like the app; the other tests use the tiny networks on a
    worker thread (saves a process start and a weights load per test)."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    main_story = request.node.name.startswith("test_place")
    recipe = BUNDLED if main_story and bundled_weights_available() else TINY
    w = _make_window(qtbot, tmp_path, recipe, process=main_story)
    w.pipe, w.gen_calls = w.host.pipeline, w.generator.batches
    yield w
    for box in open_boxes():
        box.done(0)


def _close_boxes() -> list[str]:
    texts = []
    for box in open_boxes():
        texts.append(box.text() + "\n" + box.informativeText())
        box.done(0)
    return texts


def _look_at(w: MainWindow, target, dist: float = 1.4) -> None:
    cam = w.viewport.plotter.renderer.GetActiveCamera()
    t = np.asarray(target, dtype=float)
    cam.SetFocalPoint(*t)
    cam.SetPosition(*(t + np.array([-0.55, 0.6, 0.55]) / np.linalg.norm([-0.55, 0.6, 0.55]) * dist))
    cam.SetViewUp(0, 1, 0)
    w.viewport.render_now()


def _mouse_drag(qtbot, widget, a: QPoint, b: QPoint, steps: int = 6) -> None:
    qtbot.mousePress(widget, Qt.MouseButton.LeftButton, pos=a)
    for k in range(1, steps + 1):
        p = QPoint(round(a.x() + (b.x() - a.x()) * k / steps), round(a.y() + (b.y() - a.y()) * k / steps))
        qtbot.mouseMove(widget, p)
    qtbot.mouseRelease(widget, Qt.MouseButton.LeftButton, pos=b)


def _object_centre(w: MainWindow) -> np.ndarray:
    o = w.doc.scene.object
    mesh = w.doc.object_mesh()
    from toho_core.geometry.rotations import np_axis_angle_to_matrix
    return np.array(o.position) + np_axis_angle_to_matrix(o.rotation) @ np.asarray(mesh.bounds.mean(0))


def test_place_pick_sample_compare_retime_undo_save_reload(win, qtbot, tmp_path):
    w, doc = win, win.doc
    vp = w.viewport
    # ---- place the object: drag it across the table top in the viewport
    c0 = _object_centre(w)
    p0 = np.array(doc.scene.object.position)
    _look_at(w, c0)
    n_undo = doc.undo_stack.count()
    a = vp.widget_point(c0)
    b = vp.widget_point(c0 + np.array([0.12, 0.0, 0.08]))
    with qtbot.waitSignal(vp.dragFinished, timeout=5000) as drag:
        _mouse_drag(qtbot, vp.plotter, a, b)
    assert drag.args == ["object"]
    p1 = np.array(doc.scene.object.position)
    assert np.allclose(p1[[0, 2]] - p0[[0, 2]], [0.12, 0.08], atol=0.03), (p0, p1)
    mesh = doc.object_mesh()
    assert p1[1] + mesh.vertices[:, 1].min() == pytest.approx(doc.scene.table.height, abs=1e-5)
    assert doc.undo_stack.count() == n_undo + 1            # the whole drag is one undo step
    # ...and type an exact x in the scene panel
    w.tabs.setCurrentIndex(1)
    spin = w.scene_panel.pos[0]
    spin.setValue(0.05)
    assert doc.scene.object.position[0] == pytest.approx(0.05)
    w.frame_scene()

    # ---- pick a task by clicking it in the list
    w.tabs.setCurrentIndex(0)
    lst = w.task_picker.list
    item = lst.item(4)  # "pour"
    qtbot.mouseClick(lst.viewport(), Qt.MouseButton.LeftButton, pos=lst.visualItemRect(item).center())
    assert doc.scene.task == "pour"

    # ---- sample 3 variants and wait for their motions (generated on a worker thread)
    w.variants_dock.raise_()
    w.variants_panel.k.setValue(3)
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        qtbot.mouseClick(w.variants_panel.sample_btn, Qt.MouseButton.LeftButton)
    assert len(doc.variants) == 3 and w.gen_calls == [3]   # one batch through the networks
    assert w.generator.process_mode                        # ...in the generation process
    assert all(doc.rt(v.uid).state == "ready" for v in doc.variants)
    qtbot.waitUntil(lambda: len(vp.renderer.ghosts) == 3, timeout=5000)
    assert all(a.GetVisibility() for a in vp.renderer.ghosts.values())   # final poses as ghosts
    assert vp.current_source() is not None                  # the main viewport shows the motion
    assert not w.progress.isVisible()

    # ---- side by side: one synchronized viewport per variant, with figures
    qtbot.keyClick(w, Qt.Key.Key_T, Qt.KeyboardModifier.ControlModifier)
    assert w.stack.currentWidget() is w.side
    cards = w.side.cards
    assert len(cards) == 3
    cams = {id(c.viewport.plotter.renderer.GetActiveCamera()) for c in cards.values()}
    assert cams == {id(w.side.camera)}                       # one camera shared by the grid
    # turning one card's view turns them all
    r0 = {u: c.viewport.render_count for u, c in cards.items()}
    first = next(iter(cards.values())).viewport
    pos0 = w.side.camera.GetPosition()
    _mouse_drag(qtbot, first.plotter, QPoint(20, 60), QPoint(90, 70))
    assert w.side.camera.GetPosition() != pos0
    qtbot.waitUntil(lambda: all(c.viewport.render_count > r0[u] for u, c in cards.items()), timeout=5000)
    qtbot.waitUntil(lambda: all(c.viewport.render_count > 0 for c in cards.values()), timeout=10000)
    qtbot.waitUntil(lambda: all("contact" in c.header.figures.text() for c in cards.values()), timeout=10000)
    # the quality suite's headline on every card, a failing measure in red (never a perfect-looking card)
    qtbot.waitUntil(lambda: all("pops" in c.header.quality.text() for c in cards.values()), timeout=20000)
    for uid, c in cards.items():
        h = doc.metrics(uid)["quality"]
        assert ("#c0392b" in c.header.quality.text()) == (not h["pass"])
    doc.set_frame(doc.n_frames // 2)
    qtbot.waitUntil(lambda: all(c.viewport.renderer.body_mesh is not None for c in cards.values()), timeout=5000)

    # ---- drag a timing-curve point: every variant re-renders from its INR, no network run
    ed = w.timing_panel.editor
    mid = doc.n_frames // 2
    take_before = doc.take(doc.current_uid).transl[mid].clone()
    qtbot.mouseDClick(ed, Qt.MouseButton.LeftButton, pos=ed.to_px(0.5, float(doc.timing.evaluate(0.5))).toPoint())
    assert len(doc.timing.points) == 3
    curve_before = doc.timing.to_dict()
    renders = {uid: c.viewport.render_count for uid, c in cards.items()}
    n_undo = doc.undo_stack.count()
    n_gen = len(w.gen_calls)
    start = ed.point_px(1).toPoint()
    end = ed.to_px(0.5, 0.85).toPoint()
    qtbot.mousePress(ed, Qt.MouseButton.LeftButton, pos=start)
    for k in range(1, 9):
        qtbot.mouseMove(ed, QPoint(round(start.x() + (end.x() - start.x()) * k / 8),
                                   round(start.y() + (end.y() - start.y()) * k / 8)))
    assert doc.live and all(c.viewport.renderer._decorations is False for c in cards.values())
    with qtbot.waitSignal(ed.dragFinished, timeout=5000):
        qtbot.mouseRelease(ed, Qt.MouseButton.LeftButton, pos=end)
    assert not doc.live
    u, tau = doc.timing.points[1]
    assert u == pytest.approx(0.5, abs=0.02) and tau == pytest.approx(0.85, abs=0.02)
    assert doc.undo_stack.count() == n_undo + 1             # one drag, one undo step
    assert len(w.gen_calls) == n_gen                        # re-timing never re-runs a network
    take_after = doc.take(doc.current_uid)
    assert not torch.allclose(take_after.transl[mid], take_before)
    # contact and figures of the re-timed takes arrive from the analysis worker after the drag
    qtbot.waitUntil(lambda: not any(doc.analysis_pending(u) for u in cards), timeout=60_000)
    assert take_after.contact is not None
    qtbot.waitUntil(lambda: all(c.viewport.render_count > renders[u] for u, c in cards.items()), timeout=5000)

    # ---- undo it (Ctrl+Z)
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert doc.timing.to_dict() == curve_before
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.ShiftModifier)
    assert doc.timing.points[1][1] == pytest.approx(0.85, abs=0.02)   # redo
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)

    # ---- choose one, rename one, save
    uids = [v.uid for v in doc.variants]
    doc.set_chosen(uids[1])
    row = w.variants_panel.rows[uids[0]]
    row.name_edit.setText("Careful pour")
    row.name_edit.editingFinished.emit()
    assert doc.variant(uids[0]).name == "Careful pour"
    path = tmp_path / "pour.toho.json"
    assert w.save_to(str(path))
    assert not doc.dirty and "pour.toho.json" in w.windowTitle()
    saved = {uid: doc.take(uid, full=True) for uid in uids}
    raw = json.loads(path.read_text())
    assert len(raw["fingerprints"]) == 3 and raw["scene"]["task"] == "pour"
    doc.set_frames(n_frames=90)        # an edit after saving; Ctrl+S saves it to the same file
    qtbot.keyClick(w, Qt.Key.Key_S, Qt.KeyboardModifier.ControlModifier)
    assert not doc.dirty and json.loads(path.read_text())["n_frames"] == 90
    doc.set_frames(n_frames=120)
    qtbot.keyClick(w, Qt.Key.Key_S, Qt.KeyboardModifier.ControlModifier)

    # ---- reload: the motions are rebuilt from the saved plans (cache dropped) and match
    doc.cache.clear()
    qtbot.keyClick(w, Qt.Key.Key_T, Qt.KeyboardModifier.ControlModifier)  # back to the single view
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        assert w.open_file(str(path))
    assert w.gen_calls[n_gen:] == [1, 2]                    # rebuilt, not cached: the one on screen first
    assert all(v.plan is not None for v in doc.variants)
    assert [v.uid for v in doc.variants] == uids and doc.chosen_uid == uids[1]
    assert doc.variant(uids[0]).name == "Careful pour"
    for uid in uids:
        t = doc.take(uid, full=True)
        for k in ("pose", "transl", "obj_transl", "obj_rot"):
            assert torch.allclose(getattr(t, k), getattr(saved[uid], k), atol=1e-5), (uid, k)
        assert w.repro[uid] <= 1e-4                          # the file's fingerprint agrees too


def test_start_pose_and_heading_drags(win, qtbot):
    w, doc = win, win.doc
    vp = w.viewport
    h = doc.scene.human
    toward_cam = np.array([-1.0, 0.0, 1.0]) / math.sqrt(2)
    disc = np.array([h.position[0], 0.01, h.position[1]]) + 0.25 * toward_cam   # on the green ring
    _look_at(w, np.array([h.position[0], 0.0, h.position[1]]), dist=2.5)
    with qtbot.waitSignal(vp.dragFinished, timeout=5000) as drag:
        _mouse_drag(qtbot, vp.plotter, vp.widget_point(disc), vp.widget_point(disc + [0.3, 0, 0.2]))
    assert drag.args[0] in ("start", "body")   # the ring or the standing body: both move the start
    assert doc.scene.human.position[0] == pytest.approx(h.position[0] + 0.3, abs=0.05)
    assert doc.scene.human.position[1] == pytest.approx(h.position[1] + 0.2, abs=0.05)
    # turn the heading: drag the arrow tip round to the +X side
    h = doc.scene.human
    _look_at(w, np.array([h.position[0], 0.0, h.position[1] + 0.3]), dist=2.0)
    tip = np.array([h.position[0], 0.012, h.position[1] + 0.42])    # the arrow head's base
    to = np.array([h.position[0] + 0.5, 0.03, h.position[1]])
    with qtbot.waitSignal(vp.dragFinished, timeout=5000) as drag:
        _mouse_drag(qtbot, vp.plotter, vp.widget_point(tip), vp.widget_point(to))
    assert drag.args == ["heading"]
    assert doc.scene.human.heading == pytest.approx(math.pi / 2, abs=0.15)
    # empty space drags the camera, not the scene
    n = doc.undo_stack.count()
    cam = vp.plotter.renderer.GetActiveCamera().GetPosition()
    _mouse_drag(qtbot, vp.plotter, QPoint(5, 40), QPoint(60, 60))
    assert doc.undo_stack.count() == n and vp.plotter.renderer.GetActiveCamera().GetPosition() != cam


def test_shortcuts_playback_and_ghost_pin(win, qtbot):
    w, doc = win, win.doc
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        w.sample(1)
    w.viewport.plotter.setFocus()
    qtbot.keyClick(w, Qt.Key.Key_Right)
    assert doc.frame == 1
    qtbot.keyClick(w, Qt.Key.Key_Left)
    assert doc.frame == 0
    with qtbot.waitSignal(doc.playingChanged, timeout=2000):
        qtbot.keyClick(w, Qt.Key.Key_Space)
    assert doc.playing
    qtbot.waitUntil(lambda: doc.frame > 5, timeout=10000)
    qtbot.keyClick(w, Qt.Key.Key_Space)
    assert not doc.playing
    # the planted-feet switch: a click turns foot planting off (an undoable edit), undo turns it on
    box = w.timeline.plant
    assert box.isChecked() and doc.plant_feet
    qtbot.mouseClick(box, Qt.MouseButton.LeftButton)
    assert not doc.plant_feet and doc.undo_stack.undo_text() == "Planted feet off"
    doc.undo_stack.undo()
    assert doc.plant_feet and box.isChecked()
    cam = w.viewport.plotter.renderer.GetActiveCamera()
    before = cam.GetPosition()
    qtbot.keyClick(w, Qt.Key.Key_F)
    assert cam.GetPosition() != before
    # pin a final pose by hand: numbers in the scene panel -> a pinned variant
    w.tabs.setCurrentIndex(1)
    w.scene_panel.set_pin_values([0.1, 1.2, -0.3, 0.0, 0.4, 0.0])
    qtbot.mouseClick(w.scene_panel.pin_btn, Qt.MouseButton.LeftButton)
    v = doc.variant(doc.current_uid)
    assert v.pinned and v.final_obj_pose == pytest.approx([0.1, 1.2, -0.3, 0.0, 0.4, 0.0], abs=1e-3)
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        qtbot.mouseClick(w.variants_panel.generate_btn, Qt.MouseButton.LeftButton)
    assert doc.rt(v.uid).state == "ready"
    assert doc.rt(v.uid).interaction.final_obj_pose == pytest.approx(v.final_obj_pose, abs=1e-5)


def test_bad_input_shows_a_dialog_and_nothing_is_lost(win, qtbot, tmp_path):
    w, doc = win, win.doc
    doc.set_task("lift")
    state = json.dumps(doc.scene.to_dict(), sort_keys=True)
    # unreadable mesh
    bad = tmp_path / "broken.obj"
    bad.write_bytes(b"\x00\x01 this is not a mesh \xff" * 20)
    assert not w.import_mesh(str(bad))
    assert w.last_error[0] == "Could not use that mesh"
    texts = _close_boxes()
    assert texts and "broken.obj" in texts[0] and "OBJ, PLY, STL or GLB" in texts[0]
    assert json.dumps(doc.scene.to_dict(), sort_keys=True) == state
    # a good mesh dropped on the window becomes the object
    import trimesh
    good = tmp_path / "vase.ply"
    m = trimesh.creation.cylinder(radius=0.05, height=0.2)
    m.export(good)
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(good))])
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        enter = QDragEnterEvent(QPoint(300, 300), Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton,
                                Qt.KeyboardModifier.NoModifier)
    assert QApplication.sendEvent(w, enter) and enter.isAccepted()
    ev = QDropEvent(QPointF(300, 300), Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton,
                    Qt.KeyboardModifier.NoModifier)
    QApplication.sendEvent(w, ev)
    assert doc.scene.object.source == str(good)
    # corrupt scene file
    corrupt = tmp_path / "corrupt.toho.json"
    corrupt.write_text('{"format": "toho-studio-scene", "version": 1, "scene": {"task": ')
    state = json.dumps(doc.scene.to_dict(), sort_keys=True)
    assert not w.open_file(str(corrupt))
    assert w.last_error[0] == "Could not open the scene" and "not valid JSON" in w.last_error[1]
    assert "unchanged" in _close_boxes()[0]
    assert json.dumps(doc.scene.to_dict(), sort_keys=True) == state
    # a missing SMPL-X directory
    assert not w.set_smplx_dir(str(tmp_path / "no-smplx-here"))
    assert w.last_error[0] == "SMPL-X directory not usable"
    assert "SMPLX_NEUTRAL" in _close_boxes()[0]
    assert (w.settings.value("smplx_dir", "") or "") == "" and w.host.pipeline is w.pipe
    # export into a folder that cannot be written
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        w.sample(1)
    if os.geteuid() == 0:
        target = "/sys/toho-export-test.glb"   # root writes anywhere except such pseudo folders
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
        target = str(ro / "take.glb")
    w.export()
    dlg = w.export_dialog
    dlg.path.setText(target)
    with qtbot.waitSignal(dlg.job.failed, timeout=60_000):
        qtbot.mouseClick(dlg.export_btn, Qt.MouseButton.LeftButton)
    texts = _close_boxes()
    assert texts and "cannot write" in texts[0] and "folder you can write to" in texts[0]
    # ...and the app keeps working: export to a writable folder succeeds
    out = tmp_path / "take.glb"
    dlg.path.setText(str(out))
    with qtbot.waitSignal(dlg.job.finished, timeout=120_000):
        qtbot.mouseClick(dlg.export_btn, Qt.MouseButton.LeftButton)
    assert out.exists() and out.stat().st_size > 1000
    dlg.close()
    assert doc.rt(doc.variants[0].uid).state == "ready"


def test_recovery_is_offered_and_restores(win, qtbot, tmp_path, fixture_body):
    w, doc = win, win.doc
    doc.set_task("inspect")
    doc.set_beta(0, 1.25)
    assert w.autosaver.autosave()
    # a new session (same config dir) finds the autosave of the one that "crashed"
    w2 = _make_window(qtbot, tmp_path, TINY, name="w2")
    state = __import__("app.model.files", fromlist=["x"]).pending_recovery()
    state["recovery"]["pid"] = 0   # the first window is still alive in this process
    assert w2.offer_recovery(state)
    box = w2.recovery_box
    restore = next(b for b in box.buttons() if b.text() == "Restore")
    qtbot.mouseClick(restore, Qt.MouseButton.LeftButton)
    assert w2.doc.scene.task == "inspect" and w2.doc.scene.human.betas[0] == pytest.approx(1.25)
    assert w2.doc.dirty


def test_screenshot_command(qtbot, tmp_path, monkeypatch, fixture_body):
    """`toho-studio --scene FILE --screenshot PNG --frame N` renders the window and exits."""
    import app.main_window as mw
    from app import main as app_main
    from app.model import files
    from app.model.document import DocumentModel
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    pipe = tiny_real_pipeline(fixture_body)
    monkeypatch.setattr(mw, "default_loader", lambda *a, **k: (lambda: pipe))
    doc = DocumentModel()
    doc.set_body(fixture_body)
    doc.add_variants(pipe.sample_variants(doc.scene, 2, 0))
    scene = tmp_path / "s.toho.json"
    files.save_document(doc, scene)
    png = tmp_path / "shot.png"
    assert app_main.main(["--scene", str(scene), "--screenshot", str(png), "--frame", "60",
                          "--size", "800x600"]) == 0
    from PySide6.QtGui import QImage
    img = QImage(str(png))
    assert img.width() >= 600 and img.height() >= 400
    # not a black or empty frame: many distinct colours
    colours = {img.pixel(x, y) for x in range(0, img.width(), 7) for y in range(0, img.height(), 7)}
    assert len(colours) > 50


@pytest.mark.skipif(not bundled_weights_available(), reason="no trained weights in assets/weights yet")
def test_bundled_weights_generate_in_the_window(qtbot, tmp_path, monkeypatch):
    """The shipped models (Pipeline.load()) generate the demo and re-time it live."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    w = _make_window(qtbot, tmp_path, Recipe("app.genproc", "load_pipeline"), process=True)
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        w.open_demo(k=1)
    doc = w.doc
    assert doc.rt(doc.current_uid).state == "ready"
    take = doc.take(doc.current_uid, full=True)
    take.validate()
    doc.apply_preset("ease-in-out")
    assert doc.take(doc.current_uid).n_frames == doc.n_frames


def test_handles_buttons_and_view_toggles(win, qtbot):
    w, doc = win, win.doc
    vp = w.viewport
    # ---- turn the object with its yellow ring: a quarter turn around it
    o = doc.scene.object
    mesh = doc.object_mesh()
    c = np.array(o.position)
    _look_at(w, c, dist=1.0)
    ring = vp.renderer.actors["yaw_ring"]
    r = float(max(mesh.extents[0], mesh.extents[2]) * 0.75 + 0.05)
    y = float(np.asarray(ring.user_matrix)[1, 3])
    cam = np.array(vp.plotter.renderer.GetActiveCamera().GetPosition())
    d = (cam - c)[[0, 2]]
    a0 = math.atan2(d[0], d[1])                      # the side of the ring facing the camera
    pts = [c + [r * math.sin(a0 + k * math.pi / 16), 0, r * math.cos(a0 + k * math.pi / 16)] for k in range(9)]
    pts = [np.array([p[0], y, p[2]]) for p in pts]
    qtbot.mousePress(vp.plotter, Qt.MouseButton.LeftButton, pos=vp.widget_point(pts[0]))
    for p in pts[1:]:
        qtbot.mouseMove(vp.plotter, vp.widget_point(p))
    qtbot.mouseRelease(vp.plotter, Qt.MouseButton.LeftButton, pos=vp.widget_point(pts[-1]))
    assert doc.scene.object.rotation[1] == pytest.approx(math.pi / 2, abs=0.2)
    assert doc.scene.object.rotation[0] == 0.0 and doc.scene.object.rotation[2] == 0.0
    # ---- a pinned variant's ghost dragged across: its final pose follows, still pinned
    w.tabs.setCurrentIndex(1)
    w.scene_panel.set_pin_values([0.35, 1.25, 0.3, 0.0, 0.0, 0.0])
    qtbot.mouseClick(w.scene_panel.pin_btn, Qt.MouseButton.LeftButton)
    uid = doc.current_uid
    g = np.array([0.35, 1.25, 0.3]) + np.asarray(mesh.bounds.mean(0))
    _look_at(w, g, dist=0.9)
    qtbot.waitUntil(lambda: uid in vp.renderer.ghosts, timeout=5000)
    with qtbot.waitSignal(vp.dragFinished, timeout=5000) as drag:
        _mouse_drag(qtbot, vp.plotter, vp.widget_point(g), vp.widget_point(g + [0.1, 0, 0.1]))
    assert drag.args == [f"ghost:{uid}"]
    fp = doc.variant(uid).final_obj_pose
    assert fp[0] == pytest.approx(0.45, abs=0.03) and fp[2] == pytest.approx(0.4, abs=0.03)
    assert fp[1] == pytest.approx(1.25) and doc.variant(uid).pinned
    # ---- variant buttons: keep, re-roll, discard (and undo brings it back)
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        w.sample(1)
    sampled = doc.variants[-1].uid
    w.variants_dock.raise_()
    row = w.variants_panel.rows[sampled]
    qtbot.mouseClick(row.keep, Qt.MouseButton.LeftButton)
    assert doc.variant(sampled).status == "kept"
    seed = doc.variant(sampled).seed
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        qtbot.mouseClick(row.reroll, Qt.MouseButton.LeftButton)
    assert doc.variant(sampled).seed != seed and doc.rt(sampled).state == "ready"
    qtbot.mouseClick(w.variants_panel.rows[sampled].discard, Qt.MouseButton.LeftButton)
    assert doc.variant(sampled).status == "discarded" and sampled not in w.variants_panel.rows
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert doc.variant(sampled).status != "discarded"
    # ---- timing editor: double-click adds a point, right-click removes it
    ed = w.timing_panel.editor
    qtbot.mouseDClick(ed, Qt.MouseButton.LeftButton, pos=ed.to_px(0.3, 0.3).toPoint())
    assert len(doc.timing.points) == 3
    qtbot.mouseClick(ed, Qt.MouseButton.RightButton, pos=ed.point_px(1).toPoint())
    assert len(doc.timing.points) == 2
    # ---- view toggles: skeleton (K) and markers (M) show their actors
    doc.set_current(sampled)
    qtbot.keyClick(w, Qt.Key.Key_K)
    qtbot.keyClick(w, Qt.Key.Key_M)
    vp.render_now()
    assert vp.renderer.actors["skeleton"].GetVisibility() and vp.renderer.actors["markers"].GetVisibility()
    qtbot.keyClick(w, Qt.Key.Key_K)
    vp.render_now()
    assert not vp.renderer.actors["skeleton"].GetVisibility()
    # ---- Ctrl+E opens the export dialog
    qtbot.keyClick(w, Qt.Key.Key_E, Qt.KeyboardModifier.ControlModifier)
    assert w.export_dialog is not None and w.export_dialog.isVisible()
    w.export_dialog.close()


def test_library_object_and_body_shape_slider(win, qtbot):
    w, doc = win, win.doc
    # pick another library object: it lands resting on the table
    w.tabs.setCurrentIndex(1)
    combo = w.scene_panel.library
    i = combo.findData("bottle")
    assert i >= 0
    combo.setCurrentIndex(i)
    combo.activated.emit(i)
    assert doc.scene.object.source == "bottle"
    low = doc.scene.object.position[1] + doc.object_mesh().vertices[:, 1].min()
    assert low == pytest.approx(doc.scene.table.height, abs=1e-5)
    qtbot.waitUntil(lambda: w.viewport.renderer.object_key == ("bottle", 0), timeout=5000)
    # drag the first shape slider's handle: one undo step for the whole drag
    w.tabs.setCurrentIndex(2)
    s = w.body_panel.sliders[0]
    qtbot.waitExposed(s)
    n = doc.undo_stack.count()
    from PySide6.QtWidgets import QStyle, QStyleOptionSlider
    opt = QStyleOptionSlider()
    s.initStyleOption(opt)
    handle = s.style().subControlRect(QStyle.ComplexControl.CC_Slider, opt,
                                      QStyle.SubControl.SC_SliderHandle, s).center()
    _mouse_drag(qtbot, s, handle, QPoint(handle.x() + s.width() // 4, handle.y()), steps=5)
    assert doc.scene.human.betas[0] > 0.5
    assert doc.undo_stack.count() == n + 1
    doc.undo_stack.undo()
    assert doc.scene.human.betas[0] == 0.0 and s.value() == 0


def test_save_bakes_outdated_takes_off_the_ui_thread(win, qtbot, tmp_path, monkeypatch):
    """After a re-timing only the displayed take is re-baked; a save fingerprints every motion, so
    it bakes the rest on a worker thread (twelve on the UI thread stalled it 126 ms in the soak),
    and the fingerprints are those of the takes the UI thread would bake."""
    import threading

    from toho_core.motion.interaction import Interaction
    from toho_core.scenefile import take_fingerprint

    w, doc = win, win.doc
    w.variants_panel.k.setValue(4)
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        qtbot.mouseClick(w.variants_panel.sample_btn, Qt.MouseButton.LeftButton)
    doc.apply_preset("ease-in-out")
    doc.take()                                    # what the viewport shows is baked at once
    stale = [uid for uid, _ in doc.stale_takes()]
    assert len(stale) >= 3 and doc.current_uid not in stale
    threads: list[str] = []
    render = Interaction.render

    def spy(self, *a, **k):
        t = threading.current_thread()
        threads.append("ui" if t is threading.main_thread() else t.name)
        return render(self, *a, **k)
    monkeypatch.setattr(Interaction, "render", spy)
    path = tmp_path / "baked.toho.json"
    assert w.save_to(str(path))
    # none on the UI thread; the save's bake thread baked every outdated take (the analysis
    # worker, a pool thread, may render one of its own meanwhile: its timers keep running)
    assert "ui" not in threads and threads.count("toho-save-bake") == len(stale), threads
    assert doc.stale_takes() == []
    saved = json.loads(path.read_text())["fingerprints"]
    monkeypatch.setattr(Interaction, "render", render)
    for uid in stale:
        ui = doc.rt(uid).interaction.render(**doc.bake_args())
        assert saved[uid] == take_fingerprint(ui)


def test_a_slow_disk_does_not_freeze_a_save(win, qtbot, tmp_path, monkeypatch):
    """The write and its fsync run off the UI thread: with a disk that takes 0.3 s to write, the
    window's timers keep running through the save (an fsync on the UI thread froze it)."""
    import time

    from PySide6.QtCore import QTimer

    from app.model import files
    write = files.write_scene_file

    def slow(*a, **k):
        time.sleep(0.3)
        return write(*a, **k)
    monkeypatch.setattr(files, "write_scene_file", slow)
    ticks: list[float] = []
    timer = QTimer()
    timer.timeout.connect(lambda: ticks.append(time.perf_counter()))
    timer.start(10)
    path = tmp_path / "slow.toho.json"
    t0 = time.perf_counter()
    assert win.save_to(str(path))
    t1 = time.perf_counter()
    timer.stop()
    during = [t for t in ticks if t0 <= t <= t1]
    assert t1 - t0 >= 0.3 and len(during) >= 10, (t1 - t0, len(during))
    assert json.loads(path.read_text())["format"] and not win.doc.dirty

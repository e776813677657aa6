"""Key-pose editing in the real window (pytest-qt under Xvfb), on the bundled weights: the
right-hand IK handle of the final grasp dragged 10 cm with the mouse, the motion updates, the
grasp stays on the object, undo restores the old take bit for bit, save/reopen/export reproduce
the edit; the side-by-side grid's focus modes and the labelled final-pose ghosts."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from PySide6.QtCore import Qt
from test_app_fakes import bundled_weights_available
from test_app_gui import BUNDLED, GEN_TIMEOUT, _make_window, _mouse_drag

from toho_core.export import export_take, load_amass_npz
from toho_core.geometry.rotations import rot6d_to_matrix

pytestmark = [pytest.mark.gui, pytest.mark.skipif(not bundled_weights_available(),
                                                  reason="no trained weights in assets/weights")]


@pytest.fixture
def win(qtbot, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    w = _make_window(qtbot, tmp_path, BUNDLED, process=False)
    w.open_demo(generate=False)
    w.doc.set_frames(n_frames=90)
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        w.sample(2)
    return w


def _same(a, b) -> bool:
    return all(torch.equal(getattr(a, k), getattr(b, k)) for k in ("pose", "transl", "obj_transl", "obj_rot"))


def _hand_object_m(inter, take, f: int) -> float:
    hv = inter.hand_vertices(take.pose[f:f + 1], take.transl[f:f + 1])
    return float(inter.obj_sdf.query_posed(hv, take.obj_rot[f:f + 1], take.obj_transl[f:f + 1]).min())


def _aim(vp, target, dist: float = 1.3) -> tuple[np.ndarray, np.ndarray]:
    """Camera on ``target`` from the front-right; the screen's up and right directions (world)."""
    d = np.array([0.8, 0.35, 0.9]) / np.linalg.norm([0.8, 0.35, 0.9])
    up = vp.look_from(target, d, dist)
    right = np.cross(-d, [0, 1, 0])
    return up, right / np.linalg.norm(right)


def _drag_handle(qtbot, vp, name: str, delta: np.ndarray) -> None:
    p0 = vp.ik_handle_positions()[name]
    with qtbot.waitSignal(vp.dragFinished, timeout=5000) as fin:
        _mouse_drag(qtbot, vp.plotter, vp.widget_point(p0), vp.widget_point(p0 + delta), steps=5)
    assert fin.args == [f"ik:{name}"]


def test_drag_the_right_hand_undo_save_reopen_export(win, qtbot, tmp_path):
    w, doc, vp = win, win.doc, win.viewport
    uid = doc.current_uid
    old_inter, old_take = doc.rt(uid).interaction, doc.take(uid)
    g_old = _hand_object_m(old_inter, old_take, old_take.n_frames - 1)
    w.tabs.setCurrentWidget(w.keypose_panel)
    w.keypose_panel.set_key(1)                          # the grasp at the final object pose
    assert doc.frame == doc.n_frames - 1                # the playhead on the keyframe
    qtbot.waitUntil(lambda: len(vp.ik_handle_positions()) == 6, timeout=5000)
    assert all(vp.renderer.ik_handles[n].GetVisibility() for n in vp.ik_handle_positions())
    p0 = vp.ik_handle_positions()["hand_r"]
    delta = 0.06 * _aim(vp, p0)[0]                      # 6 cm up the screen (10 cm takes the shoulder past its range)
    n_undo = doc.undo_stack.count()
    refused: list[str] = []
    vp.keyPoseRefused.connect(refused.append)
    _drag_handle(qtbot, vp, "hand_r", delta)
    assert refused == []
    assert doc.undo_stack.count() == n_undo + 1         # the drag is one undo step
    qtbot.waitUntil(lambda: doc.rt(uid).interaction is not old_inter
                    and not doc.runtime_model.key_pose_pending(uid), timeout=30_000)
    new_inter, new_take = doc.rt(uid).interaction, doc.take(uid)
    p1 = vp.ik_handle_positions()["hand_r"]
    assert np.linalg.norm(p1 - (p0 + delta)) < 0.01     # the hand went where the mouse took it
    last = new_take.n_frames - 1
    moved = (new_take.obj_transl[last] - old_take.obj_transl[last]).numpy()
    np.testing.assert_allclose(moved, delta, atol=0.01)  # the object went with it
    assert abs(_hand_object_m(new_inter, new_take, last) - g_old) < 0.005   # the grasp is kept
    assert not _same(new_take, old_take)
    # ---- undo restores the old take, bit for bit; redo brings the edit back (both cached)
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert doc.rt(uid).interaction is old_inter and _same(doc.take(uid), old_take)
    qtbot.waitUntil(lambda: np.linalg.norm(vp.ik_handle_positions()["hand_r"] - p0) < 1e-6, timeout=5000)
    qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.ShiftModifier)
    assert doc.rt(uid).interaction is new_inter
    # ---- save, reopen (rebuilt from the saved plan, cache dropped), export
    path = tmp_path / "edited.toho.json"
    assert w.save_to(str(path))
    doc.cache.clear()
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        assert w.open_file(str(path))
    assert doc.variant(uid).plan.keypose.edits[0]["kind"] == "hand_r"
    reopened = doc.take(uid)
    assert _same(reopened, new_take)
    out = tmp_path / "edited.npz"
    export_take(reopened, out, body=doc.body)           # what the export dialog writes
    back = load_amass_npz(out, body=doc.body)
    torch.testing.assert_close(rot6d_to_matrix(back.pose.double()), rot6d_to_matrix(new_take.pose.double()),
                               atol=1e-4, rtol=0)
    torch.testing.assert_close(back.obj_transl.double(), new_take.obj_transl.double(), atol=1e-4, rtol=0)
    from toho_core.cli import main  # and `toho export` of the saved scene
    cli_out = tmp_path / "cli.npz"
    assert main(["export", str(path), "--variant", doc.variant(uid).name, "--out", str(cli_out)]) == 0
    cli = load_amass_npz(cli_out, body=doc.body)
    torch.testing.assert_close(cli.obj_transl.double(), new_take.obj_transl.double(), atol=1e-4, rtol=0)


def test_a_refused_handle_drag_keeps_the_last_pose(win, qtbot):
    w, doc, vp = win, win.doc, win.viewport
    w.keypose_panel.set_key(0)                          # initial grasp: the right hand is locked
    qtbot.waitUntil(lambda: len(vp.ik_handle_positions()) == 6, timeout=5000)
    p0 = vp.ik_handle_positions()["hand_r"]
    right = _aim(vp, p0)[1]
    before = doc.variant(doc.current_uid).plan.to_dict()
    n_undo = doc.undo_stack.count()
    with qtbot.waitSignal(vp.keyPoseRefused, timeout=5000) as why:
        _drag_handle(qtbot, vp, "hand_r", 0.1 * right)
    assert "holds the object" in why.args[0]
    assert doc.undo_stack.count() == n_undo and doc.variant(doc.current_uid).plan.to_dict() == before
    # the panel's joint rotation: one undo step, realised like a drag
    w.keypose_panel.set_key(1)
    pan = w.keypose_panel
    pan.joint.setCurrentIndex(pan.joint.findData("spine3"))
    pan.angles[0].setValue(pan.angles[0].value() + 6)
    pan.angles[0].setValue(pan.angles[0].value() + 2)
    assert doc.undo_stack.count() == n_undo + 1
    qtbot.waitUntil(lambda: not doc.runtime_model.key_pose_pending(doc.current_uid), timeout=30_000)


def test_focus_modes_and_ghost_labels(win, qtbot):
    w, doc = win, win.doc
    vp = w.viewport
    vp.render_now()
    assert sorted(vp.renderer.ghost_label_texts) == ["final object pose, Variant 1", "final object pose, Variant 2"]
    w.set_side_by_side(True)
    side = w.side
    cur = doc.current_uid
    side.set_focus("large")
    idx = side.grid.indexOf(side.cards[cur])
    assert side.grid.getItemPosition(idx) == (0, 0, 1, 1)    # one other card: the same width
    other = next(u for u in side.cards if u != cur)
    assert side.grid.getItemPosition(side.grid.indexOf(side.cards[other]))[0] == 1
    qtbot.waitUntil(lambda: side.cards[cur].height() > 1.5 * side.cards[other].height(), timeout=5000)
    doc.set_current(other)                                   # the large card follows the current one
    assert side.grid.getItemPosition(side.grid.indexOf(side.cards[other]))[0] == 0
    side.set_focus("hand")
    doc.set_frame(doc.n_frames - 1)
    for card in side.cards.values():
        card.viewport.render_now()
        cam = card.viewport.plotter.renderer.GetActiveCamera()
        assert cam is not side.camera                         # each close-up has its own camera
        wrist = card.viewport.current_source().frame(doc.n_frames - 1)[1][21]
        np.testing.assert_allclose(cam.GetFocalPoint(), wrist, atol=1e-4)
        assert np.linalg.norm(np.array(cam.GetPosition()) - wrist) == pytest.approx(0.55, abs=1e-3)
    side.set_focus("grid")
    assert all(c.viewport.plotter.renderer.GetActiveCamera() is side.camera for c in side.cards.values())


def test_start_pose_handles(win, qtbot):
    from toho_core.body.pose_library import POSE_NAMES
    w, doc, vp = win, win.doc, win.viewport
    doc.set_start_pose({"library": POSE_NAMES[0]})
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        w.generator.generate()
    w.keypose_panel.set_key(-1)                          # the start pose
    assert doc.frame == 0
    qtbot.waitUntil(lambda: len(vp.ik_handle_positions()) == 6, timeout=5000)
    p0 = vp.ik_handle_positions()["hand_l"]
    up = _aim(vp, p0)[0]
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):   # every variant realised again
        _drag_handle(qtbot, vp, "hand_l", 0.05 * up)
    assert "pose" in doc.scene.human.start_pose
    assert np.linalg.norm(doc.start_pose_handles()["hand_l"] - (p0 + 0.05 * up)) < 0.01
    assert all(doc.rt(v.uid).state == "ready" for v in doc.variants)
    take = doc.take(doc.current_uid)
    from toho_core.geometry.rotations import rot6d_to_matrix
    sk = doc.start_pose_key()
    torch.testing.assert_close(rot6d_to_matrix(take.pose[0]), rot6d_to_matrix(sk[0]), atol=0.05, rtol=0)

"""A scripted soak of the studio: 200 random user actions on the real window (under Xvfb).

Place, drag (object, timing curve), sample, cancel, re-roll, keep/discard, undo/redo, task and
shape edits, save, open and export, in a seeded random order, with generation in the child
process as in the app (the real pipeline code on small untrained networks and the fixture body,
``test_app_fakes.tiny_fixture_pipeline``). A 10 ms probe timer on the UI thread measures every
gap between its ticks: user actions are handled on that thread, so a slow handler shows as a
gap. At the end: no exception, no unexpected error dialog, the largest gap under 100 ms, and the
saved scene reopens identically (same file contents, motions rebuilt from the plans match).
Also here: the studio's unit question for a mesh modelled in decimetres.
"""

from __future__ import annotations

import json
import random
import time

import pytest
from PySide6.QtCore import QPoint, Qt, QTimer
from test_app_gui import TINY, _close_boxes, _make_window

from toho_core.data.objects import make_object

pytestmark = pytest.mark.gui
N_ACTIONS = 200
SEED = 16
MAX_GAP_MS = 100.0
GEN_TIMEOUT = 120_000
# dialogs a random user can legitimately get (exporting before anything is generated)
EXPECTED_BOXES = ("Nothing to export", "The selected takes have no generated motion")


class Probe:
    """Largest gap between ticks of a 10 ms timer on the UI thread (what a user would feel)."""

    def __init__(self) -> None:
        self.gaps: list[tuple[float, str]] = []
        self.label = "start"
        self._last = time.perf_counter()
        self.timer = QTimer()
        self.timer.setTimerType(Qt.TimerType.PreciseTimer)
        self.timer.timeout.connect(self._tick)
        self.timer.start(10)

    def _tick(self) -> None:
        now = time.perf_counter()
        self.gaps.append(((now - self._last) * 1000.0, self.label))
        self._last = now

    def worst(self) -> tuple[float, str]:
        return max(self.gaps) if self.gaps else (0.0, "")


def _drag(qtbot, widget, a: QPoint, b: QPoint, steps: int = 6) -> None:
    """A mouse drag as a hand makes it: one move every 16 ms, the event loop running between."""
    qtbot.mousePress(widget, Qt.MouseButton.LeftButton, pos=a)
    for k in range(1, steps + 1):
        qtbot.wait(16)
        qtbot.mouseMove(widget, QPoint(round(a.x() + (b.x() - a.x()) * k / steps),
                                       round(a.y() + (b.y() - a.y()) * k / steps)))
    qtbot.wait(16)
    qtbot.mouseRelease(widget, Qt.MouseButton.LeftButton, pos=b)


def test_soak_200_random_actions(qtbot, tmp_path, monkeypatch, capfd):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    w = _make_window(qtbot, tmp_path, TINY, name="soak", process=True)
    doc, rng = w.doc, random.Random(SEED)
    scene_path, export_path = tmp_path / "soak.toho.json", tmp_path / "takes.glb"
    boxes: list[str] = []
    counts: dict[str, int] = {}

    def uids() -> list[str]:
        return [v.uid for v in doc.visible_variants()]

    def place() -> None:
        o = doc.scene.object
        doc.move_object_on_surface(o.position[0] + rng.uniform(-0.08, 0.08),
                                   o.position[2] + rng.uniform(-0.06, 0.06))

    def move_start() -> None:
        h = doc.scene.human
        doc.set_human(position=(h.position[0] + rng.uniform(-0.3, 0.3),
                                max(-3.0, min(-1.0, h.position[1] + rng.uniform(-0.3, 0.3)))),
                      heading=rng.uniform(-0.5, 0.5))

    def drag_timing() -> None:
        ed = w.timing_panel.editor
        if len(doc.timing.points) < 3:
            at = ed.to_px(0.5, float(doc.timing.evaluate(0.5))).toPoint()
            qtbot.mouseDClick(ed, Qt.MouseButton.LeftButton, pos=at)
            return
        i = rng.randrange(1, len(doc.timing.points) - 1)
        u, _ = doc.timing.points[i]
        _drag(qtbot, ed, ed.point_px(i).toPoint(), ed.to_px(u, rng.uniform(0.15, 0.85)).toPoint())

    def sample() -> None:
        if len(doc.variants) < 12:
            w.sample(rng.randint(1, 3))

    def cancel() -> None:
        qtbot.mouseClick(w.cancel_btn, Qt.MouseButton.LeftButton) if w.cancel_btn.isVisible() \
            else w.generator.cancel()

    def reroll() -> None:
        u = uids()
        if u and u[0] in w.variants_panel.rows:
            qtbot.mouseClick(w.variants_panel.rows[rng.choice(u)].reroll, Qt.MouseButton.LeftButton) \
                if rng.random() < 0.5 else w.generator.reroll(rng.choice(u))

    def keep_or_discard() -> None:
        u = [x for x in uids() if x in w.variants_panel.rows]
        if u:
            row = w.variants_panel.rows[rng.choice(u)]
            qtbot.mouseClick(row.keep if rng.random() < 0.6 else row.discard, Qt.MouseButton.LeftButton)

    def choose() -> None:
        u = uids()
        if u:
            doc.set_chosen(rng.choice(u))
            doc.set_current(rng.choice(u))

    def undo() -> None:
        qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)

    def redo() -> None:
        qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.ShiftModifier)

    def task() -> None:
        doc.set_task(rng.choice(["lift", "pass", "drink", "pour", "inspect", "offhand"]))

    def shape() -> None:
        doc.set_beta(rng.randrange(3), round(rng.uniform(-2.0, 2.0), 2))

    def frames() -> None:
        doc.set_frames(n_frames=rng.choice([60, 90, 120, 150]))

    def play() -> None:
        qtbot.keyClick(w, Qt.Key.Key_Space)
        qtbot.wait(rng.randint(30, 120))
        if doc.playing:
            qtbot.keyClick(w, Qt.Key.Key_Space)

    def save() -> None:
        assert w.save_to(str(scene_path))

    def open_() -> None:
        if scene_path.exists():
            assert w.open_file(str(scene_path))

    def export() -> None:
        w.export()
        dlg = w.export_dialog
        dlg.path.setText(str(export_path))
        if dlg.job.running:
            return
        qtbot.mouseClick(dlg.export_btn, Qt.MouseButton.LeftButton)  # or "Nothing to export"
        qtbot.waitUntil(lambda: not dlg.job.running, timeout=60_000)
        dlg.close()

    actions = [(place, 12), (move_start, 6), (drag_timing, 12), (sample, 12), (cancel, 6),
               (reroll, 6), (keep_or_discard, 6), (choose, 6), (undo, 12), (redo, 8), (task, 5),
               (shape, 5), (frames, 3), (play, 3), (save, 6), (open_, 4), (export, 4)]
    pool = [a for a, n in actions for _ in range(n)]
    probe = Probe()
    t0 = time.perf_counter()
    try:
        for i in range(N_ACTIONS):
            act = rng.choice(pool)
            probe.label = f"{i}:{act.__name__}"
            counts[act.__name__] = counts.get(act.__name__, 0) + 1
            act()
            qtbot.wait(rng.randint(5, 40))
            boxes += _close_boxes()
    finally:
        probe.timer.stop()
    soak_s = time.perf_counter() - t0
    worst = probe.worst()
    assert not [b for b in boxes if not any(e in b for e in EXPECTED_BOXES)], boxes

    # ---- settle: every visible variant generated, saved, reopened from its plan: the same
    qtbot.waitUntil(lambda: not w.generator.busy, timeout=GEN_TIMEOUT)
    if doc.needs_generation():
        with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
            w.generator.generate()
    assert all(doc.rt(u).state == "ready" for u in uids()), [doc.rt(u).state for u in uids()]
    assert w.save_to(str(scene_path))
    saved = json.loads(scene_path.read_text())
    doc.cache.clear()
    with qtbot.waitSignal(w.generator.allDone, timeout=GEN_TIMEOUT):
        assert w.open_file(str(scene_path))
    qtbot.waitUntil(lambda: not w.generator.busy, timeout=GEN_TIMEOUT)
    assert all(w.repro.get(u, 0.0) <= 1e-4 for u in uids()), w.repro     # motions match the file
    again_path = tmp_path / "again.toho.json"
    assert w.save_to(str(again_path))
    again = json.loads(again_path.read_text())
    assert again == saved     # scene, variants with their plans, timing, frames, fingerprints
    assert "Traceback" not in capfd.readouterr().err
    print(f"soak: {N_ACTIONS} actions in {soak_s:.1f} s, worst UI gap {worst[0]:.1f} ms at "
          f"{worst[1]}, {len(probe.gaps)} probe ticks, {len(doc.variants)} variants; {counts}")
    assert worst[0] < MAX_GAP_MS, f"UI gap {worst[0]:.1f} ms during action {worst[1]}"


def test_a_decimetre_mesh_asks_for_its_unit(qtbot, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    w = _make_window(qtbot, tmp_path, TINY, name="units")
    mug = make_object("mug", 0).mesh.copy()
    mug.apply_scale(10.0)                       # modelled in decimetres: 1.27 units tall
    p = tmp_path / "dm_mug.obj"
    mug.export(p)
    before = w.doc.scene.object.source
    assert not w.import_mesh(str(p))            # not imported yet: the studio asks
    box = w.units_box
    assert "Which unit" in box.text() and w.doc.scene.object.source == before
    dm = next(b for b in box.buttons() if b.text().startswith("Decimetres"))
    qtbot.mouseClick(dm, Qt.MouseButton.LeftButton)
    o = w.doc.scene.object
    assert o.source == str(p) and o.units == "dm"
    assert w.doc.object_mesh().extents.max() == pytest.approx(0.127, abs=0.01)
    assert json.loads(json.dumps(w.doc.scene.to_dict()))["object"]["units"] == "dm"

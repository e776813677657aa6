"""Screenshots of TOHO Studio for the docs (run under Xvfb with a 24-bit screen):

    xvfb-run -a -s "-screen 0 1280x800x24" python tools/make_screenshots.py [--out docs]

Writes ``studio_main.png`` (main window with a generated motion), ``studio_side_by_side.png``
(the variants in synchronized viewports with their figures) and ``studio_timing_drag.png`` (the
timing-curve editor in the middle of a drag). Uses the bundled trained weights; ``--allow-untrained``
falls back to untrained networks (layout checks only: the motions are then meaningless).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / "docs"))
    ap.add_argument("--k", type=int, default=4)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--allow-untrained", action="store_true")
    args = ap.parse_args(argv)
    os.environ.setdefault("XDG_CONFIG_HOME", tempfile.mkdtemp(prefix="toho-shots-config-"))
    from PySide6.QtCore import QEvent, QPointF, QSettings, Qt
    from PySide6.QtGui import QMouseEvent
    from PySide6.QtWidgets import QApplication

    _app = QApplication.instance() or QApplication(sys.argv[:1])  # held for the run
    from bench_studio import run_loop

    from app.devpipe import bundled_weights
    from app.genproc import Recipe
    from app.main import grab_window
    from app.main_window import MainWindow
    from app.workers import configure_torch_threads
    configure_torch_threads()
    if not bundled_weights() and not args.allow_untrained:
        raise SystemExit("no trained weights in assets/weights (use --allow-untrained for a layout check)")
    recipe = Recipe("app.devpipe", "pipeline_only")
    s = QSettings(os.path.join(os.environ["XDG_CONFIG_HOME"], "shots.ini"), QSettings.Format.IniFormat)
    w = MainWindow(loader=recipe, qsettings=s, autosave_s=3600, confirm_close=False)
    w.resize(1280, 800)
    w.show()
    w.start_pipeline()
    run_loop(300, w.host.ready, lambda: w.host.pipeline is not None)
    doc = w.doc
    w.open_demo(generate=False)
    doc.sample_seed = args.seed
    w.variants_panel.k.setValue(args.k)
    w.sample(args.k)
    run_loop(900, w.generator.allDone, lambda: len(doc.variants) == args.k and not w.generator.busy
             and all(doc.rt(v.uid).state in ("ready", "failed") for v in doc.variants))
    run_loop(120, doc.analysisChanged, lambda: not any(doc.analysis_pending(v.uid) for v in doc.variants))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    # ---- main window: the chosen variant mid-manipulation, contact highlighted
    uid = doc.variants[0].uid
    doc.set_current(uid)
    doc.set_chosen(uid)
    take = doc.take(uid)
    grasp = int(take.meta.get("grasp_frame", doc.n_frames // 2)) if take is not None else doc.n_frames // 2
    doc.set_frame(min(doc.n_frames - 1, grasp + (doc.n_frames - grasp) // 2))
    cam = w.viewport.plotter.renderer.GetActiveCamera()   # a front-right three-quarter view
    foc = (0.0, 0.9, -0.2)
    cam.SetFocalPoint(*foc)
    cam.SetPosition(foc[0] - 1.9, foc[1] + 0.9, foc[2] + 2.3)
    cam.SetViewUp(0, 1, 0)
    w.viewport.frame_scene(include_start=False)
    run_loop(0.5)
    grab_window(w, str(out / "studio_main.png"))

    # ---- side by side
    w.set_side_by_side(True)
    run_loop(2.0, cond=lambda: all(c.viewport.render_count > 0 for c in w.side.cards.values()))
    run_loop(0.5)
    grab_window(w, str(out / "studio_side_by_side.png"))
    w.set_side_by_side(False)

    # ---- timing editor mid-drag: a slow start, the point still held
    ed = w.timing_panel.editor
    doc.add_timing_point(0.5, 0.5)
    run_loop(0.3)
    doc.set_frame(int(doc.n_frames * 0.45))

    def send(kind: QEvent.Type, pos: QPointF) -> None:
        ev = QMouseEvent(kind, pos, ed.mapToGlobal(pos),
                         Qt.MouseButton.LeftButton if kind != QEvent.Type.MouseMove else Qt.MouseButton.NoButton,
                         Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier)
        QApplication.sendEvent(ed, ev)
    send(QEvent.Type.MouseButtonPress, ed.point_px(1))
    for k in range(1, 9):
        send(QEvent.Type.MouseMove, ed.to_px(0.5 + 0.12 * k / 8, 0.5 - 0.25 * k / 8))
        run_loop(0.05)
    run_loop(0.5)
    grab_window(w, str(out / "studio_timing_drag.png"))
    send(QEvent.Type.MouseButtonRelease, ed.to_px(0.62, 0.25))
    for name in ("studio_main.png", "studio_side_by_side.png", "studio_timing_drag.png"):
        print(out / name)
    w.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

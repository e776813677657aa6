"""Figures of key-pose editing (issue #18 items 1 and 6), drawn by the studio itself under Xvfb.

    xvfb-run -a -s "-screen 0 1280x800x24" python tools/keypose_figures.py --out docs/

Writes ``studio_keypose.png`` (the main window, IK handles on the final grasp after a 10 cm
right-hand drag), ``keypose_edit.png`` (that keyframe before (grey) and after (coloured), the
object at both final poses) and ``studio_focus_hand.png`` (the side-by-side grid's hand close-up).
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
    ap.add_argument("--out", default="docs")
    args = ap.parse_args(argv)
    out = Path(args.out)
    os.environ.setdefault("XDG_CONFIG_HOME", tempfile.mkdtemp(prefix="toho-figs-"))
    import numpy as np
    import torch
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication
    _app = QApplication.instance() or QApplication(sys.argv[:1])  # held for the run
    from bench_studio import run_loop

    from app.genproc import Recipe
    from app.main import grab_window
    from app.main_window import MainWindow
    from app.views.render import IK_COLOURS, display_point
    from app.workers import configure_torch_threads
    configure_torch_threads()
    settings = QSettings(os.path.join(os.environ["XDG_CONFIG_HOME"], "figs.ini"), QSettings.Format.IniFormat)
    w = MainWindow(loader=Recipe("app.genproc", "load_pipeline"), qsettings=settings, autosave_s=3600,
                   confirm_close=False, generate_in_process=False)
    w.resize(1280, 800)
    w.show()
    w.start_pipeline()
    run_loop(300, w.host.ready, lambda: w.host.pipeline is not None)
    doc, vp = w.doc, w.viewport
    w.open_demo(generate=False)
    doc.set_frames(n_frames=120)
    w.sample(3)
    run_loop(600, w.generator.allDone, lambda: len(doc.variants) == 3 and not w.generator.busy
             and all(doc.rt(v.uid).state == "ready" for v in doc.variants))
    uid = doc.current_uid
    before = doc.variant(uid).plan
    w.tabs.setCurrentWidget(w.keypose_panel)
    w.keypose_panel.set_key(1)
    run_loop(0.5)
    p = vp.ik_handle_positions()["hand_r"]
    up = vp.look_from(p + np.array([0.0, -0.3, 0.0]), (0.9, 0.3, 0.75), 2.9)
    ren = vp.plotter.renderer
    vp.begin_drag(*display_point(ren, p))
    vp.drag_to(*display_point(ren, p + 0.1 * up))
    vp.end_drag()
    run_loop(60, doc.takeChanged, lambda: not doc.runtime_model.key_pose_pending(uid))
    run_loop(1.0)
    grab_window(w, str(out / "studio_keypose.png"))
    after = doc.variant(uid).plan

    # ---- the keyframe before and after, off screen
    import pyvista as pv

    from toho_core.geometry.rotations import np_axis_angle_to_matrix
    body = doc.body
    betas = torch.tensor([doc.scene.human.betas], dtype=torch.float32)
    mesh = doc.object_mesh()
    pl = pv.Plotter(off_screen=True, window_size=(1400, 800), shape=(1, 2), border=False)
    faces = np.hstack([np.full((len(body.faces), 1), 3), np.asarray(body.faces)]).ravel()
    ofaces = np.hstack([np.full((len(mesh.faces), 1), 3), np.asarray(mesh.faces)]).ravel()
    ed = doc.key_pose_editor()
    wr0 = ed.handles(before, 1)["hand_r"]
    focal = wr0 + np.array([0.0, -0.3, 0.0])
    titles = ("final grasp keyframe as generated", "edited: right-hand handle 10 cm up, the mug carried")
    for col, (plan, title) in enumerate(((before, titles[0]), (after, titles[1]))):
        pl.subplot(0, col)
        pl.set_background("white")
        with torch.no_grad():
            o = body(betas, plan.grasp_pose[1:2], plan.grasp_transl[1:2])
        pl.add_mesh(pv.PolyData(o.vertices[0].numpy(), faces), color="#c4a080", smooth_shading=True)
        fp = np.asarray(plan.final_obj_pose, float)
        v = np.asarray(mesh.vertices) @ np_axis_angle_to_matrix(fp[3:]).T + fp[:3]
        pl.add_mesh(pv.PolyData(v, ofaces), color="#7fa7d9", smooth_shading=True)
        for name, pos in ed.handles(plan, 1).items():
            pl.add_mesh(pv.Sphere(radius=0.03, center=pos), color=IK_COLOURS[name])
        pl.add_mesh(pv.Sphere(radius=0.012, center=wr0), color="#303040")   # where the hand was
        pl.add_text(title, font_size=11, color="#303040")
        pl.camera.focal_point = focal.tolist()
        pl.camera.position = (focal + np.array([1.3, 0.25, 1.15]) * 1.9).tolist()
        pl.camera.up = (0, 1, 0)
    pl.screenshot(str(out / "keypose_edit.png"))
    pl.close()

    # ---- side by side, hand close-up for all
    w.set_side_by_side(True)
    w.side.set_focus("hand")
    doc.set_frame(doc.n_frames - 1)
    run_loop(1.5)
    grab_window(w, str(out / "studio_focus_hand.png"))
    w.side.set_focus("large")
    run_loop(1.0)
    grab_window(w, str(out / "studio_focus_large.png"))
    w.shutdown()
    print("wrote", [str(out / n) for n in ("studio_keypose.png", "keypose_edit.png", "studio_focus_hand.png",
                                           "studio_focus_large.png")])
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Close-ups of the right hand on the object at the grasp frame, for several variants and grasp
temperatures (one row per temperature): do variants grasp differently, and how?

    python tools/render_grasps.py --task drink --object mug --temperatures 0 0.5 --out docs/grasp_variety.png

Rendering is off-screen through pyvista; toho_core never imports pyvista.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from toho_core.pipeline import Pipeline
from toho_core.scene import Scene


def _poly(vertices: np.ndarray, faces: np.ndarray):
    import pyvista as pv
    return pv.PolyData(vertices, np.hstack([np.full((len(faces), 1), 3), faces]).astype(np.int64).ravel())


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="drink")
    ap.add_argument("--object", default="mug")
    ap.add_argument("--variants", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--temperatures", type=float, nargs="+", default=[0.0, 0.5])
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    import pyvista as pv
    pipe = Pipeline.load()
    scene = Scene(task=a.task)
    scene.object.source = a.object
    faces = np.asarray(pipe.body.faces)
    pl = pv.Plotter(shape=(len(a.temperatures), a.variants), window_size=(400 * a.variants, 400 * len(a.temperatures)),
                    off_screen=True)
    for r, temp in enumerate(a.temperatures):
        for c, inter in enumerate(pipe.generate(scene, a.variants, seed=a.seed, temperature=temp)):
            take = inter.render(with_contact=False)
            g = int(take.meta["grasp_frame"])
            with torch.no_grad():
                v = pipe.body(take.betas.reshape(1, -1).float(), take.pose[g:g + 1].float(),
                              take.transl[g:g + 1].float()).vertices[0].numpy()
            rot, t = take.obj_rot[g].double().numpy(), take.obj_transl[g].double().numpy()
            pl.subplot(r, c)
            pl.add_mesh(_poly(v, faces), color="tan", smooth_shading=True)
            pl.add_mesh(_poly(np.asarray(take.obj_mesh.vertices) @ rot.T + t, np.asarray(take.obj_mesh.faces)),
                        color="steelblue")
            pl.add_text(f"temperature {temp:g}, variant {c + 1}", font_size=10)
            pl.camera.focal_point = t
            pl.camera.position = t + np.array([0.35, 0.25, -0.35])
            pl.camera.up = (0, 1, 0)
    pl.screenshot(a.out)
    print(a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

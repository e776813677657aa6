"""Filmstrips of a generated approach (issue #14): side and front rows and a top view of the path.

    python tools/render_approach.py --layout 2 --task lift --object bottle --out docs/walk/layout2

Writes ``OUT_side.png`` (panels every ``--step`` frames from the start to the grasp, seen from the
walker's right), ``OUT_front.png`` (the same frames from in front) and ``OUT_top.png`` (the whole
approach from above: the body every ``--step`` frames as a fading trail, the table, the pelvis
path). The scene is one cell of the quality grid (``toho_core.evaluation.quality.LAYOUTS``),
generated with the bundled weights; ``toho_core`` never imports pyvista.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

from render_filmstrip import faces_pv
from render_quality import BODY_RGB, LEG_RGB, OBJECT_RGB, TABLE_RGB, render_take, take_object, take_vertices


def top_view(body, take, frames: list[int], table, out: Path, title: str) -> Path:
    import pyvista as pv

    from app.model.assets import table_meshes
    pl = pv.Plotter(off_screen=True, window_size=(900, 900))
    pl.set_background("white")
    verts = take_vertices(body, take, frames)
    fp = faces_pv(body.faces)
    for n, v in enumerate(verts):
        a = 0.25 + 0.75 * n / max(len(verts) - 1, 1)
        pl.add_mesh(pv.PolyData(v, fp), color=BODY_RGB, opacity=a, smooth_shading=True)
    g = take.meta["grasp_frame"]
    pl.add_mesh(pv.PolyData(take_object(take, min(g, take.n_frames - 1)), faces_pv(np.asarray(take.obj_mesh.faces))),
                color=OBJECT_RGB)
    if table is not None and table.enabled:
        for mesh, rgb in zip(table_meshes(tuple(table.centre), tuple(table.size), float(table.height)),
                             (TABLE_RGB, LEG_RGB)):
            pl.add_mesh(pv.PolyData(np.asarray(mesh.vertices), faces_pv(np.asarray(mesh.faces))), color=rgb,
                        opacity=0.7)
    b = take.betas.reshape(1, -1).float().expand(take.n_frames, -1)
    with torch.no_grad():
        pel = body.joints(b, take.pose.float(), take.transl.float())[:, 0].numpy()
    pel[:, 1] = 0.005
    pl.add_mesh(pv.lines_from_points(pel), color="red", line_width=3)
    c = pel[: g + 1].mean(0)
    span = float(np.ptp(pel[: g + 1, [0, 2]], axis=0).max()) + 2.0
    pl.camera_position = [(c[0], span * 1.6, c[2] + 1e-3), (c[0], 0, c[2]), (0, 0, 1)]
    pl.add_mesh(pv.Plane(center=(c[0], 0, c[2]), direction=(0, 1, 0), i_size=span + 2, j_size=span + 2),
                color=(0.9, 0.9, 0.9))
    pl.add_text(title, font_size=10, color="black")
    pl.screenshot(str(out))
    pl.close()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layout", type=int, default=0)
    ap.add_argument("--task", default="lift")
    ap.add_argument("--object", default="bottle")
    ap.add_argument("--seed", type=int, default=None, help="default: the layout index (as the probe)")
    ap.add_argument("--variant", type=int, default=0)
    ap.add_argument("--k", type=int, default=3)
    ap.add_argument("--step", type=int, default=6)
    ap.add_argument("--panels", type=int, default=12)
    ap.add_argument("--no-plant-feet", action="store_true")
    ap.add_argument("--no-clear-table", action="store_true", help="the INR's own arms (no lift over the top)")
    ap.add_argument("--reach", type=float, default=None, metavar="S",
                    help="only the last S seconds before the grasp (the reach), every --step frames")
    ap.add_argument("--start", type=float, nargs=3, metavar=("X", "Z", "HEADING_DEG"),
                    help="override the layout's start (e.g. 0 2.5 180: behind the table, facing it)")
    ap.add_argument("--weights", default=None)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    from toho_core.evaluation.quality import LAYOUTS, make_scene
    from toho_core.pipeline import Pipeline
    pipe = Pipeline.load(a.weights)
    lay = LAYOUTS[a.layout]
    scene = make_scene(a.task, a.object, lay)
    name = lay.name
    if a.start:
        import math
        scene.human.position = (a.start[0], a.start[1])
        scene.human.heading = math.radians(a.start[2])
        name = f"start ({a.start[0]:g}, {a.start[1]:g}) facing {a.start[2]:g} deg, {lay.table_h} m table"
    seed = a.layout if a.seed is None else a.seed
    inter = pipe.generate(scene, a.k, seed=seed)[a.variant]
    take = inter.render(plant_feet=not a.no_plant_feet, clear_table=not a.no_clear_table)
    g = int(take.meta["grasp_frame"])
    first = 0 if a.reach is None else max(0, g - int(round(a.reach * take.fps)))
    step = max(a.step, int(np.ceil((g - first) / a.panels)))
    frames = list(range(first, g + 1, step))[: a.panels]
    if frames[-1] != g:
        frames.append(g)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    feet = ("own legs" if a.no_plant_feet else "planted feet") + (", own arms" if a.no_clear_table else "")
    title = f"{name} | {a.task} {a.object} seed {seed} v{a.variant} | {feet}"
    size = (160 * len(frames), 430)
    render_take(pipe.body, take, frames, scene.table, out.with_name(out.name + "_side.png"), "side", title,
                size=size)
    render_take(pipe.body, take, frames, scene.table, out.with_name(out.name + "_front.png"), "front", title,
                size=size)
    top_view(pipe.body, take, list(range(0, g + 1, 10)), scene.table, out.with_name(out.name + "_top.png"), title)
    print(out, "frames", frames, "approach", inter.meta.get("approach"))
    return 0


if __name__ == "__main__":
    sys.exit(main())

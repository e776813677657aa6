"""Filmstrips of the worst takes of a quality run (docs/quality.md), rendered off-screen with pyvista.

    python tools/render_quality.py docs/quality.json --out docs/quality [--measures table,pops,...]

For each measure, the take with the worst figure in the JSON is generated again from its recorded
scene and seed (``toho eval quality`` writes both) with the bundled weights, and a row of frames
around its worst frame is drawn: body, object and the studio's table (top and legs, the geometry of
``app/model/assets.table_meshes``), seen from the side or, for hand measures, close up. Reuses the
body/object helpers of ``tools/render_filmstrip.py``; ``toho_core`` never imports pyvista.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

from render_filmstrip import faces_pv

from toho_core.geometry.rotations import rot6d_to_matrix

BODY_RGB, OBJECT_RGB, TABLE_RGB, LEG_RGB = (0.85, 0.66, 0.55), (0.25, 0.45, 0.85), (0.45, 0.32, 0.2), \
    (0.35, 0.25, 0.15)


def take_vertices(body, take, frames: list[int]) -> np.ndarray:
    """(F, V, 3) body vertices of a Take at ``frames``."""
    b = take.betas.reshape(1, -1).float().expand(len(frames), -1)
    with torch.no_grad():
        return body(b, take.pose[frames].float(), take.transl[frames].float()).vertices.numpy()


def take_object(take, f: int) -> np.ndarray:
    r = take.obj_rot[f].double().numpy()
    return np.asarray(take.obj_mesh.vertices) @ r.T + take.obj_transl[f].double().numpy()


def _camera(take, verts: np.ndarray, f: int, view: str, focus: np.ndarray | None):
    """Eye and focus for one panel: 'side' (from the body's right), 'front', 'hand' (close-up;
    'hand_left' from the left), 'profile' (the head and the object at it, from the right),
    'feet' (close-up of the feet against the floor), 'face' (the head and the object at it, from
    in front and to the right)."""
    r = rot6d_to_matrix(take.pose[f, 0].double()).numpy()
    fwd = r[:, 2] * np.array([1, 0, 1])
    fwd /= max(np.linalg.norm(fwd), 1e-9)
    right = np.cross(fwd, [0, 1, 0])
    if view == "feet":   # from the body's right, low, at the feet (the floor contact)
        low = verts[verts[:, 1] < 0.12]
        c = (low if len(low) else verts).mean(0)
        c[1] = 0.04
        return c + 0.95 * right + 0.1 * fwd + np.array([0, 0.12, 0]), c
    if view in ("hand", "hand_left"):   # close-up from the body's right (left) side, in front
        c = focus if focus is not None else take.obj_transl[f].double().numpy()
        side = right if view == "hand" else -right
        return c + 0.42 * side + 0.22 * np.array([0, 1, 0]) + 0.2 * fwd, c
    if view == "face":   # the head and what is held at it from in front and to the right
        c = focus if focus is not None else take.obj_transl[f].double().numpy()
        return c + 0.6 * fwd + 0.3 * right + np.array([0, 0.08, 0]), c
    if view == "profile":   # the head and what is held at it, level, from the body's right
        c = focus if focus is not None else take.obj_transl[f].double().numpy()
        return c + 0.8 * right + 0.05 * fwd + np.array([0, 0.04, 0]), c
    c = verts.mean(0)
    c[1] = 0.9
    if view == "front":
        return c + 2.6 * fwd + 0.3 * right + np.array([0, 0.5, 0]), c
    return c + 2.6 * right + 0.6 * fwd + np.array([0, 0.45, 0]), c


def render_take(body, take, frames: list[int], table=None, out: str | Path = "strip.png",
                view: str = "side", title: str = "", marks: dict | None = None,
                size: tuple[int, int] = (1800, 520), focus=None) -> Path:
    """A row of panels (one per frame). ``table``: a Scene's TableSpec (or None); ``marks``:
    frame -> text shown on that panel."""
    import pyvista as pv

    from app.model.assets import table_meshes
    pl = pv.Plotter(off_screen=True, shape=(1, len(frames)), window_size=size, border=False)
    verts = take_vertices(body, take, frames)
    fp = faces_pv(body.faces)
    of = faces_pv(np.asarray(take.obj_mesh.faces))
    tab = table_meshes(tuple(table.centre), tuple(table.size), float(table.height)) \
        if table is not None and table.enabled else None
    for col, (f, v) in enumerate(zip(frames, verts)):
        pl.subplot(0, col)
        pl.set_background("white")
        pl.add_mesh(pv.PolyData(v, fp), color=BODY_RGB, smooth_shading=True)
        pl.add_mesh(pv.PolyData(take_object(take, f), of), color=OBJECT_RGB, smooth_shading=True)
        if tab is not None:
            for mesh, rgb in zip(tab, (TABLE_RGB, LEG_RGB)):
                pl.add_mesh(pv.PolyData(np.asarray(mesh.vertices), faces_pv(np.asarray(mesh.faces))),
                            color=rgb)
        c = v.mean(0)
        pl.add_mesh(pv.Plane(center=(c[0], 0, c[2]), direction=(0, 1, 0), i_size=4, j_size=4),
                    color=(0.88, 0.88, 0.88))
        eye, foc = _camera(take, v, f, view, focus)
        pl.camera_position = [tuple(eye), tuple(foc), (0, 1, 0)]
        text = f"f{f}" + (f"  {marks[f]}" if marks and f in marks else "")
        pl.add_text((title + "\n" if col == 0 and title else "") + text, font_size=9, color="black")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    pl.screenshot(str(out))
    pl.close()
    return out


def around(frame: int, n_frames: int, n: int = 5, step: int = 3) -> list[int]:
    """``n`` frames centred on ``frame`` every ``step`` frames, inside the take."""
    start = min(max(0, frame - step * (n // 2)), max(0, n_frames - 1 - step * (n - 1)))
    return [min(n_frames - 1, start + step * i) for i in range(n)]


def regenerate(pipe, row: dict):
    """The take of a ``toho eval quality`` row, generated again from its scene and seed."""
    from toho_core.scene import Scene
    scene = Scene.from_dict(row["scene"])
    inters = pipe.generate(scene, row["k"], seed=row["seed"])
    return scene, inters[row["variant"]].render()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", help="the JSON of toho eval quality")
    ap.add_argument("--out", default=str(ROOT / "docs" / "quality"))
    ap.add_argument("--measures", help="comma-separated worst-take keys (default: all in the JSON)")
    args = ap.parse_args(argv)
    from toho_core.pipeline import Pipeline
    rep = json.loads(Path(args.report).read_text())
    pipe = Pipeline.load()
    rows = {r["id"]: r for r in rep["takes"]}
    wanted = args.measures.split(",") if args.measures else list(rep["summary"]["worst"])
    for key in wanted:
        w = rep["summary"]["worst"].get(key)
        if not w:
            continue
        row = rows[w["id"]]
        scene, take = regenerate(pipe, row)
        frame = int(w.get("frame") or 0)
        view = {"slip": "hand", "opposition": "hand", "penetration": "hand", "task": "front"}.get(key, "side")
        frames = around(frame, take.n_frames, 5, 2 if view == "hand" else 4)
        title = f"{key}: {row['task']} / {row['object']} [{w['id']}]  {w['label']}"
        p = render_take(pipe.body, take, frames, scene.table, Path(args.out) / f"worst_{key}.png",
                        view=view, title=title, marks={frame: "<- worst"})
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())

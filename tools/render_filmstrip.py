"""Render a 6-panel filmstrip (one synthesized sequence per task) of a GRAB-layout corpus.

Each panel overlays several frames of one sequence (walk, reach, grasp, task, end) with the object
at each of those frames and the table, seen from the side of the person at the table. Rendering is
off-screen through pyvista (EGL, no display needed); toho_core never imports pyvista.

    python tools/render_filmstrip.py CORPUS --out docs/synth_filmstrip.png [--smplx-dir DIR]
    python tools/render_filmstrip.py CORPUS --seq s3/mug_drink_27 --closeup --out /tmp/hand.png
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from toho_core.data.grab import grab_files, load_grab_sequence
from toho_core.geometry.rotations import rot6d_to_matrix
from toho_core.tasks import TASKS


def body_vertices(body, seq, frames: list[int]) -> np.ndarray:
    b = torch.as_tensor(seq.betas)[None].expand(len(frames), -1)
    with torch.no_grad():
        out = body(b, torch.as_tensor(seq.pose[frames]), torch.as_tensor(seq.transl[frames]))
    return out.vertices.numpy()


def object_world(seq, f: int) -> np.ndarray:
    r = rot6d_to_matrix(torch.as_tensor(seq.obj_rot6d[f], dtype=torch.float64)).numpy()
    return np.asarray(seq.obj_mesh.vertices) @ r.T + seq.obj_transl[f]


def pick_frames(seq, n: int = 5) -> list[int]:
    """Start, mid-walk, the grasp, mid-task and the end."""
    g, t = seq.grasp_frame, seq.n_frames - 1
    return [0, int(0.4 * g), g, int(0.5 * (g + t)), t][:n]


def faces_pv(faces: np.ndarray) -> np.ndarray:
    return np.hstack([np.full((len(faces), 1), 3), faces]).astype(np.int64).ravel()


def table_mesh(seq):
    import pyvista as pv
    if not seq.table:
        return None
    h = float(seq.table["height"])
    w, d = seq.table["size"]
    c = np.asarray(seq.table["centre"], float)
    box = pv.Cube(center=(0, h - 0.015, 0), x_length=w, y_length=0.03, z_length=d)
    yaw = float(seq.table.get("yaw", 0.0))
    box.rotate_y(np.rad2deg(yaw), point=(0, 0, 0), inplace=True)
    box.translate(c, inplace=True)
    return box


def render_panel(pl, body, seq, frames, closeup: bool = False) -> None:
    import pyvista as pv
    colours = [(0.55, 0.65, 0.85), (0.5, 0.7, 0.75), (0.85, 0.6, 0.45), (0.9, 0.55, 0.35),
               (0.85, 0.45, 0.3), (0.75, 0.35, 0.3)]
    verts = body_vertices(body, seq, frames)
    fp = faces_pv(body.faces)
    for k, (f, v) in enumerate(zip(frames, verts)):
        op = 0.35 + 0.65 * (k + 1) / len(frames)
        pl.add_mesh(pv.PolyData(v, fp), color=colours[k % len(colours)], opacity=op,
                    smooth_shading=True)
        ov = object_world(seq, f)
        pl.add_mesh(pv.PolyData(ov, faces_pv(np.asarray(seq.obj_mesh.faces))), color=(0.95, 0.85, 0.2),
                    opacity=op, smooth_shading=True)
    t = table_mesh(seq)
    if t is not None:
        pl.add_mesh(t, color=(0.6, 0.45, 0.3), opacity=0.8)
    floor = pv.Plane(center=(float(seq.transl[:, 0].mean()), 0, float(seq.transl[:, 2].mean())),
                     direction=(0, 1, 0), i_size=6, j_size=6)
    pl.add_mesh(floor, color=(0.9, 0.9, 0.9))
    # camera: from the person's right side at the table, a little above
    r = rot6d_to_matrix(torch.as_tensor(seq.pose[-1, 0], dtype=torch.float64)).numpy()
    fwd = r[:, 2] * np.array([1, 0, 1])
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0, 1, 0])
    if closeup:
        focus = seq.obj_transl[seq.grasp_frame].astype(float)
        eye = focus + 0.45 * right + 0.25 * np.array([0, 1, 0]) - 0.25 * fwd
    else:
        allv = np.concatenate([verts.reshape(-1, 3)])
        focus = 0.5 * (allv.min(0) + allv.max(0))
        focus[1] = 0.9
        span = float(np.ptp(allv[:, [0, 2]], axis=0).max())
        eye = focus + (1.6 + 1.1 * span) * right + np.array([0, 0.9, 0]) - 0.3 * fwd
    pl.camera_position = [tuple(eye), tuple(focus), (0, 1, 0)]
    pl.add_text(f"{seq.task}: {seq.object_name}", font_size=11, color="black")


def render_row(pl, row: int, body, seq, frames: list[int], label: bool = True) -> None:
    """One sequence as a row of panels (one frame each), seen from the person's front-right."""
    import pyvista as pv
    verts = body_vertices(body, seq, frames)
    fp = faces_pv(body.faces)
    r = rot6d_to_matrix(torch.as_tensor(seq.pose[-1, 0], dtype=torch.float64)).numpy()
    fwd = r[:, 2] * np.array([1, 0, 1])
    fwd /= np.linalg.norm(fwd)
    right = -np.cross([0, 1, 0], fwd)  # body's right (-X at yaw 0)
    right = -right if right @ (r[:, 0]) > 0 else right
    table = table_mesh(seq)
    names = {0: "start", 1: "walk"}
    for col, (f, v) in enumerate(zip(frames, verts)):
        pl.subplot(row, col)
        pl.set_background("white")
        pl.add_mesh(pv.PolyData(v, fp), color=(0.85, 0.62, 0.5), smooth_shading=True)
        ov = object_world(seq, f)
        pl.add_mesh(pv.PolyData(ov, faces_pv(np.asarray(seq.obj_mesh.faces))), color=(0.95, 0.8, 0.1),
                    smooth_shading=True)
        if table is not None:
            pl.add_mesh(table, color=(0.55, 0.42, 0.3))
        c = v.mean(0)
        floor = pv.Plane(center=(c[0], 0, c[2]), direction=(0, 1, 0), i_size=4, j_size=4)
        pl.add_mesh(floor, color=(0.88, 0.88, 0.88))
        focus = np.array([c[0], 1.0, c[2]]) + 0.25 * fwd
        eye = focus + 2.3 * right + 1.2 * fwd + np.array([0, 0.35, 0])
        pl.camera_position = [tuple(eye), tuple(focus), (0, 1, 0)]
        tag = names.get(col, "grasp" if f == seq.grasp_frame else ("end" if f == seq.n_frames - 1 else "task"))
        txt = f"{seq.task}: {seq.object_name}  [{tag} f{f}]" if (label and col == 0) else f"[{tag} f{f}]"
        pl.add_text(txt, font_size=9, color="black")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus")
    ap.add_argument("--out", default=str(ROOT / "docs" / "synth_filmstrip.png"))
    ap.add_argument("--smplx-dir")
    ap.add_argument("--fixture-body", action="store_true")
    ap.add_argument("--seq", help="render only this sequence (subject/stem)")
    ap.add_argument("--closeup", action="store_true", help="close-up of the hand at the grasp")
    ap.add_argument("--frames", help="comma-separated frames (with --seq)")
    ap.add_argument("--size", default="2000,2400")
    ap.add_argument("--objects", nargs="*", help="prefer sequences with these objects")
    args = ap.parse_args(argv)
    import pyvista as pv

    from toho_core.body import BodyModel, make_fixture_body
    body = BodyModel(make_fixture_body()) if args.fixture_body else BodyModel.load(args.smplx_dir)
    files = grab_files(args.corpus)
    w, h = (int(x) for x in args.size.split(","))
    if args.seq:
        f = next(p for p in files if f"{p.parent.name}/{p.stem}" == args.seq)
        seq = load_grab_sequence(f, body)
        frames = [int(x) for x in args.frames.split(",")] if args.frames else (
            [seq.grasp_frame] if args.closeup else pick_frames(seq))
        if args.closeup:
            pl = pv.Plotter(off_screen=True, window_size=(w, h))
            pl.set_background("white")
            render_panel(pl, body, seq, frames, args.closeup)
        else:
            pl = pv.Plotter(off_screen=True, shape=(1, len(frames)), window_size=(w, h), border=False)
            render_row(pl, 0, body, seq, frames)
        pl.screenshot(args.out)
        print(args.out)
        return 0
    chosen = {}
    for f in files:
        task = f.stem.split("_")[1]
        if task in TASKS and task not in chosen and (args.objects is None or f.stem.split("_")[0] in args.objects):
            chosen[task] = f
    n_cols = 5
    pl = pv.Plotter(off_screen=True, shape=(len(TASKS), n_cols), window_size=(w, h), border=False)
    for i, task in enumerate(TASKS):
        if task not in chosen:
            continue
        seq = load_grab_sequence(chosen[task], body)
        render_row(pl, i, body, seq, pick_frames(seq, n_cols)[:n_cols])
    pl.screenshot(args.out)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

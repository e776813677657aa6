"""Off-screen screenshots of a body (pyvista via EGL, no display needed). Tools only: the core never
imports pyvista.

``python tools/render_body.py [--body NPZ] [--pose rest|action] --out PNG [--view front|side|...]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from toho_core.body import JOINT_NAMES, BodyModel, load_body_npz
from toho_core.body.data import load_default_body
from toho_core.geometry.rotations import axis_angle_to_rot6d

J = {n: i for i, n in enumerate(JOINT_NAMES)}
VIEWS = {  # camera direction (from target to camera), view-up
    "front": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)), "back": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    "side": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)), "three_quarter": ((0.7, 0.25, 1.0), (0.0, 1.0, 0.0)),
    "top": ((0.0, 1.0, 0.001), (0.0, 0.0, -1.0)),
}


def action_pose() -> torch.Tensor:
    """(1,55,6) a walking step, the right hand reaching forward, fingers of both hands curled.

    Axis-angle per joint in SMPL-X's parent-relative convention (+X left, +Y up, +Z forward).
    """
    aa = torch.zeros(55, 3)
    aa[J["left_hip"]] = torch.tensor([-0.55, 0.0, 0.0])     # left thigh forward
    aa[J["left_knee"]] = torch.tensor([0.35, 0.0, 0.0])     # knee bends (shin back)
    aa[J["right_hip"]] = torch.tensor([0.35, 0.0, 0.0])     # right thigh back
    aa[J["right_knee"]] = torch.tensor([0.6, 0.0, 0.0])
    aa[J["right_ankle"]] = torch.tensor([0.3, 0.0, 0.0])      # push-off: toes down
    aa[J["spine2"]] = torch.tensor([0.1, -0.15, 0.0])       # lean and turn a little
    aa[J["left_shoulder"]] = torch.tensor([0.0, 0.0, -1.2])  # left arm down by the side
    aa[J["left_elbow"]] = torch.tensor([0.0, -0.4, 0.0])
    aa[J["right_shoulder"]] = torch.tensor([0.0, 1.2, 0.35])  # right arm swings forward, a bit down
    aa[J["right_elbow"]] = torch.tensor([0.0, 0.5, 0.0])     # elbow bends forward
    aa[J["right_wrist"]] = torch.tensor([0.0, 0.0, 0.3])
    aa[J["head"]] = torch.tensor([0.2, -0.2, 0.0])          # looks down at the reach
    for side, s in (("left", 1.0), ("right", -1.0)):
        for f, curl in (("index", 0.6), ("middle", 0.8), ("ring", 0.9), ("pinky", 1.0)):
            for i in (1, 2, 3):  # flex about Z: fingertips (along +-X) go down, to the palm side
                aa[J[f"{side}_{f}{i}"]] = torch.tensor([0.0, 0.0, -s * curl])
        thumb_axis = torch.tensor([0.86, 0.0, -0.51 * s])  # thumb (forward-out) x down
        aa[J[f"{side}_thumb2"]] = 0.4 * thumb_axis
        aa[J[f"{side}_thumb3"]] = 0.5 * thumb_axis
    return axis_angle_to_rot6d(aa)[None]


def render(body: BodyModel, pose: torch.Tensor, out: Path, view: str = "front",
           markers: bool = True, size: tuple[int, int] = (900, 1100), title: str = "",
           focus: str | None = None, extent: float | None = None) -> None:
    """Render the posed body (smooth shading) with its markers as small spheres to a PNG.

    ``focus`` (a joint name) and ``extent`` (m) zoom in, e.g. on a hand to check the fingers."""
    import pyvista as pv
    with torch.no_grad():
        o = body(torch.zeros(1, 10), pose, torch.zeros(1, 3))
    v = o.vertices[0].numpy()
    faces = np.hstack([np.full((len(body.faces), 1), 3), body.faces]).astype(np.int64)
    mesh = pv.PolyData(v, faces.ravel())
    pl = pv.Plotter(off_screen=True, window_size=list(size))
    pl.set_background("white")
    pl.add_mesh(mesh, color=(0.80, 0.70, 0.62), smooth_shading=True, specular=0.2)
    if markers:
        pts = pv.PolyData(o.markers[0].numpy())
        r = 0.008 if not focus else 0.003
        pl.add_mesh(pts.glyph(geom=pv.Sphere(radius=r), scale=False, orient=False),
                    color=(0.1, 0.35, 0.9))
    centre = o.joints[0, J[focus]].numpy() if focus else v.min(0) * 0.5 + v.max(0) * 0.5
    extent = extent or float(np.ptp(v, 0).max())
    d, up = VIEWS[view]
    pl.camera.focal_point = centre
    pl.camera.position = centre + np.asarray(d) / np.linalg.norm(d) * extent * 2.6
    pl.camera.up = up
    pl.camera.view_angle = 30.0
    if title:
        pl.add_text(title, font_size=10, color="black")
    out.parent.mkdir(parents=True, exist_ok=True)
    pl.screenshot(str(out))
    pl.close()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="render a body off-screen")
    ap.add_argument("--body", type=Path, default=None, help="body npz (default: the bundled body)")
    ap.add_argument("--pose", choices=("rest", "action"), default="rest")
    ap.add_argument("--view", choices=tuple(VIEWS), default="front")
    ap.add_argument("--no-markers", action="store_true")
    ap.add_argument("--focus", default=None, help="joint name to zoom on")
    ap.add_argument("--extent", type=float, default=None, help="size of the view (m) with --focus")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    torch.set_num_threads(2)
    body = BodyModel(load_body_npz(a.body) if a.body else load_default_body())
    pose = action_pose() if a.pose == "action" else axis_angle_to_rot6d(torch.zeros(1, 55, 3))
    render(body, pose, a.out, a.view, markers=not a.no_markers, focus=a.focus, extent=a.extent)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

"""PNGs of the shipped start-pose library (issue #18 item 2): each pose from the front and the side.

    python tools/render_start_poses.py --out docs/start_poses

Writes ``OUT_<name>.png`` per pose (front and side panels) and prints each pose's anatomy verdict
(quality/anatomy.py) and the height of each sole above the floor. ``toho_core`` never imports pyvista.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
import trimesh

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

from render_quality import render_take


def pose_take(body, name: str):
    """A two-frame Take of library pose ``name`` at the origin facing +Z."""
    from toho_core.body.pose_library import library_pose
    from toho_core.motion.take import Take
    betas = torch.zeros(10)
    pose, y = library_pose(name, body, betas)
    j0 = body.rest_joints(betas[None])[0, 0]
    transl = torch.tensor([-float(j0[0]), y, -float(j0[2])])
    return Take(name=name, fps=30.0, betas=betas, pose=pose.expand(2, 55, 6).clone(),
                transl=transl.expand(2, 3).clone(), obj_transl=torch.tensor([[0.0, -5.0, 0.0]] * 2),
                obj_rot=torch.eye(3).expand(2, 3, 3).clone(),
                obj_mesh=trimesh.creation.box(extents=(0.01, 0.01, 0.01)), meta={"grasp_frame": 2})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    from toho_core.body import BodyModel
    from toho_core.body.pose_library import POSE_NAMES
    from toho_core.quality.anatomy import anatomy
    from toho_core.quality.kinematics import take_kinematics
    body = BodyModel.load()
    out = Path(a.out)
    for name in POSE_NAMES:
        take = pose_take(body, name)
        k = take_kinematics(take, body)
        res = anatomy(k, body.rest_joints(take.betas[None])[0].double().numpy())
        print(name, "anatomy pass", res["pass"], res["worst_joint"], list(res["worst"].items())[:2])
        for view in ("front", "side"):
            render_take(body, take, [0], None, out.with_name(f"{out.name}_{name}_{view}.png"), view,
                        name, size=(480, 720))
    return 0


if __name__ == "__main__":
    sys.exit(main())

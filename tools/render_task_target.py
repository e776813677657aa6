"""Close-ups of takes with the task targets off and on (docs/task_target.md), off-screen with pyvista.

    python tools/render_task_target.py --scenes 31,32,8 --out docs/task_target

For each quality-grid scene (``evaluation.quality.grid()`` index) the first variant (seed = the
index, as ``toho eval quality`` makes it) is generated twice with the bundled weights, with
``Pipeline.task_targets`` off and on, and one row per take is drawn at the same frames (drink and
inspect: the head in profile from the body's right; pass: from the front): the second half of the
manipulation, ending on its last frame (the final keyframe, where the target acts), the camera
between the object and the mouth at that frame.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))
os.environ.setdefault("XDG_CACHE_HOME", str(ROOT / ".cache"))

from render_quality import render_take


def _focus(body, take, f: int, view: str):
    """Between the object and the mouth in a profile (both in the picture), else the object."""
    obj = take.obj_transl[f].double().numpy()
    if view not in ("profile", "face"):
        return obj
    m = body.markers(take.betas.reshape(1, -1).float(), take.pose[f:f + 1].float(), take.transl[f:f + 1].float())
    mouth = m[0, [body.marker_index[f"MTH{i}"] for i in range(1, 9)]].mean(0).double().numpy()
    return 0.5 * (obj + mouth)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="31,32,8", help="quality-grid scene indices")
    ap.add_argument("--out", default="docs/task_target")
    ap.add_argument("--variant", type=int, default=0, help="which variant (seeds n .. n+variant)")
    ap.add_argument("--only", choices=("off", "on"), help="one of the two takes")
    ap.add_argument("--view", help="another view than the task's (render_quality.py: face, hand, ...)")
    a = ap.parse_args(argv)
    from toho_core.evaluation.quality import grid, make_scene
    from toho_core.pipeline import Pipeline
    pipe = Pipeline.load(None)
    out = Path(a.out)
    for n in (int(x) for x in a.scenes.split(",")):
        scene = make_scene(*grid()[n])
        for on in (False, True):
            if a.only and a.only != ("on" if on else "off"):
                continue
            pipe.task_targets = on
            take = pipe.generate(scene, a.variant + 1, seed=n)[a.variant].render()
            manip = take.meta["manipulation"].nonzero()[:, 0]
            g, e = int(manip[0]), int(manip[-1])
            frames = sorted({g + (e - g) // 2, g + 3 * (e - g) // 4, e - 8, e - 3, e})
            what = f"targets {'on' if on else 'off'}: {scene.task} {scene.object.source}, s{n:03d}v{a.variant}"
            view = a.view or {"pass": "front", "drink": "profile", "inspect": "profile"}.get(scene.task, "hand")
            name = f"{'on' if on else 'off'}_{n}v{a.variant}{'_' + a.view if a.view else ''}.png"
            render_take(pipe.body, take, frames, scene.table, out / name,
                        view=view, title=what, focus=_focus(pipe.body, take, e, view), size=(1500, 380))
            print(n, what)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

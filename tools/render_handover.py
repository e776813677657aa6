"""Filmstrips of offhand takes around the handover (docs/handover.md), off-screen with pyvista.

    python tools/render_handover.py --scenes 18,21,24 --out docs/handover [--tag new]

For each quality-grid scene (``evaluation.quality.grid()`` index; offhand ones) the first variant
(seed = the index, as ``toho eval quality`` makes it) is generated with the bundled weights and
two rows are drawn at the same frames: the body from the front, and the hands close up on the
object from the body's left (where the left hand comes in). The frames run from the left hand's
reach to the last frame, centred on the frame the left hand takes the object
(``take.meta['left_holds']``); a take without a handover (code from before it, or one whose
keyframe has no left-hand contact) is centred 12 frames before its end.
``TOHO_ROOT`` renders with another checkout's code and weights (the before pictures).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(os.environ.get("TOHO_ROOT") or Path(__file__).resolve().parent.parent)
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))   # that checkout's render_quality (it puts its root first)

from render_quality import render_take


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="18,21,24", help="quality-grid scene indices (offhand ones)")
    ap.add_argument("--out", default="docs/handover")
    ap.add_argument("--tag", default="new", help="file name prefix (new / old)")
    a = ap.parse_args(argv)
    from toho_core.evaluation.quality import grid, make_scene
    from toho_core.pipeline import Pipeline
    pipe = Pipeline.load(None)
    out = Path(a.out)
    for n in (int(x) for x in a.scenes.split(",")):
        scene = make_scene(*grid()[n])
        take = pipe.generate(scene, 1, seed=n)[0].render()
        t, g = take.n_frames, int(take.meta["grasp_frame"])
        left = take.meta.get("left_holds")
        handed = left is not None and bool(left.any())
        h = int(left.float().argmax()) if handed else t - 12
        frames = sorted({max(g, h - 18), max(g, h - 6), h, min(t - 1, h + 12), t - 1})
        what = f"{a.tag}: {scene.task} {scene.object.source}, " + \
            (f"left hand holds from f{h}" if handed else "no handover")
        render_take(pipe.body, take, frames, scene.table, out / f"{a.tag}_{n}_front.png", view="front",
                    title=what, size=(1500, 450))
        render_take(pipe.body, take, frames, scene.table, out / f"{a.tag}_{n}_hands.png", view="hand_left",
                    title=what, focus=take.obj_transl[h].double().numpy(), size=(1500, 380))
        print(n, what)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Close-ups of the hand on objects with the hand placement off (the default) and on
(docs/goalnet_height.md), off-screen with pyvista.

    python tools/render_placement.py --objects mug:drink,bottle:drink,hammer:lift --out docs/placement

For each ``object:task`` the default scene (``Scene(task=...)``, that object) is generated once
with ``Pipeline.place_hand`` off and once on (the way-in clean-up at its default, on; variant seed
0, the default grasp temperature), and drawn from the body's right at the hand: 10 frames before the
grasp, the grasp, and the middle and end of the task; the two rows go in one PNG
(``<out>/<object>_<task>.png``, top: off, bottom: on).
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", default="mug:drink,bottle:drink,glass:drink,wineglass:drink,hammer:lift,box:lift")
    ap.add_argument("--out", default="docs/placement")
    ap.add_argument("--view", default="hand")
    a = ap.parse_args(argv)
    from PIL import Image

    from toho_core.pipeline import Pipeline
    from toho_core.scene import Scene
    pipe = Pipeline.load(None)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    for item in a.objects.split(","):
        obj, task = item.split(":")
        scene = Scene(task=task)
        scene.object.source = obj
        rows = []
        for on in (False, True):
            pipe.place_hand = on
            take = pipe.generate(scene, 1, seed=0)[0].render()
            g, n = int(take.meta["grasp_frame"]), take.n_frames
            frames = [max(0, g - 10), g, g + (n - 1 - g) // 2, n - 1]
            title = f"{obj}, {task}: hand placement {'on' if on else 'off (default)'}"
            rows.append(render_take(pipe.body, take, frames, table=scene.table, view=a.view, title=title,
                                    out=out / f"_{obj}_{task}_{int(on)}.png", size=(1400, 350)))
        ims = [Image.open(p) for p in rows]
        sheet = Image.new("RGB", (max(i.width for i in ims), sum(i.height for i in ims)), "white")
        y = 0
        for im, p in zip(ims, rows):
            sheet.paste(im, (0, y))
            y += im.height
            p.unlink()
        sheet.save(out / f"{obj}_{task}.png")
        print(out / f"{obj}_{task}.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

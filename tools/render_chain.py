"""Filmstrips of a chained take (issue #18): ``toho chain``'s joined animation, side view and top view.

Writes ``OUT_side1.png`` and ``OUT_side2.png`` (panels spread over the whole chain, each labelled
with its take; the frames either side of each join are always among them) and ``OUT_top.png``
(the body every 12 frames from above, the table, the object). ``toho_core`` never imports pyvista.

    python tools/render_chain.py chain.json --out docs/start_pose/chain --panels 12
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

from render_approach import top_view
from render_quality import render_take


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("--out", required=True)
    ap.add_argument("--panels", type=int, default=14)
    a = ap.parse_args(argv)
    from toho_core.chain import ChainSpec, join_report, run_chain
    from toho_core.pipeline import Pipeline
    pipe = Pipeline.load()
    spec = ChainSpec.from_dict(json.loads(Path(a.spec).read_text()))
    res = run_chain(pipe, spec)
    take = res.joined
    n = take.n_frames
    frames = sorted(set(np.linspace(0, n - 1, a.panels).round().astype(int).tolist())
                    | {f - 1 for f in res.joins} | set(res.joins))
    starts = [0, *res.joins]
    marks = {}
    for f in frames:
        k = max(i for i, s in enumerate(starts) if s <= f)
        marks[f] = res.takes[k].name + (" (join)" if f in res.joins else "")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    feet = "planted feet" if spec.plant_feet else "own legs"
    rep = join_report(res, pipe.body)
    title = f"chain: {' > '.join(t.name for t in res.takes)} | {feet} | pops {rep['pops']}"
    # the take is long: the side camera of each panel follows the body
    half = (len(frames) + 1) // 2
    for row, part in enumerate((frames[:half], frames[half:])):
        render_take(pipe.body, take, part, spec.scene.table, out.with_name(f"{out.name}_side{row + 1}.png"),
                    "side", title if row == 0 else "", marks=marks, size=(230 * len(part), 520))
    take.meta["grasp_frame"] = n - 1
    top_view(pipe.body, take, list(range(0, n, 12)), spec.scene.table, out.with_name(out.name + "_top.png"),
             title)
    print(out, "frames", frames, "joins", res.joins, json.dumps(rep["joins"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())

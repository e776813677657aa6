"""The corpus figures behind the data-derived quality thresholds (toho_core/quality/smoothness.py).

    toho data synth --n 300 --seed 0 --out CORPUS
    python tools/quality_thresholds.py CORPUS [--json FILE]

Prints, per joint group of ``smoothness.GROUPS``, the 50th/99th/99.9th percentile and the maximum of
the joint accelerations (second differences of world joint positions * fps^2) over every frame of
every sequence, the threshold rule's result (1.5 x p99.9, rounded up to 5 m/s^2), and the largest
values with their sequence and frame (the corpus's own snaps).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from toho_core.body import BodyModel
from toho_core.body.skeleton import JOINT_NAMES
from toho_core.data.grab import grab_files, load_grab_sequence
from toho_core.quality.smoothness import GROUPS, accelerations

MARGIN = 1.5


def corpus_accelerations(folder: str, body) -> tuple[np.ndarray, list]:
    """(frames, 55) accelerations of every sequence, and (acc, sequence, frame, joint) per sequence max."""
    acc, peaks = [], []
    for f in grab_files(folder):
        seq = load_grab_sequence(f, body, with_mesh=False)
        b = torch.as_tensor(seq.betas)[None].expand(seq.n_frames, -1)
        with torch.no_grad():
            j = body.joints(b, torch.as_tensor(seq.pose), torch.as_tensor(seq.transl)).double().numpy()
        a, _ = accelerations(j, seq.fps)
        acc.append(a)
        t, jj = np.unravel_index(int(a.argmax()), a.shape)
        peaks.append((float(a.max()), f"{f.parent.name}/{f.stem}", int(t + 1), JOINT_NAMES[jj]))
    return np.concatenate(acc), sorted(peaks, reverse=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    torch.set_num_threads(2)
    acc, peaks = corpus_accelerations(args.corpus, BodyModel.load())
    rows = {}
    for group, joints in GROUPS.items():
        x = acc[:, list(joints)]
        p999 = float(np.percentile(x, 99.9))
        rows[group] = {"p50": round(float(np.percentile(x, 50)), 2),
                       "p99": round(float(np.percentile(x, 99)), 2),
                       "p99.9": round(p999, 2), "max": round(float(x.max()), 1),
                       "threshold": 5.0 * math.ceil(MARGIN * p999 / 5.0)}
        print(f"{group:6s} " + "  ".join(f"{k} {v}" for k, v in rows[group].items()))
    print("largest per sequence:")
    for p in peaks[:10]:
        print(f"  {p[0]:7.1f} m/s^2  {p[1]} frame {p[2]} {p[3]}")
    res = {"corpus": args.corpus, "frames": int(len(acc)), "sequences": len(peaks), "groups": rows,
           "largest": [{"acc_ms2": round(a, 1), "sequence": s, "frame": f, "joint": j}
                       for a, s, f, j in peaks[:10]]}
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

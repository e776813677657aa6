"""Why the goal net's hand sits too high on a low object (docs/goalnet_height.md), measured.

    python tools/goalnet_height.py --data CORPUS [--weights assets/weights/goalnet.pt] [--scenes 28,29,31,33,34]

1. On the corpus's own grasp rows (every sequence, keyframe 0: the grasp at the object's start):
   the right hand's height (mean of the 99 offset vertices) against the object's, the corpus's
   and the net's at the mean latent (z = 0) and at the encoder's posterior mean, binned by the
   object's height; the slope of the net's hand height on the object's (the corpus's is ~1);
   the correlation of each latent dimension's posterior mean with the object's height.
2. On quality-grid scenes (``evaluation.quality.grid()`` index): the raw hand's height over the
   object's centre at z = 0, the same with one part of the condition (betas, BPS, object
   translation, rotation, task) taken from the nearest corpus row of the same class, and where the
   net's own offsets head puts the hand (``optim.reach.placement_move``).

Prints JSON. Needs a corpus (``toho data synth --n 200 --seed 0 --out CORPUS``: ~4 min).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("XDG_CACHE_HOME", str(ROOT / ".cache"))

import numpy as np
import torch

BINS = ((0.5, 0.75), (0.75, 0.85), (0.85, 0.95), (0.95, 1.05), (1.05, 1.3))


def _hand(body, net, betas, pose, transl):
    return body.vertices_at(net.rhand_ids, betas.float(), pose.float(), transl.float()).mean(1)   # (B, 3)


def corpus_part(body, net, data: str) -> dict:
    from toho_core.train.goalnet import GRASP_KEYS
    from toho_core.train.sampler import open_dataset, stack_rows
    ds = open_dataset("GraspDataset", data, body, "none", "train")
    rows = stack_rows(ds, GRASP_KEYS)
    first = torch.tensor([int(ds[i]["keyframe"]) == 0 for i in range(len(ds))])
    rows = {k: v[first] for k, v in rows.items()}
    cond = net.condition(rows["betas"], rows["bps"], rows["obj_t"], rows["obj_r"], rows["task"])
    mu, _ = net.encode(net.encoder_input(rows), cond)
    oy = rows["obj_t"][:, 1].float()
    gt = _hand(body, net, rows["betas"], rows["pose"], rows["transl"])
    at = {}
    for name, z in (("mean latent", torch.zeros_like(mu)), ("posterior mean", mu)):
        g = net.decode(cond, z)
        at[name] = _hand(body, net, rows["betas"], g.pose, g.transl)
    quant = np.quantile(oy.numpy(), [0, .05, .5, .95, 1]).round(3).tolist()
    out: dict = {"rows": int(len(oy)), "object_height_quantiles_m": quant, "bins": []}
    for lo, hi in BINS:
        s = (oy >= lo) & (oy < hi)
        if int(s.sum()) == 0:
            continue
        row = {"object_y_m": [lo, hi], "n": int(s.sum()),
               "corpus_hand_over_centre_m": round(float((gt - rows["obj_t"])[s, 1].mean()), 4)}
        for name, h in at.items():
            row[f"net_{name.replace(' ', '_')}_m"] = round(float((h - rows["obj_t"])[s, 1].mean()), 4)
        out["bins"].append(row)
    def slope(h):
        return round(float(np.polyfit(oy.numpy(), h[:, 1].numpy(), 1)[0]), 3)
    out["slope_hand_on_object_height"] = {"corpus": slope(gt), **{n: slope(h) for n, h in at.items()}}
    out["latent_corr_with_object_height"] = [round(float(np.corrcoef(mu[:, d].numpy(), oy.numpy())[0, 1]), 2)
                                             for d in range(mu.shape[1])]
    out["_rows"] = rows
    return out


def scene_part(pipe, rows: dict, scenes: list[int]) -> list[dict]:
    from toho_core.evaluation.quality import grid, make_scene
    from toho_core.geometry.rotations import matrix_to_rot6d
    from toho_core.models.goalnet import object_bps
    from toho_core.optim.grasp import RefineConfig
    from toho_core.optim.reach import placement_move
    body, net = pipe.body, pipe.goalnet
    sd = net.cond_norm.std[10:10 + 1024]

    def over_centre(c: dict) -> tuple[float, object, object]:
        g, _ = net.generate(c["betas"], c["bps"], c["ot"], c["orr"], c["task"], z=torch.zeros(1, net.cfg.latent))
        h = body.vertices_at(net.rhand_ids, c["betas"].float(), g.pose, g.transl)
        return float((h.mean(1) - c["ot"])[0, 1]), g, h

    out = []
    g_all = grid()
    for idx in scenes:
        task, obj, lay = g_all[idx]
        (_, mesh, gobj), frame, (taskv, betas, t0_s, r0_s, _, _) = pipe._scene_inputs(make_scene(task, obj, lay))
        base = {"betas": betas[None], "bps": object_bps(gobj.bps_surface, r0_s[None]), "ot": t0_s[None],
                "orr": matrix_to_rot6d(r0_s[None]), "task": taskv[None]}
        y0, g, h = over_centre(base)
        cfg = RefineConfig()
        w = torch.exp(-cfg.offset_decay * g.rhand_offsets.norm(dim=-1))
        move = placement_move(h, g.rhand_offsets, w / w.sum(-1, keepdim=True), gobj.sdf, r0_s[None], t0_s[None])
        rec = {"scene": idx, "task": task, "object": obj, "layout": lay.name,
               "object_centre_y_m": round(float(t0_s[1]), 3),
               "object_half_height_m": round(float(mesh.extents[1]) / 2, 4),
               "raw_hand_over_centre_m": round(y0, 4),
               "offsets_head_hand_over_centre_m": round(y0 + float(move[0, 1]), 4), "swapped_from_corpus": {}}
        same = [i for i, n in enumerate(rows["obj_name"]) if n == obj]
        if same:
            d = ((rows["bps"][same].float() - base["bps"]) / sd).pow(2).mean(-1).sqrt()
            j = same[int(d.argmin())]
            one = {k: rows[k][j:j + 1] for k in ("betas", "bps", "obj_t", "obj_r", "task")}
            corp = {"betas": one["betas"].float(), "bps": one["bps"].float(), "ot": one["obj_t"].float(),
                    "orr": one["obj_r"].float(), "task": torch.nn.functional.one_hot(one["task"].long(), 6).float()}
            for k in base:
                rec["swapped_from_corpus"][k] = round(over_centre({**base, k: corp[k]})[0], 4)
            rec["swapped_from_corpus"]["row_object_centre_y_m"] = round(float(rows["obj_t"][j, 1]), 3)
        out.append(rec)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="a corpus folder (toho data synth)")
    ap.add_argument("--weights", default=None, help="a weights folder (default: the bundled weights)")
    ap.add_argument("--scenes", default="28,29,31,33,34", help="quality-grid scene indices")
    a = ap.parse_args(argv)
    from toho_core.pipeline import Pipeline
    torch.set_grad_enabled(False)
    pipe = Pipeline.load(a.weights)
    corpus = corpus_part(pipe.body, pipe.goalnet, a.data)
    rows = corpus.pop("_rows")
    from toho_core.train.sampler import open_dataset
    ds = open_dataset("GraspDataset", a.data, pipe.body, "none", "train")
    rows["obj_name"] = [ds[i]["obj_name"] for i in range(len(ds)) if int(ds[i]["keyframe"]) == 0]
    res = {"corpus": corpus, "scenes": scene_part(pipe, rows, [int(s) for s in a.scenes.split(",") if s])}
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

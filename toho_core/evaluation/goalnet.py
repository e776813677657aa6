"""``toho eval goalnet``: grasp quality of the goal net before and after refinement, held-out objects.

For each held-out sequence, both grasp keyframes (the initial object pose at the grasp frame and the
final object pose at the last frame) are generated from the true condition (betas, BPS, object pose,
task) with the net's configured latent temperature (0: the mean grasp; seeded otherwise), then
refined (``toho_core.optim.grasp``). Per keyframe and method (ground truth, raw decoder, refined):
- contact ratio: fraction of grasps with some right-hand vertex within 5 mm of the surface or inside;
- penetration: depth of the deepest right-hand vertex inside the object (mm), mean and max;
- feet: fraction of grasps with both feet's lowest points within 2 cm of the floor, and the mean of
  the larger of the two |heights| (mm);
- offset error: mean |current - predicted| over the 99 hand-to-object offsets (mm, net outputs);
- gaze: angle between head forward and the direction to the object (deg);
- vertex error: mean distance of the 400 body vertices / 99 hand vertices to the ground truth (m).
"""

from __future__ import annotations

import datetime as _dt
import platform
import time

import numpy as np
import torch

from ..errors import InputError
from ..geometry.rotations import rot6d_to_matrix
from ..models.goalnet import GoalNet, load_goalnet
from ..optim.grasp import GraspEval, GraspObject, RefineConfig, evaluate_grasps, refine_grasps
from . import eval_inputs, note_trained_body, write_report
from .sampler import sequence_files

KEYFRAMES = {0: "initial", 1: "final"}


def _rows(ev: GraspEval, v_err: torch.Tensor, h_err: torch.Tensor) -> list[dict]:
    a = ev.as_numpy()
    feet = np.maximum(np.abs(a["foot_l"]), np.abs(a["foot_r"]))
    return [{"contact": bool(a["contact"][i]), "pen_mm": 1000 * float(a["penetration"][i]),
             "feet_ok": bool(a["feet_ok"][i]), "feet_mm": 1000 * float(feet[i]),
             "offset_mm": 1000 * float(a["offset_err"][i]), "gaze_deg": float(a["gaze_deg"][i]),
             "v400_m": float(v_err[i]), "hand_m": float(h_err[i])} for i in range(len(feet))]


def summarize(rows: list[dict]) -> dict:
    if not rows:
        return {}
    g = lambda k: np.array([r[k] for r in rows], float)
    off = g("offset_mm")
    return {"n": len(rows), "contact_ratio": float(g("contact").mean()), "pen_mean_mm": float(g("pen_mm").mean()),
            "pen_max_mm": float(g("pen_mm").max()), "feet_ok": float(g("feet_ok").mean()),
            "feet_mean_mm": float(g("feet_mm").mean()),
            "offset_mm": float(np.nanmean(off)) if np.isfinite(off).any() else None,
            "gaze_deg": float(g("gaze_deg").mean()), "v400_m": float(g("v400_m").mean()),
            "hand_m": float(g("hand_m").mean())}


def evaluate_goalnet(model: GoalNet, body, corpus, seqs: list[int], *, refine_cfg: RefineConfig | None = None,
                     seed: int = 0, limit: int | None = None, progress: bool = False) -> dict:
    """{method: {keyframe|'all': summary}} for 'ground truth', 'raw decoder', 'refined', + timing."""
    from ..data.grab import load_grab_sequence
    refine_cfg = refine_cfg or RefineConfig()
    files = sequence_files(corpus)
    d = corpus.data
    g = d["grasp"]
    seqs = seqs if limit is None else seqs[:limit]
    if not seqs:
        raise InputError("no held-out sequences to evaluate")
    rh = model.rhand_ids
    per: dict[str, dict[int, list]] = {m: {k: [] for k in KEYFRAMES}
                                       for m in ("ground truth", "raw decoder", "refined")}
    t_net, t_ref, n_snap = [], [], 0
    for n_done, s in enumerate(seqs):
        seq = load_grab_sequence(files[d["names"][s]], body)
        obj = GraspObject.from_mesh(seq.obj_mesh)
        r = torch.tensor([2 * s, 2 * s + 1])
        betas = d["betas"][s][None].expand(2, -1).float()
        task = d["tasks"][s][None].expand(2).long()
        ot, orr = g["obj_t"][r], g["obj_r"][r]
        rot = rot6d_to_matrix(orr)
        t0 = time.perf_counter()
        raw, _ = model.generate(betas, g["bps"][r], ot, orr, task, seed=seed + s)
        t1 = time.perf_counter()
        res = refine_grasps(body, betas, raw.pose, raw.transl, raw.rhand_offsets, obj, rot, ot,
                            rhand99=rh, cfg=refine_cfg)
        t2 = time.perf_counter()
        t_net.append(t1 - t0)
        t_ref.append(t2 - t1)
        n_snap += int(res.snapped.sum()) if res.snapped is not None else 0
        gt_v = g["verts400"][r]
        with torch.no_grad():
            gt_h = body.vertices_at(rh, betas, g["pose"][r], g["transl"][r])
        for name, (pose, tr, pred) in {"ground truth": (g["pose"][r], g["transl"][r], None),
                                       "raw decoder": (raw.pose, raw.transl, raw.rhand_offsets),
                                       "refined": (res.pose, res.transl, raw.rhand_offsets)}.items():
            ev = evaluate_grasps(body, betas, pose, tr, obj, rot, ot, rhand99=rh, pred_offsets=pred)
            with torch.no_grad():
                v = body.vertices_at(body.sample_ids, betas, pose, tr)
                h = body.vertices_at(rh, betas, pose, tr)
            rows = _rows(ev, (v - gt_v).norm(dim=-1).mean(-1), (h - gt_h).norm(dim=-1).mean(-1))
            for k in KEYFRAMES:
                per[name][k].append(rows[k])
        if progress:
            print(f"  {n_done + 1}/{len(seqs)} {d['names'][s]}", flush=True)
    out: dict = {}
    for name, kf in per.items():
        out[name] = {KEYFRAMES[k]: summarize(v) for k, v in kf.items()}
        out[name]["all"] = summarize(kf[0] + kf[1])
    out["timing"] = {"net_ms_per_pair": 1000 * float(np.median(t_net)),
                     "refine_ms_per_pair": 1000 * float(np.median(t_ref)),
                     "refine_steps": refine_cfg.steps, "snapped_fraction": n_snap / (2 * len(seqs))}
    out["n_sequences"] = len(seqs)
    return out


def format_table(res: dict) -> str:
    cols = [("contact_ratio", "contact", "{:.3f}"), ("pen_mean_mm", "pen mean (mm)", "{:.1f}"),
            ("pen_max_mm", "pen max (mm)", "{:.1f}"), ("feet_ok", "feet ok", "{:.3f}"),
            ("feet_mean_mm", "feet (mm)", "{:.1f}"), ("offset_mm", "offsets (mm)", "{:.1f}"),
            ("gaze_deg", "gaze (deg)", "{:.1f}"), ("v400_m", "400-vert err (m)", "{:.3f}"),
            ("hand_m", "hand err (m)", "{:.3f}")]
    lines = ["| method | keyframe | n | " + " | ".join(c[1] for c in cols) + " |",
             "|---" * (len(cols) + 3) + "|"]
    for name in ("ground truth", "raw decoder", "refined"):
        for kf in ("initial", "final", "all"):
            r = res[name][kf]
            vals = [(c[2].format(r[c[0]]) if r.get(c[0]) is not None else "-") for c in cols]
            lines.append(f"| {name} | {kf} | {r['n']} | " + " | ".join(vals) + " |")
    return "\n".join(lines)


def run(args) -> int:
    """``toho eval goalnet --data DIR [--weights DIR] [--json FILE] [--split S] [--seed N] [--limit N]``."""
    from ..train.sampler import open_dataset
    a = eval_inputs(args, "goalnet")
    model = load_goalnet(a.weights / "goalnet.pt")
    note_trained_body("goalnet.pt", getattr(model, "checkpoint_info", {}).get("body_model_id"), a.body)
    ds = open_dataset("GraspDataset", a.data, a.body, a.split, a.part)
    res = evaluate_goalnet(model, a.body, ds.corpus, list(ds.seqs), seed=a.seed, limit=a.limit)
    what = "every sequence" if a.split == "none" else f"held-out sequences, {a.split} split"
    print(f"Goal net + refinement on {res['n_sequences']} sequences ({what}) of {a.data}")
    print(format_table(res))
    print("timing:", res["timing"])
    if getattr(args, "json", None):
        res["meta"] = {"date": _dt.datetime.now().isoformat(timespec="seconds"), "machine": platform.node(),
                       "data": str(a.data), "split": a.split, "seed": a.seed,
                       "weights": str(a.weights / "goalnet.pt"),
                       "data_hash": getattr(model, "checkpoint_info", {}).get("data_hash")}
    write_report(getattr(args, "json", None), res)
    return 0

"""``toho eval all``: the paper-style tables on the held-out split of a corpus.

- Table 2 (motion inbetweening): SLERP / CNN / TOHO-INR, ADE, skate, PSKL-J, at 1x and 4x
  (``toho_core.evaluation.inbetween``);
- Table 3 (whole human-object motion): contact ratio and interpenetration depth for the ground
  truth, our full pipeline, and the pose predictor (refined goal-net keyframes), as the paper
  reports them: each *sequence's* figure (its contact ratio over the manipulation frames; its
  penetration depth, the mean over those frames, and its deepest frame), then max / min / average
  over the sequences (``quality.paper.over_sequences``); skating as MOJO/SAGA define it. The
  earlier pooled figures (per-frame means over all sequences, either-heel skating) stay under
  ``earlier`` in the JSON;
- Table 5 (object motion ablation): the closed-form object motion with and without R_n (both
  without our contact hold, as in the paper; Table 3 has ours with and without it);
- per task with held-out object classes: contact ratio, penetration and skating of generated
  motions (the pipeline's acceptance figures).

Our motions are generated from each held-out sequence's own start: its task, object mesh and
initial pose, body shape, start position and heading; the final object pose is sampled.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..errors import InputError
from ..geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle, rot6d_to_matrix
from ..geometry.sdf import ObjectSDF
from ..io_utils import atomic_write_json
from ..metrics import contact_ratio, foot_skating_ratio, hand_signed_distances, penetration_depth
from ..paths import asset


def _scene_of(seq, body):
    """The Scene a held-out sequence starts from."""
    from ..scene import HumanSpec, ObjectSpec, Scene, TableSpec
    betas = torch.as_tensor(seq.betas, dtype=torch.float32)
    j0 = body.rest_joints(betas[None])[0, 0]
    pel = j0 + torch.as_tensor(seq.transl[0], dtype=torch.float32)
    root = rot6d_to_matrix(torch.as_tensor(seq.pose[0, 0], dtype=torch.float32))
    heading = math.atan2(float(root[0, 2]), float(root[2, 2]))
    rot = rot6d_to_matrix(torch.as_tensor(seq.obj_rot6d[0], dtype=torch.float32))
    tbl = seq.table or {}
    return Scene(task=seq.task,
                 object=ObjectSpec(f"eval:{seq.name}", 0, tuple(float(x) for x in seq.obj_transl[0]),  # type: ignore[arg-type]  # (3,)
                                   tuple(matrix_to_axis_angle(rot).tolist())),
                 table=TableSpec(enabled=bool(tbl), height=float(tbl.get("height", 0.0))),
                 human=HumanSpec(tuple(float(b) for b in seq.betas), (float(pel[0]), float(pel[2])),
                                 heading))


def _skates(markers: torch.Tensor, fps: float) -> dict:
    """Skating both ways: MOJO/SAGA's definition (cited) and our earlier either-heel variant."""
    from ..metrics import heel_marker_idx
    from ..quality.paper import skating_mojo
    return {"skating_mojo": skating_mojo(markers[:, heel_marker_idx()].double().numpy(), fps),
            "skating_ratio": float(foot_skating_ratio(markers, fps=fps))}


def _gt_figures(seq, body, sdf: ObjectSDF) -> dict:
    t = seq.n_frames
    betas = torch.as_tensor(seq.betas, dtype=torch.float32)[None].expand(t, -1)
    pose = torch.as_tensor(seq.pose, dtype=torch.float32)
    transl = torch.as_tensor(seq.transl, dtype=torch.float32)
    with torch.no_grad():
        hand = body.vertices_at(body.rhand_ids, betas, pose, transl)
        markers = body.markers(betas, pose, transl)
    rot = rot6d_to_matrix(torch.as_tensor(seq.obj_rot6d, dtype=torch.float32))
    sd = hand_signed_distances(sdf, hand, rot, torch.as_tensor(seq.obj_transl, dtype=torch.float32))
    man = torch.zeros(t, dtype=torch.bool)
    man[seq.grasp_frame:(seq.release_frame or t)] = True
    return {"contact_ratio": float(contact_ratio(sd, man)), **_pen(penetration_depth(sd, man)),
            **_skates(markers, seq.fps)}


def _pen(d: dict) -> dict:
    return {"penetration_max_m": d["max"], "penetration_min_m": d["min"], "penetration_mean_m": d["mean"]}


def _take_figures(inter, take) -> dict:
    man = take.meta["manipulation"]
    hand = inter.hand_vertices(take.pose, take.transl)
    sd = hand_signed_distances(inter.obj_sdf, hand, take.obj_rot, take.obj_transl)
    b = take.betas.reshape(1, -1).expand(take.n_frames, -1)
    markers = inter.body.markers(b, take.pose, take.transl)
    return {"contact_ratio": float(contact_ratio(sd, man)), **_pen(penetration_depth(sd, man)),
            **_skates(markers, take.fps)}


def _mean(rows: list[dict]) -> dict:
    """The earlier pooled form: means of the per-sequence figures, max of maxima, min of minima."""
    if not rows:
        return {}
    keys = rows[0].keys()
    out = {k: float(np.mean([r[k] for r in rows])) for k in keys if k != "penetration_max_m"
           and k != "penetration_min_m"}
    out["penetration_max_m"] = float(np.max([r["penetration_max_m"] for r in rows]))
    out["penetration_min_m"] = float(np.min([r["penetration_min_m"] for r in rows]))
    out["n"] = len(rows)
    return out


def _table(rows: list[dict]) -> dict:
    """Table 3 as the paper reports it: max / min / avg over sequences of each sequence's figure."""
    from ..quality.paper import over_sequences
    if not rows:
        return {}
    out: dict[str, Any] = {k: over_sequences([r[k] for r in rows if k in r])
           for k in ("contact_ratio", "penetration_mean_m", "penetration_max_m", "skating_mojo")}
    out["n"] = len(rows)
    out["earlier"] = _mean(rows)
    return out


def evaluate_all(data: str | Path, weights: str | Path | None = None, split: str = "object",
                 limit: int | None = None, seed: int = 0, smplx_dir: str | None = None,
                 with_inbetween: bool = True) -> dict:
    from ..data.grab import grab_files, load_grab_sequence
    from ..data.splits import split_indices
    from ..optim.grasp import evaluate_grasps
    from ..pipeline import Pipeline
    weights = Path(weights) if weights else asset("weights")
    pipe = Pipeline.load(weights, smplx_dir)
    body = pipe.body
    files = grab_files(data)
    if not files:
        raise InputError(f"{data}: no GRAB-layout sequences to evaluate on")
    seqs = [load_grab_sequence(f, body) for f in files]
    _, test = split_indices([s.object_name for s in seqs], [s.subject for s in seqs],
                            split if split != "none" else "object")
    if split == "none":
        test = list(range(len(seqs)))
    test = test[:limit] if limit else test
    if not test:
        raise InputError(f"{data}: the '{split}' split has no held-out sequences")
    res: dict = {"data": str(data), "weights": str(weights), "split": split, "n_test": len(test),
                 "date": time.strftime("%Y-%m-%d %H:%M"), "body": body.name}
    from ..quality import QualityConfig, evaluate_take
    gt_rows, ours_rows, raw_rows, nohold_rows, norot_rows, pred_rows = [], [], [], [], [], []
    per_task: dict[str, list] = {}
    quality: dict[str, list[bool]] = {}
    for n, i in enumerate(test):
        seq = seqs[i]
        scene = _scene_of(seq, body)
        pipe.objects.put(scene.object.source, seq.obj_mesh, seq.object_name)
        gobj = pipe.objects.get(scene.object.source, 0)[2]
        gt_rows.append(_gt_figures(seq, body, gobj.sdf))
        inter = pipe.generate(scene, 1, seed=seed + n)[0]
        take = inter.render()
        ours = _take_figures(inter, take)
        q = evaluate_take(take, body, scene, gobj.sdf, QualityConfig(per_frame=False))["headline"]
        for k in ("table_penetration", "pops", "slip", "task", "anatomy"):
            quality.setdefault(k, []).append(bool(q[k]["pass"]))
        quality.setdefault("all", []).append(bool(q["pass"]))
        ours_rows.append(ours)
        per_task.setdefault(seq.task, []).append(ours)
        raw_rows.append(_take_figures(inter, inter.render(plant_feet=False)))
        nohold_rows.append(_take_figures(inter, inter.render(hold_contact=False)))
        inter.use_object_rotation = False   # the paper's ablation: the plain fit without R_n
        norot_rows.append(_take_figures(inter, inter.render(hold_contact=False)))
        # the pose predictor alone: the refined keyframes against the object at its two poses
        g = inter.meta
        fp = torch.tensor(inter.final_obj_pose)
        rots = torch.stack([inter.obj_rot0, axis_angle_to_matrix(fp[3:])])
        ts = torch.stack([inter.obj_t0, fp[:3]])
        ev = evaluate_grasps(body, inter.betas[None].expand(2, -1), g["grasp_pose"], g["grasp_transl"],
                             gobj, rots, ts)
        pen = ev.penetration
        pred_rows.append({"contact_ratio": float(ev.contact.float().mean()),
                          "penetration_max_m": float(pen.max()), "penetration_min_m": float(pen.min()),
                          "penetration_mean_m": float(pen.mean())})   # keyframes: no skating
    res["table3"] = {"ground_truth": _table(gt_rows), "ours": _table(ours_rows),
                     "ours_inr_legs": _table(raw_rows), "ours_no_contact_hold": _table(nohold_rows),
                     "pose_predictor": _table(pred_rows)}
    res["table5"] = {"with_R": _table(nohold_rows), "without_R": _table(norot_rows)}
    res["per_task"] = {t: _table(r) for t, r in sorted(per_task.items())}
    res["quality_headline_pass"] = {k: round(float(np.mean(v)), 3) for k, v in quality.items()}
    res["held_out_objects"] = sorted({seqs[i].object_name for i in test})
    if with_inbetween:
        import tempfile

        from . import inbetween
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "t2.json"
            inbetween.run(argparse.Namespace(data=str(data), weights=str(weights), json=str(p),
                                             split=split, smplx_dir=smplx_dir, seed=seed, limit=None))
            res["table2"] = json.loads(p.read_text())
    return res


def format_tables(res: dict) -> str:
    """Tables 3 and 5 with the paper's per-sequence statistics (max / min / avg over sequences)."""
    def st(r: dict, k: str, scale: float = 1.0, f: str = ".3f") -> str:
        v = r.get(k) or {}
        if v.get("avg") is None:
            return "- | - | -"
        return " | ".join(format(scale * v[x], f) for x in ("max", "min", "avg"))

    def row(name: str, r: dict) -> str:
        sk = (r.get("skating_mojo") or {}).get("avg")
        return (f"| {name} | {st(r, 'contact_ratio')} | {st(r, 'penetration_mean_m', 1000, '.1f')} | "
                f"{st(r, 'penetration_max_m', 1000, '.1f')} | {'-' if sk is None else format(sk, '.3f')} |")
    head = ("| | contact max | min | avg | pen. (mean/seq, mm) max | min | avg | deepest/seq (mm) max | min "
            "| avg | skating (MOJO) avg |\n|---|---|---|---|---|---|---|---|---|---|---|")
    t3 = res["table3"]
    lines = [f"Held-out split '{res['split']}' ({res['n_test']} sequences; objects "
             f"{', '.join(res['held_out_objects'])})", "", "Table 3 (whole interaction)", "", head,
             row("ground truth", t3["ground_truth"]), row("TOHO (ours)", t3["ours"]),
             row("TOHO, the INR's own legs (no planted feet)", t3["ours_inr_legs"]),
             row("TOHO, fingertip fit only (no contact hold)", t3["ours_no_contact_hold"]),
             row("pose predictor (keyframes)", t3["pose_predictor"]), "",
             "Table 5 (object motion)", "", head, row("with R_n", res["table5"]["with_R"]),
             row("without R_n", res["table5"]["without_R"]), "", "Per task (ours)", "", head]
    lines += [row(t, r) for t, r in res["per_task"].items()]
    if res.get("quality_headline_pass"):
        lines += ["", "Quality suite headline, fraction of our takes that pass: " + ", ".join(
            f"{k} {v:.2f}" for k, v in res["quality_headline_pass"].items())]
    return "\n".join(lines)


def run(args) -> int:
    data = args.data
    if data is None:
        raise InputError("toho eval all needs --data: a corpus folder (e.g. the one `toho train all` "
                         "made in OUT/corpus, or `toho data synth --n 60 --seed 7 --out held_out/`)")
    res = evaluate_all(data, args.weights, args.split, args.limit, args.seed, args.smplx_dir)
    print(format_tables(res))
    if "table2" in res:
        from .inbetween import format_table
        print("\nTable 2 (inbetweening)\n")
        print(format_table(res["table2"]))
    if args.json:
        atomic_write_json(args.json, res)
    return 0

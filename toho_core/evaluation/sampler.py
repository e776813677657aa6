"""``toho eval sampler``: the stage-1 table on held-out sequences (held-out objects by default).

Per held-out sequence, K = 10 offsets are sampled (seed + sequence index) for its condition and
compared to the true final offset (scene frame):
- best-of-k distance (k = 1, 5, 10): min over the first k samples of |t_off - t_off_gt| (m), and
  the rotation angle (deg) of that same sample against the true r_off;
- APD: mean pairwise distance between the K sampled translations (m) (as ``toho_core.metrics.apd``);
- plausibility: fraction of sampled final object poses whose lowest mesh point is not below its
  support (the table top when the object centre is over the table, else the floor; 2 cm
  tolerance) AND whose centre is within 0.8 m of a plausible right shoulder: the true right
  shoulder joint at the grasp keyframe (where the person stands when the manipulation starts).
  The ground truth's own rate under the same rule is reported beside it.
The no-betas ablation (``sampler_nobetas.pt``) is evaluated with the same seeds when present.
"""

from __future__ import annotations

import datetime as _dt
import platform
from pathlib import Path

import numpy as np
import torch

from ..body.skeleton import JOINT_INDEX
from ..errors import InputError
from ..geometry.rotations import rot6d_to_matrix
from ..models.sampler import ObjectSampler, load_sampler, offsets_to_final
from . import eval_inputs, write_report

K_LIST = (1, 5, 10)
REACH_M = 0.8
SUPPORT_TOL_M = 0.02
R_SHOULDER = JOINT_INDEX["right_shoulder"]


# ----------------------------------------------------------------------------- scene context

def sequence_files(corpus) -> dict[str, Path]:
    """Corpus sequence name ('s3/mug_lift_1') -> its file."""
    from ..data.grab import grab_files
    return {f"{p.parent.name}/{p.stem}": p for p in grab_files(corpus.folder)}


def scene_context(corpus, seqs: list[int], body) -> list[dict]:
    """Per sequence (scene frame): object mesh vertices (object frame), the table (or None) and the
    right shoulder at the grasp keyframe. Reads each sequence file once (meshes, tables)."""
    from ..data.datasets import facing_at_grasp, scene_frame
    from ..data.grab import load_grab_sequence
    from ..geometry.rotations import rot_y
    files = sequence_files(corpus)
    d = corpus.data
    g = d["grasp"]
    out = []
    for s in seqs:
        seq = load_grab_sequence(files[d["names"][s]], body)
        j0 = d["j0"][s].double().numpy()
        rs, off = scene_frame(j0 + seq.transl[0].astype(np.float64), seq.obj_transl[0].astype(np.float64),
                              seq.table, facing_at_grasp(seq))
        table = None
        if seq.table:
            c = rs @ np.asarray(seq.table["centre"], float) + off
            yaw_world = float(seq.table.get("yaw", 0.0))
            table = {"height": float(seq.table["height"]), "centre": c, "size": np.asarray(seq.table["size"], float),
                     "rot": rs @ rot_y(yaw_world)}       # table axes in the scene frame
        r = 2 * s  # grasp keyframe row
        with torch.no_grad():
            sh = body.joints(d["betas"][s][None].float(), g["pose"][r][None], g["transl"][r][None])[0, R_SHOULDER]
        out.append({"verts": np.asarray(seq.obj_mesh.vertices, np.float64), "table": table,
                    "shoulder": sh.double().numpy()})
    return out


def plausible(ctx: dict, t_final: np.ndarray, r_final: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(above support, within reach) booleans for K final poses t (K,3), R (K,3,3)."""
    low = np.einsum("kij,vj->kvi", r_final, ctx["verts"])[..., 1].min(1) + t_final[:, 1]  # (K,)
    support = np.zeros(len(t_final))
    tb = ctx["table"]
    if tb is not None:
        local = (t_final - tb["centre"]) @ tb["rot"]                     # table frame
        over = (np.abs(local[:, 0]) <= tb["size"][0] / 2) & (np.abs(local[:, 2]) <= tb["size"][1] / 2)
        support = np.where(over, tb["height"], 0.0)
    above = low >= support - SUPPORT_TOL_M
    reach = np.linalg.norm(t_final - ctx["shoulder"], axis=-1) <= REACH_M
    return above, reach


# ----------------------------------------------------------------------------- evaluation

def _angle_deg(r6_a: torch.Tensor, r6_b: torch.Tensor) -> torch.Tensor:
    ra, rb = rot6d_to_matrix(r6_a), rot6d_to_matrix(r6_b)
    tr = (ra.transpose(-1, -2) @ rb).diagonal(dim1=-2, dim2=-1).sum(-1)
    return torch.rad2deg(torch.acos(((tr - 1) / 2).clamp(-1, 1)))


@torch.no_grad()
def evaluate_sampler(model: ObjectSampler, dataset, contexts: list[dict] | None = None, *,
                     n_samples: int = 10, seed: int = 0, limit: int | None = None) -> dict:
    """Figures of one sampler on a SamplerDataset split (see the module docstring)."""
    n = len(dataset) if limit is None else min(limit, len(dataset))
    if n == 0:
        raise InputError("no held-out sequences to evaluate")
    best: dict[int, list[float]] = {k: [] for k in K_LIST}
    best_rot: dict[int, list[float]] = {k: [] for k in K_LIST}
    apd, above, reach, both, gt_ok = [], [], [], [], []
    for i in range(n):
        r = dataset[i]
        cond = model.condition(r["task_onehot"][None], r["betas"][None], r["obj_t0"][None], r["obj_r0"][None])
        off, _ = model.sample(cond, n_samples, seed=seed + i)                 # (K, 9)
        d = (off[:, :3] - r["off_t"][None]).norm(dim=-1)                      # (K,)
        ang = _angle_deg(off[:, 3:], r["off_r"][None].expand(n_samples, -1))
        for k in K_LIST:
            j = int(d[:k].argmin())
            best[k].append(float(d[j]))
            best_rot[k].append(float(ang[j]))
        t = off[:, :3]
        pd = torch.cdist(t, t)
        apd.append(float(pd.sum() / (n_samples * (n_samples - 1))))
        if contexts is not None:
            tf, rf = offsets_to_final(r["obj_t0"][None].expand(n_samples, -1),
                                      r["obj_r0"][None].expand(n_samples, -1), off)
            a, re = plausible(contexts[i], tf.double().numpy(), rot6d_to_matrix(rf).double().numpy())
            above.append(a.mean())
            reach.append(re.mean())
            both.append((a & re).mean())
            tg, rg = offsets_to_final(r["obj_t0"][None], r["obj_r0"][None],
                                      torch.cat([r["off_t"], r["off_r"]])[None])
            ga, gr = plausible(contexts[i], tg.double().numpy(), rot6d_to_matrix(rg).double().numpy())
            gt_ok.append(float((ga & gr).mean()))
    res = {"n": n, "n_samples": n_samples,
           **{f"best_of_{k}_m": float(np.mean(best[k])) for k in K_LIST},
           **{f"best_of_{k}_rot_deg": float(np.mean(best_rot[k])) for k in K_LIST},
           "apd_m": float(np.mean(apd))}
    if contexts is not None:
        res.update({"above_support": float(np.mean(above)), "within_reach": float(np.mean(reach)),
                    "plausible": float(np.mean(both)), "gt_plausible": float(np.mean(gt_ok))})
    return res


def format_table(results: dict[str, dict]) -> str:
    cols = [("best_of_1_m", "best@1 (m)"), ("best_of_5_m", "best@5 (m)"), ("best_of_10_m", "best@10 (m)"),
            ("best_of_10_rot_deg", "rot@10 (deg)"), ("apd_m", "APD (m)"), ("above_support", "above"),
            ("within_reach", "reach"), ("plausible", "plausible")]
    lines = ["| sampler | " + " | ".join(c[1] for c in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for name, r in results.items():
        lines.append(f"| {name} | " + " | ".join(f"{r[c[0]]:.3f}" if c[0] in r else "-" for c in cols) + " |")
    return "\n".join(lines)


def run(args) -> int:
    """``toho eval sampler --data DIR [--weights DIR] [--json FILE] [--split S] [--seed N] [--limit N]``."""
    from ..train.sampler import open_dataset
    a = eval_inputs(args, "sampler")
    ds = open_dataset("SamplerDataset", a.data, a.body, a.split, a.part)
    n = len(ds) if a.limit is None else min(a.limit, len(ds))
    ctx = scene_context(ds.corpus, ds.seqs[:n], a.body)
    results = {}
    for name, fname in (("with betas", "sampler.pt"), ("without betas (ablation)", "sampler_nobetas.pt")):
        if (a.weights / fname).exists():
            m = load_sampler(a.weights / fname)
            results[name] = evaluate_sampler(m, ds, ctx, seed=a.seed, limit=n)
            results[name]["weights"] = str(a.weights / fname)
            results[name]["data_hash"] = getattr(m, "checkpoint_info", {}).get("data_hash")
    if not results:
        raise InputError(f"{a.weights}: no sampler.pt / sampler_nobetas.pt")
    gt = next(iter(results.values())).get("gt_plausible")
    what = "every sequence" if a.split == "none" else f"held-out sequences, {a.split} split"
    print(f"Sampler on {n} sequences ({what}) of {a.data}, seed {a.seed}")
    print(format_table(results))
    print(f"ground truth plausible under the same rule: {gt:.3f}")
    meta = {"date": _dt.datetime.now().isoformat(timespec="seconds"), "machine": platform.node(),
            "data": str(a.data), "split": a.split, "seed": a.seed, "n": n}
    write_report(getattr(args, "json", None), {"meta": meta, "results": results})
    return 0

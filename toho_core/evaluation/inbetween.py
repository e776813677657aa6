"""``toho eval inbetween``: the paper's Table 2 (SLERP vs CNN vs TOHO-INR) at 1x and 4x frame rate.

For each held-out 64-frame window, every method gets the two end frames and fills the rest:
- 1x: the 64 window frames (tau = k/63) against the ground truth;
- 4x: tau at 256 samples against the ground truth *resampled* at the same taus (SLERP of joint
  rotations between neighbouring frames, linear root). The CNN is resampled the same way from its
  64 frames; the INR is simply queried at the 256 taus.
Measures: ADE of the 99 markers (m); foot skating as MOJO/SAGA define it (``quality.paper``: both
heels > 5 mm per step at 15 fps, i.e. 75 mm/s, within 5 cm of the floor; ``skate_mojo``) and our
earlier variant (either heel, 150 mm/s; ``skate``); PSKL-J as LEMO defines it, on the 55 joints'
*accelerations*, over the whole set, both directions (``pskl_acc_*``), and our earlier variant on
joint positions (``pskl_*``), where the constant term holds most of the power. Foot-contact
accuracy and the ground truth's own skating go under "meta".
"""

from __future__ import annotations

import datetime as _dt
import platform
from typing import Any

import numpy as np
import torch

from .. import metrics as M
from ..data.grab import WINDOW_S
from ..errors import InputError
from ..models.baselines import SlerpInbetweener, load_cnn_infill, resample
from ..models.inbetween import load_inbetween, window_endpoints
from . import eval_inputs, note_trained_body, write_report

METHODS = (("slerp", "SLERP"), ("cnn", "CNN"), ("inr", "TOHO-INR"))
RATES = {"1x": 64, "4x": 256}


def _collate(items: list[dict]) -> dict:
    keys = ("pose", "transl", "betas", "foot_contact") + (("phase",) if "phase" in items[0] else ())
    return {k: torch.stack([torch.as_tensor(np.asarray(it[k])) if not torch.is_tensor(it[k]) else it[k]
                            for it in items]).float() for k in keys}


def _skin(body, betas: torch.Tensor, pose: torch.Tensor, transl: torch.Tensor):
    """(B, N, 55, 6), (B, N, 3) -> markers (B, N, 99, 3), joints (B, N, 55, 3)."""
    b, n = pose.shape[:2]
    bb = betas[:, None].expand(b, n, -1).reshape(b * n, -1)
    p, t = pose.reshape(b * n, 55, 6), transl.reshape(b * n, 3)
    mk = body.markers(bb, p, t).reshape(b, n, -1, 3)
    jt = body.joints(bb, p, t).reshape(b, n, 55, 3)
    return mk, jt


@torch.no_grad()
def evaluate_inbetween(dataset, body, inr, cnn, *, limit: int | None = None, seed: int = 0,
                       batch_size: int = 32, progress: bool = False) -> dict:
    """Figures for every method and rate: {"1x"|"4x": {method: {ade, skate, pskl_p_gt, pskl_gt_p}},
    "meta": {...}}. ``inr``/``cnn``: trained models (either may be None to leave it out)."""
    n_all = len(dataset)
    if n_all == 0:
        raise InputError("no windows to evaluate")
    idx = np.arange(n_all)
    if limit is not None and limit < n_all:
        idx = np.sort(np.random.default_rng(seed).choice(n_all, size=limit, replace=False))
    methods = {"slerp": SlerpInbetweener()}
    if cnn is not None:
        methods["cnn"] = cnn
    if inr is not None:
        methods["inr"] = inr
    from ..quality.paper import skating_mojo
    heels = M.heel_marker_idx()

    def mojo(mk: torch.Tensor, fps: float) -> list[float]:
        h = mk[:, :, heels].double().numpy()
        return [skating_mojo(h[i], fps) for i in range(len(h))]

    def accel(jt: torch.Tensor) -> torch.Tensor:
        return jt[:, 2:] - 2 * jt[:, 1:-1] + jt[:, :-2]

    acc: dict[str, dict[str, dict[str, Any]]] = {
        r: {m: {"ade": [], "skate": [], "mojo": [], "ps": 0.0, "ps_acc": 0.0} for m in methods}
           for r in RATES}
    gt_acc: dict[str, dict[str, Any]] = {r: {"skate": [], "mojo": [], "ps": 0.0, "ps_acc": 0.0} for r in RATES}
    contact: dict[str, list] = {m: [] for m in methods}
    it = range(0, len(idx), batch_size)
    if progress:
        from tqdm import tqdm
        it = tqdm(it, desc="eval inbetween", unit="batch")
    for s in it:
        batch = _collate([dataset[int(i)] for i in idx[s:s + batch_size]])
        th1, thT, dt, t1 = window_endpoints(batch)
        betas = batch["betas"]
        for rate, n in RATES.items():
            tau = torch.linspace(0, 1, n)
            fps = (n - 1) / WINDOW_S
            gt = resample(batch["pose"], batch["transl"], tau) if n != batch["pose"].shape[1] else None
            gp, gtr = (batch["pose"], batch["transl"]) if gt is None else (gt.pose, gt.transl)
            g_mk, g_jt = _skin(body, betas, gp, gtr)
            gt_acc[rate]["skate"].append(M.foot_skating_ratio(g_mk, fps=fps))
            gt_acc[rate]["mojo"] += mojo(g_mk, fps)
            gt_acc[rate]["ps"] = gt_acc[rate]["ps"] + M.power_sum(g_jt)
            gt_acc[rate]["ps_acc"] = gt_acc[rate]["ps_acc"] + M.power_sum(accel(g_jt))
            for name, m in methods.items():
                # the INR's gait clock comes with the window (the data's, as in training)
                clock = batch.get("phase") if getattr(getattr(m, "cfg", None), "phase_harmonics", 0) else None
                args = (th1, thT, dt, t1) if clock is None else (th1, thT, dt, t1, clock)
                out = m.query(m.encode(*args), tau)
                mk, jt = _skin(body, betas, out.pose, out.transl)
                a = acc[rate][name]
                a["ade"].append(M.ade(mk, g_mk, reduce=False))
                a["skate"].append(M.foot_skating_ratio(mk, fps=fps))
                a["mojo"] += mojo(mk, fps)
                a["ps"] = a["ps"] + M.power_sum(jt)
                a["ps_acc"] = a["ps_acc"] + M.power_sum(accel(jt))
                if rate == "1x":
                    pred = out.contact() if out.contact_logits is not None else \
                        M.foot_contact_labels(mk, body.foot_marker_idx, fps)
                    contact[name].append((pred == batch["foot_contact"].bool()).double().mean((1, 2)))
    res: dict = {}
    for rate in RATES:
        g_ps = M.normalize_power(gt_acc[rate]["ps"])
        g_pa = M.normalize_power(gt_acc[rate]["ps_acc"])
        res[rate] = {}
        for name in methods:
            a = acc[rate][name]
            p_ps, p_pa = M.normalize_power(a["ps"]), M.normalize_power(a["ps_acc"])
            res[rate][name] = {"ade": float(torch.cat(a["ade"]).mean()),
                               "skate_mojo": float(np.mean(a["mojo"])),
                               "pskl_acc_p_gt": float(M.ps_kl(p_pa, g_pa)),
                               "pskl_acc_gt_p": float(M.ps_kl(g_pa, p_pa)),
                               "skate": float(torch.cat(a["skate"]).mean()),
                               "pskl_p_gt": float(M.ps_kl(p_ps, g_ps)),
                               "pskl_gt_p": float(M.ps_kl(g_ps, p_ps))}
    res["meta"] = {
        "n_windows": int(len(idx)),
        "gt_skate": {r: float(torch.cat(gt_acc[r]["skate"]).mean()) for r in RATES},
        "gt_skate_mojo": {r: float(np.mean(gt_acc[r]["mojo"])) for r in RATES},
        "foot_contact_acc": {k: float(torch.cat(v).mean()) for k, v in contact.items()},
        "frames": dict(RATES), "date": _dt.datetime.now().isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} {platform.processor() or platform.system()}, "
                   f"torch {torch.__version__}, {torch.get_num_threads()} threads",
    }
    return res


def format_table(res: dict) -> str:
    """The Table 2 layout, one block per rate: the cited definitions first, our earlier ones after."""
    lines = []
    head = (f"{'':<10}{'ADE (m)':>9}{'Skate':>8}{'PSKL-J (P,GT)':>15}{'PSKL-J (GT,P)':>15}"
            f"{'| earlier: skate':>17}{'PSKL-J pos (P,GT)':>19}{'(GT,P)':>9}")
    for rate in RATES:
        if rate not in res:
            continue
        lines.append(f"{rate} ({RATES[rate]} samples per window)")
        lines.append(head)
        for key, label in METHODS:
            if key in res[rate]:
                r = res[rate][key]
                lines.append(f"{label:<10}{r['ade']:>9.4f}{r.get('skate_mojo', float('nan')):>8.4f}"
                             f"{r.get('pskl_acc_p_gt', float('nan')):>15.4f}"
                             f"{r.get('pskl_acc_gt_p', float('nan')):>15.4f}{r['skate']:>17.4f}"
                             f"{r['pskl_p_gt']:>19.5f}{r['pskl_gt_p']:>9.5f}")
        meta = res.get("meta", {})
        gt, gtm = meta.get("gt_skate", {}).get(rate), meta.get("gt_skate_mojo", {}).get(rate)
        if gt is not None:
            lines.append(f"{'(GT)':<10}{'':>9}{(gtm if gtm is not None else float('nan')):>8.4f}"
                         f"{'':>30}{gt:>17.4f}")
        lines.append("")
    meta = res.get("meta", {})
    if "foot_contact_acc" in meta:
        lines.append("foot-contact accuracy (1x): " + ", ".join(
            f"{label} {meta['foot_contact_acc'][k]:.3f}" for k, label in METHODS if k in meta["foot_contact_acc"]))
    return "\n".join(lines)


def run(args) -> int:
    """``toho eval inbetween --data DIR [--weights DIR] [--json FILE] [--split S] [--limit N]``."""
    from ..train.inbetween import open_windows
    a = eval_inputs(args, "inbetween", "a corpus folder, ours or GRAB")
    inr = load_inbetween(a.weights / "inbetween.pt")
    cnn = load_cnn_infill(a.weights / "cnn_infill.pt")
    for name, m in (("inbetween.pt", inr), ("cnn_infill.pt", cnn)):
        note_trained_body(name, (getattr(m, "checkpoint_info", None) or {}).get("body_model_id"), a.body)
    ds = open_windows(a.data, a.body, a.split, a.part, seed=a.seed)
    res = evaluate_inbetween(ds, a.body, inr, cnn, limit=a.limit, seed=a.seed)
    res["meta"].update({"data": str(a.data), "weights": str(a.weights), "split": a.split})
    print(f"Inbetweening on {res['meta']['n_windows']} held-out windows ({a.split} split) of {a.data}")
    print(format_table(res))
    write_report(getattr(args, "json", None), res)
    return 0

"""Measuring corpus sequences with the same suite: a canonical Sequence as a Take, and its table."""

from __future__ import annotations

import numpy as np
import torch

from ..geometry.rotations import rot6d_to_matrix
from ..motion.take import Take
from .scene_contact import Table


def sequence_take(seq) -> Take:
    """A :class:`~toho_core.data.sequence.Sequence` as a Take (manipulation = grasp to release; in
    our corpus's offhand, where the release is the handover to the left hand, grasp to the end
    with the left hand holding from the release: ``meta['left_holds']``)."""
    t = seq.n_frames
    manip = torch.zeros(t, dtype=torch.bool)
    handover = seq.task == "offhand" and seq.release_frame is not None
    end = t if seq.release_frame is None or handover else int(seq.release_frame)
    manip[int(seq.grasp_frame): end] = True
    extra = {}
    if handover:
        extra["left_holds"] = torch.arange(t) >= int(seq.release_frame)
    return Take(name=seq.name, fps=float(seq.fps), betas=torch.as_tensor(np.asarray(seq.betas, np.float32)),
                pose=torch.as_tensor(seq.pose, dtype=torch.float32),
                transl=torch.as_tensor(seq.transl, dtype=torch.float32),
                obj_transl=torch.as_tensor(seq.obj_transl, dtype=torch.float32),
                obj_rot=rot6d_to_matrix(torch.as_tensor(seq.obj_rot6d, dtype=torch.float32)),
                obj_mesh=seq.obj_mesh, obj_name=seq.object_name,
                meta={"task": seq.task, "grasp_frame": int(seq.grasp_frame), "manipulation": manip, **extra})


def sequence_table(seq) -> Table | None:
    return Table.from_dict(seq.table)


def sequence_report(seq, body) -> dict:
    """The suite on one corpus sequence, reduced to what a corpus summary counts."""
    from . import QualityConfig, evaluate_take
    r = evaluate_take(sequence_take(seq), body, sequence_table(seq), config=QualityConfig(per_frame=False))
    fails = [k for k, v in r["headline"].items() if k != "pass" and not v["pass"]]
    flags = list(r["gait"]["flags"]) + list(r["hand_object"].get("flags", []))
    if not r["scene_contact"]["body_floor"]["pass"]:
        flags.append("body below the floor")
    return {"headline_fails": fails, "flags": flags,
            "figures": {"past_edge_m": r["headline"]["table_penetration"]["past_edge_m"],
                        "acc_max_ms2": r["smoothness"]["acc_max_ms2"],
                        "anatomy_worst_deg": r["anatomy"]["worst_excess_deg"],
                        "slip_mm": r["headline"]["slip"]["mm"],
                        "floor_m": r["scene_contact"]["body_floor"]["max_m"],
                        "knee_at_grasp_deg": r["gait"].get("grasp_posture", {}).get("knee_flexion_deg")}}


def corpus_summary(reports: list[dict]) -> dict:
    """How many sequences fail each headline measure and raise each flag; medians of the figures."""
    from collections import Counter
    reports = [r for r in reports if r]
    heads = Counter(k for r in reports for k in r["headline_fails"])
    flags = Counter(k for r in reports for k in r["flags"])
    figs = {k: float(np.median([r["figures"][k] for r in reports if r["figures"][k] is not None]))
            for k in (reports[0]["figures"] if reports else {})}
    return {"sequences": len(reports), "headline_fails": dict(heads), "flags": dict(flags),
            "all_headline_pass": int(sum(not r["headline_fails"] for r in reports)),
            "median": {k: round(v, 4) for k, v in figs.items()}}

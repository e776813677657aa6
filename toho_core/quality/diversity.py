"""Diversity of a scene's variants: APD (``toho_core.metrics.apd``) of their marker motions.

APD = mean over the K(K-1)/2 pairs of variants of the mean per-marker L2 distance (the paper's
diversity of whole motions, on the 99 markers). Variants differ in length (the approach follows the
sampled goal), so each part is resampled to a common frame count first (linear in normalised time):
- whole: every frame, resampled to the shortest variant's length;
- approach: frames before the grasp, resampled to the shortest approach;
- grasp: the markers at the grasp frame alone (the goal net's grasp pose);
- final: the markers at the last frame.
Variants closer than :data:`IDENTICAL_M` are the same motion to the eye (1 cm mean marker distance is
less than a finger's width at the studio's viewing distance): "compare variants" then compares
nothing.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ..metrics import apd

Array = np.ndarray
IDENTICAL_M = 0.01


def resample(x: Array, n: int) -> Array:
    """(T, ...) -> (n, ...) by linear interpolation over normalised time."""
    t = x.shape[0]
    if t == n:
        return x
    s = np.linspace(0, t - 1, n)
    i0 = np.floor(s).astype(int)
    i1 = np.minimum(i0 + 1, t - 1)
    w = (s - i0).reshape((-1,) + (1,) * (x.ndim - 1))
    return (1 - w) * x[i0] + w * x[i1]


def _apd(parts: list[Array]) -> float:
    n = min(len(p) for p in parts)
    if n == 0:
        return 0.0
    return float(apd(torch.as_tensor(np.stack([resample(p, n) for p in parts]))))


def diversity(markers: list[Array], grasp_frames: list[int]) -> dict:
    """K variants' markers (T_k, 99, 3) and grasp frames -> APD of each part (m) and flags."""
    if len(markers) < 2:
        return {"variants": len(markers), "pass": True, "flags": []}
    g = [max(1, min(int(f), len(m) - 1)) for f, m in zip(grasp_frames, markers)]
    out: dict[str, Any] = {"variants": len(markers),
           "apd_whole_m": round(_apd(markers), 4),
           "apd_approach_m": round(_apd([m[:f] for m, f in zip(markers, g)]), 4),
           "apd_grasp_m": round(_apd([m[f:f + 1] for m, f in zip(markers, g)]), 4),
           "apd_final_m": round(_apd([m[-1:] for m in markers]), 4)}
    flags = [f"identical {part}" for part in ("approach", "grasp", "whole")
             if out[f"apd_{part}_m"] < IDENTICAL_M]
    out.update(identical_m=IDENTICAL_M, flags=flags, **{"pass": not flags})
    return out

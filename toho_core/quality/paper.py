"""The paper's metrics as the cited papers define them, next to the variants we used before.

- PSKL-J, cited (LEMO, Zhang et al. 2021, as the TOHO paper cites it): per joint, the power spectrum
  over time of the joint's *acceleration* (second differences), summed over the set, + 1e-8,
  normalised over frequency; KL both ways, averaged over joint channels (:func:`pskl_j_acc`).
  Earlier variant (``metrics.pskl_j``): the same on joint *positions*, where the constant term holds
  most of the power and the value depends on where the windows are.
- Foot skating, cited (MOJO, Zhang et al. 2021, its released evaluation code eval_bm_skating.py;
  SAGA reports the same measure): a frame skates when *both* heel markers move more than 5 mm
  horizontally from the previous frame while both are within 5 cm of the floor, at MOJO's 15 fps
  (AMASS at 120 fps taken every 8th frame), i.e. 75 mm/s (:func:`skating_mojo`). Earlier variant
  (``metrics.foot_skating_ratio``): *either* heel, 5 mm per frame at 30 fps (150 mm/s).
- Contact ratio and penetration, cited (TOHO Table 3; definitions in ``toho_core.metrics``): each
  sequence's figure (contact ratio over its manipulation frames; penetration depth, mean and max
  over those frames), then max / min / average over the sequences (:func:`table3`). Earlier
  variant: the per-frame mean pooled over all frames of all sequences.
"""

from __future__ import annotations

import numpy as np
import torch

from ..metrics import foot_skating_ratio, normalize_power, power_sum, ps_kl, pskl_j

Array = np.ndarray
MOJO_STEP_M = 0.005          # per frame at MOJO's rate
MOJO_FPS = 15.0
MOJO_HEIGHT_M = 0.05


def skating_mojo(heels: Array, fps: float, floor: float = 0.0) -> float:
    """(T, 2, 3) left/right heel markers -> fraction of the T-1 steps in which both heels skate."""
    if len(heels) < 2:
        return 0.0
    step = np.linalg.norm(np.diff(heels[..., [0, 2]], axis=0), axis=-1)          # (T-1, 2)
    low = np.abs(heels[1:, :, 1] - floor) < MOJO_HEIGHT_M
    skate = (step > MOJO_STEP_M * MOJO_FPS / fps) & low
    return float((skate[:, 0] & skate[:, 1]).mean())


def skating_ours(markers: Array, fps: float) -> float:
    """The earlier variant (either heel, 5 mm / frame at 30 fps): ``metrics.foot_skating_ratio``."""
    return float(foot_skating_ratio(torch.as_tensor(markers), fps=fps))


def pskl_j_acc(pred: Array, gt: Array) -> tuple[float, float]:
    """LEMO's PSKL-J on accelerations: joint positions (N, T, J, 3) of two sets (same T) ->
    (KL(P||GT), KL(GT||P))."""
    def spectrum(x: Array):
        x = np.asarray(x, float)
        return normalize_power(power_sum(x[:, 2:] - 2 * x[:, 1:-1] + x[:, :-2]))
    p, g = spectrum(pred), spectrum(gt)
    return float(ps_kl(p, g)), float(ps_kl(g, p))


def pskl_j_positions(pred: Array, gt: Array) -> tuple[float, float]:
    """The earlier variant, on positions: ``metrics.pskl_j``."""
    return pskl_j(torch.as_tensor(np.asarray(pred)), torch.as_tensor(np.asarray(gt)))


def over_sequences(values: list[float]) -> dict:
    """Table 3 style: max / min / average over sequences of each sequence's figure."""
    v = np.asarray([x for x in values if x is not None], float)
    if not len(v):
        return {"max": None, "min": None, "avg": None, "n": 0}
    return {"max": round(float(v.max()), 5), "min": round(float(v.min()), 5),
            "avg": round(float(v.mean()), 5), "n": int(len(v))}


def table3(results: list[dict]) -> dict:
    """Per-sequence contact and penetration statistics over takes (``evaluate_take`` results),
    and the earlier pooled per-frame mean for comparison."""
    ho = [r["hand_object"] for r in results if r["hand_object"].get("manipulation_frames")]
    frames = np.asarray([h["manipulation_frames"] for h in ho], float)
    pooled = float((frames * [h["penetration_mean_m"] for h in ho]).sum() / frames.sum()) if len(ho) else None
    return {"contact_ratio": over_sequences([h["contact_ratio"] for h in ho]),
            "penetration_mean_m": over_sequences([h["penetration_mean_m"] for h in ho]),
            "penetration_max_m": over_sequences([h["penetration_max_m"] for h in ho]),
            "pooled_per_frame_penetration_m (earlier variant)": None if pooled is None else round(pooled, 5)}


def paper_take(k) -> dict:
    """The per-take paper figures: skating both ways (whole take and approach)."""
    heels = k.markers[:, k.index.heels]
    g = max(2, int(k.grasp_frame))
    return {"skating_mojo": round(skating_mojo(heels, k.fps), 4),
            "skating_mojo_approach": round(skating_mojo(heels[:g], k.fps), 4),
            "skating_ours (earlier variant)": round(skating_ours(k.markers, k.fps), 4)}

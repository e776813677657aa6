"""Grip hold: the holding hand's fingers keep their grasp while the object is carried.

Stage 4 (object_motion.py) moves the object with the five fingertips relative to the palm, so
every change of the fingers' shape moves the object in the hand. The manipulation's two keyframes
hold the object with the same fingers (the final one carries the first: ``Pipeline._carried_final``),
but the INR's residual over their linear path bends the fingers up to 30-38 deg mid-window (the
corpus holds them still), and the object followed: a median 6 mm of slip over the quality grid's
carried takes, 16 mm over all (docs/grasp.md). A clean-up, like the foot planting: the right
hand's fingers go along the keys' own path, eased (smoothstep, no velocity step at a key), which
is the keys' grip wherever they agree.
``Interaction.render(hold_grip=False)`` gives the INR's own fingers.
"""

from __future__ import annotations

import torch

from ..body.skeleton import RIGHT_HAND_JOINTS

Tensor = torch.Tensor
RIGHT_FINGERS = list(RIGHT_HAND_JOINTS[1:])   # the right hand's finger joints (without the wrist)


def held_fingers(weights, bounds: Tensor | None, tau: Tensor) -> Tensor | None:
    """The right-hand fingers (N, 15, 6) at a segment's taus (N,) along its keys (the INR inputs
    ``weights.theta_1`` / ``theta_T`` (K, 55, 6) of its K chained windows, ``bounds`` (K+1,) or None
    for one window); None when the weights do not carry their keys (a baseline's)."""
    th1, thT = getattr(weights, "theta_1", None), getattr(weights, "theta_T", None)
    if th1 is None or thT is None:
        return None
    k = th1.shape[0]
    if bounds is None or k == 1:
        idx = torch.zeros_like(tau, dtype=torch.long)
        local = tau
    else:
        b = bounds.to(tau.dtype)
        idx = torch.bucketize(tau, b[1:-1].contiguous(), right=True).clamp(0, k - 1)
        local = (tau - b[idx]) / (b[idx + 1] - b[idx])
    s = local.clamp(0, 1)
    s = (s * s * (3 - 2 * s))[:, None, None]                                    # (N, 1, 1)
    a = th1[:, RIGHT_FINGERS].to(tau.dtype)[idx]                                # (N, 15, 6)
    z = thT[:, RIGHT_FINGERS].to(tau.dtype)[idx]
    return a + s * (z - a)

"""Gait phase of a walk from its feet: the clock the INR's walking windows are conditioned on.

Phase is counted in gait cycles (strides): 0 where the left foot is furthest ahead of the right
along the walking direction (about the left heel strike: at initial contact the leading foot is at
its furthest, Perry & Burnfield), 0.5 at the opposite extreme, linear between them. A window's
clock is the straight line through its events, phi(tau) = phi0 + cycles * tau: a walking person
keeps a near-constant cadence over a 2 s window (stride-time variability ~2-3 %, Hausdorff 2005).
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray
PROMINENCE_M = 0.08   # a step separates the feet by >= ~0.3 m; 8 cm rejects sway and shuffles


def phase_events(sep: Array) -> list[tuple[int, float]]:
    """(frame, phase) of the extremes of the signed fore-aft separation left - right (T,) (m)."""
    from scipy.signal import find_peaks
    hi, _ = find_peaks(sep, prominence=PROMINENCE_M)
    lo, _ = find_peaks(-sep, prominence=PROMINENCE_M)
    return sorted([(int(i), 0.0) for i in hi] + [(int(i), 0.5) for i in lo])


def phase_track(sep: Array) -> Array:
    """Phase (T,) in [0, 1) per frame, NaN outside the first and last event (and across two
    events of the same foot in a row)."""
    ev = phase_events(sep)
    ph = np.full(len(sep), np.nan)
    for (a, pa), (b, pb) in zip(ev, ev[1:]):
        if pa == pb:
            continue
        u = (np.arange(a, b + 1) - a) / max(b - a, 1)
        ph[a:b + 1] = (pa + 0.5 * u) % 1.0
    return ph


def window_clock(sep: Array) -> tuple[float, float]:
    """(phi0 in [0, 1), cycles over the window) of a window's separation track (T,): the line
    through its alternating events; (0, 0) with fewer than two (no walk in the window)."""
    ev = phase_events(sep)
    if len(ev) < 2:
        return 0.0, 0.0
    frames, phases = [ev[0][0]], [ev[0][1]]
    for f, p in ev[1:]:
        step = (p - phases[-1] % 1.0) % 1.0          # 0.5 for the other foot, 0 (-> 1) for the same
        phases.append(phases[-1] + (step if step > 0 else 1.0))
        frames.append(f)
    slope, icpt = np.polyfit(np.asarray(frames, float), np.asarray(phases), 1)
    n = len(sep) - 1
    return float(icpt % 1.0), float(slope * n)


def separation(left: Array, right: Array, direction: Array) -> Array:
    """Signed fore-aft separation (T,) of left and right foot points (T, 3) along a floor
    direction (2,) (x, z)."""
    d = np.asarray(direction, float)
    d = d / max(float(np.linalg.norm(d)), 1e-9)
    return (left[:, [0, 2]] - right[:, [0, 2]]) @ d

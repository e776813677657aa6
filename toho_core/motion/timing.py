"""Timing curves: output time u in [0, 1] -> the INR's temporal coordinate tau in [0, 1].

A curve is a list of control points ``(u, tau)`` with strictly increasing u, non-decreasing tau,
pinned ends (0, 0) and (1, 1), joined by a monotone piecewise cubic Hermite (Fritsch-Carlson /
PCHIP slopes). Monotone *by construction*: the slopes are limited so every segment stays between its
two control values, so the motion never rewinds whatever the user drags. Editing keeps the
invariants (a moved point is clamped between its neighbours), so the GUI never has to validate.

``interp="linear"`` joins the points by straight lines instead (monotone trivially); the ``2x``
preset uses it: tau = min(1, 2u), the motion at twice the speed in half the samples (the paper's
"2x"), then held. Pure numpy (torch only for ``taus``); no Qt.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np
import torch

from ..errors import InputError
from ..limits import MAX_TIMING_POINTS

PRESETS: tuple[str, ...] = ("uniform", "2x", "fast-to-slow", "slow-to-fast", "ease-in-out")
INTERPOLATIONS: tuple[str, ...] = ("pchip", "linear")
FORMAT_VERSION = 1
_MIN_GAP = 1e-4  # smallest u distance between two control points


def _pchip_slopes(u: np.ndarray, tau: np.ndarray, end_slopes: tuple[float | None, float | None]
                  ) -> np.ndarray:
    """Fritsch-Carlson slopes (as scipy's PchipInterpolator) with optional clamped end slopes.

    Every slope m_k satisfies 0 <= m_k <= 3 * min(adjacent secants), the sufficient condition for a
    monotone cubic Hermite; user end slopes are clamped into that range too.
    """
    h = np.diff(u)                    # (K-1,)
    d = np.diff(tau) / h              # secants (K-1,), all >= 0
    k = len(u)
    m = np.zeros(k)
    if k == 2:
        m[:] = d[0]
    else:
        w1 = 2 * h[1:] + h[:-1]
        w2 = h[1:] + 2 * h[:-1]
        both = (d[:-1] > 0) & (d[1:] > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            hm = (w1 + w2) / (w1 / d[:-1] + w2 / d[1:])
        m[1:-1] = np.where(both, hm, 0.0)

        def end(h0, h1, d0, d1):
            s = ((2 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
            if s <= 0 or d0 <= 0:
                return 0.0
            if d1 <= 0 and s > 3 * d0:
                return 3 * d0
            return min(s, 3 * d0)
        m[0] = end(h[0], h[1], d[0], d[1])
        m[-1] = end(h[-1], h[-2], d[-1], d[-2])
    for idx, seg in ((0, 0), (-1, -1)):
        s = end_slopes[0 if idx == 0 else 1]
        if s is not None:
            m[idx] = float(np.clip(s, 0.0, 3 * d[seg]))
    return m


@dataclass
class TimingCurve:
    """Monotone timing curve. ``points`` is a list of ``(u, tau)``; ends pinned at (0,0) and (1,1).

    ``end_slopes``: optional d tau / d u at u=0 and u=1 (None: PCHIP's own end rule); the
    ease-in-out preset uses (0, 0). ``interp``: "pchip" (smooth) or "linear" (straight segments).
    """

    points: list[tuple[float, float]] = field(default_factory=lambda: [(0.0, 0.0), (1.0, 1.0)])
    end_slopes: tuple[float | None, float | None] = (None, None)
    interp: str = "pchip"
    name: str = "custom"

    def __post_init__(self) -> None:
        self.points = [(float(a), float(b)) for a, b in self.points]
        # a tuple of any length here: _validate refuses all but two
        self.end_slopes = tuple(None if s is None else float(s) for s in self.end_slopes)  # type: ignore[assignment]
        self._validate()

    # ------------------------------------------------------------------ invariants
    def _validate(self) -> None:
        p = self.points
        if len(p) < 2:
            raise InputError("a timing curve needs at least its two end points")
        if p[0] != (0.0, 0.0) or p[-1] != (1.0, 1.0):
            raise InputError(f"timing curve must start at (0, 0) and end at (1, 1), got {p[0]} .. {p[-1]}")
        u = np.array([a for a, _ in p])
        t = np.array([b for _, b in p])
        if not np.all(np.isfinite(u)) or not np.all(np.isfinite(t)):
            raise InputError("timing curve points must be finite")
        if np.any(np.diff(u) <= 0):
            raise InputError("timing curve u values must be strictly increasing")
        if np.any(np.diff(t) < 0) or t.min() < 0 or t.max() > 1:
            raise InputError("timing curve tau values must be non-decreasing within [0, 1] "
                             "(a curve that goes back would rewind the motion)")
        if self.interp not in INTERPOLATIONS:
            raise InputError(f"timing curve interpolation must be one of {INTERPOLATIONS}, "
                             f"got '{self.interp}'")
        if len(self.end_slopes) != 2 or any(s is not None and not (math.isfinite(s) and s >= 0)
                                            for s in self.end_slopes):
            raise InputError(f"end slopes must be two values >= 0 or None, got {self.end_slopes}")
        self._cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def _coeffs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cache = getattr(self, "_cache", None)
        if cache is None:
            u = np.array([a for a, _ in self.points])
            t = np.array([b for _, b in self.points])
            m = np.diff(t) / np.diff(u) if self.interp == "linear" else \
                _pchip_slopes(u, t, self.end_slopes)
            cache = self._cache = (u, t, m)
        return cache

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, u):
        """tau(u) for a float, numpy array or torch tensor (returns the same kind); u clamped to [0,1]."""
        is_t = torch.is_tensor(u)
        arr = u.detach().cpu().double().numpy() if is_t else np.asarray(u, dtype=np.float64)
        out = self._eval(arr, 0)
        if is_t:
            return torch.as_tensor(out, dtype=u.dtype if u.is_floating_point() else torch.float32,
                                   device=u.device)
        return float(out) if np.ndim(u) == 0 else out

    def derivative(self, u):
        """d tau / d u (the playback speed of the motion) at u; same input kinds as ``evaluate``."""
        arr = np.asarray(u.detach().cpu().double().numpy() if torch.is_tensor(u) else u, np.float64)
        out = self._eval(arr, 1)
        return float(out) if np.ndim(u) == 0 else out

    def _eval(self, x: np.ndarray, order: int) -> np.ndarray:
        uk, tk, mk = self._coeffs()
        x = np.clip(x, 0.0, 1.0)
        i = np.clip(np.searchsorted(uk, x, side="right") - 1, 0, len(uk) - 2)
        h = uk[i + 1] - uk[i]
        s = (x - uk[i]) / h
        y0, y1 = tk[i], tk[i + 1]
        if self.interp == "linear":
            return y0 + s * (y1 - y0) if order == 0 else mk[i] + 0 * s
        m0, m1 = mk[i] * h, mk[i + 1] * h
        if order == 0:
            s2, s3 = s * s, s * s * s
            y = (2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * y1 \
                + (s3 - s2) * m1
            return np.clip(y, y0, y1)  # round-off never leaves the segment: monotone exactly
        s2 = s * s
        dy = (6 * s2 - 6 * s) * y0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * y1 + (3 * s2 - 2 * s) * m1
        return np.maximum(dy / h, 0.0)

    # ------------------------------------------------------------------ editing
    def _clamp(self, i: int, u: float, tau: float) -> tuple[float, float]:
        (u0, t0), (u1, t1) = self.points[i - 1], self.points[i + 1]
        u = float(np.clip(u, u0 + _MIN_GAP, u1 - _MIN_GAP))
        tau = float(np.clip(tau, t0, t1))
        return u, tau

    def move_point(self, i: int, u: float, tau: float) -> tuple[float, float]:
        """Move interior point i, clamped between its neighbours; returns where it went.

        The end points are pinned: moving them returns them unchanged.
        """
        n = len(self.points)
        if not -n <= i < n:
            raise InputError(f"no control point {i} (the curve has {n})")
        i %= n
        if i in (0, n - 1):
            return self.points[i]
        if self.points[i + 1][0] - self.points[i - 1][0] <= 2 * _MIN_GAP:
            return self.points[i]
        self.points[i] = self._clamp(i, u, tau)
        self._cache = None
        self.name = "custom"
        return self.points[i]

    def add_point(self, u: float, tau: float | None = None) -> int:
        """Insert a point at u (tau defaults to the curve's value there, so the shape is kept
        nearly unchanged); tau is clamped between the neighbours. Returns its index."""
        u = float(u)
        uk = [a for a, _ in self.points]
        if not (0.0 < u < 1.0):
            raise InputError(f"a new control point needs 0 < u < 1, got {u}")
        j = int(np.searchsorted(uk, u))
        if min(abs(u - uk[j - 1]), abs(uk[j] - u)) < _MIN_GAP:
            raise InputError(f"a control point already sits at u={u:.4f}")
        tau = self.evaluate(u) if tau is None else float(tau)
        tau = float(np.clip(tau, self.points[j - 1][1], self.points[j][1]))
        self.points.insert(j, (u, tau))
        self._cache = None
        self.name = "custom"
        return j

    def remove_point(self, i: int) -> None:
        """Remove interior point i (the pinned end points cannot be removed)."""
        n = len(self.points)
        if not -n <= i < n:
            raise InputError(f"no control point {i} (the curve has {n})")
        i %= n
        if i in (0, n - 1):
            raise InputError("the end points of a timing curve cannot be removed")
        del self.points[i]
        self._cache = None
        self.name = "custom"

    def set_end_slopes(self, start: float | None, end: float | None) -> None:
        self.end_slopes = (start, end)
        self._validate()
        self.name = "custom"

    def copy(self) -> TimingCurve:
        return TimingCurve(list(self.points), self.end_slopes, self.interp, self.name)

    # ------------------------------------------------------------------ presets
    @classmethod
    def preset(cls, name: str, ratio: float = 4.0, n_points: int = 5) -> TimingCurve:
        """A named curve. ``ratio``: first/last interval length of the geometric presets.

        uniform: tau = u. 2x: tau = min(1, 2u) (linear). fast-to-slow / slow-to-fast: frame intervals
        a geometric sequence (continuous form tau = (1 - q^u) / (1 - q), q = 1/ratio or ratio),
        sampled at ``n_points`` control points with exact end slopes. ease-in-out: smoothstep
        (zero speed at both ends).
        """
        if name == "uniform":
            return cls(name="uniform")
        if name == "2x":
            return cls([(0.0, 0.0), (0.5, 1.0), (1.0, 1.0)], interp="linear", name="2x")
        if name == "ease-in-out":
            return cls(end_slopes=(0.0, 0.0), name="ease-in-out")
        if name in ("fast-to-slow", "slow-to-fast"):
            if not ratio > 1:
                raise InputError(f"geometric preset ratio must be > 1, got {ratio}")
            q = 1.0 / ratio if name == "fast-to-slow" else ratio
            u = np.linspace(0.0, 1.0, max(2, n_points))
            tau = (1 - q ** u) / (1 - q)
            slope = -math.log(q) * q ** u / (1 - q)
            pts = [(float(a), float(b)) for a, b in zip(u, tau)]
            pts[0], pts[-1] = (0.0, 0.0), (1.0, 1.0)
            return cls(pts, (float(slope[0]), float(slope[-1])), name=name)
        raise InputError(f"unknown timing preset '{name}' (choose from {', '.join(PRESETS)})")

    # ------------------------------------------------------------------ serialization
    def to_dict(self) -> dict:
        return {"version": FORMAT_VERSION, "name": self.name, "interp": self.interp,
                "points": [[a, b] for a, b in self.points], "end_slopes": list(self.end_slopes)}

    @classmethod
    def from_dict(cls, d: dict) -> TimingCurve:
        if not isinstance(d, dict) or "points" not in d:
            raise InputError("not a timing curve (no 'points')")
        v = d.get("version", 1)
        if isinstance(v, bool) or not isinstance(v, int):
            raise InputError(f"timing curve version must be a whole number, got {v!r}")
        if v > FORMAT_VERSION:
            raise InputError(f"timing curve format {v} is newer than this software understands")
        if not isinstance(d["points"], list) or len(d["points"]) > MAX_TIMING_POINTS:
            raise InputError(f"a timing curve has at most {MAX_TIMING_POINTS} points, given as a "
                             "list of [u, tau] pairs")
        try:
            pts = [(float(a), float(b)) for a, b in d["points"]]
            slopes = tuple(d.get("end_slopes", (None, None)))
        except (TypeError, ValueError) as e:
            raise InputError(f"timing curve points are malformed ({e})") from e
        return cls(pts, slopes, str(d.get("interp", "pchip")), str(d.get("name", "custom"))[:200])

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    @classmethod
    def from_json(cls, s: str) -> TimingCurve:
        try:
            d = json.loads(s)
        except json.JSONDecodeError as e:
            raise InputError(f"timing curve JSON is invalid ({e})") from e
        return cls.from_dict(d)


def preset(name: str, **kw) -> TimingCurve:
    return TimingCurve.preset(name, **kw)


def taus(curve: TimingCurve | None, n_frames: int, dtype=torch.float32) -> torch.Tensor:
    """(n_frames,) tau values at uniformly spaced output times u = linspace(0, 1, n_frames)."""
    if n_frames < 1:
        raise InputError(f"n_frames must be >= 1, got {n_frames}")
    u = np.linspace(0.0, 1.0, n_frames)
    t = u if curve is None else curve.evaluate(u)
    return torch.as_tensor(np.asarray(t, np.float64), dtype=dtype)


def sample_at(table: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
    """Linear interpolation of ``table`` (S, ...), sampled at S uniform taus on [0, 1], at tau (N,)
    -> (N, ...). What a variant plans once over a segment (feet, contact hold), a render reads."""
    x = tau.clamp(0, 1) * (table.shape[0] - 1)
    i0 = x.floor().long().clamp(max=table.shape[0] - 2)
    w = (x - i0).to(table.dtype).reshape((-1,) + (1,) * (table.dim() - 1))
    return table[i0] * (1 - w) + table[i0 + 1] * w

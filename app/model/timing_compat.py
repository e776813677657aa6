"""The timing curve the document edits: ``toho_core.motion.timing`` when it exists.

Until the core's module lands, a small stand-in with the same API keeps the studio usable
(points, move_point, add_point, remove_point, preset, evaluate, to_dict/from_dict, taus).
"""

from __future__ import annotations

try:  # the core's implementation is the one that counts
    from toho_core.motion.timing import TimingCurve, taus  # type: ignore[attr-defined]
    CORE_TIMING = True
except ImportError:  # pragma: no cover - only before the core module exists
    CORE_TIMING = False
    import numpy as np

    PRESETS = ("uniform", "2x", "ease-in-out", "fast-to-slow", "slow-to-fast")
    _EPS = 1e-3

    class TimingCurve:  # type: ignore[no-redef]
        """Monotone piecewise-cubic (PCHIP) map u -> tau through control points."""

        def __init__(self, points=None) -> None:
            self.points: list[tuple[float, float]] = [tuple(map(float, p)) for p in
                                                      (points or [(0.0, 0.0), (1.0, 1.0)])]

        @classmethod
        def preset(cls, name: str) -> "TimingCurve":
            u = np.linspace(0, 1, 5)
            if name == "uniform":
                return cls([(0.0, 0.0), (1.0, 1.0)])
            if name == "2x":
                return cls([(0.0, 0.0), (0.5, 1.0), (1.0, 1.0)])
            if name == "ease-in-out":
                return cls(list(zip(u, 0.5 - 0.5 * np.cos(np.pi * u))))
            if name == "fast-to-slow":
                return cls(list(zip(u, 1 - (1 - u) ** 2)))
            if name == "slow-to-fast":
                return cls(list(zip(u, u ** 2)))
            raise ValueError(f"unknown preset {name!r}")

        def _clamp(self, i: int, u: float, tau: float) -> tuple[float, float]:
            n = len(self.points)
            if i == 0:
                return 0.0, 0.0
            if i == n - 1:
                return 1.0, 1.0
            lo_u, lo_t = self.points[i - 1]
            hi_u, hi_t = self.points[i + 1]
            return (float(np.clip(u, lo_u + _EPS, hi_u - _EPS)), float(np.clip(tau, lo_t, hi_t)))

        def move_point(self, i: int, u: float, tau: float) -> None:
            self.points[i] = self._clamp(i, u, tau)

        def add_point(self, u: float, tau: float | None = None) -> int:
            u = float(np.clip(u, _EPS, 1 - _EPS))
            tau = float(self.evaluate(u)) if tau is None else float(tau)
            i = int(np.searchsorted([p[0] for p in self.points], u))
            self.points.insert(i, (u, tau))
            self.points[i] = self._clamp(i, u, tau)
            return i

        def remove_point(self, i: int) -> None:
            if 0 < i < len(self.points) - 1:
                del self.points[i]

        def evaluate(self, u):
            from scipy.interpolate import PchipInterpolator
            p = np.asarray(self.points, dtype=np.float64)
            f = PchipInterpolator(p[:, 0], p[:, 1])
            return np.clip(f(np.clip(u, 0.0, 1.0)), 0.0, 1.0)

        def to_dict(self) -> dict:
            return {"points": [list(p) for p in self.points]}

        @classmethod
        def from_dict(cls, d: dict) -> "TimingCurve":
            return cls([tuple(p) for p in d["points"]])

    def taus(curve: TimingCurve, n: int):
        import torch
        return torch.as_tensor(curve.evaluate(np.linspace(0, 1, n)), dtype=torch.float32)

__all__ = ["TimingCurve", "taus", "CORE_TIMING"]

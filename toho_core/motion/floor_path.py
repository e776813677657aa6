"""The walking path on the floor: from the start (facing where the person faces) to the standing
spot (arriving along the grasp's heading), around the table when the straight line would cross it.

A person turns while stepping off rather than spinning on the spot, and cannot walk a corner
sharper than about half a metre in radius at a normal speed (turning gait: Hase & Stein 1999,
"Turning strategies during human walking"; a 0.5-1 m radius at 1 m/s). So the path is made of
Dubins legs (the shortest turn-straight-turn curves with a bounded turn radius, Dubins 1957) from
the start heading, through the corners of the table's footprint grown by the body's half-width plus
a margin when the straight way is blocked (the shortest way on their visibility graph), into a
straight arrival along the grasp's heading. The side around the table is the shorter one; a variant may
take the other when the two differ by less than ``SIDE_TIE_M`` (two people walk around a table
either way). Pure numpy: the corpus synthesizer and the pipeline can share it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Array = np.ndarray
TURN_RADIUS_M = 0.55      # tightest walking turn (m)
BODY_RADIUS_M = 0.28      # half the shoulder width plus the arm's swing (m): the path's clearance
MARGIN_M = 0.12           # extra room a walker keeps from a table edge (m)
PIVOT_M_PER_RAD = 0.4
SIDE_TIE_M = 0.6          # routes around the table that differ by less than this are both natural
DS = 0.01                 # path sampling (m)
# a turn on the spot costs as much as this much walking per radian (two or three small steps turn a
# person by 90 deg in about the time of one stride, Hase & Stein 1999): below it, a loop is longer


def direction(yaw: float | Array) -> Array:
    """Unit floor direction(s) (..., 2) as (x, z) for yaw about +Y (0 faces +Z)."""
    yaw = np.asarray(yaw, float)
    return np.stack([np.sin(yaw), np.cos(yaw)], -1)


@dataclass(frozen=True)
class Box:
    """An axis-aligned obstacle footprint on the floor: centre (x, z) and half extents (x, z)."""

    centre: tuple[float, float]
    half: tuple[float, float]

    def grown(self, r: float) -> Box:
        return Box(self.centre, (self.half[0] + r, self.half[1] + r))

    def inside(self, p: Array) -> Array:
        """(..., 2) points -> (...,) bool, strictly inside."""
        d = np.abs(np.asarray(p) - np.asarray(self.centre))
        return (d[..., 0] < self.half[0]) & (d[..., 1] < self.half[1])

    def corners(self) -> Array:
        cx, cz = self.centre
        hx, hz = self.half
        return np.array([[cx - hx, cz - hz], [cx + hx, cz - hz], [cx + hx, cz + hz], [cx - hx, cz + hz]])


@dataclass
class FloorPath:
    """A walked path: points (N, 2) every DS metres, headings (N,) (rad, unwrapped), arc length s
    (N,), and the turn on the spot (rad) a start facing away makes before it."""

    pts: Array
    yaw: Array
    s: Array
    pivot: float = 0.0     # turn on the spot before the first step (rad, + = left): path yaw[0] - start yaw

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def at(self, s: Array | float) -> tuple[Array, Array]:
        """Point(s) (..., 2) and heading(s) (...,) at arc length s (clamped to the path)."""
        s = np.clip(np.asarray(s, float), 0.0, self.length)
        p = np.stack([np.interp(s, self.s, self.pts[:, k]) for k in (0, 1)], -1)
        return p, np.interp(s, self.s, self.yaw)

    def clearance(self, box: Box, upto_m: float | None = None) -> float:
        """Smallest distance (m) from the path (its first ``upto_m`` metres) to the box (negative:
        the path enters it)."""
        pts = self.pts if upto_m is None else self.pts[self.s <= upto_m]
        d = np.abs(pts - np.asarray(box.centre)) - np.asarray(box.half)
        out = np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(d.max(-1), 0.0)
        return float(out.min())


def _segment_hits(a: Array, b: Array, box: Box) -> bool:
    """Does the segment a -> b pass through the box? (sampled every 2 cm)"""
    n = max(2, int(np.linalg.norm(b - a) / 0.02) + 1)
    u = np.linspace(0.0, 1.0, n)[:, None]
    return bool(box.inside(a + u * (b - a)).any())


def _visible(p: Array, q: Array, box: Box) -> bool:
    # shrunk by a millimetre: a route may run along the grown box's sides and through its corners
    return not _segment_hits(p, q, box.grown(-1e-3))


def _shortest(a: Array, b: Array, nodes: list[Array], box: Box) -> list[Array] | None:
    """Shortest waypoint list a -> b through ``nodes`` (Dijkstra on the visibility graph)."""
    pts = [a, *nodes, b]
    n = len(pts)
    dist = [np.inf] * n
    prev = [-1] * n
    dist[0] = 0.0
    todo = set(range(n))
    while todo:
        u = min(todo, key=lambda i: dist[i])
        if not np.isfinite(dist[u]) or u == n - 1:
            break
        todo.remove(u)
        for v in todo:
            if _visible(pts[u], pts[v], box):
                d = dist[u] + float(np.linalg.norm(pts[v] - pts[u]))
                if d < dist[v]:
                    dist[v], prev[v] = d, u
    if not np.isfinite(dist[n - 1]):
        return None
    way, i = [], n - 1
    while i > 0:
        way.append(pts[i])
        i = prev[i]
    return way[::-1]


def _routes(a: Array, b: Array, box: Box) -> list[list[Array]]:
    """Waypoint lists a -> b, shortest first: straight when clear, else round the box's corners,
    and the way round its other side (the corners the first route does not use)."""
    if not _segment_hits(a, b, box):
        return [[b]]
    corners = list(box.corners())
    first = _shortest(a, b, corners, box)
    if first is None:
        return [[b]]
    used = {tuple(np.round(w, 9)) for w in first[:-1]}
    other = _shortest(a, b, [c for c in corners if tuple(np.round(c, 9)) not in used], box)
    return [first] + ([other] if other is not None else [])


def _route_length(a: Array, way: list[Array]) -> float:
    pts = [a, *way]
    return sum(float(np.linalg.norm(q - p)) for p, q in zip(pts, pts[1:]))


def _dubins_csc(p0: Array, yaw0: float, p1: Array, yaw1: float, r: float) -> tuple[Array, Array] | None:
    """The shortest turn-straight-turn path (Dubins' LSL, RSR, LSR, RSL words) from (p0, yaw0) to
    (p1, yaw1) with turns of radius r, sampled every DS; None if no such word exists (too close)."""
    def centre(p, yaw, side):           # side +1: turning left (towards +yaw)
        left = np.array([np.cos(yaw), -np.sin(yaw)])   # the walker's left for heading yaw
        return p + side * r * left
    best = None
    for s0 in (1, -1):
        for s1 in (1, -1):
            c0, c1 = centre(p0, yaw0, s0), centre(p1, yaw1, s1)
            d = c1 - c0
            dl = float(np.linalg.norm(d))
            if s0 == s1:
                theta = float(np.arctan2(d[0], d[1]))             # straight part parallel to c0->c1
                straight = dl
            else:
                if dl < 2 * r:
                    continue
                straight = float(np.sqrt(dl ** 2 - 4 * r ** 2))
                # heading of the inner tangent: rotate c0->c1 by the tangent angle towards the turn
                theta = float(np.arctan2(d[0], d[1])) + s0 * np.arcsin(2 * r / dl)
            a0 = ((theta - yaw0) * s0) % (2 * np.pi)             # first turn (rad, >= 0)
            a1 = ((yaw1 - theta) * s1) % (2 * np.pi)
            total = r * (a0 + a1) + straight
            if best is None or total < best[0]:
                best = (total, s0, a0, straight, s1, a1)
    if best is None:
        return None
    _, s0, a0, straight, s1, a1 = best
    pts, yaws = [np.asarray(p0, float)], [float(yaw0)]
    p, yaw = pts[0].copy(), float(yaw0)
    for side, length, kind in ((s0, r * a0, "turn"), (0, straight, "line"), (s1, r * a1, "turn")):
        n = int(np.ceil(length / DS))
        for _ in range(n):
            step = length / n
            if kind == "turn":
                yaw += side * step / r
            p = p + step * direction(yaw)
            pts.append(p.copy())
            yaws.append(yaw)
    return np.array(pts), np.array(yaws)


def _len(leg: tuple[Array, Array]) -> float:
    return float(np.linalg.norm(np.diff(leg[0], axis=0), axis=1).sum())


def _leg(p0: Array, yaw0: float, p1: Array, yaw1: float, radius: float) -> tuple[Array, Array]:
    """One Dubins leg: the widest turn radius (radius, then tighter) that does not loop (within
    1.3 x the shortest of the radii tried); a straight step when the two are a hand's width apart."""
    legs = []
    for r in (radius, 0.7 * radius, 0.45 * radius, 0.25 * radius):
        leg = _dubins_csc(p0, yaw0, p1, yaw1, r)
        if leg is not None:
            legs.append(leg)
    if not legs:
        return np.stack([p0, p1]), np.array([yaw0, yaw1])
    shortest = min(_len(g) for g in legs)
    return next(g for g in legs if _len(g) <= 1.3 * shortest + 1e-9)


def plan_path(start: Array, start_yaw: float, goal: Array, goal_yaw: float, table: Box | None = None,
              arrive_m: float = 0.6, prefer_side: int = 0, radius: float = TURN_RADIUS_M) -> FloorPath:
    """The path from ``start`` (x, z) facing ``start_yaw`` to ``goal`` arriving along ``goal_yaw``.

    arrive_m: the last stretch is straight along goal_yaw (the person steps in facing the object).
    prefer_side: 0 the shorter way around the table; +-1 picks the other one when both are within
    SIDE_TIE_M of each other (a variant's choice).
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    pre = goal - direction(goal_yaw) * arrive_m
    grown = table.grown(BODY_RADIUS_M + MARGIN_M) if table is not None else None
    if grown is not None and grown.inside(pre):      # no room to arrive straight: arrive shorter
        for f in (0.5, 0.25, 0.0):
            pre = goal - direction(goal_yaw) * arrive_m * f
            if not grown.inside(pre):
                break
    routes = _routes(start, pre, grown) if grown is not None else [[pre]]
    if grown is not None and grown.inside(start):  # starting against the table: step away first
        routes = [[pre]]
    routes.sort(key=lambda w: _route_length(start, w))
    pick = routes[0]
    if prefer_side and len(routes) > 1 and \
            _route_length(start, routes[1]) - _route_length(start, routes[0]) < SIDE_TIE_M:
        pick = routes[1] if prefer_side > 0 else routes[0]
    # Dubins legs (shortest turn-straight-turn at the walking turn radius) through each corner,
    # passing it along the bisector of the way in and the way out, into the arrival stretch
    way = [start, *pick]
    heads = [float(start_yaw)]
    for k in range(1, len(way) - 1):
        d_in, d_out = way[k] - way[k - 1], way[k + 1] - way[k]
        b_ = d_in / max(np.linalg.norm(d_in), 1e-9) + d_out / max(np.linalg.norm(d_out), 1e-9)
        heads.append(float(np.arctan2(b_[0], b_[1])))
    heads.append(float(goal_yaw))
    pts, yaws = start[None], np.array([float(start_yaw)])
    pivot = 0.0
    for k in range(len(way) - 1):
        leg = _leg(pts[-1], float(yaws[-1]), way[k + 1], heads[k + 1], radius)
        if k == 0:  # a person facing away turns on the spot before stepping off rather than loop
            d = way[1] - start
            turn = float((np.arctan2(d[0], d[1]) - start_yaw + np.pi) % (2 * np.pi) - np.pi)
            straight = _leg(start, start_yaw + turn, way[1], heads[1], radius)
            if _len(straight) + PIVOT_M_PER_RAD * abs(turn) < _len(leg):
                leg, pivot = straight, turn
                pts, yaws = start[None], np.array([float(start_yaw + turn)])
        pts = np.concatenate([pts, leg[0][1:]])
        yaws = np.concatenate([yaws, leg[1][1:]])
    n = max(1, int(np.ceil(np.linalg.norm(goal - pre) / DS)))
    u = np.linspace(0.0, 1.0, n + 1)[1:, None]
    pts = np.concatenate([pts, pre + u * (goal - pre)])
    yaws = np.concatenate([yaws, np.full(n, yaws[-1])])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    yaws = np.unwrap(yaws)
    return FloorPath(pts, yaws, s, pivot)

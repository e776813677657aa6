"""Procedural, watertight, hand-sized object meshes with grasp regions.

Object frame: +Y up (the object's resting orientation on a table), metres, origin at the centre of
the bounding box, so the object stands on a table at height h with ``transl_y = h + height / 2``.
Each shape is built as closed surfaces only (surfaces of revolution closed at the axis, tubes with
caps, boxes, spheres), so every connected piece is watertight without booleans. Sizes are drawn
from a ``numpy.random.Generator``: the same seed gives the same mesh.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

import numpy as np
import trimesh

Array = np.ndarray


@dataclass
class GraspRegion:
    """Where and how a right hand may hold an object (object frame).

    The hand's palm faces along ``normal`` (into the object) with its thumb side along ``axis``;
    fingers wrap around ``axis``. The region may be swept by rotating it about ``sym_axis``
    through ``sym_point`` by an angle in ``sym_range`` (rotational symmetry or a range of grips).
    """

    name: str
    centre: Array                  # (3,)
    axis: Array                    # (3,) unit, thumb direction
    normal: Array                  # (3,) unit, palm normal (into the object), orthogonal to axis
    radius: float                  # rough half-thickness of the held part (initial palm offset)
    sym_axis: Array = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    sym_point: Array = field(default_factory=lambda: np.zeros(3))
    sym_range: tuple[float, float] = (-np.pi, np.pi)
    oblique: float = 0.0           # turn the thumb axis about the palm normal (tool handles lie
                                   # across the palm obliquely, not along the thumb)

    def at(self, angle: float) -> tuple[Array, Array, Array]:
        """(centre, thumb axis, palm normal) of the region rotated by ``angle`` about its symmetry axis."""
        from ...geometry.rotations import rot_axis
        r = rot_axis(self.sym_axis, angle)
        c = r @ (self.centre - self.sym_point) + self.sym_point
        n = r @ self.normal
        a = r @ self.axis
        if self.oblique:
            a = rot_axis(n, self.oblique) @ a
        return c, a, n


@dataclass
class ObjectShape:
    """A generated object: mesh (object frame), grasp regions and what it can be used for."""

    name: str
    mesh: trimesh.Trimesh
    grasps: list[GraspRegion]
    tasks: tuple[str, ...]
    params: dict
    facing: Array | None = None    # (3,) object-frame direction that should point at the person...
    facing_offset: float = 0.0     # ...turned by this yaw (rad, +Y); e.g. a mug handle to the right
    overhang: float = 0.0          # how far the first grasp centre should stick out past the table edge

    @property
    def height(self) -> float:
        return float(self.mesh.extents[1])


ALL_TASKS = ("lift", "pass", "offhand", "drink", "pour", "inspect")
CONTAINER_TASKS = ALL_TASKS
SOLID_TASKS = ("lift", "pass", "offhand", "inspect")


# ----------------------------------------------------------------------------- primitives

def lathe(profile: list[tuple[float, float]], segments: int = 32) -> trimesh.Trimesh:
    """Closed surface of revolution about +Y from a profile [(r, y), ...].

    The profile must start and end on the axis (r = 0); it runs outside-up and (for vessels)
    inside-down, so the result is one closed, watertight surface.
    """
    prof = np.asarray(profile, dtype=np.float64)
    assert prof[0, 0] == 0 and prof[-1, 0] == 0, "profile must start and end on the axis"
    ang = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    cs, sn = np.cos(ang), np.sin(ang)
    verts = [np.array([[0.0, prof[0, 1], 0.0]])]
    rings = []
    idx = 1
    for r, y in prof[1:-1]:
        verts.append(np.stack([r * cs, np.full(segments, y), r * sn], 1))
        rings.append(np.arange(idx, idx + segments))
        idx += segments
    verts.append(np.array([[0.0, prof[-1, 1], 0.0]]))
    top = idx
    faces = []
    nxt = np.roll(np.arange(segments), -1)
    first = rings[0]
    faces += [[0, first[nxt[i]], first[i]] for i in range(segments)]
    for a, b in zip(rings[:-1], rings[1:]):
        for i in range(segments):
            faces.append([a[i], a[nxt[i]], b[nxt[i]]])
            faces.append([a[i], b[nxt[i]], b[i]])
    last = rings[-1]
    faces += [[top, last[i], last[nxt[i]]] for i in range(segments)]
    mesh = trimesh.Trimesh(np.concatenate(verts), np.array(faces), process=True)
    _orient_outward(mesh)
    return mesh


def tube(path: Array, radius: float, sides: int = 14) -> trimesh.Trimesh:
    """A closed tube of constant radius along a polyline path (N, 3), capped at both ends."""
    path = np.asarray(path, dtype=np.float64)
    n = len(path)
    tang = np.gradient(path, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    ref = np.array([0.0, 1.0, 0.0]) if abs(tang[0, 1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    verts, rings = [], []
    u_prev = None
    for i in range(n):
        u = ref - (ref @ tang[i]) * tang[i] if u_prev is None else u_prev - (u_prev @ tang[i]) * tang[i]
        u /= np.linalg.norm(u)
        w = np.cross(tang[i], u)
        u_prev = u
        ang = np.linspace(0, 2 * np.pi, sides, endpoint=False)
        verts.append(path[i] + radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w))
        rings.append(np.arange(i * sides, (i + 1) * sides))
    verts = np.concatenate(verts)
    c0, c1 = len(verts), len(verts) + 1
    verts = np.concatenate([verts, path[:1], path[-1:]])
    nxt = np.roll(np.arange(sides), -1)
    faces = []
    for a, b in zip(rings[:-1], rings[1:]):
        for i in range(sides):
            faces += [[a[i], a[nxt[i]], b[nxt[i]]], [a[i], b[nxt[i]], b[i]]]
    faces += [[c0, rings[0][nxt[i]], rings[0][i]] for i in range(sides)]
    faces += [[c1, rings[-1][i], rings[-1][nxt[i]]] for i in range(sides)]
    mesh = trimesh.Trimesh(verts, np.array(faces), process=True)
    _orient_outward(mesh)
    return mesh


def _orient_outward(mesh: trimesh.Trimesh) -> None:
    if mesh.volume < 0:
        mesh.invert()


def _combine(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Concatenate closed parts and centre the result on its bounding box."""
    m = cast(trimesh.Trimesh, trimesh.util.concatenate(parts)) if len(parts) > 1 else parts[0]
    m.apply_translation(-m.bounds.mean(0))
    return m


def _vertical_wrap(name: str, y: float, radius: float) -> GraspRegion:
    return GraspRegion(name, np.array([0.0, y, 0.0]), np.array([0.0, 1.0, 0.0]),
                       np.array([0.0, 0.0, 1.0]), radius)


def _shift(regions: list[GraspRegion], offset: Array) -> None:
    for g in regions:
        g.centre = g.centre + offset
        g.sym_point = g.sym_point + offset


def _centred(name: str, m: trimesh.Trimesh, regions: list[GraspRegion], params: dict) -> ObjectShape:
    """A container shape with its bounding-box centre at the origin (its grasp regions moved too)."""
    off = -m.bounds.mean(0)
    m.apply_translation(off)
    _shift(regions, off)
    return ObjectShape(name, m, regions, CONTAINER_TASKS, params)


# ----------------------------------------------------------------------------- the library

def make_bottle(rng: np.random.Generator) -> ObjectShape:
    r = rng.uniform(0.03, 0.042)
    h = rng.uniform(0.18, 0.26)
    rn = rng.uniform(0.011, 0.015)
    body_h = h * rng.uniform(0.55, 0.65)
    prof = [(0, 0), (r * 0.92, 0), (r, 0.006), (r, body_h), (r * 0.75, body_h + 0.25 * (h - body_h)),
            (rn, body_h + 0.6 * (h - body_h)), (rn, h - 0.012), (rn * 1.15, h - 0.012),
            (rn * 1.15, h), (0, h)]
    m = lathe(prof)
    g = [_vertical_wrap("body", body_h * rng.uniform(0.45, 0.6), r)]
    return _centred("bottle", m, g, {"radius": r, "height": h})


def make_glass(rng: np.random.Generator) -> ObjectShape:
    r0 = rng.uniform(0.026, 0.032)
    r1 = r0 * rng.uniform(1.05, 1.25)
    h = rng.uniform(0.09, 0.14)
    wall = 0.004
    base = 0.01
    prof = [(0, 0), (r0, 0), (r1, h), (r1 - wall, h), (r0 - wall, base), (0, base)]
    m = lathe(prof)
    y = h * rng.uniform(0.4, 0.55)
    g = [_vertical_wrap("wall", y, r0 + (r1 - r0) * y / h)]
    return _centred("glass", m, g, {"radius": r0, "height": h})


def make_wineglass(rng: np.random.Generator) -> ObjectShape:
    rb = rng.uniform(0.03, 0.038)
    sr = rng.uniform(0.0045, 0.006)
    sh = rng.uniform(0.06, 0.085)
    bowl_r = rng.uniform(0.035, 0.043)
    bowl_h = rng.uniform(0.08, 0.1)
    wall = 0.0035
    prof = [(0, 0), (rb, 0), (rb, 0.004), (sr * 1.8, 0.01), (sr, 0.02), (sr, sh)]
    ts = np.linspace(0.08, 1.0, 10)
    outer = [(bowl_r * np.sin(0.5 * np.pi * min(1.0, t * 1.25)) * (1 - 0.12 * max(0, t - 0.8) / 0.2),
              sh + bowl_h * t) for t in ts]
    prof += outer
    rim_r, rim_y = outer[-1]
    inner = [(max(r - wall, 0.002), y) for r, y in reversed(outer[2:])]
    prof += [(rim_r - wall, rim_y)] + inner[1:] + [(0, sh + bowl_h * ts[2] + 0.002)]
    m = lathe(prof)
    y = sh + bowl_h * rng.uniform(0.3, 0.45)
    g = [_vertical_wrap("bowl", y, bowl_r * 0.9)]
    return _centred("wineglass", m, g, {"radius": bowl_r, "height": sh + bowl_h})


def make_mug(rng: np.random.Generator) -> ObjectShape:
    r = rng.uniform(0.035, 0.045)
    h = rng.uniform(0.085, 0.11)
    wall = 0.005
    prof = [(0, 0), (r - 0.003, 0), (r, 0.003), (r, h), (r - wall, h), (r - wall, 0.008), (0, 0.008)]
    cup = lathe(prof)
    hr = rng.uniform(0.006, 0.008)           # handle tube radius
    reach = rng.uniform(0.028, 0.036)        # how far the handle sticks out
    y0, y1 = h * 0.22, h * 0.82
    s = np.linspace(0, np.pi, 16)
    yc, ry = 0.5 * (y0 + y1), 0.5 * (y1 - y0)
    path = np.stack([r - 0.001 + reach * np.sin(s), yc - ry * np.cos(s), np.zeros_like(s)], 1)
    handle = tube(path, hr)
    m = _combine([cup, handle])
    off = -trimesh.util.concatenate([cup, handle]).bounds.mean(0)
    bar = np.array([r + reach, yc, 0.0]) + off
    regions = [GraspRegion("handle", bar, np.array([0.0, 1.0, 0.0]), np.array([-1.0, 0.0, 0.0]), hr,
                           sym_axis=np.array([0.0, 1.0, 0.0]), sym_point=bar, sym_range=(-0.35, 0.35)),
               GraspRegion("body", np.array([0.0, h * 0.5, 0.0]) + off, np.array([0.0, 1.0, 0.0]),
                           np.array([0.0, 0.0, 1.0]), r, sym_point=off)]
    return ObjectShape("mug", m, regions, CONTAINER_TASKS, {"radius": r, "height": h},
                       facing=np.array([1.0, 0.0, 0.0]), facing_offset=0.5 * np.pi)


def make_can(rng: np.random.Generator) -> ObjectShape:
    r = rng.uniform(0.028, 0.036)
    h = rng.uniform(0.1, 0.16)
    b = 0.004
    m = lathe([(0, 0), (r - b, 0), (r, b), (r, h - b), (r - b, h), (0, h)])
    g = [_vertical_wrap("body", h * rng.uniform(0.4, 0.6), r)]
    return _centred("cylinder", m, g, {"radius": r, "height": h})


def make_bowl(rng: np.random.Generator) -> ObjectShape:
    r = rng.uniform(0.055, 0.07)
    h = rng.uniform(0.045, 0.065)
    wall = 0.005
    ts = np.linspace(0.0, 1.0, 9)
    outer = [(r * 0.55 + r * 0.45 * np.sin(0.5 * np.pi * t), h * t) for t in ts]
    prof = [(0, 0)] + outer + [(r - wall, h)]
    prof += [(rr - wall, y) for rr, y in reversed(outer[1:-1])] + [(0, wall + 0.002)]
    m = lathe(prof)
    g = [_vertical_wrap("rim", h * 0.72, r * 0.97)]
    return _centred("bowl", m, g, {"radius": r, "height": h})


def make_box(rng: np.random.Generator) -> ObjectShape:
    w = rng.uniform(0.045, 0.07)
    d = rng.uniform(0.035, 0.06)
    h = rng.uniform(0.09, 0.16)
    m = trimesh.creation.box(extents=(w, h, d))
    g = [GraspRegion("side", np.array([0.0, h * rng.uniform(0.0, 0.12), 0.0]), np.array([0.0, 1.0, 0.0]),
                     np.array([0.0, 0.0, 1.0]), 0.5 * d)]
    return ObjectShape("box", m, g, SOLID_TASKS, {"size": (w, h, d)})


def make_sphere(rng: np.random.Generator) -> ObjectShape:
    r = rng.uniform(0.035, 0.05)
    m = trimesh.creation.icosphere(subdivisions=3, radius=r)
    n = np.array([0.0, -np.sin(0.5), np.cos(0.5)])  # palm faces a little downwards
    a = np.array([0.0, np.cos(0.5), np.sin(0.5)])
    g = [GraspRegion("ball", np.zeros(3), a, n, r)]
    return ObjectShape("sphere", m, g, SOLID_TASKS, {"radius": r})


def make_torus(rng: np.random.Generator) -> ObjectShape:
    big = rng.uniform(0.04, 0.055)
    small = rng.uniform(0.012, 0.017)
    m = trimesh.creation.torus(major_radius=big, minor_radius=small, major_sections=40,
                               minor_sections=16)
    # torus() builds it about +Z; lay it flat (axis +Y)
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    _orient_outward(m)
    # palm on top of the tube nearest the person, fingers through the hole, thumb along the tube
    g = [GraspRegion("ring", np.array([0.0, 0.0, -(big + small + 0.01)]), np.array([1.0, 0.0, 0.0]),
                     np.array([0.0, -1.0, 0.0]), small)]
    return ObjectShape("torus", m, g, SOLID_TASKS, {"major": big, "minor": small})


def make_hammer(rng: np.random.Generator) -> ObjectShape:
    hr = rng.uniform(0.012, 0.015)
    hl = rng.uniform(0.2, 0.26)
    head_l = rng.uniform(0.09, 0.12)
    head_s = rng.uniform(0.026, 0.032)
    head = trimesh.creation.box(extents=(head_l, head_s, head_s))
    head.apply_translation([0, head_s / 2 - hr, hl + head_s / 2])  # bottoms level with the handle
    s = np.linspace(0, hl + 0.0005, 12)
    handle = tube(np.stack([np.zeros_like(s), np.zeros_like(s), s], 1), hr, sides=16)
    parts = [handle, head]
    off = -trimesh.util.concatenate(parts).bounds.mean(0)
    m = _combine(parts)
    c = np.array([0.0, 0.0, hl * rng.uniform(0.25, 0.4)]) + off
    g = [GraspRegion("handle", c, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), hr,
                     sym_axis=np.array([0.0, 0.0, 1.0]), sym_point=c, sym_range=(-1.1, 0.2),
                     )]
    return ObjectShape("hammer", m, g, SOLID_TASKS, {"handle_radius": hr, "handle_length": hl},
                       facing=np.array([0.0, 0.0, -1.0]), overhang=0.08)


def make_fryingpan(rng: np.random.Generator) -> ObjectShape:
    r = rng.uniform(0.07, 0.09)
    h = rng.uniform(0.03, 0.04)
    wall = 0.004
    pan = lathe([(0, 0), (r * 0.85, 0), (r, h), (r - wall, h), (r * 0.85 - wall, wall), (0, wall)])
    hr = rng.uniform(0.011, 0.014)
    hl = rng.uniform(0.12, 0.15)
    s = np.linspace(0, hl, 12)
    start = np.array([0.0, h * 0.7, -(r - 0.002)])
    path = start + np.stack([np.zeros_like(s), s * 0.12, -s], 1)
    handle = tube(path, hr, sides=16)
    parts = [pan, handle]
    off = -trimesh.util.concatenate(parts).bounds.mean(0)
    m = _combine(parts)
    c = path[int(len(path) * 0.7)] + off
    ax = -(path[-1] - path[0]) / np.linalg.norm(path[-1] - path[0])
    n0 = np.cross(ax, np.array([0.0, 1.0, 0.0]))
    n0 = -n0 / np.linalg.norm(n0)
    g = [GraspRegion("handle", c, ax, n0, hr, sym_axis=ax, sym_point=c, sym_range=(-1.1, 0.2),
                     )]
    return ObjectShape("fryingpan", m, g, ("lift", "pass", "offhand", "pour", "inspect"),
                       {"radius": r, "handle_length": hl}, facing=np.array([0.0, 0.0, -1.0]),
                       overhang=0.07)


BUILDERS = {
    "bottle": make_bottle, "glass": make_glass, "wineglass": make_wineglass, "mug": make_mug,
    "cylinder": make_can, "bowl": make_bowl, "box": make_box, "sphere": make_sphere,
    "torus": make_torus, "hammer": make_hammer, "fryingpan": make_fryingpan,
}

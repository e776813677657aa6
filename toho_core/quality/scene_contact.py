"""Scene contact: how deep the body (and the object) goes into the table and below the floor.

The table is five boxes in its own frame (origin on the floor under the top's centre, +Y up, x along
its width): the top, from ``height - thickness`` to ``height``, and four square legs under it. Two
geometries exist in the project and both are reproduced here, so the measure sees what is drawn:
- the scene's table (``scene.TableSpec``, which the studio draws with ``app/model/assets.table_meshes``):
  4 cm top, 4 cm square legs centred 4 cm in from each corner;
- the synthesizer's table (``data/synth/scene.table_mesh``): ``TABLE_TOP_THICKNESS`` top, 5 cm
  square legs centred 5 cm in from each corner, turned by its yaw.

Per frame (m, >= 0):
- ``depth``: the deepest point inside a box, i.e. its distance to the nearest box face (a signed
  distance); inside the thin top it is at most half the thickness;
- ``past_edge``: for points inside the top, how far they are in from the nearest edge of the top
  (horizontal) - what a person sees as "the hips 25 cm into the table";
- floor: the deepest point below y = 0.
Body points are the uniform 2000-point surface sample of ``kinematics`` (~3 cm apart; finer than the
4 cm top and legs); the object uses all its mesh vertices (at most ``MAX_OBJECT_POINTS``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.rotations import np_rotation_about_y
from ..metrics import HAND_CONTACT_M
from ..scene import TableSpec
from .kinematics import TakeKinematics

Array = np.ndarray
# Touching is within 5 mm (metrics.HAND_CONTACT_M, the hand-object contact tolerance); a
# point deeper than that inside the table or the floor is through it, not on it.
PENETRATION_TOL_M = HAND_CONTACT_M
MAX_OBJECT_POINTS = 1500
STUDIO_TOP_M, STUDIO_LEG_M = TableSpec.TOP_M, TableSpec.LEG_M   # the scene's table (the studio draws it)


@dataclass(frozen=True)
class Table:
    """A table top with four legs, placed on the floor."""

    centre: tuple[float, float]     # x, z of the top's centre
    size: tuple[float, float]       # extent along the table's x (width) and z (depth), m
    height: float                   # top surface (m)
    yaw: float = 0.0                # rotation about +Y (rad)
    thickness: float = STUDIO_TOP_M
    leg: float = STUDIO_LEG_M       # side of a square leg; its centre is ``leg`` in from the corner

    @classmethod
    def from_scene(cls, scene) -> Table | None:
        """The studio/pipeline table of a :class:`~toho_core.scene.Scene` (None if disabled)."""
        t = scene.table
        if not t.enabled:
            return None
        return cls(tuple(map(float, t.centre)), tuple(map(float, t.size)), float(t.height))  # type: ignore[arg-type]  # 2-vectors (Scene)

    @classmethod
    def from_dict(cls, d: dict | None) -> Table | None:
        """A synthesized sequence's table ({'height', 'centre' (3,), 'size', 'yaw'})."""
        if not d:
            return None
        from ..data.synth.scene import TABLE_LEG, TABLE_TOP_THICKNESS
        c = np.asarray(d["centre"], float)
        return cls((float(c[0]), float(c[-1])), tuple(map(float, d["size"])), float(d["height"]),  # type: ignore[arg-type]  # a 2-vector
                   float(d.get("yaw", 0.0)), TABLE_TOP_THICKNESS, TABLE_LEG)

    def boxes(self) -> tuple[Array, Array]:
        """Box centres (5, 3) and half extents (5, 3) in the table frame; row 0 is the top."""
        w, d = self.size
        h, th, lg = self.height, self.thickness, self.leg
        leg_h = max(h - th, 0.0)
        centres = [(0.0, h - th / 2, 0.0)] + [(sx * (w / 2 - lg), leg_h / 2, sz * (d / 2 - lg))
                                             for sx in (-1, 1) for sz in (-1, 1)]
        halves = [(w / 2, th / 2, d / 2)] + [(lg / 2, leg_h / 2, lg / 2)] * 4
        return np.asarray(centres), np.asarray(halves)

    def to_local(self, p: Array) -> Array:
        """(..., 3) world points -> the table frame."""
        r = np_rotation_about_y(self.yaw)   # table -> world about +Y
        return (p - np.array([self.centre[0], 0.0, self.centre[1]])) @ r

    def over_top(self, p: Array) -> Array:
        """(..., 3) world points -> (...,) bool: above the top's footprint."""
        q = self.to_local(p)
        return (np.abs(q[..., 0]) <= self.size[0] / 2) & (np.abs(q[..., 2]) <= self.size[1] / 2)

    def penetration(self, p: Array) -> dict[str, Array]:
        """(T, N, 3) world points -> per frame (T,) 'top_depth', 'past_edge', 'leg_depth' (m)."""
        centres, halves = self.boxes()
        loc = self.to_local(p)                                                # (T, N, 3)
        t = loc.shape[0]
        out = {k: np.zeros(t) for k in ("top_depth", "past_edge", "leg_depth")}
        # every box lies inside the top's footprint and under the top surface: cull to those points
        cand = (np.abs(loc[..., 0]) < self.size[0] / 2) & (np.abs(loc[..., 2]) < self.size[1] / 2) \
            & (loc[..., 1] < self.height) & (loc[..., 1] > 0)
        ti, ni = np.nonzero(cand)
        if len(ti) == 0:
            return out
        q = np.abs(loc[ti, ni][:, None, :] - centres) - halves                 # (M, 5, 3) < 0 inside
        depth = np.where((q < 0).all(-1), -q.max(-1), 0.0)                      # (M, 5)
        edge = np.where(depth[:, 0] > 0, -q[:, 0, [0, 2]].max(-1), 0.0)         # (M,)
        np.maximum.at(out["top_depth"], ti, depth[:, 0])
        np.maximum.at(out["past_edge"], ti, edge)
        np.maximum.at(out["leg_depth"], ti, depth[:, 1:].max(-1))
        return out


def _frames(x: Array, tol: float) -> list[int]:
    return np.flatnonzero(x > tol).tolist()


def scene_contact(k: TakeKinematics, table: Table | None, tol: float = PENETRATION_TOL_M) -> dict:
    """Body and object against the table and the floor, per frame and summarised."""
    floor = np.maximum(0.0, -k.surface[..., 1].min(-1))                      # (T,)
    v = k.obj_vertices[:: max(1, len(k.obj_vertices) // MAX_OBJECT_POINTS + 1)]
    obj = k.obj_world(v)                                                      # (T, P, 3)
    obj_floor = np.maximum(0.0, -obj[..., 1].min(-1))
    out: dict = {"tolerance_m": tol,
                 "body_floor": _summary(floor, tol), "object_floor": _summary(obj_floor, tol),
                 "table": table is not None}
    per_frame = {"body_floor_m": floor, "object_floor_m": obj_floor}
    if table is not None:
        b = table.penetration(k.surface)
        o = table.penetration(obj)
        body_any = np.maximum(b["top_depth"], b["leg_depth"])
        out["body_table_top"] = {**_summary(b["top_depth"], tol),
                                 "past_edge_max_m": float(b["past_edge"].max()),
                                 "past_edge_frame": int(b["past_edge"].argmax())}
        out["body_table_legs"] = _summary(b["leg_depth"], tol)
        out["body_table"] = _summary(body_any, tol)
        out["object_table"] = _summary(np.maximum(o["top_depth"], o["leg_depth"]), tol)
        per_frame.update(body_table_top_m=b["top_depth"], body_past_edge_m=b["past_edge"],
                         body_table_legs_m=b["leg_depth"], object_table_m=o["top_depth"])
    out["per_frame"] = {key: np.round(val, 4).tolist() for key, val in per_frame.items()}
    return out


def _summary(x: Array, tol: float) -> dict:
    """Worst depth, its frame, and the frames deeper than ``tol``."""
    frames = _frames(x, tol)
    return {"max_m": float(x.max()) if len(x) else 0.0, "frame": int(x.argmax()) if len(x) else 0,
            "frames_over": len(frames), "frames": frames, "pass": not frames}

"""The scene frame's heading: which way the person faces the object when they reach it.

Stage 1's offsets and stage 2's keyframes are learned and generated in a scene frame: origin on the
floor under the object, +Z the way the person faces it. The paper's data (GRAB) has people standing
at the table from the first frame, so there the start pelvis gives that heading. A person who
walks up to a table does not keep the heading they started from: they stand at an edge and face
across it (our corpus always does; a start anywhere around the table walks there). A frame from
the start would turn the final pose and the keyframes by up to 70 deg between two starts of one
scene, which no network can predict from its inputs; the edge's frame is the same for every start.

Generation picks the edge from the scene (:func:`facing_yaw` with the way from the start to the
object); a corpus sequence from where its person faced at the grasp (the same function with the
pelvis's heading there), so both read the same edge.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

NEAR_TABLE_M = 0.15   # an object this far past the top's edge is still reached across that edge
REACH_IN_M = 0.40     # an object this far in from an edge is reached across it (the 5-40 cm)
REACH_WEIGHT = 2.0    # a reach 10 cm deeper weighs as much as half a turn's cosine (cos 0 -> cos 60)


def facing_yaw(obj_xz: Sequence[float] | np.ndarray, toward_xz: Sequence[float] | np.ndarray, table: dict | None = None,
               default: float = 0.0) -> float:
    """Yaw (rad, atan2(x, z) about +Y) of the scene frame's +Z.

    ``toward_xz``: the way the person comes to the object (generation: from the start to it; a
    corpus sequence: the pelvis's heading at the grasp). ``table``: {"centre": (x, z) or (x, y, z),
    "size": (along its x, along its z), "yaw": rad (optional)} or None.

    With the object over the table top (or within ``NEAR_TABLE_M`` of it: a pan's handle past the
    edge): facing across an edge (its inward normal). Of the edges the object is within
    ``REACH_IN_M`` of, the best of nearness and being in line with ``toward`` (nobody walks
    round a table to reach across the far side when the near side will do, nor stretches 20 cm
    further to save a turn); if none, the nearest edge. Without a table
    (or an object beside it): ``toward`` itself (``default`` if it is zero)."""
    ox, oz = float(obj_xz[0]), float(obj_xz[1])
    tx, tz = float(toward_xz[0]), float(toward_xz[1])
    if table is not None:
        c = np.asarray(table["centre"], float).ravel()
        cx, cz = (c[0], c[2]) if len(c) == 3 else (c[0], c[1])
        yaw = float(table.get("yaw", 0.0))
        ax, az = math.cos(yaw), -math.sin(yaw)          # the table's local x in the world (rot_y(yaw))
        bx, bz = math.sin(yaw), math.cos(yaw)           # its local z
        dx, dz = ox - cx, oz - cz
        lx, lz = dx * ax + dz * az, dx * bx + dz * bz   # object in table coordinates
        hx, hz = 0.5 * float(table["size"][0]), 0.5 * float(table["size"][1])
        if abs(lx) <= hx + NEAR_TABLE_M and abs(lz) <= hz + NEAR_TABLE_M:
            # the four edges: (distance of the object in from it, inward normal in the world)
            edges = [(hx - lx, (-ax, -az)), (hx + lx, (ax, az)), (hz - lz, (-bx, -bz)), (hz + lz, (bx, bz))]
            reach = [e for e in edges if e[0] <= REACH_IN_M]
            n = math.hypot(tx, tz)
            if reach and n > 1e-9:
                # cos(angle to the way there) - REACH_WEIGHT * distance / REACH_IN_M
                _, (fx, fz) = max(reach, key=lambda e: (e[1][0] * tx + e[1][1] * tz) / n
                                  - REACH_WEIGHT * e[0] / REACH_IN_M)
            else:
                _, (fx, fz) = min(edges, key=lambda e: e[0])
            return math.atan2(fx, fz)
    return math.atan2(tx, tz) if math.hypot(tx, tz) > 1e-9 else float(default)

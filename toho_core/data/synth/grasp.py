"""Grasp solver: place the right hand on a grasp region and close the fingers onto the surface.

Works for any SMPL-X-layout body: the hand is the body's own right-hand vertices, skinned with the
body's weights. The hand frame (palm normal p, thumb side t, finger direction f = p x t) is read off
the rest T-pose (palms face -Y). Steps: orient the hand to the region (palm along the region normal,
thumb along its axis); slide it in along the normal until the open hand first touches (object
signed distance ~ 1.5 mm, table top included); then close each finger joint by joint (proximal,
middle, distal) until that finger's moving part touches (SDF ~ 0.5 mm). The result is accepted when
the deepest hand vertex is less than ``max_penetration`` inside and at least three fingertips touch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import torch

from ...body.skeleton import JOINT_INDEX
from ...geometry.rotations import rot_axis
from ...geometry.sdf import ObjectSDF
from ...metrics import HAND_CONTACT_M
from .kinematics import frame_from
from .shapes import GraspRegion

FINGERS = ("index", "middle", "pinky", "ring", "thumb")
# flexion limits per finger joint (deg): proximal, middle, distal
_MAX_FLEX = {"index": (90, 105, 80), "middle": (90, 105, 80), "pinky": (90, 105, 80),
             "ring": (90, 105, 80), "thumb": (60, 60, 75)}
OPPOSITION = 0.9
OPEN_FLEX = {"index": (4, 4, 2), "middle": (4, 4, 2), "pinky": (6, 5, 3), "ring": (5, 5, 3),
             "thumb": (-18, 0, 0)}
RELAXED_FLEX = {"index": (14, 22, 10), "middle": (18, 26, 12), "pinky": (26, 30, 14),
                "ring": (22, 28, 13), "thumb": (8, 10, 8)}


def finger_joints(side: str) -> list[int]:
    """The 15 finger joint indices of one hand in SMPL-X order (index, middle, pinky, ring, thumb)."""
    return [JOINT_INDEX[f"{side}_{f}{i}"] for f in FINGERS for i in (1, 2, 3)]


def flex_vector(table: dict[str, tuple], scale: float = 1.0) -> np.ndarray:
    """(15,) flexion angles (rad) from a per-finger table (deg)."""
    return np.deg2rad(np.array([v for f in FINGERS for v in table[f]], float)) * scale


class HandModel:
    """One hand of one body shape, in the wrist's rest frame (all joint rotations identity)."""

    def __init__(self, body, betas: np.ndarray, side: str = "right"):
        self.body = body
        self.side = side
        self.betas = torch.as_tensor(np.asarray(betas, np.float32)).reshape(1, -1)
        self.joints = finger_joints(side)                       # (15,)
        wrist = JOINT_INDEX[f"{side}_wrist"]
        self.wrist = wrist
        with torch.no_grad():
            rest = body.rest_joints(self.betas)[0].double().numpy()  # (55, 3)
        self.rest = rest
        parents = body.parents.numpy()
        axes = []
        palm_n = np.array([0.0, -1.0, 0.0])
        for j in self.joints:
            kids = [c for c in range(len(parents)) if parents[c] == j]
            bone = rest[kids[0]] - rest[j] if kids else rest[j] - rest[parents[j]]
            a = np.cross(bone, palm_n)
            axes.append(a / np.linalg.norm(a))
        self.axes = np.array(axes)                              # (15, 3) flexion axes
        f = rest[JOINT_INDEX[f"{side}_middle1"]] - rest[wrist]
        f = f / np.linalg.norm(f)
        p = palm_n - (palm_n @ f) * f
        p /= np.linalg.norm(p)
        self.f_rest, self.p_rest = f, p
        self.t_rest = np.cross(f, p)                            # thumb side
        # about the palm normal, the sense that turns the thumb side towards the fingers
        self.opp_axis = p if side == "right" else -p
        ids = body.rhand_ids if side == "right" else _hand_ids(body, side)
        self.ids = ids
        w = body.data.weights[ids.numpy()]
        dom = w.argmax(1)
        self.group = np.full(len(ids), -1)
        for k, j in enumerate(self.joints):
            self.group[dom == j] = k
        # the palm point a grasp centres on: the inner hand marker (RIHAND / LIHAND)
        palm_id = int(body.marker_ids[body.palm_marker_idx]) if side == "right" else \
            int(body.marker_ids[body.marker_index["LIHAND"]])
        self.palm_local = self.vertices(np.zeros((1, 15)), torch.tensor([palm_id]))[0, 0]
        # fingertip vertex of each finger: the vertex of the distal group farthest from its joint
        v0 = self.vertices(np.zeros((1, 15)))[0]
        self.tip_index = []
        for fi in range(5):
            k = 3 * fi + 2
            sel = np.flatnonzero(self.group == k)
            if len(sel) == 0:
                sel = np.flatnonzero(self.group == 3 * fi + 1)
            d = np.linalg.norm(v0[sel] - (rest[self.joints[k]] - rest[wrist]), axis=1)
            self.tip_index.append(int(sel[d.argmax()]) if len(sel) else 0)

    def rotations(self, angles: np.ndarray) -> np.ndarray:
        """(..., 15) flexion angles -> (..., 15, 3, 3) local rotations.

        The thumb's first joint also opposes as it flexes: it turns about the palm normal towards
        the fingers by OPPOSITION x its flexion, so a closing thumb wraps across the object instead
        of lying along it.
        """
        out = np.empty(angles.shape + (3, 3))
        for k in range(15):
            out[..., k, :, :] = rot_axis(self.axes[k], angles[..., k])
        k = 12  # thumb1
        opp = rot_axis(self.opp_axis, OPPOSITION * angles[..., k])
        out[..., k, :, :] = opp @ out[..., k, :, :]
        return out

    def vertices(self, angles: np.ndarray, ids: torch.Tensor | None = None) -> np.ndarray:
        """(B, 15) angles -> (B, H, 3) hand vertices in the wrist rest frame (origin at the wrist)."""
        b = angles.shape[0]
        rot = torch.eye(3).repeat(b, 55, 1, 1)
        rot[:, self.joints] = torch.as_tensor(self.rotations(angles), dtype=torch.float32)
        ids = self.ids if ids is None else ids
        with torch.no_grad():
            v = self.body.vertices_at(ids, self.betas.expand(b, -1), rot, torch.zeros(b, 3))
        return v.double().numpy() - self.rest[self.wrist]

    def orientation(self, normal: np.ndarray, axis: np.ndarray) -> np.ndarray:
        """Rotation putting the rest palm normal on ``normal`` and the thumb side on ``axis``."""
        return frame_from(normal, axis) @ frame_from(self.p_rest, self.t_rest).T


def _hand_ids(body, side: str) -> torch.Tensor:
    from ...body.skeleton import LEFT_HAND_JOINTS
    dom = body.data.weights.argmax(1)
    return torch.as_tensor(np.flatnonzero(np.isin(dom, LEFT_HAND_JOINTS)), dtype=torch.long)


@dataclass
class Grasp:
    """A solved grasp: the wrist pose in the object frame and the finger angles."""

    rot: np.ndarray            # (3, 3) wrist rotation in the object frame
    pos: np.ndarray            # (3,) wrist position in the object frame
    angles: np.ndarray         # (15,) finger flexion (rad)
    normal: np.ndarray         # (3,) palm normal used (object frame)
    region: str
    penetration: float         # m, deepest hand vertex inside the object (>= 0)
    tips_in_contact: int
    min_distance: float        # m, signed distance of the closest hand vertex
    info: dict = field(default_factory=dict)

    def matrix(self) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = self.rot, self.pos
        return m


class GraspSolver:
    """Solves grasps of one hand on one object (object frame), avoiding a table plane."""

    def __init__(self, hand: HandModel, sdf: ObjectSDF, floor_y: float | None = None,
                 edge_point: np.ndarray | None = None, edge_normal: np.ndarray | None = None,
                 contact_eps: float = 0.0015, touch: float = 0.0005, step_deg: float = 2.0):
        """floor_y: table top height in the object frame; edge_point/edge_normal (object frame):
        the table ends at the plane through edge_point with outward normal edge_normal."""
        self.hand, self.sdf, self.floor_y = hand, sdf, floor_y
        self.edge_point, self.edge_normal = edge_point, edge_normal
        self.contact_eps, self.touch = contact_eps, touch
        self.step = np.deg2rad(step_deg)

    def table_distance(self, pts: np.ndarray) -> np.ndarray:
        """(..., 3) -> distance to the table slab top (inf without a table); negative inside."""
        if self.floor_y is None:
            return np.full(pts.shape[:-1], np.inf)
        dy = pts[..., 1] - self.floor_y
        if self.edge_normal is None:
            return dy
        u = (pts - self.edge_point) @ self.edge_normal       # > 0: beyond the edge
        return np.where(u <= 0, dy, np.where(dy >= 0, np.hypot(u, dy), u))

    def distance(self, pts: np.ndarray) -> np.ndarray:
        """(..., 3) object-frame points -> (...,) distance to object or table, whichever is nearer."""
        d = self.sdf.query(torch.as_tensor(pts, dtype=torch.float32)).double().numpy()
        return np.minimum(d, self.table_distance(pts))

    def clear_table(self, rot: np.ndarray, centre: np.ndarray, axis: np.ndarray,
                    angles: np.ndarray, margin: float = 0.004) -> np.ndarray:
        """Slide a grasp centre up its (mostly vertical) axis until the open hand clears the table."""
        if self.floor_y is None or axis[1] < 0.5:
            return centre
        local = self.hand.vertices(angles[None])[0] @ rot.T
        palm = self.hand.palm_local if self.hand.palm_local is not None else local.mean(0)
        low = float((local - rot @ palm)[:, 1].min())  # lowest hand point below the palm point
        need = self.floor_y + margin - (centre[1] + low)
        return centre + axis * max(0.0, need) / axis[1]

    def place(self, rot: np.ndarray, centre: np.ndarray, normal: np.ndarray, radius: float,
              angles: np.ndarray) -> tuple[np.ndarray, float] | None:
        """Slide the hand in along ``normal`` until it first touches; returns (wrist pos, standoff)."""
        local = self.hand.vertices(angles[None])[0]                  # (H, 3)
        palm = self.hand.palm_local if self.hand.palm_local is not None else local.mean(0)
        s = np.arange(radius + 0.08, max(radius - 0.03, 0.0), -0.001)  # (S,)
        pos = centre[None] - normal[None] * s[:, None] - (rot @ palm)[None]  # (S, 3)
        pts = (local @ rot.T)[None] + pos[:, None]                   # (S, H, 3)
        d = self.distance(pts).min(1)                                # (S,)
        hit = np.flatnonzero(d < self.contact_eps)
        if len(hit) == 0:
            return pos[-1], float(s[-1])  # never touches: deepest position (the search limit)
        i = hit[0]
        if i == 0:
            return None                   # already inside at the widest standoff
        return pos[i - 1], float(s[i - 1])

    # coupled curls: (joints moved, share of each joint's remaining range per unit of curl)
    _STAGES = ((0, 1, 2), (1, 2), (2,))
    _SHARE: ClassVar[dict[tuple[int, ...], tuple[float, ...]]] = {
        (0, 1, 2): (0.75, 0.85, 0.6), (1, 2): (1.0, 0.8), (2,): (1.0,)}

    def close(self, rot: np.ndarray, pos: np.ndarray, angles: np.ndarray, n: int = 28) -> np.ndarray:
        """Curl the fingers until they touch: whole finger (natural wrap), then the middle and
        distal joints, then the distal joint alone, each stopped at first contact of the part it
        moves (SDF ~ ``touch``)."""
        angles = angles.copy()
        maxr = np.deg2rad(np.array([_MAX_FLEX[f] for f in FINGERS], float))  # (5, 3)
        for joints in self._STAGES:
            share = np.array(self._SHARE[joints])
            u = np.linspace(0.0, 1.0, n)                                     # (n,)
            batch = np.repeat(angles[None], n, 0)
            for fi in range(5):
                ks = [3 * fi + j for j in joints]
                room = np.maximum(maxr[fi, list(joints)] - angles[ks], 0.0)
                batch[:, ks] = angles[ks][None] + u[:, None] * (room * share)[None]
            pts = self.hand.vertices(batch) @ rot.T + pos                   # (n, H, 3)
            d = self.distance(pts)                                           # (n, H)
            for fi in range(5):
                ks = [3 * fi + j for j in joints]
                moving = np.flatnonzero((self.hand.group >= 3 * fi + joints[0]) & (self.hand.group < 3 * fi + 3))
                if len(moving) == 0:
                    continue
                dm = d[:, moving].min(1)
                hit = np.flatnonzero(dm < self.touch)
                if len(hit) == 0:
                    i, frac = n - 1, 0.0
                elif hit[0] == 0:
                    i, frac = 0, 0.0
                else:
                    i = hit[0] - 1
                    d0, d1 = dm[i], dm[i + 1]
                    frac = float(np.clip((d0 - self.touch) / max(d0 - d1, 1e-9), 0, 1))
                j = min(i + 1, n - 1)
                angles[ks] = batch[i, ks] + frac * (batch[j, ks] - batch[i, ks])
        return angles

    def evaluate(self, rot: np.ndarray, pos: np.ndarray, angles: np.ndarray) -> tuple[float, int, float]:
        """(penetration m, fingertips within 5 mm, min signed distance) of a hand pose."""
        pts = self.hand.vertices(angles[None])[0] @ rot.T + pos
        d = self.sdf.query(torch.as_tensor(pts, dtype=torch.float32)).double().numpy()
        tips = int((d[self.hand.tip_index] < HAND_CONTACT_M).sum())
        return float(max(0.0, -d.min())), tips, float(d.min())

    def solve(self, candidates: list[tuple[GraspRegion, np.ndarray, np.ndarray, np.ndarray]],
              max_penetration: float = 0.004, min_tips: int = 3, max_tries: int = 8) -> Grasp | None:
        """Try (region, centre, axis, normal) candidates in order; first acceptable grasp wins.

        Returns the best one found (lowest penetration, most tips) if none is acceptable, or None
        when no candidate could even be placed.
        """
        open_a = flex_vector(OPEN_FLEX)
        best: Grasp | None = None
        for region, centre, axis, normal in candidates[:max_tries]:
            rot = self.hand.orientation(normal, axis)
            centre = self.clear_table(rot, centre, axis, open_a)
            placed = self.place(rot, centre, normal, region.radius, open_a)
            if placed is None:
                continue
            pos, standoff = placed
            angles = self.close(rot, pos, open_a)
            pen, tips, dmin = self.evaluate(rot, pos, angles)
            g = Grasp(rot, pos, angles, normal, region.name, pen, tips, dmin,
                      {"standoff": standoff, "axis": axis, "centre": centre})
            if pen <= max_penetration and tips >= min_tips and dmin < HAND_CONTACT_M:
                return g
            if best is None or (pen - 0.002 * tips) < (best.penetration - 0.002 * best.tips_in_contact):
                best = g
        return best

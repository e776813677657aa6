"""Quality measures of interaction sequences (``toho data check``), on the definitions of
``toho_core.metrics`` (skating, hand contact: one definition and one threshold each, there).

All world-frame, +Y up, metres, floor at y = 0; the loader gives 30 fps, the rate the
definitions were made for.
- foot skating: ``metrics.foot_skating_ratio`` of the two heel markers;
- hand-object contact: some right-hand vertex within ``metrics.HAND_CONTACT_M`` of the surface
  (or inside it);
- penetration: depth of the deepest right-hand vertex inside the object (>= 0), per frame;
- floating object: neither touched by the hand nor resting on the table top/floor (lowest point
  within 2 cm above a support it is over).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..metrics import HAND_CONTACT_M, foot_skating_ratio

SUPPORT_M = 0.02


def hand_object_distances(hand: np.ndarray, obj_rot: np.ndarray, obj_transl: np.ndarray, sdf
                          ) -> np.ndarray:
    """Signed distance (T, H) of hand vertices (T, H, 3) to the object posed at (T,3,3), (T,3)."""
    local = np.einsum("tnj,tjk->tnk", hand - obj_transl[:, None], obj_rot)  # R^T (p - t)
    return sdf.query(torch.as_tensor(local, dtype=torch.float32)).double().numpy()


def supported(verts: np.ndarray, table: dict | None) -> np.ndarray:
    """(T,) bool: the object rests on the floor, or on the table top with its lowest points over it.

    verts: (T, N, 3) world vertices of the object. The points within 1 cm of the lowest one are
    its contact patch; on the table, some of them must be over the table's footprint.
    """
    low = verts[..., 1].min(1)                                   # (T,)
    on_floor = low < SUPPORT_M
    if not table:
        return on_floor
    c = np.asarray(table["centre"], float)
    w, d = table["size"]
    yaw = float(table.get("yaw", 0.0))
    rel = verts - c
    x = rel[..., 0] * np.cos(yaw) - rel[..., 2] * np.sin(yaw)
    z = rel[..., 0] * np.sin(yaw) + rel[..., 2] * np.cos(yaw)
    over = (np.abs(x) <= w / 2 + 0.01) & (np.abs(z) <= d / 2 + 0.01)
    patch = verts[..., 1] < low[:, None] + 0.01
    h = float(table["height"])
    on_table = (patch & over).any(1) & (low > h - SUPPORT_M) & (low < h + SUPPORT_M)
    return on_floor | on_table


@dataclass
class SequenceQuality:
    frames: int
    manip_frames: int
    skating_ratio: float
    contact_frames: int          # manipulation frames with hand contact
    penetration_manip: np.ndarray  # (M,) per manipulation frame (m)
    penetration_max: float       # over all frames (m)
    float_frames: int

    @property
    def contact_ratio(self) -> float:
        return self.contact_frames / self.manip_frames if self.manip_frames else 1.0


def sequence_quality(seq, body, sdf=None) -> SequenceQuality:
    """Measure one canonical Sequence with ``body`` (its heel markers and right-hand vertices)."""
    from ..geometry.rotations import rot6d_to_matrix
    from ..geometry.sdf import ObjectSDF
    if sdf is None:
        sdf = ObjectSDF(seq.obj_mesh, resolution=64, n_samples=30000)
    t = seq.n_frames
    betas = torch.as_tensor(seq.betas, dtype=torch.float32)[None].expand(t, -1)
    pose = torch.as_tensor(seq.pose, dtype=torch.float32)
    transl = torch.as_tensor(seq.transl, dtype=torch.float32)
    with torch.no_grad():
        markers = body.markers(betas, pose, transl).double().numpy()
        hand = body.vertices_at(body.rhand_ids, betas, pose, transl).double().numpy()
    heels = markers[:, [body.marker_index["LHEL"], body.marker_index["RHEL"]]]
    skate = float(foot_skating_ratio(heels, heel_idx=[0, 1]))
    o_rot = rot6d_to_matrix(torch.as_tensor(seq.obj_rot6d, dtype=torch.float64)).numpy()
    d = hand_object_distances(hand, o_rot, seq.obj_transl.astype(np.float64), sdf)  # (T, H)
    dmin = d.min(1)
    contact = dmin < HAND_CONTACT_M
    pen = np.maximum(0.0, -dmin)
    g0 = int(seq.grasp_frame)
    g1 = t if seq.release_frame is None else int(seq.release_frame)
    manip = np.zeros(t, bool)
    manip[g0:g1] = True
    v = np.asarray(seq.obj_mesh.vertices, float)
    world = np.einsum("tij,nj->tni", o_rot, v) + seq.obj_transl[:, None]
    sup = supported(world, seq.table)
    floating = ~(contact | sup)
    return SequenceQuality(t, int(manip.sum()), skate, int((contact & manip).sum()), pen[manip],
                           float(pen.max()) if t else 0.0, int(floating.sum()))


def summarize(qs: list[SequenceQuality]) -> dict:
    """Corpus figures: frame-weighted skating, contact ratio over all manipulation frames, etc."""
    if not qs:
        return {"skating_ratio": None, "contact_ratio": None, "penetration_mean_m": None,
                "penetration_max_m": None, "float_frames": 0}
    frames = sum(q.frames for q in qs)
    manip = sum(q.manip_frames for q in qs)
    pen = np.concatenate([q.penetration_manip for q in qs]) if manip else np.zeros(1)
    return {
        "skating_ratio": float(sum(q.skating_ratio * max(q.frames - 1, 0) for q in qs)
                               / max(sum(max(q.frames - 1, 0) for q in qs), 1)),
        "contact_ratio": float(sum(q.contact_frames for q in qs) / max(manip, 1)),
        "penetration_mean_m": float(pen.mean()),
        "penetration_max_m": float(max(q.penetration_max for q in qs)),
        "float_frames": int(sum(q.float_frames for q in qs)),
        "frames": int(frames), "manipulation_frames": int(manip),
    }

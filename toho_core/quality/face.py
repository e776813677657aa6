"""The hand in the face: how deep the right hand goes into the head while it holds the object.

A mug held by a claw on its rim and brought to the mouth puts the fingers over the opening and
into the nose and lips (docs/task_target/: the drink check passed such takes, since the rim came
within 5 cm of the mouth). Nothing else in the suite looks at the body against itself.

Per manipulation frame where the right hand comes within :data:`NEAR_M` of the head (the vertices
skinned mostly to the head, the jaw or the eyes, ``BodyIndex.head``): each hand vertex's nearest
head vertex and that vertex's outward normal (the area-weighted normals of the posed head faces);
a hand vertex is inside by ``-(p - v) . n`` where that is positive (the nearest-point sign test of
a closed surface, good near it, geometry/inside.py; only vertices within :data:`NEAR_M` of the head
count; it reads shallow where a point has passed the lips into the mouth). A take has
the hand in the face when the depth passes :data:`FACE_TOL_M` in any frame. The tolerance is 1 cm,
twice the body-table one: lips, cheeks and chin are soft and a finger resting on them sinks in, and
the nearest-vertex sign test reads a few millimetres deep where the surface is concave (lip corners,
under the chin). The corpus's own drink (wineglass, seed 0) touches the chin 7 mm deep for 4 frames,
which is contact, not a hand through the face; the claws over a mug's rim at the mouth go 1.7-2 cm
in (docs/task_target.md).
"""

from __future__ import annotations

import numpy as np
import torch

from ..geometry.inside import depth_inside, vertex_normals
from .kinematics import TakeKinematics

FACE_TOL_M = 0.01
NEAR_M = 0.04


def hand_in_face(k: TakeKinematics) -> dict:
    """The right hand's deepest point inside the head over the manipulation frames (module
    docstring), the frame, and the frames (take indices) where it passes the tolerance."""
    hand, head = k.hands["right"], k.head
    out: dict = {"tolerance_m": FACE_TOL_M, "max_m": 0.0, "frame": None, "frames_over": 0, "frames": [], "pass": True}
    if len(hand) == 0 or head.shape[1] == 0:
        return out
    lo, hi = head.min(1) - NEAR_M, head.max(1) + NEAR_M                    # (M, 3)
    near = ((hand >= lo[:, None]) & (hand <= hi[:, None])).all(-1).any(-1)  # (M,)
    sel = np.flatnonzero(near)
    if len(sel) == 0:
        return out
    h = torch.as_tensor(hand[sel])
    v = torch.as_tensor(head[sel])
    n = vertex_normals(v, torch.as_tensor(k.index.head_faces, dtype=torch.long))
    depth = depth_inside(h, v, n, NEAR_M)                                  # (S, H)
    per = depth.amax(-1).double().numpy()                                   # (S,)
    i = int(per.argmax())
    out.update(max_m=round(float(per[i]), 4), frame=int(k.hand_frames[sel[i]]),
               frames_over=int((per > FACE_TOL_M).sum()),
               frames=[int(x) for x in k.hand_frames[sel[per > FACE_TOL_M]]], **{"pass": bool(per[i] <= FACE_TOL_M)})
    return out

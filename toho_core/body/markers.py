"""Named surface markers: the 99-marker layout, foot-contact markers, right fingertips and palm.

The names and their SMPL-X vertex ids are facts (``assets/body/smplx_markers.json``). Other bodies
(the default body, the test fixture) carry their own vertex ids for the same names.
``MARKER_ANCHORS`` says where each marker sits anatomically (the joint whose segment carries it and
an outward direction in the rest pose, +X = body's left, +Y = up, +Z = forward); builders of new
bodies use it to place markers at matching spots.
"""

from __future__ import annotations

import json
from functools import lru_cache

from ..paths import asset

FOOT_CONTACT = ("LHEL", "RHEL", "LMT1", "LMT5", "LTOE", "RMT1", "RMT5", "RTOE")
RIGHT_FINGERTIPS = ("RTHM4", "RIDX3", "RMID3", "RRNG3", "RPNK3")
RIGHT_PALM = "RIHAND"  # inner (palmar) hand marker; the palm reference of the object motion
MOUTH_MARKERS = tuple(f"MTH{i}" for i in range(1, 9))   # the eight lip markers round the mouth
EYE_MARKERS = ("LEYE1", "LEYE2", "REYE1", "REYE2")       # the upper and lower eyelids


@lru_cache(maxsize=1)
def smplx_marker_table() -> dict:
    with open(asset("body", "smplx_markers.json"), encoding="utf-8") as f:
        return json.load(f)


@lru_cache(maxsize=1)
def marker_names() -> tuple[str, ...]:
    """The 99 marker names in layout order (foot-contact markers last)."""
    return tuple(m["name"] for m in smplx_marker_table()["markers_99"])


def smplx_marker_vertices() -> dict[str, int]:
    return {m["name"]: int(m["smplx_vertex"]) for m in smplx_marker_table()["markers_99"]}


_L, _R, _U, _D, _F, _B = (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)


def _side(name: str, joint: str, d: tuple[float, float, float]) -> dict[str, tuple[str, tuple]]:
    """Left and right versions of a marker (mirror x); central joints (head) are not prefixed."""
    lj, rj = (joint, joint) if joint in ("head", "neck", "pelvis") else ("left_" + joint, "right_" + joint)
    return {"L" + name: (lj, d), "R" + name: (rj, (-d[0], d[1], d[2]))}


def _anchors() -> dict[str, tuple[str, tuple[float, float, float]]]:
    a: dict[str, tuple[str, tuple]] = {
        "C7": ("neck", _B), "CLAV": ("spine3", (0, 0.5, 1)), "STRN": ("spine3", _F),
        "T10": ("spine2", _B), "MBWT": ("pelvis", _B), "MFWT": ("pelvis", _F),
        "ARIEL": ("head", _U), "MTH1": ("jaw", (0, 0.2, 1)), "MTH2": ("jaw", (0.3, 0.1, 1)),
        "MTH3": ("jaw", (0, -0.1, 1)), "MTH4": ("jaw", (-0.3, 0.1, 1)), "MTH5": ("jaw", (0.2, 0.2, 1)),
        "MTH6": ("jaw", (-0.2, 0.2, 1)), "MTH7": ("jaw", (0.2, -0.1, 1)), "MTH8": ("jaw", (-0.2, -0.1, 1)),
        "CHN1": ("jaw", (0, -1, 1)), "CHN2": ("jaw", (0, -1, 0.5)),
        "REYE1": ("right_eye_smplhf", (0, 0.3, 1)), "REYE2": ("right_eye_smplhf", (0, -0.3, 1)),
        "LEYE1": ("left_eye_smplhf", (0, 0.3, 1)), "LEYE2": ("left_eye_smplhf", (0, -0.3, 1)),
    }
    a.update(_side("ANK", "ankle", (1, 0, 0)))
    a.update(_side("BSH", "shoulder", (0, 0.5, -1)))
    a.update(_side("BWT", "hip", (0.5, 0.5, -1)))
    a.update(_side("ELB", "elbow", (0, 0, -1)))
    a.update(_side("FRM", "elbow", (0, 1, 0)))
    a.update(_side("FSH", "shoulder", (0, 0.5, 1)))
    a.update(_side("FWT", "hip", (0.5, 0.5, 1)))
    a.update(_side("IEL", "elbow", (0, 0, 1)))
    a.update(_side("KNE", "knee", (0, 0, 1)))
    a.update(_side("KNI", "knee", (-1, 0, 0)))
    a.update(_side("SHN", "knee", (0, -0.5, 1)))
    a.update(_side("THI", "hip", (1, -0.5, 0.3)))
    a.update(_side("UPA", "shoulder", (0, 0, -1)))
    a.update(_side("OWR", "wrist", (0, 1, -1)))
    a.update(_side("IWR", "wrist", (0, 1, 1)))
    a.update(_side("FHD", "head", (0.5, 0.3, 1)))
    a.update(_side("BHD", "head", (0.5, 0.3, -1)))
    a.update(_side("HEL", "ankle", (0, -1, -1)))
    a.update(_side("MT1", "foot", (-1, -1, 0)))
    a.update(_side("MT5", "foot", (1, -1, 0)))
    a.update(_side("TOE", "foot", (0, -0.3, 1)))
    for f, short in (("index", "IDX"), ("middle", "MID"), ("pinky", "PNK"), ("ring", "RNG")):
        for i in (1, 2, 3):
            a.update(_side(f"{short}{i}", f"{f}{i}", (1, 0.5, 0) if i < 3 else (1, 0, 0)))
    a.update(_side("THM1", "wrist", (0.5, 0, 1)))
    for i in (2, 3, 4):
        a.update(_side(f"THM{i}", f"thumb{i - 1}", (0.6, 0, 1)))
    a.update(_side("IHAND", "wrist", (0.7, -1, 0)))  # palm side (palms face down in the T-pose)
    a.update(_side("OHAND", "wrist", (0.7, 1, 0)))  # back of the hand
    return a


MARKER_ANCHORS = _anchors()

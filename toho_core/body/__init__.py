"""The body layer: SMPL-X-layout models (real SMPL-X files, the bundled default body, a test fixture)."""

from .data import BodyData, load_body_npz, load_default_body, load_smplx, save_body_npz
from .fixture import make_fixture_body
from .markers import FOOT_CONTACT, RIGHT_FINGERTIPS, RIGHT_PALM, marker_names
from .model import BodyModel, BodyOutput
from .skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS

__all__ = [
    "FOOT_CONTACT",
    "JOINT_NAMES",
    "NUM_JOINTS",
    "PARENTS",
    "RIGHT_FINGERTIPS",
    "RIGHT_PALM",
    "BodyData",
    "BodyModel",
    "BodyOutput",
    "load_body_npz",
    "load_default_body",
    "load_smplx",
    "make_fixture_body",
    "marker_names",
    "save_body_npz",
]

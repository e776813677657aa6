"""The final keyframe standing on the first keyframe's feet (issue #15 item 1; beyond the paper).

The goal net makes the grasp at the object's initial pose and the one at its final pose
independently, so their feet land 8-9 cm apart (median over the quality grid; 15 cm at the 90th
percentile), while a person lifting, pouring or passing an object at a table stands where they
stood to pick it up, as every sequence of our corpus does. In-between, the INR glides the feet
from one stance to the other, and the planted-feet clean-up holds them at the first stance while
the pelvis follows the INR towards the second: the legs bend, and the front of the thighs went
3-6 cm past the table's edge in the middle of the task at 0.68-0.75 m tables (docs/reach.md).

``stand_on`` moves the final keyframe's body horizontally so its ankles' midpoint is the first
keyframe's, keeping its height, facing and upper body, and then re-poses its legs (two-bone IK,
``footplant.legs_onto``) onto the first keyframe's ankles. Where that puts the body into the
table (an upright body over the feet of a lean: the thighs of a pass at a 0.68 m table), the
pelvis alone moves back out of the edge over the same feet, as a person shifts the hips back.
The pipeline then re-places the grasping arm on the object (optim/carry.py) and keeps the result
only where both are clean (``Pipeline._carried_final``).
"""

from __future__ import annotations

import torch

from ..geometry.rotations import rot6d_to_matrix
from .footplant import leg_chain, legs_onto

Tensor = torch.Tensor


def ankles(body, betas: Tensor, pose: Tensor, transl: Tensor) -> tuple[Tensor, Tensor]:
    """One keyframe (pose (55, 6), transl (3,); betas (10,)) -> its ankles' world positions (2, 3)
    and global rotations (2, 3, 3), [left, right]."""
    joints = body.rest_joints(betas[None].float())[0]
    ch = leg_chain(rot6d_to_matrix(pose[None].float()), transl[None].float(), joints)
    return ch["ankle"][0], ch["g_ankle"][0]


def stand_on(body, betas: Tensor, pose: Tensor, transl: Tensor, feet: tuple[Tensor, Tensor],
             nudge: Tensor | None = None) -> tuple[Tensor, Tensor, float]:
    """The keyframe (pose (55, 6), transl (3,)) standing on ``feet`` = (ankle positions (2, 3),
    their global rotations (2, 3, 3)): moved horizontally by the difference of the ankles'
    midpoints (plus ``nudge`` (3,), which moves the pelvis off the feet: out of a table's edge),
    legs re-posed onto the ankles. Returns the pose, the translation and how far the re-posed
    ankles still are from ``feet`` (m: > 0 where a leg could not reach)."""
    ank, rot_a = feet
    own, _ = ankles(body, betas, pose, transl)
    shift = (ank.mean(0) - own.mean(0)) * torch.tensor([1.0, 0.0, 1.0])
    t = transl.float() + shift + (0.0 if nudge is None else nudge.float())
    joints = body.rest_joints(betas[None].float())[0]
    new = legs_onto(pose[None].float(), t[None], joints, ank[None].float(), rot_a[None].float())[0]
    got, _ = ankles(body, betas, new, t)
    return new.to(pose.dtype), t.to(transl.dtype), float((got - ank).norm(dim=-1).max())

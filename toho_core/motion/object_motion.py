"""Closed-form object motion (TOHO, stage 4): the object follows the right hand's fingertips.

With v^f the 5 right fingertip markers and v^0 the palm marker at frame n,
o_n^i = v_n^{fi} - v_n^{f0};  R_n = Kabsch rotation aligning o_n to o_1;
rot_n = R_n^T rot_1;  t_n = mean_i v_n^{i} + R_n^T (t_1 - mean_i v_1^{i})   (means over the 6 markers).
Here "aligning o_n to o_1" means R_n o_n ~= o_1, so R_n^T carries the grasp frame's hand to frame n.
"""

from __future__ import annotations

import torch

from ..geometry.kabsch import kabsch

Tensor = torch.Tensor


def object_motion(fingertips: Tensor, palm: Tensor, rot_1: Tensor, t_1: Tensor,
                  use_rotation: bool = True) -> tuple[Tensor, Tensor]:
    """Object poses for every frame from the grasp frame (index 0) on.

    fingertips (..., T, 5, 3), palm (..., T, 3): world markers; rot_1 (..., 3, 3), t_1 (..., 3):
    the object pose at the grasp frame. ``use_rotation=False`` is the paper's ablation without R_n
    (the object only translates with the hand). Returns rot (..., T, 3, 3), transl (..., T, 3).
    """
    o = fingertips - palm[..., None, :]                     # (..., T, 5, 3)
    o_1 = o[..., :1, :, :].expand_as(o)
    if use_rotation:
        r = kabsch(o, o_1)                                  # (..., T, 3, 3): r @ o_n ~= o_1
    else:
        r = torch.eye(3, dtype=o.dtype, device=o.device).expand(o.shape[:-2] + (3, 3))
    rt = r.transpose(-1, -2)
    six = torch.cat([fingertips, palm[..., None, :]], -2)   # (..., T, 6, 3)
    c = six.mean(-2)                                        # (..., T, 3)
    c_1 = c[..., :1, :]
    rot = rt @ rot_1[..., None, :, :]
    transl = c + (rt @ (t_1[..., None, :] - c_1)[..., None]).squeeze(-1)
    return rot, transl

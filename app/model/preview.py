"""A faster stand-in for ``Interaction.render(with_contact=False)`` (the displayed takes).

Without the contact pass, a render still skins every right-hand vertex (with pose correctives)
for every manipulation frame, although the object motion needs only the five fingertips and the
palm: at 512 frames that is ~90% of a re-timing. ``fast_preview`` gives a shallow copy whose
partial skinner covers just those six vertices, after checking on a short render that it agrees
with the original; if anything differs (or the core's internals change), the original is used.
Suggested core change (then this module goes): skin only the six when ``with_contact=False``.
"""

from __future__ import annotations

import copy
from typing import Any

import torch


def fast_preview(inter: Any) -> Any:
    """An object whose ``render(n, timing, fps, with_contact=False)`` matches ``inter``'s, faster."""
    try:
        from toho_core.optim.skinning import PartialSkinner
        six = inter._six_ids
        lite = copy.copy(inter)
        lite._skin = PartialSkinner(inter.body, six, inter.betas.reshape(1, -1).to(inter.obj_t0))
        a = inter.render(n_frames=9, with_contact=False)
        b = lite.render(n_frames=9, with_contact=False)
        same = all(torch.allclose(getattr(a, k), getattr(b, k), atol=1e-6)
                   for k in ("pose", "transl", "obj_transl", "obj_rot"))
        return lite if same else inter
    except Exception:  # noqa: BLE001 - any mismatch with the core's internals: the plain path
        return inter

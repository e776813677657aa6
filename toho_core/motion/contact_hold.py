"""Contact hold: a small per-frame shift of the object that keeps the grasp's hand-object contact.

The closed-form object motion (stage 4) is the rigid fit of the five fingertips and the palm
against the grasp frame. When the fingers change shape during the manipulation (the INR goes from
one grasp keyframe to the other), the fitted object drifts off the hand by a few millimetres, and
the hand no longer touches it. Once per variant we sample the manipulation at a few taus and solve,
per sample, the translation that puts the hand vertices touching the object at the grasp frame
back at their grasp-frame distances (damped Gauss-Newton on the SDF, 5 steps); a render interpolates it.
It is zero at the grasp frame, so the hand takes the object exactly where the grasp put it.
"""

from __future__ import annotations

import torch

from ..metrics import HAND_CONTACT_M

Tensor = torch.Tensor
N_SAMPLES = 33
TOUCH_M = HAND_CONTACT_M  # hand vertices this close at the grasp frame are the ones that hold it
MAX_SHIFT_M = 0.03     # never move the object more than this from the fingertip fit
DAMPING = 0.3         # of the mean curvature of the least-squares problem
PUSH_OUT_WEIGHT = 3.0  # of a penetrating vertex's row against a holding one's
BAND = 0.0015          # a holding vertex may drift this much from its grasp distance


def plan_contact_hold(inter, n_samples: int = N_SAMPLES, iters: int = 5) -> Tensor:
    """(S,) taus' object shifts (S, 3), world frame, for ``inter``'s manipulation segment."""
    tau = torch.linspace(0, 1, n_samples)
    with torch.no_grad():
        pose, transl, rot, t = inter.manipulation_at(tau)
        hand = inter.hand_vertices(pose, transl)                                # (S, H, 3)
        d0 = inter.obj_sdf.query_posed(hand[:1], rot[:1], t[:1])[0]             # (H,)
    touch = d0 < TOUCH_M
    if int(touch.sum()) < 8:                                                    # a loose grasp
        touch = torch.zeros_like(touch)
        touch[d0.topk(8, largest=False).indices] = True
    shift = torch.zeros(n_samples, 3)
    eye = torch.eye(3)
    for _ in range(iters):
        p = hand.clone().requires_grad_(True)
        with torch.enable_grad():
            d = inter.obj_sdf.query_posed(p, rot, t + shift)                   # (S, H)
            g, = torch.autograd.grad(d.sum(), p)                               # dd/dp (S, H, 3)
        # moving the object by s moves its distance field by -s: d(p - s) ~ d - g.s. The vertices
        # that held the object pull it back when they leave a band of +-BAND around their grasp
        # distance (a deadband: the fingers change shape, the exact distances cannot all hold);
        # any other vertex pushes it out when it goes deeper than BAND inside
        d = d.detach()
        r_touch = (d - d0 - BAND).clamp_min(0) - (d0 - BAND - d).clamp_min(0)
        r_other = -(-BAND - d).clamp_min(0)
        # (weighted rows: not pushing the hand into the object matters more than touching it)
        wt = torch.where(touch, 1.0, PUSH_OUT_WEIGHT)[..., None]
        r = torch.where(touch, r_touch, r_other)[..., None] * wt               # (S, H, 1)
        g = g * (r != 0) * wt
        a = g.transpose(1, 2) @ g                                               # (S, 3, 3)
        # Levenberg-Marquardt damping: no sliding along the surface where the contacts leave a
        # direction free (they often share one normal), only the shift they ask for
        a = a + eye * (DAMPING * a.diagonal(dim1=1, dim2=2).sum(-1) / 3 + 1e-6)[:, None, None]
        shift = shift + torch.linalg.solve(a, g.transpose(1, 2) @ r)[..., 0]
        n = shift.norm(dim=-1, keepdim=True)
        shift = shift * (MAX_SHIFT_M / n.clamp_min(MAX_SHIFT_M))
    shift[0] = 0.0
    return shift.detach()

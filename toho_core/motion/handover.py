"""Offhand's handover (beyond the paper): the left hand takes the object from the right.

Stage 4 reads the object off the right hand's fingertips (object_motion.py). In the offhand task
the corpus hands the object over (data/synth/handover.py): the right hand brings it across, the
left hand closes on it, then the right opens and drops. Generation splits the manipulation the
same way, into two INR windows:

1. the first grasp -> the *handover keyframe*: the goal net's final keyframe (it learned the left
   hand's grasp from the corpus), its left hand refined into contact with the object at the final
   pose (optim/grasp.py, ``left`` rows) and its right arm carrying the object there as in every task
   (``Pipeline._carried_final``): both hands hold it;
2. the handover keyframe -> the *release* (:func:`release_keyframes`): the same body with the right
   arm and fingers of the goal net's own final keyframe (trained on the corpus's last frames, where
   the left hand holds and the right arm hangs), over :data:`RELEASE_S`. These windows are settles
   (motion/approach.py: each joint on its shortest arc, eased), not the INR: the corpus's tails
   after a handover are shorter than the INR's 2.1 s training windows, so no window of it starts at
   one, and the INR's own window there was seen lifting the root 0.4 m.

The object follows the right fingertips through window 1 and keeps its pose in the left wrist's
frame through window 2 (the handover tau is the boundary): at the boundary both rules give the
object's final pose, so it does not jump. The right fingers hold the first grasp's grip through
window 1 and open over :data:`OPEN_S` after it. Where the handover keyframe's hands do not both
touch the object (a refinement that failed), there is no release: the right hand keeps the
object and the quality suite's offhand check fails, as it should.
"""

from __future__ import annotations

import torch

from ..body.skeleton import JOINT_INDEX, RIGHT_HAND_JOINTS
from ..geometry.rotations import axis_angle_to_matrix, matrix_to_rot6d, rot6d_to_matrix
from ..metrics import HAND_CONTACT_M

Tensor = torch.Tensor
RELEASE_S = (0.45, 0.55)   # the release's two settles: the hand draws back, then the arm comes down
                           # (the corpus: the wrist backs off in 0.35 s, then the arm comes down)
WITHDRAWN_ELBOW_DEG = 75.0   # the release's middle key: the hanging arm with the elbow bent this much more
OPEN_S = 0.3          # the right fingers open over this long after the handover (the corpus: 0.27 s)
LEFT_WRIST = JOINT_INDEX["left_wrist"]
RIGHT_ARM = tuple(JOINT_INDEX[n] for n in ("right_collar", "right_shoulder", "right_elbow")) \
    + tuple(RIGHT_HAND_JOINTS)   # with the wrist and the fingers


def release_keyframes(body, betas: Tensor, pose: Tensor, transl: Tensor, obj, final_obj_pose,
                      hang: Tensor) -> Tensor | None:
    """The release's two keyframes (2, 55, 6) after the handover keyframe ``pose`` (55, 6) at
    ``transl`` (3,) (world): the right arm of ``hang`` (55, 6) with its elbow bent (the hand drawn
    back to the hip, :func:`withdrawn`), then the whole right arm and fingers of ``hang``. One
    shortest-arc settle from holding to hanging swung the hand up past the face; one that dropped
    the upper arm first put the fingers 2 cm into a 0.9 m table; one that drew the wrist back by
    IK in the holding arm's plane raised the elbow to the side; None unless
    both hands of the keyframe are on the object (``obj``: optim.grasp.GraspObject) at
    ``final_obj_pose`` (x y z rx ry rz, world): the right one carried it there, the left takes it."""
    from ..optim.grasp import left_hand_ids
    fp = torch.as_tensor(list(final_obj_pose), dtype=torch.float32)
    with torch.no_grad():
        for ids in (left_hand_ids(body), body.rhand_ids):
            v = body.vertices_at(ids, betas.reshape(1, -1).float(), pose[None].float(), transl[None].float())
            d = obj.sdf.query_posed(v, axis_angle_to_matrix(fp[3:])[None], fp[None, :3]).min()
            if float(d) > HAND_CONTACT_M:
                return None
    hang = hang.to(pose)
    end = pose.clone()
    end[list(RIGHT_ARM)] = hang[list(RIGHT_ARM)]
    mid = end.clone()
    mid[list(RIGHT_ARM)] = withdrawn(hang)[list(RIGHT_ARM)]
    return torch.stack([mid, end])


def withdrawn(hang: Tensor) -> Tensor:
    """(55, 6) ``hang`` with the right elbow bent :data:`WITHDRAWN_ELBOW_DEG` more: the upper arm
    down by the side, the forearm forward, the hand by the hip (flexion about the elbow's rest
    y axis, fixed in the upper arm's frame)."""
    a = torch.deg2rad(torch.tensor(WITHDRAWN_ELBOW_DEG, dtype=torch.float64))
    c, s = torch.cos(a), torch.sin(a)
    flex = torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=torch.float64)   # about +y
    el = JOINT_INDEX["right_elbow"]
    out = hang.clone()
    out[el] = matrix_to_rot6d(flex @ rot6d_to_matrix(hang[el].double())).to(out)
    return out


def with_settles(weights, theta_1: Tensor, theta_T: Tensor, t_1: Tensor):
    """One INR window's weights (InrWeights, batch 1) with settle windows after it
    (``approach.settle_query``: keys only): theta_1, theta_T (S, 55, 6) and t_1 (S, 3), standing
    still (dt 0). Their network tensors repeat the INR window's (a settle never reads them), so
    the hypernetwork does not run for them."""
    from .approach import SETTLE_KEY
    n = theta_1.shape[0]
    out = weights._map(lambda t: torch.cat([t, t[-1:].expand(n, *t.shape[1:])]))
    out.theta_1[1:], out.theta_T[1:] = theta_1.to(out.theta_1), theta_T.to(out.theta_T)
    out.t_1[1:], out.dt[1:] = t_1.to(out.t_1), 0.0
    out.meta[SETTLE_KEY] = tuple(range(1, n + 1))
    return out


def hold_until(shift: Tensor, tau_h: float) -> Tensor:
    """A contact hold's shifts (S, 3) over [0, 1] kept at their last value before ``tau_h``: past
    the handover the right hand lets go, and its hold has nothing to keep."""
    tau = torch.linspace(0, 1, shift.shape[0], dtype=shift.dtype)
    out = shift.clone()
    last = int((tau <= tau_h).sum()) - 1
    out[last + 1:] = out[last]
    return out


def wrist_frames(rot: Tensor, transl: Tensor, rest_joints: Tensor, joint: int = LEFT_WRIST
                 ) -> tuple[Tensor, Tensor]:
    """(N, 55, 3, 3) local rotations, (N, 3), rest joints (55, 3) -> the joint's world rotation
    (N, 3, 3) and position (N, 3) (forward kinematics along its chain only)."""
    from .clearance import joint_frame
    return joint_frame(rot, transl, rest_joints.to(rot.dtype), joint)


def follow_wrist(w_rot: Tensor, w_pos: Tensor, anchor: tuple[Tensor, Tensor, Tensor, Tensor]
                 ) -> tuple[Tensor, Tensor]:
    """Object poses (N, 3, 3), (N, 3) that keep the anchor's object-in-wrist pose.

    w_rot (N, 3, 3), w_pos (N, 3): the wrist; anchor = (wrist rot (3, 3), wrist pos (3,), object
    rot (3, 3), object pos (3,)) at the handover."""
    ra, pa, ro, to = anchor
    rel_r = ra.T @ ro                                        # object in the wrist's frame
    rel_p = ra.T @ (to - pa)
    return w_rot @ rel_r, w_pos + w_rot @ rel_p


def released(held: Tensor, final: Tensor, tau: Tensor, tau_h: float, span: float) -> Tensor:
    """Right fingers (N, 15, 6): the grip ``held`` (15, 6) until ``tau_h``, then eased (smoothstep)
    to the release keyframe's ``final`` (15, 6) over ``span`` of tau."""
    s = ((tau - tau_h) / max(span, 1e-6)).clamp(0, 1)
    s = (s * s * (3 - 2 * s))[:, None, None]
    return held[None] + s * (final - held)[None]

import math

import torch

from toho_core.geometry import axis_angle_to_matrix
from toho_core.motion.object_motion import object_motion


def _hand_track(t: int):
    """A rigid 'hand' (5 tips + palm) moving along a path while turning about a tilted axis."""
    g = torch.Generator().manual_seed(0)
    local = torch.randn(6, 3, generator=g) * 0.05            # tips 0..4, palm 5
    ang = torch.linspace(0, 1.2, t)
    axis = torch.nn.functional.normalize(torch.tensor([0.3, 1.0, 0.2]), dim=0)
    rot = axis_angle_to_matrix(ang[:, None] * axis)           # (T, 3, 3)
    pos = torch.stack([torch.linspace(0, 0.5, t), 0.8 + 0.3 * torch.sin(ang), torch.zeros(t)], -1)
    pts = (rot @ local.T).transpose(-1, -2) + pos[:, None]    # (T, 6, 3)
    return pts[:, :5], pts[:, 5], rot, pos


def test_object_rigidly_follows_the_hand():
    tips, palm, hand_rot, hand_pos = _hand_track(30)
    obj_rot_1 = axis_angle_to_matrix(torch.tensor([0.1, -0.4, 0.2]))
    obj_t_1 = torch.tensor([0.05, 0.82, 0.03])
    rot, transl = object_motion(tips, palm, obj_rot_1, obj_t_1)
    # the object's pose relative to the hand must stay what it was at the grasp frame
    rel_rot_1 = hand_rot[0].T @ obj_rot_1
    rel_t_1 = hand_rot[0].T @ (obj_t_1 - hand_pos[0])
    for n in (0, 7, 29):
        assert torch.allclose(hand_rot[n].T @ rot[n], rel_rot_1, atol=1e-5)
        assert torch.allclose(hand_rot[n].T @ (transl[n] - hand_pos[n]), rel_t_1, atol=1e-5)


def test_ablation_without_rotation_only_translates():
    tips, palm, _, _ = _hand_track(10)
    r1 = torch.eye(3)
    rot, transl = object_motion(tips, palm, r1, torch.zeros(3), use_rotation=False)
    assert torch.allclose(rot, r1.expand(10, 3, 3))
    six = torch.cat([tips, palm[:, None]], 1).mean(1)
    assert torch.allclose(transl - transl[0], six - six[0], atol=1e-6)


def test_batched_over_variants():
    """Three different variants in one call give what each gives alone (a batch never mixes them)."""
    tips, palm, _, _ = _hand_track(12)
    turn = axis_angle_to_matrix(torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.7, 0.0], [0.4, 0.0, -0.3]]))
    shift = torch.tensor([[0.0, 0.0, 0.0], [0.2, 0.0, -0.1], [-0.3, 0.1, 0.2]])
    tips_b = (turn[:, None, None] @ tips[None, ..., None])[..., 0] + shift[:, None, None]  # (3, 12, 5, 3)
    palm_b = (turn[:, None] @ palm[None, ..., None])[..., 0] + shift[:, None]              # (3, 12, 3)
    r1 = axis_angle_to_matrix(torch.tensor([[0.1, 0.2, 0.0], [0.0, -0.5, 0.3], [0.6, 0.0, 0.1]]))
    t1 = torch.tensor([[0.05, 0.8, 0.0], [0.1, 0.9, -0.1], [0.0, 0.7, 0.2]])
    rot, transl = object_motion(tips_b, palm_b, r1, t1)
    assert rot.shape == (3, 12, 3, 3) and transl.shape == (3, 12, 3)
    for v in range(3):
        r_v, t_v = object_motion(tips_b[v], palm_b[v], r1[v], t1[v])
        assert torch.allclose(rot[v], r_v, atol=1e-6) and torch.allclose(transl[v], t_v, atol=1e-6)
    assert not torch.allclose(rot[0], rot[1], atol=1e-3)   # the variants really differ
    assert abs(float(torch.det(rot[1, 5])) - 1) < 1e-5 and math.isfinite(float(transl.sum()))

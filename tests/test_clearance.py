"""Hands over the table top (motion/clearance.py): a wrist that comes up through the top is lifted
over it, smoothly, with its arm's bones and the wrist's bend kept, and the segment's
ends untouched; in generated takes the hands go into the top in fewer frames, the grasp unchanged."""

import math

import pytest
import torch

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.evaluation.quality import LAYOUTS, make_scene
from toho_core.geometry.rotations import rot6d_to_matrix
from toho_core.motion.clearance import ARMS, MARGIN_M, TableTop, _hand_points, apply_lift, joint_frame, plan_lift
from toho_core.motion.footplant import N_SAMPLES
from toho_core.pipeline import Pipeline, standing_pose
from toho_core.quality.kinematics import take_kinematics
from toho_core.quality.scene_contact import Table


def _walking_in(body):
    """A standing body gliding 0.6 m forward (+Z) over 2 s, and a table whose near edge its right
    hand meets half-way, 2 cm under the top surface (the edge of a tall table on a reach)."""
    betas = torch.zeros(1, 10)
    joints = body.rest_joints(betas)[0]
    tau = torch.linspace(0, 1, N_SAMPLES)
    pose = standing_pose(0.0).expand(N_SAMPLES, 55, 6).clone()
    transl = torch.stack([torch.zeros_like(tau), torch.zeros_like(tau), 0.6 * tau - 0.3], -1)
    mid = transl[N_SAMPLES // 2:N_SAMPLES // 2 + 1]
    wrist = joint_frame(rot6d_to_matrix(pose[:1]), mid, joints, J["right_wrist"])[1][0]
    top = TableTop((float(wrist[0]), float(wrist[2]) + 0.4), (0.3, 0.4), float(wrist[1]) + 0.02, 0.04)
    return joints, tau, pose, transl, top


def test_a_hand_coming_up_through_the_top_is_lifted_over_it(fixture_body):
    joints, tau, pose, transl, top = _walking_in(fixture_body)
    plan = plan_lift(pose, transl, joints, top, duration_s=2.0)
    assert plan is not None
    assert float(plan.lift[0].abs().max()) == 0 and float(plan.lift[-1].abs().max()) == 0   # the ends stay
    assert float(plan.lift[:, 1].max()) == 0          # the left hand is nowhere near the table
    out = apply_lift(plan, tau, pose, transl, joints)
    rot0, rot1 = rot6d_to_matrix(pose), rot6d_to_matrix(out)
    def in_top(rot):            # (S,) bool: a wrist or finger end inside the top, over it
        p = _hand_points(rot, transl, joints, 0)
        over = ((p[..., 0] - top.centre[0]).abs() <= top.half[0]) & ((p[..., 2] - top.centre[1]).abs() <= top.half[1])
        return (over & (p[..., 1] < top.height) & (p[..., 1] > top.height - top.thickness)).any(-1)

    before, after = in_top(rot0), in_top(rot1)
    assert int(before.sum()) > 20
    inner = slice(N_SAMPLES // 5, 4 * N_SAMPLES // 5)   # away from the fade at the ends
    assert not bool(after[inner].any()), "the hand still goes into the top"
    p1 = _hand_points(rot1, transl, joints, 0)[inner]
    over = top.over(p1).all(-1)
    assert float(p1[over][..., 1].min()) >= top.height      # over the top, the whole hand is above it
    # bones kept, the wrist's own bend kept (the hand rides with the forearm), only the shoulder
    # and elbow changed
    _, sh, el, wr = ARMS[0]
    assert torch.allclose(rot1[:, wr], rot0[:, wr], atol=1e-5)
    for a, b in ((sh, el), (el, wr)):
        l1 = (joint_frame(rot1, transl, joints, a)[1] - joint_frame(rot1, transl, joints, b)[1]).norm(dim=-1)
        assert torch.allclose(l1, (joints[a] - joints[b]).norm().expand_as(l1), atol=1e-4)
    changed = (out - pose).abs().amax((0, 2)) > 1e-6
    assert set(torch.nonzero(changed)[:, 0].tolist()) <= {sh, el, wr}
    assert {sh, el} <= set(torch.nonzero(changed)[:, 0].tolist())
    # smooth: the wrist's lift changes by at most a few mm between neighbouring samples (no pop)
    w0 = joint_frame(rot0, transl, joints, wr)[1]
    w1 = joint_frame(rot1, transl, joints, wr)[1]
    assert float((w1 - w0)[:, 1].diff().abs().max()) < 0.01
    assert MARGIN_M > 0


def test_no_table_or_no_contact_plans_nothing(fixture_body):
    joints, _, pose, transl, top = _walking_in(fixture_body)
    far = TableTop((top.centre[0] + 3.0, top.centre[1]), top.half, top.height, top.thickness)
    assert plan_lift(pose, transl, joints, far, 2.0) is None


def _own_and_cleared(inter, body) -> tuple[dict, dict]:
    """The take rendered with the table clean-up off (False) and on (True), and their kinematics."""
    takes = {on: inter.render(with_contact=False, clear_table=on) for on in (False, True)}
    return takes, {on: take_kinematics(t, body) for on, t in takes.items()}


@pytest.fixture(scope="module")
def tall_table_take():
    pipe = Pipeline.load()
    scene = make_scene("pass", "wineglass", LAYOUTS[2])      # 1.0 m table, walked up to from behind
    return pipe, scene, pipe.generate(scene, 1, seed=3)[0]


def test_generated_hands_stay_out_of_a_tall_table(tall_table_take):
    pipe, scene, inter = tall_table_take
    assert inter.approach.arm_lift is not None
    table = Table.from_scene(scene)
    takes, kin = _own_and_cleared(inter, pipe.body)
    frames = {on: int((table.penetration(kin[on].surface)["top_depth"] > 0.005).sum()) for on in kin}
    assert frames[True] < frames[False] / 3, frames
    g = int(takes[True].meta["grasp_frame"])
    for i in (0, -1):           # the start and the end are the network's own
        assert torch.equal(takes[True].pose[i], takes[False].pose[i])
    # the grasp keyframe lies between frames g - 1 and g, where the lift has faded to ~0
    wrists = [pipe.body.joints(t.betas.reshape(1, -1).float().expand(2, -1), t.pose[g - 1:g + 1].float(),
                               t.transl[g - 1:g + 1].float())[:, J["right_wrist"]] for t in (takes[True], takes[False])]
    assert float((wrists[0] - wrists[1]).norm(dim=-1).max()) < 0.005


def test_a_hanging_hand_at_the_tops_edge_is_moved_back_out_of_it(fixture_body):
    """A body standing still with its left hand by its side, and a table whose near edge its left
    fingers are 1.5 cm inside, 1 cm under the surface (the free hand as the body leans over a 0.75 m
    table): the hand is not lifted onto the top (it does not reach over it) but moved back out
    across the edge, the ends kept, only that arm changed."""
    from toho_core.motion.clearance import OUT_M, _finger_tips
    betas = torch.zeros(1, 10)
    joints = fixture_body.rest_joints(betas)[0]
    tau = torch.linspace(0, 1, N_SAMPLES)
    pose = standing_pose(0.0).expand(N_SAMPLES, 55, 6).clone()
    transl = torch.zeros(N_SAMPLES, 3)
    rot = rot6d_to_matrix(pose)
    tips = _finger_tips(rot[:1], transl[:1], joints, 1)[0]                  # (5, 3) left fingertips
    lowest = tips[int(tips[:, 1].argmin())]
    top = TableTop((float(lowest[0]), float(lowest[2]) - 0.015 + 0.4), (0.3, 0.4), float(lowest[1]) + 0.01, 0.04)
    plan = plan_lift(pose, transl, joints, top, duration_s=2.0, sides=(0,))
    assert plan is not None and plan.back is not None
    assert float(plan.lift.abs().max()) == 0                        # nothing is lifted onto the top
    assert float(plan.back[:, 0].abs().max()) == 0                  # the right hand is left alone
    assert float(plan.back[0].abs().max()) == 0 and float(plan.back[-1].abs().max()) == 0
    out = apply_lift(plan, tau, pose, transl, joints)
    inner = slice(N_SAMPLES // 5, 4 * N_SAMPLES // 5)
    after = _finger_tips(rot6d_to_matrix(out), transl, joints, 1)[inner]
    near_edge = top.centre[1] - top.half[1]
    in_band = after[..., 1] < top.height                            # the fingers at the top's height
    assert bool(in_band.any())
    assert float(after[..., 2][in_band].max()) <= near_edge - OUT_M + 1e-3   # out across the near edge
    _, sh, el, wr = ARMS[1]
    changed = (out - pose).abs().amax((0, 2)) > 1e-6
    assert set(torch.nonzero(changed)[:, 0].tolist()) <= {sh, el, wr}


def test_hips_that_come_forward_into_the_edge_are_moved_back():
    """Thigh points at a top's height that come 2 cm past its near edge in the middle of a segment
    (the INR's hips moving forward between two keyframes clear of it): the pelvis is moved back
    along the floor just enough, held and eased, zero at both ends; points clear stay unmoved."""
    from toho_core.motion.clearance import OUT_M, plan_hips_back
    s = 201
    tau = torch.linspace(0, 1, s)
    top = TableTop((0.0, 0.4), (0.4, 0.3), 0.7, 0.03)                 # near edge at z = 0.1
    ahead = 0.02 * torch.sin(math.pi * tau) ** 2                       # 0 -> 2 cm past -> 0
    pts = torch.stack(torch.meshgrid(torch.linspace(-0.1, 0.1, 5), torch.tensor([0.69]),
                                     torch.tensor([0.0]), indexing="ij"), -1).reshape(-1, 3)
    pts = pts[None].repeat(s, 1, 1)
    pts[..., 2] = 0.1 - 0.01 + ahead[:, None]                          # 1 cm short of the edge at the ends
    pelvis = torch.stack([torch.zeros(s), torch.full((s,), 0.9), ahead - 0.15], -1)
    back = plan_hips_back(pts, pelvis, top, duration_s=3.0)
    assert back is not None
    assert float(back[0].abs().max()) == 0 and float(back[-1].abs().max()) == 0
    assert float(back[:, 0].abs().max()) == 0 and float(back[:, 1].max()) <= 0    # back along -z only
    inner = slice(s // 4, 3 * s // 4)
    moved = pts[inner, :, 2] + back[inner, 1, None]
    assert float(moved.max()) <= 0.1 - OUT_M + 1e-4                   # out of the edge again
    assert float(back[:, 1].diff().abs().max()) < 0.002                 # smooth
    far = pts.clone()
    far[..., 2] -= 0.2
    assert plan_hips_back(far, pelvis, top, duration_s=3.0) is None


def test_planted_takes_keep_the_hips_out_of_a_low_table():
    """A pass at a 0.60 m table whose hips came 1-2 cm into the top mid-task: with the feet
    planted (the hips moved back over the same feet) the body stays within 1 cm of it."""
    pipe = Pipeline.load()
    scene = make_scene("pass", "hammer", LAYOUTS[1])            # 0.60 m table, object 10 cm in
    table = Table.from_scene(scene)
    backs = 0
    for inter in pipe.generate(scene, 3, seed=57):
        backs += inter.manipulation.foot_plan.back is not None
        take = inter.render(with_contact=False)
        depth = table.penetration(take_kinematics(take, pipe.body).surface)["top_depth"]
        assert float(depth.max()) <= 0.01
    assert backs >= 1


def test_a_larger_lift_is_held_longer_before_it_is_needed():
    """The lift's envelope holds a need of h m for h / LIFT_SPEED s either side (at least HOLD_S):
    a 20 cm lift is fully up 0.4 s before the edge, a 2 cm one 0.2 s before."""
    from toho_core.motion.clearance import HOLD_S, LIFT_SPEED, _lift_bump
    s, dur = 301, 3.0
    t = torch.linspace(0, dur, s)
    for h in (0.02, 0.2):
        need = torch.zeros(s)
        need[150] = h                                            # needed at 1.5 s only
        lift = (_lift_bump(need, dur) * need[None]).amax(-1)
        hold = max(HOLD_S, h / LIFT_SPEED)
        full = t[lift >= h - 1e-6]
        assert float(full.min()) == pytest.approx(1.5 - hold, abs=0.011)
        assert float(full.max()) == pytest.approx(1.5 + hold, abs=0.011)
        assert float(lift[0]) == 0.0                             # eased out long before


def _sinking_box(s: int, dur: float):
    """A 10 cm box resting on a 0.75 m top at the grasp (t = 0), pushed 2 cm into it over
    0.1-0.3 s by the hand, then lifted off from 0.6 s: (S, 8, 3) corners, the top, the depth (S,)."""
    t = torch.linspace(0, dur, s)
    top = TableTop((0.0, 0.0), (0.4, 0.3), 0.75, 0.04)
    corners = torch.tensor([[x, y, z] for x in (-0.05, 0.05) for y in (0.75, 0.85) for z in (-0.05, 0.05)])
    sink = 0.02 * ((t - 0.1) / 0.2).clamp(0, 1) - 0.3 * (t - 0.6).clamp_min(0)
    pts = corners[None] - torch.stack([torch.zeros_like(t), sink, torch.zeros_like(t)], -1)[:, None]
    return pts, top, sink.clamp_min(0)


def test_a_held_object_sinking_into_the_top_lifts_the_hand_from_the_grasp_on():
    from toho_core.motion.clearance import plan_object_lift
    s, dur = 257, 2.0
    pts, top, depth = _sinking_box(s, dur)
    lift = plan_object_lift(pts, top, dur)
    assert lift is not None
    assert float(lift[0]) == 0.0 and float(lift[-1]) == 0.0          # the grasp and the final key stay
    assert bool((lift >= depth - 1e-6).all())                        # never in the top
    assert float(lift.max()) <= 0.02 + 1e-6                          # never more than it needed
    assert float(lift.diff().abs().max()) < 0.002                    # no jump (2 cm over 0.2 s: 26 samples)
    t = torch.linspace(0, dur, s)
    assert float(lift[t > 1.2].max()) == 0.0                         # eased out once the object is up
    # beside the table, or under it: nothing
    assert plan_object_lift(pts + torch.tensor([1.0, 0.0, 0.0]), top, dur) is None
    under = (pts[:1] - torch.tensor([0.0, 0.5, 0.0])).expand(s, 8, 3)    # held still under the top
    assert plan_object_lift(under, top, dur) is None
    # after a handover the right hand's needs are not counted
    assert plan_object_lift(pts, top, dur, until=0.05) is None
    # an object the scene set 3 cm into the top: only what it sinks after the grasp is lifted
    deep = pts - torch.tensor([0.0, 0.03, 0.0])
    lift2 = plan_object_lift(deep, top, dur)
    assert lift2 is not None and float(lift2[0]) == 0.0 and float(lift2.max()) <= 0.02 + 1e-6
    assert plan_object_lift(deep[:1].expand(s, 8, 3), top, dur) is None    # held still: nothing


def test_lifted_objects_stay_out_of_the_top_in_generated_takes():
    """A lift of a hammer at a 0.75 m table whose object the network's hand pushed 2 cm into the
    top just after the grasp (the quality grid's s054v1): with the table clean-up on it stays out
    (the quality suite's 5 mm), the grasp frame unchanged."""
    from toho_core.quality.scene_contact import scene_contact
    pipe = Pipeline.load()
    scene = make_scene("lift", "hammer", LAYOUTS[0])
    inter = pipe.generate(scene, 2, seed=54)[1]
    table = Table.from_scene(scene)
    takes, kin = _own_and_cleared(inter, pipe.body)
    depth = {on: scene_contact(kin[on], table)["object_table"]["max_m"] for on in kin}
    assert depth[False] > 0.01 and depth[True] <= 0.005, depth
    g = int(takes[True].meta["grasp_frame"])
    assert torch.equal(takes[True].obj_transl[:g], takes[False].obj_transl[:g])

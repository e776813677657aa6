"""Planted feet (motion/footplant.py): footsteps on the INR's root path, leg IK at render time."""

import pytest
import torch

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.geometry.rotations import rot6d_to_matrix
from toho_core.metrics import heel_marker_idx
from toho_core.motion.approach import query_chain
from toho_core.motion.footplant import N_SAMPLES, STEP_LEN_RANGE, apply_plan, leg_chain, plan_feet
from toho_core.motion.timing import TimingCurve
from toho_core.optim.grasp import floor_sole_ids
from toho_core.pipeline import Pipeline, standing_pose
from toho_core.scene import Scene


@pytest.fixture(scope="module")
def real():
    pipe = Pipeline.load()
    s = Scene(task="pour")
    s.object.source = "wineglass"     # a held-out class
    return pipe, pipe.generate(s, 2, seed=11)


def _standing(body, heading: float):
    """Rest joints, the plan's taus and a standing pose held at every one of them."""
    betas = torch.zeros(1, 10)
    tau = torch.linspace(0, 1, N_SAMPLES)
    return betas, body.rest_joints(betas)[0], tau, standing_pose(heading).expand(N_SAMPLES, 55, 6).clone()


def test_a_gliding_root_gets_planted_feet(fixture_body):
    """A standing pose dragged 2 m along +Z (pure skating) walks with feet fixed while they stand."""
    body = fixture_body
    betas, joints, tau, pose = _standing(body, 0.0)
    floor = float(body.floor_offset(betas)[0])
    transl = torch.stack([torch.zeros_like(tau), torch.full_like(tau, -floor), 2.0 * tau], -1)
    plan = plan_feet(pose, transl, joints, duration_s=3.0, scale=float(body.height(betas)[0]) / 1.7)
    assert plan.steps >= 4
    n = 91
    t = torch.linspace(0, 1, n)
    p0 = plan.at(t)[0]
    pose_n = standing_pose(0.0).expand(n, 55, 6).clone()
    tr = torch.stack([torch.zeros(n), torch.full((n,), -floor), 2.0 * t], -1)
    new_pose, new_tr = apply_plan(plan, t, pose_n, tr)
    assert torch.isfinite(new_pose).all() and torch.isfinite(new_tr).all()
    ankles = leg_chain(rot6d_to_matrix(new_pose), new_tr, joints)["ankle"]      # (n, 2, 3)
    err = (ankles - p0).norm(dim=-1)                                             # (n, 2)
    still = torch.zeros_like(err, dtype=torch.bool)
    still[1:] = (p0[1:] - p0[:-1]).norm(dim=-1) < 1e-5
    assert still.float().mean() > 0.4
    # the IK reaches the planted ankles, except where the heel rises about the ball of the foot
    # (heel-off: the ankle would dorsiflex past its 20 deg), which lifts the ankle a few cm, and
    # within the soft IK's shortfall where the leg is nearly straight (SOFT_IK: at most ~5 mm)
    assert float((err[still] < 2e-3).float().mean()) > 0.4
    assert float((err[still] < 6e-3).float().mean()) > 0.5
    # a swinging one may fall a little short of its arc; a heel-off lifts the ankle by at most the
    # ball's lever (~0.13 m) x sin(0.8 rad), the largest heel rise the plan allows
    assert float(err.max()) < 0.14
    mk = body.markers(betas.expand(n, -1), new_pose, new_tr)
    before = body.markers(betas.expand(n, -1), pose_n, tr)
    def heel_steps(m):                                    # (n-1, 2) horizontal heel motion per frame
        h = m[:, heel_marker_idx()]
        return (h[1:] - h[:-1])[..., [0, 2]].norm(dim=-1)
    assert float(heel_steps(before).min()) > 0.02         # the input glides (2 m in 90 frames)
    balls = body.joints(betas.expand(n, -1), new_pose, new_tr)[:, [J["left_foot"], J["right_foot"]]]
    ball_steps = (balls[1:] - balls[:-1])[..., [0, 2]].norm(dim=-1)
    assert float(ball_steps[still[1:]].max()) < 2e-3      # a standing foot's ball stays put
    # the feet really travel (a walk, not a freeze)
    heel = mk[:, heel_marker_idx()]
    assert float(heel[-1, :, 2].min() - heel[0, :, 2].max()) > 1.5


def test_generated_walks_do_not_skate_and_keep_the_keyframes(real):
    pipe, inters = real
    for inter in inters:
        planted = inter.render()
        raw = inter.render(plant_feet=False)
        assert torch.isfinite(planted.pose).all()
        # the cleanup lowers the network's own skating (since #14 that is under 0.1 on some takes)
        assert inter.metrics(planted)["skating_ratio"] <= min(0.1, inter.metrics(raw)["skating_ratio"])
        # the start pose and the keyframes are the networks' (feet planted where they stand)
        for f in (0, planted.n_frames - 1):
            assert torch.allclose(planted.pose[f], raw.pose[f], atol=1e-5), f
            assert torch.allclose(planted.transl[f], raw.transl[f], atol=1e-5), f
        # only the legs change, toes included (the arms' table clean-up solves its IK from the
        # pelvis the plan lowered: the same rotations to float rounding, ~1e-6)
        legs = [1, 2, 4, 5, 7, 8, 10, 11]
        other = [j for j in range(55) if j not in legs]
        soles = floor_sole_ids(pipe.body)
        for seg in (inter.approach, inter.manipulation):
            ends = torch.tensor([0.0, 1.0])
            pose, transl = query_chain(inter.inbetweener, seg.weights, seg.bounds, ends)
            p, t = apply_plan(seg.foot_plan, ends, pose, transl)
            assert torch.allclose(t, transl, atol=1e-5) and torch.allclose(p[:, other], pose[:, other], atol=1e-5)
            for k in range(2):   # a key's legs change only to lift a sole that is under the floor onto it
                if torch.allclose(p[k], pose[k], atol=1e-5):
                    continue
                low = [min(float(pipe.body.vertices_at(ids, inter.betas[None].float(), q[k:k + 1].float(),
                                                       t[k:k + 1].float())[0, :, 1].min()) for ids in soles)
                       for q in (pose, p)]
                assert low[0] < -1e-3 and low[1] > -1e-3, low
        assert torch.allclose(planted.pose[:, other], raw.pose[:, other], atol=1e-5)


def test_footsteps_follow_the_timing_curve(real):
    """The plan lives in tau: a re-timed render has the same footsteps, only at other times."""
    _, inters = real
    inter = inters[0]
    fast = inter.render(200, TimingCurve.preset("fast-to-slow"))
    assert inter.metrics(fast)["skating_ratio"] <= 0.1


def test_a_long_walk_in_little_time_still_plans_ordered_steps(fixture_body):
    """4 m in 2.2 s (more steps than fit): landings stay in order and nothing is NaN."""
    _, joints, tau, pose = _standing(fixture_body, 0.3)
    transl = torch.stack([4.0 * tau ** 2, torch.zeros_like(tau), 0.5 * tau], -1)
    plan = plan_feet(pose, transl, joints, duration_s=2.2)
    assert torch.isfinite(plan.ankle).all() and torch.isfinite(plan.ankle_rot).all()
    assert torch.isfinite(plan.drop).all() and float(plan.drop.min()) >= 0.0
    # in order: neither foot ever steps back along the path, and both arrive where the root does
    step_x = plan.ankle[1:, :, 0] - plan.ankle[:-1, :, 0]                  # (S-1, 2)
    assert float(step_x.min()) >= -1e-6
    assert plan.steps >= 4 / STEP_LEN_RANGE[1]                             # 4 m in steps of <= 0.8 m
    assert (plan.ankle[-1, :, 0] - transl[-1, 0]).abs().max() < 0.15
    new_pose, new_tr = apply_plan(plan, tau, pose, transl)
    assert torch.isfinite(new_pose).all() and torch.isfinite(new_tr).all()


def test_planting_never_bends_a_leg_past_its_range(real):
    """Issue #14: foot planting is a cleanup; where a planted foot would dorsiflex the ankle past
    its range the heel lifts instead, so the legs are never worse than the INR's own."""
    from toho_core.quality import evaluate_take
    pipe, inters = real
    legs = {f"{s}_{j}" for s in ("left", "right") for j in ("hip", "knee", "ankle")}
    for inter in inters:
        worst = {}
        for plant in (True, False):
            r = evaluate_take(inter.render(with_contact=False, plant_feet=plant), pipe.body, None, inter.obj_sdf)
            worst[plant] = {k: v["excess_deg"] for k, v in (r["anatomy"].get("worst") or {}).items() if k in legs}
        for joint, excess in worst[True].items():
            assert excess <= worst[False].get(joint, 0.0) + 2.0, (joint, worst)


def test_a_turn_on_the_spot_pivots_the_planted_feet_about_their_heels(fixture_body, monkeypatch):
    """A body turning 180 deg on the spot: a planted foot turns with the leg once it is PIVOT_DEG
    off the INR's own foot (no ankle twisted past its range), about its heel (which stays put)."""
    import math

    from toho_core.geometry.rotations import matrix_to_rot6d, rotation_about_y
    from toho_core.metrics import heel_marker_idx
    from toho_core.motion import footplant as fp

    body = fixture_body
    betas, joints, tau, pose = _standing(body, 0.0)
    yaw = math.pi * (3 * tau ** 2 - 2 * tau ** 3)
    pose[:, 0] = matrix_to_rot6d(rotation_about_y(yaw) @ rot6d_to_matrix(pose[:, 0]))
    transl = torch.zeros(N_SAMPLES, 3)
    transl[:, 1] = -float(body.floor_offset(betas)[0])
    heels = body.shaped_vertices(betas, body.marker_ids[heel_marker_idx()])[0]
    own = leg_chain(rot6d_to_matrix(pose), transl, joints)["g_ankle"]

    def worst_turn(plan) -> float:
        d = fp._yaw(rot6d_to_matrix(plan.ankle_rot)) - fp._yaw(own)
        return float(torch.rad2deg((torch.remainder(d + math.pi, 2 * math.pi) - math.pi).abs()).max())

    plan = plan_feet(pose, transl, joints, duration_s=2.0, heels=heels)
    assert worst_turn(plan) <= fp.PIVOT_DEG + 0.5
    offset = (heels - joints[[J["left_ankle"], J["right_ankle"]]])[None, :, :, None]     # (1, 2, 3, 1)
    heel = plan.ankle + (rot6d_to_matrix(plan.ankle_rot) @ offset)[..., 0]
    still = (plan.ankle[1:] - plan.ankle[:-1])[..., 1].abs() < 1e-6       # not lifting or landing
    moved = (heel[1:] - heel[:-1])[..., [0, 2]].norm(dim=-1)
    assert float(moved[still & (moved < 0.05)].max()) < 2e-3                # the heel stays put
    monkeypatch.setattr(fp, "PIVOT_DEG", 1e9)                               # held at the footfall's yaw
    assert worst_turn(plan_feet(pose, transl, joints, duration_s=2.0, heels=heels)) > 60


def test_soft_reach_eases_a_leg_towards_straight_without_a_kink():
    """The leg's solved reach: the distance itself below SOFT_IK of the leg, then eased (slope 1
    where the easing starts, never past the straight leg, monotonic): the knee angle has no kink
    to snap at, as the hard clamp had."""
    from toho_core.motion import footplant as fp
    full = torch.tensor([0.85, 0.86])
    d = torch.linspace(0.5, 1.2, 7001)[:, None].expand(-1, 2)
    r = fp._soft_reach(d, full)
    assert torch.equal(r[d <= fp.SOFT_IK * full], d[d <= fp.SOFT_IK * full])
    assert bool((r <= full).all()) and bool((r.diff(dim=0) >= 0).all())
    slope = r.diff(dim=0) / d.diff(dim=0)
    assert float(slope.diff(dim=0).abs().max()) < 0.05       # no kink anywhere (the clamp's jumps 1 -> 0)
    hard = torch.minimum(d, full)
    assert float((hard.diff(dim=0) / d.diff(dim=0)).diff(dim=0).abs().max()) > 0.5


def test_an_approach_plan_ends_on_the_grasp_keyframes_feet():
    """Each segment's planted feet end where its keyframe's feet are, so the legs do not jump at the
    join. With the INR's own footfalls pinned ("own" mode), a foot the network glides into the
    keyframe used to keep its last footfall (20-50 cm away) up to the grasp frame, and the knees
    popped there at 300-600 m/s^2 (the quality suite, on 16 of 33 takes of the -45 deg layout)."""
    from toho_core.evaluation.quality import LAYOUTS, grid, make_scene
    pipe = Pipeline.load()
    lay = next(x for x in LAYOUTS if x.name.startswith("0.68 m table"))
    n = next(i for i, (t, o, x) in enumerate(grid()) if (t, o, x) == ("pass", "mug", lay))
    inters = pipe.generate(make_scene("pass", "mug", lay), 3, seed=n)
    joints = pipe.body.rest_joints(inters[0].betas[None])[0]
    for inter in inters:
        for seg in (inter.approach, inter.manipulation):
            pose, transl = query_chain(inter.inbetweener, seg.weights, seg.bounds, torch.tensor([0.0, 1.0]))
            own = leg_chain(rot6d_to_matrix(pose), transl, joints)["ankle"]             # (2, 2, 3)
            assert float((seg.foot_plan.ankle[-1] - own[-1]).norm(dim=-1).max()) < 0.01, seg.foot_plan.mode
        take = inter.render()
        g = take.meta["grasp_frame"]
        b = take.betas[None].expand(take.n_frames, -1)
        j = pipe.body.joints(b, take.pose, take.transl)[:, [1, 2, 4, 5, 7, 8]]         # hips, knees, ankles
        acc = (j[2:] - 2 * j[1:-1] + j[:-2]).norm(dim=-1).amax(-1) * take.fps ** 2      # (T-2,)
        assert float(acc[g - 4:g + 2].max()) < 100.0, acc[g - 4:g + 2]


def test_planted_walks_stand_on_the_floor(real):
    """No body point more than 5 mm under the floor in any frame with the feet planted: the walk's
    keys grounded on this body's soles (the gait bank's pelvis heights are other bodies'), the
    INR's own footfalls laid flat, toes bent up over the floor as the foot rolls off them, and a
    carried arm that steps in along the floor (it once lowered the body 7 cm into it)."""
    pipe, inters = real
    for inter in inters:
        take = inter.render()
        b = take.betas.reshape(1, -1).expand(take.n_frames, -1)
        with torch.no_grad():
            low = pipe.body(b, take.pose, take.transl).vertices[..., 1].amin(-1)
        assert float(low.min()) >= -0.005, (int(low.argmin()), float(low.min()))

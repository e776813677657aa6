"""Task targets (optim/task_target.py): the held object is moved into its task's region at the final
keyframe, measured with the quality suite's own definitions (quality/tasks.py), and generated drink
plans bring the rim to the mouth where the sampled pose left it short."""

import math

import pytest
import torch

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.evaluation.quality import LAYOUTS, make_scene
from toho_core.geometry.inside import vertex_normals
from toho_core.geometry.rotations import axis_angle_to_matrix, rot6d_to_matrix
from toho_core.optim.task_target import FACE_GAP_M, MOUTH_MARKERS, STEPS, clear_of_head, head_ids, target_shift
from toho_core.pipeline import Pipeline, standing_pose
from toho_core.quality.tasks import VIEW_CONE_DEG, TaskChecks

CHECK = TaskChecks()
EYES = ("LEYE1", "LEYE2", "REYE1", "REYE2")


def _cup(n: int = 24, r: float = 0.04, h: float = 0.1) -> torch.Tensor:
    """(2n, 3) points of an open cylinder standing on its local +Y (object frame, base at 0)."""
    a = torch.arange(n) * (2 * math.pi / n)
    ring = torch.stack([r * torch.cos(a), torch.zeros(n), r * torch.sin(a)], -1)
    return torch.cat([ring, ring + torch.tensor([0.0, h, 0.0])])


def _body(fixture_body):
    pose, transl = standing_pose(0.0), torch.tensor([0.0, 0.9, 0.0])
    joints, rel, _ = fixture_body.skeleton(torch.zeros(1, 10), rot6d_to_matrix(pose[None]), transl[None])
    m = fixture_body.markers(torch.zeros(1, 10), pose[None], transl[None])[0]
    pts = {"mouth": m[[fixture_body.marker_index[n] for n in MOUTH_MARKERS]].mean(0),
           "eyes": m[[fixture_body.marker_index[n] for n in EYES]].mean(0),
           "look": rel[0, J["head"], :3, 2], "pelvis": joints[0, 0], "forward": rel[0, 0, :3, 2]}
    return pose, transl, pts


@pytest.mark.parametrize("task", ["drink", "pass", "inspect", "lift"])
def test_the_moved_object_passes_the_suite_check(fixture_body, task):
    pose, transl, b = _body(fixture_body)
    cup = _cup()
    rot0, t0 = torch.eye(3), torch.tensor([0.1, 0.75, 0.35])     # on a table, ahead and to the right
    # held just above where it stood, tilted 45 deg towards the body (about +X)
    rot = axis_angle_to_matrix(torch.tensor([-math.pi / 4, 0.0, 0.0]))
    t = t0 + torch.tensor([0.0, 0.05, -0.05])
    shift = target_shift(fixture_body, torch.zeros(10), pose, transl, task, cup, rot0, t0, rot, t)
    assert float(shift.norm()) > 0.05                            # it was not there
    t2 = t + shift
    centre = rot @ (0.5 * (cup.amin(0) + cup.amax(0))) + t2
    if task == "drink":
        rim = cup[cup[:, 1] >= cup[:, 1].max() - 0.005] @ rot.T + t2
        assert float((rim - b["mouth"]).norm(dim=-1).min()) <= CHECK.drink_mouth_m
    elif task == "pass":
        fwd = b["forward"] * torch.tensor([1.0, 0.0, 1.0])
        assert float((centre - b["pelvis"]) @ (fwd / fwd.norm())) >= CHECK.pass_forward_m
        assert CHECK.pass_height_m[0] <= float(centre[1]) <= CHECK.pass_height_m[1]
    elif task == "inspect":
        v = centre - b["eyes"]
        assert float(v.norm()) <= CHECK.inspect_eyes_m
        cos = float(v @ b["look"]) / float(v.norm() * b["look"].norm())
        assert math.degrees(math.acos(min(cos, 1.0))) <= VIEW_CONE_DEG
    else:
        assert float(centre[1] - (0.5 * (cup.amin(0) + cup.amax(0)) + t0)[1]) >= CHECK.lift_m
    # in the region now: no further move
    again = target_shift(fixture_body, torch.zeros(10), pose, transl, task, cup, rot0, t0, rot, t2)
    assert float(again.norm()) < 1e-4


def test_tasks_without_a_target_are_left_alone(fixture_body):
    pose, transl, _ = _body(fixture_body)
    for task in ("pour", "offhand"):
        s = target_shift(fixture_body, torch.zeros(10), pose, transl, task, _cup(), torch.eye(3),
                         torch.tensor([0.1, 0.75, 0.35]), torch.eye(3), torch.tensor([0.1, 0.8, 0.3]))
        assert torch.equal(s, torch.zeros(3))


def _rim_to_mouth(pipe: Pipeline, scene, plan) -> float:
    """The final keyframe's nearest rim point to its mouth (m), world frame, from the plan alone."""
    (_, _, gobj), _, (_, betas, _, _, _, rot0_w) = pipe._scene_inputs(scene)
    s = gobj.surface.float()
    up = rot0_w.float().T @ torch.tensor([0.0, 1.0, 0.0])
    fp = torch.tensor(plan.final_obj_pose, dtype=torch.float32)
    rim = s[s @ up >= (s @ up).max() - 0.005] @ axis_angle_to_matrix(fp[3:]).T + fp[:3]
    m = pipe.body.markers(betas[None].float(), plan.grasp_pose[1:2].float(), plan.grasp_transl[1:2].float())[0]
    mouth = m[[pipe.body.marker_index[n] for n in MOUTH_MARKERS]].mean(0)
    return float((rim - mouth).norm(dim=-1).min())


def test_drink_plans_bring_the_rim_to_the_mouth():
    """The quality grid's wineglass drink at a 1.0 m table, 35 cm in (4 m away, back to it): the
    sampled final poses leave the rim 12-19 cm from the final keyframe's mouth; with the targets
    every variant's rim is at the lip, and the hand holding the glass stays off the face."""
    pipe = Pipeline.load()
    scene = make_scene("drink", "wineglass", LAYOUTS[2])
    variants = pipe.sample_variants(scene, 3, seed=32)
    pipe.task_targets = False
    before = [_rim_to_mouth(pipe, scene, p) for p in pipe.plan_variants(scene, variants)]
    pipe.task_targets = True
    plans = pipe.plan_variants(scene, variants)
    after = [_rim_to_mouth(pipe, scene, p) for p in plans]
    assert all(d > 0.1 for d in before), before
    assert all(d <= CHECK.drink_mouth_m for d in after), after
    betas = torch.tensor(scene.human.betas)[None]
    for p in plans:
        hand = pipe.body.vertices_at(pipe.body.rhand_ids, betas, p.grasp_pose[1:2].float(), p.grasp_transl[1:2].float())
        head = pipe.body.vertices_at(head_ids(pipe.body), betas, p.grasp_pose[1:2].float(), p.grasp_transl[1:2].float())
        assert float(torch.cdist(hand[0], head[0]).min()) >= FACE_GAP_M - 0.002


def test_the_move_stops_before_the_face(fixture_body):
    """An object pushed through the face stops short of it; one moved away goes all the way."""
    pose, transl, b = _body(fixture_body)
    cup = _cup()
    t = b["mouth"] + 0.12 * b["look"] - torch.tensor([0.0, 0.05, 0.0])
    into = -0.3 * b["look"]
    share = clear_of_head(fixture_body, torch.zeros(10), pose, transl, cup, torch.eye(3), t, into)
    assert 0 < share < 1
    head = fixture_body.vertices_at(head_ids(fixture_body), torch.zeros(1, 10), pose[None], transl[None])[0]
    hand = fixture_body.vertices_at(fixture_body.rhand_ids, torch.zeros(1, 10), pose[None], transl[None])[0]
    held = torch.cat([hand, cup + t])
    assert float(torch.cdist(held + share * into, head).min()) >= FACE_GAP_M
    # and it is the last clear step: the next one comes within the gap
    assert float(torch.cdist(held + (share + 1 / STEPS) * into, head).min()) < FACE_GAP_M
    assert clear_of_head(fixture_body, torch.zeros(10), pose, transl, cup, torch.eye(3), t, -into) == 1.0


def test_a_hand_in_the_face_is_moved_out():
    """Points 8 mm inside the face come out along the head's forward axis until they only touch;
    points outside stay (the bundled body: the fixture body's 40-vertex head is no closed surface
    for the depth test)."""
    from toho_core.body import BodyModel
    from toho_core.optim.task_target import BACK_OFF_STEP_M, TOUCH_M, _depths, back_off, head_faces
    body = BodyModel.load()
    pose, transl, b = _body(body)
    head = body.vertices_at(head_ids(body), torch.zeros(1, 10), pose[None], transl[None])[0]
    normals = vertex_normals(head[None], head_faces(body))[0]
    look = b["look"] / b["look"].norm()
    face = head[torch.argsort(-(head @ look))[:150]]                  # the front of the face
    nf = normals[torch.argsort(-(head @ look))[:150]]
    inside = face - 0.008 * nf
    assert float(_depths(inside, head, normals, torch.zeros(1, 3))[0]) > 0.005
    move = back_off(inside, head, normals, look)
    assert float(move @ look) > 0 and float(torch.linalg.cross(move, look).norm()) < 1e-6
    after = _depths(inside, head, normals, torch.stack([move, move - BACK_OFF_STEP_M * look]))
    assert float(after[0]) <= TOUCH_M < float(after[1])
    assert float(back_off(face + 0.01 * nf, head, normals, look).norm()) == 0


def test_drink_plans_take_the_hand_out_of_the_face():
    """Grid scene s028 (a mug held by a claw on its rim, the fingers over the opening in the nose
    at the mouth): with the targets no final keyframe has the hand deeper than TOUCH_M in the face;
    without, some does."""
    from toho_core.evaluation.quality import grid
    from toho_core.optim.task_target import BACK_OFF_DEPTH_M, TOUCH_M, _depths, head_faces
    pipe = Pipeline.load()
    scene = make_scene(*grid()[28])
    assert (scene.task, scene.object.source) == ("drink", "mug")
    variants = pipe.sample_variants(scene, 3, seed=28)
    betas = torch.tensor(scene.human.betas)[None]
    deepest = {}
    for on in (False, True):
        pipe.task_targets = on
        d = []
        for p in pipe.plan_variants(scene, variants):
            pose, tr = p.grasp_pose[1:2].float(), p.grasp_transl[1:2].float()
            head = pipe.body.vertices_at(head_ids(pipe.body), betas, pose, tr)[0]
            hand = pipe.body.vertices_at(pipe.body.rhand_ids, betas, pose, tr)[0]
            normals = vertex_normals(head[None], head_faces(pipe.body))[0]
            d.append(float(_depths(hand, head, normals, torch.zeros(1, 3))[0]))
        deepest[on] = max(d)
    assert deepest[False] > BACK_OFF_DEPTH_M and deepest[True] <= TOUCH_M + 1e-4, deepest

"""The final keyframe stands on the first one's feet (motion/stance.py, issue #15 item 1).

The goal net's two grasps put the feet 8-9 cm apart; the planted feet then held the first stance
while the pelvis followed the INR to the second, and the thighs went 3-6 cm past the table's edge
in the middle of a pass at a 0.68 m table. Here: the keyframes share their ankles, a sampled final
object pose moves with the body (a pinned one does not), the body stays out of the table over the
whole task and the feet stay put; without the change (``Pipeline.same_stance = False``) the feet
part and the person shuffles mid-task (the hips are now also kept out of the edge by the planted
feet's clean-up, clearance.plan_hips_back, so the table alone no longer shows it)."""

import numpy as np
import pytest
import torch

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.evaluation.quality import LAYOUTS, make_scene
from toho_core.motion.stance import ankles
from toho_core.pipeline import Pipeline
from toho_core.quality.kinematics import take_kinematics
from toho_core.quality.scene_contact import Table
from toho_core.variant import Variant

LOW_TABLE = LAYOUTS[5]          # 0.68 m table, the object 25 cm in from the edge


@pytest.fixture(scope="module")
def pipe():
    return Pipeline.load()


@pytest.fixture(scope="module")
def scene():
    return make_scene("pass", "bottle", LOW_TABLE)


def _apart(pipe, scene, plan) -> float:
    b = torch.tensor(scene.human.betas, dtype=torch.float32)
    a0, _ = ankles(pipe.body, b, plan.grasp_pose[0], plan.grasp_transl[0])
    a1, _ = ankles(pipe.body, b, plan.grasp_pose[1], plan.grasp_transl[1])
    return float((a1 - a0)[:, [0, 2]].norm(dim=-1).max())


def _table_in_task(pipe, scene, inter) -> float:
    """Deepest body point (m) in the table over the manipulation frames."""
    take = inter.render(with_contact=False)
    k = take_kinematics(take, pipe.body)
    depth = Table.from_scene(scene).penetration(k.surface)["top_depth"]
    return float(depth[take.meta["grasp_frame"]:].max())


def test_the_final_keyframe_stands_where_the_first_does_and_the_body_stays_out_of_the_table(pipe, scene):
    vs = pipe.sample_variants(scene, 3, 15)
    inters = pipe.generate_variants(scene, vs)
    for inter in inters:
        assert _apart(pipe, scene, inter.plan) < 0.01
        assert _table_in_task(pipe, scene, inter) <= 0.01
    # the sampled final pose moved with the body (the sampler placed it relative to the body)
    moved = [np.linalg.norm(np.subtract(i.plan.final_obj_pose[:3], v.final_obj_pose[:3])) for v, i in zip(vs, inters)]
    assert max(moved) > 0.01
    for i in inters:   # only horizontally, and the object's rotation is the sampler's
        v = next(v for v in vs if v.seed == i.seed)
        assert i.plan.final_obj_pose[1] == pytest.approx(v.final_obj_pose[1], abs=1e-6)
        assert i.plan.final_obj_pose[3:] == pytest.approx(v.final_obj_pose[3:], abs=1e-6)


def _feet_travel(pipe, inter) -> float:
    """How far (m) a planted ankle moves along the floor over the manipulation."""
    take = inter.render(with_contact=False)
    g = take.meta["grasp_frame"]
    b = take.betas.reshape(1, -1).expand(take.n_frames - g, -1)
    with torch.no_grad():
        j = pipe.body.joints(b, take.pose[g:], take.transl[g:])[:, [J["left_ankle"], J["right_ankle"]]]
    return float((j[:, :, [0, 2]] - j[:1, :, [0, 2]]).norm(dim=-1).max())


def test_without_it_the_feet_part_and_the_person_shuffles(pipe, scene):
    vs = pipe.sample_variants(scene, 3, 15)
    pipe.same_stance = False
    try:
        apart = pipe.generate_variants(scene, vs)
    finally:
        pipe.same_stance = True
    together = pipe.generate_variants(scene, vs)
    assert max(_apart(pipe, scene, i.plan) for i in apart) > 0.03
    assert max(_feet_travel(pipe, i) for i in apart) > 0.03          # a step or a slide mid-task
    assert max(_feet_travel(pipe, i) for i in together) < 0.01


def test_a_pinned_final_pose_stays_where_it_was_pinned(pipe, scene):
    (v,) = pipe.sample_variants(scene, 1, 15)
    pinned = Variant(v.seed, None, list(v.final_obj_pose), pinned=True)
    (plan,) = pipe.plan_variants(scene, [pinned])
    assert plan.final_obj_pose == pytest.approx(v.final_obj_pose, abs=1e-6)
    assert _apart(pipe, scene, plan) < 0.01

"""The final keyframe stands on the first one's feet (motion/stance.py, issue #15 item 1).

The goal net's two grasps put the feet 8-9 cm apart; the planted feet then held the first stance
while the pelvis followed the INR to the second, and the thighs went 3-6 cm past the table's edge
in the middle of a pass at a 0.68 m table. Here: the keyframes share their ankles, a sampled final
object pose moves with the body (a pinned one does not), the body stays out of the table over the
whole task, and without the change (``Pipeline.same_stance = False``) the defect is there."""

import numpy as np
import pytest
import torch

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


def test_without_it_the_feet_part_and_the_thighs_pass_the_edge(pipe, scene):
    vs = pipe.sample_variants(scene, 3, 15)
    pipe.same_stance = False
    try:
        inters = pipe.generate_variants(scene, vs)
    finally:
        pipe.same_stance = True
    assert max(_apart(pipe, scene, i.plan) for i in inters) > 0.03
    assert max(_table_in_task(pipe, scene, i) for i in inters) > 0.01


def test_a_pinned_final_pose_stays_where_it_was_pinned(pipe, scene):
    (v,) = pipe.sample_variants(scene, 1, 15)
    pinned = Variant(v.seed, None, list(v.final_obj_pose), pinned=True)
    (plan,) = pipe.plan_variants(scene, [pinned])
    assert plan.final_obj_pose == pytest.approx(v.final_obj_pose, abs=1e-6)
    assert _apart(pipe, scene, plan) < 0.01

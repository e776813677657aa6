"""Grasp refinement: fast skinning equals the body model, metrics on known cases, and the
optimisation removes penetration and offset error on a constructed case (fixture body + sphere)."""

import pytest
import torch
import trimesh
from tiny import one_torch_thread

from toho_core.geometry.rotations import identity_rot6d, rot6d_to_matrix
from toho_core.optim.grasp import (
    GraspObject,
    RefineConfig,
    _world_surface,
    body_parts,
    current_offsets,
    evaluate_grasps,
    refine_grasps,
)
from toho_core.optim.skinning import PartialSkinner

one_thread = pytest.fixture(autouse=True)(one_torch_thread)


@pytest.fixture(scope="module")
def sphere():
    return GraspObject.from_mesh(trimesh.creation.icosphere(3, radius=0.04), resolution=40,
                                 n_sdf_samples=8000)


def _case(body, obj, b=2, seed=0):
    """True grasp: rest pose, sphere under the lowest right-hand vertex; then a perturbed copy
    (body 2 cm too low -> hand inside the sphere and feet under the floor, arm pose noise)."""
    betas, pose, tr = torch.zeros(b, 10), identity_rot6d(b, 55), torch.zeros(b, 3)
    parts = body_parts(body)
    hv = body.vertices_at(parts.rhand, betas[:1], pose[:1], tr[:1])[0]
    low = hv[hv[:, 1].argmin()]
    rot = torch.eye(3).expand(b, 3, 3)
    ot = (low - torch.tensor([0.0, 0.04, 0.0])).expand(b, 3)
    h99 = body.vertices_at(parts.rhand99, betas, pose, tr)
    pred = current_offsets(h99, _world_surface(obj, rot, ot))
    g = torch.Generator().manual_seed(seed)
    pose_p = pose.clone()
    pose_p[:, [19, 21]] += 0.03 * torch.randn(b, 2, 6, generator=g)     # elbow, wrist
    pose_p[:, 40:55] += 0.1 * torch.randn(b, 15, 6, generator=g)        # fingers
    tr_p = tr + torch.tensor([0.0, -0.02, 0.0]) + 0.003 * torch.randn(b, 3, generator=g)
    return betas, (pose, tr), (pose_p, tr_p), pred, rot, ot


def test_partial_skinner_matches_body(fixture_body):
    g = torch.Generator().manual_seed(0)
    b = 3
    betas, pose, t = torch.randn(b, 10, generator=g), torch.randn(b, 55, 6, generator=g), torch.randn(b, 3, generator=g)
    ids = torch.cat([fixture_body.rhand_ids, fixture_body.marker_ids[:20]])
    v, j, grot = PartialSkinner(fixture_body, ids, betas)(rot6d_to_matrix(pose), t)
    assert torch.allclose(v, fixture_body.vertices_at(ids, betas, pose, t), atol=1e-5)
    full = fixture_body(betas, pose, t)
    assert torch.allclose(j[:, 21], full.joints[:, 21], atol=1e-5)            # right wrist
    assert torch.allclose(grot[:, 21], full.transforms[:, 21, :3, :3], atol=1e-5)


def test_metrics_on_known_cases(fixture_body, sphere):
    betas, (pose, tr), (pose_p, tr_p), pred, rot, ot = _case(fixture_body, sphere)
    e = evaluate_grasps(fixture_body, betas, pose, tr, sphere, rot, ot, pred_offsets=pred)
    assert e.contact.all() and (e.penetration < 1e-3).all() and e.feet_ok.all()
    assert (e.offset_err < 1e-3).all()
    low = evaluate_grasps(fixture_body, betas, pose, tr - torch.tensor([0.0, 0.02, 0.0]), sphere, rot, ot)
    assert torch.allclose(low.penetration, torch.full((2,), 0.02), atol=3e-3)
    assert torch.allclose(low.foot_l, torch.full((2,), -0.02), atol=1e-4) and not low.feet_ok.any()
    far = evaluate_grasps(fixture_body, betas, pose, tr + torch.tensor([0.0, 0.05, 0.0]), sphere, rot, ot)
    assert not far.contact.any() and (far.penetration == 0).all()


def test_refinement_removes_penetration_and_offset_error(fixture_body, sphere):
    betas, _, (pose_p, tr_p), pred, rot, ot = _case(fixture_body, sphere)
    cfg = RefineConfig(gaze_max_deg=180.0)  # the sphere is at the side of a T-posed body
    before = evaluate_grasps(fixture_body, betas, pose_p, tr_p, sphere, rot, ot, pred_offsets=pred)
    res = refine_grasps(fixture_body, betas, pose_p, tr_p, pred, sphere, rot, ot, cfg=cfg)
    after = evaluate_grasps(fixture_body, betas, res.pose, res.transl, sphere, rot, ot, pred_offsets=pred)
    assert (before.penetration > 0.005).all()
    assert (after.penetration < 0.003).all(), after.penetration
    assert (after.offset_err < 0.5 * before.offset_err).all(), (before.offset_err, after.offset_err)
    assert after.contact.all() and after.feet_ok.all()
    assert res.loss_history[-1] < 0.2 * res.loss_history[0]
    again = refine_grasps(fixture_body, betas, pose_p, tr_p, pred, sphere, rot, ot, cfg=cfg)
    assert torch.equal(again.pose, res.pose)  # deterministic


def test_final_snap_makes_contact(fixture_body, sphere):
    betas, (pose, tr), _, pred, rot, ot = _case(fixture_body, sphere)
    up = tr + torch.tensor([0.0, 0.015, 0.0])  # hovering 1.5 cm above the sphere
    only_snap = RefineConfig(steps=0, feet_init=False)
    res = refine_grasps(fixture_body, betas, pose, up, pred, sphere, rot, ot, cfg=only_snap)
    e = evaluate_grasps(fixture_body, betas, res.pose, res.transl, sphere, rot, ot)
    assert res.snapped.all() and e.contact.all() and (e.penetration < 0.003).all()
    off = refine_grasps(fixture_body, betas, pose, up, pred, sphere, rot, ot,
                        cfg=RefineConfig(steps=0, snap=False, feet_init=False))
    assert not evaluate_grasps(fixture_body, betas, off.pose, off.transl, sphere, rot, ot).contact.any()


def test_feet_init_puts_the_lower_foot_on_the_floor(fixture_body, sphere):
    betas, (pose, tr), _, pred, rot, ot = _case(fixture_body, sphere)
    up = tr + torch.tensor([0.0, 0.07, 0.0])
    res = refine_grasps(fixture_body, betas, pose, up, pred, sphere, rot, ot,
                        cfg=RefineConfig(steps=0, snap=False))
    e = evaluate_grasps(fixture_body, betas, res.pose, res.transl, sphere, rot, ot)
    assert torch.allclose(torch.minimum(e.foot_l, e.foot_r), torch.zeros(2), atol=1e-5)


def test_thread_setting_is_restored(fixture_body, sphere):
    betas, (pose, tr), _, pred, rot, ot = _case(fixture_body, sphere)
    torch.set_num_threads(2)
    refine_grasps(fixture_body, betas, pose, tr, pred, sphere, rot, ot, cfg=RefineConfig(steps=1, threads=1))
    assert torch.get_num_threads() == 2


def test_the_table_slab_measures_its_legs():
    """TableSlab.leg_depth: a shin inside a leg (centred ``leg`` in from the corner) is that deep
    in it, grown by the margin; beside the leg, under the top's middle or at the top's height it is
    not (the top has its own measure)."""
    from toho_core.optim.grasp import TableSlab
    slab = TableSlab(torch.tensor([0.0, 0.75, 0.0]), torch.eye(3), (0.4, 0.3), 0.04, 0.04)
    leg = torch.tensor([0.36, 0.3, -0.26])                       # a leg's centre, 0.3 m up
    pts = torch.stack([leg + torch.tensor([0.01, 0.0, 0.0]),     # 1 cm in from its centre
                       leg + torch.tensor([-0.05, 0.0, 0.0]),    # 3 cm beside it
                       torch.tensor([0.0, 0.3, 0.0]),            # under the middle of the top
                       leg + torch.tensor([0.0, 0.44, 0.0])])[None]   # at the top's height
    d = slab.leg_depth(pts, 0.01)[0]
    assert float(d[0]) == pytest.approx(0.02 + 0.01 - 0.01, abs=1e-6)
    assert float(d[1:].abs().max()) == 0
    assert float(TableSlab(slab.centre, slab.rot, slab.half, 0.04).leg_depth(pts, 0.01).max()) == 0   # no legs

"""The grasping hand brought to the object before the refinement (optim/reach.py): a wrist target
out of the arm's reach is met by leaning the trunk in, the wrist keeps its bend, and
generated takes at a tall table far in touch the object at the grasp."""

import numpy as np
import torch

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.evaluation.quality import LAYOUTS, make_scene
from toho_core.geometry.rotations import rot6d_to_matrix
from toho_core.optim.reach import LEAN_MAX_DEG, reach_object
from toho_core.pipeline import Pipeline, standing_pose


def _wrist(body, pose, transl):
    joints, rel, _ = body.skeleton(torch.zeros(1, 10), rot6d_to_matrix(pose[None]), transl[None])
    return joints[0], rel[0, :, :3, :3]


def test_a_far_target_is_reached_by_leaning_in(fixture_body):
    pose, transl = standing_pose(0.0), torch.tensor([0.0, 0.9, 0.0])
    joints, rots = _wrist(fixture_body, pose, transl)
    wr, sh = joints[J["right_wrist"]], joints[J["right_shoulder"]]
    arm = float((joints[J["right_elbow"]] - sh).norm() + (wr - joints[J["right_elbow"]]).norm())
    # forward (+Z) and a little down, a hand's length beyond the straight arm from the shoulder
    target = sh + torch.tensor([0.0, -0.25, 0.0]) + torch.tensor([0.0, 0.0, 1.0]) * (arm ** 2 - 0.25 ** 2) ** 0.5 \
        + torch.tensor([0.0, 0.0, 0.12])
    out, lean, short = reach_object(fixture_body, torch.zeros(10), pose, transl, target - wr)
    j2, r2 = _wrist(fixture_body, out, transl)
    assert 0 < lean <= LEAN_MAX_DEG and short == 0.0
    assert float((j2[J["right_wrist"]] - target).norm()) < 0.01
    assert torch.equal(out[J["right_wrist"]], pose[J["right_wrist"]])                   # the wrist's bend kept
    assert torch.equal(out[J["left_knee"]], pose[J["left_knee"]])                       # the legs stay
    # a target the arm reaches as it stands needs no lean
    near = wr + torch.tensor([0.0, 0.05, 0.1])
    _, lean, short = reach_object(fixture_body, torch.zeros(10), pose, transl, near - wr)
    assert lean == 0.0 and short == 0.0


def test_grasps_far_in_on_a_tall_table_touch_the_object(monkeypatch):
    """The quality grid's pour of a bottle 35 cm in on a 1.0 m table: without the reach every
    variant's grasp stops 17 cm short (three redraws, then the mean grasp) and the bottle moves
    untouched; with it every variant holds the bottle."""
    import toho_core.optim.grasp as grasp
    from toho_core.quality import evaluate_take
    pipe = Pipeline.load()
    scene = make_scene("pour", "bottle", LAYOUTS[2])
    assert scene.table.height == 1.0

    def held(inter) -> bool:
        ho = evaluate_take(inter.render(), pipe.body, scene)["hand_object"]
        return ho["contact_ratio"] > 0.5 and ho["palm_gap_at_grasp_mm"] < 100

    assert all(held(inter) for inter in pipe.generate(scene, 3, seed=42))
    monkeypatch.setattr(grasp, "_reached", lambda body, betas, pose, *rest: pose)
    assert not any(held(inter) for inter in pipe.generate(scene, 3, seed=42))


def test_placement_move_puts_the_offsets_points_on_the_surface():
    """A hand 10 cm over a cylinder (a 10 cm mug) whose predicted offsets describe a side grasp
    (three rows of points 3 cm apart, each 3-10 mm outside the side, pointing in) is moved down
    onto the side, its top row below the rim; the nearest-point move (hand_move) stops at the rim
    height, as the goal net's claws did (reach.placement_move, docs/goalnet_height.md)."""
    import trimesh

    from toho_core.geometry.sdf import ObjectSDF
    from toho_core.optim.grasp import current_offsets
    from toho_core.optim.reach import hand_move, placement_move
    mesh = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=48)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))   # axis +Y
    sdf = ObjectSDF(mesh)
    ang = torch.linspace(-0.6, 0.6, 5).repeat(3)
    gap = torch.linspace(0.003, 0.01, 15)
    row = torch.tensor([-0.03, 0.0, 0.03]).repeat_interleave(5)
    inward = torch.stack([torch.cos(ang), torch.zeros(15), torch.sin(ang)], -1)
    pred = -gap[:, None] * inward                                          # (15, 3)
    h = ((0.04 + gap)[:, None] * inward + torch.stack([torch.zeros(15), row + 0.10, torch.zeros(15)], -1))[None]
    w = torch.full((1, 15), 1 / 15)
    rot, t = torch.eye(3)[None], torch.zeros(1, 3)
    move = placement_move(h, pred[None], w, sdf, rot, t)[0]
    after = sdf.query_posed(h + pred[None] + move, rot, t)[0]
    assert float(after.abs().max()) < 0.004, after
    assert float(move[1]) < -0.075, move    # the top row (0.13 m) below the rim (0.05 m)
    surf = torch.as_tensor(np.asarray(mesh.sample(4000)), dtype=torch.float32)[None]
    near = hand_move(current_offsets(h, surf), pred[None], w)[0]
    assert float(near[1]) > -0.065, near    # ~5 cm: the hand's points just reach the top


def test_placement_move_is_the_same_in_any_batch():
    """Same seed, same bytes: a row's placement move does not depend on the rows beside it (the
    refinement places every variant's grasps in one batch)."""
    import trimesh

    from toho_core.geometry.sdf import ObjectSDF
    from toho_core.optim.reach import placement_move
    g = torch.Generator().manual_seed(0)
    sdf = ObjectSDF(trimesh.creation.cylinder(radius=0.04, height=0.1))
    h = 0.03 * torch.randn(5, 99, 3, generator=g) + torch.tensor([0.0, 0.08, 0.0])
    pred = 0.01 * torch.randn(5, 99, 3, generator=g)
    w = torch.rand(5, 99, generator=g)
    w = w / w.sum(-1, keepdim=True)
    rot, t = torch.eye(3).expand(5, 3, 3).contiguous(), torch.zeros(5, 3)
    together = placement_move(h, pred, w, sdf, rot, t)
    alone = torch.cat([placement_move(h[i:i + 1], pred[i:i + 1], w[i:i + 1], sdf, rot[i:i + 1], t[i:i + 1])
                       for i in range(5)])
    assert torch.equal(together, alone)
    assert float(together[:, 1].min()) < -0.01    # the moves are not all zero

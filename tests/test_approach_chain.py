"""The approach as chained INR windows through gait-bank key poses (issue #14 item 3).

Windows keep the trained length; joins are continuous; variants (and tasks) walk differently; the
grasp keyframes stay out of the table; the gait bank file is checked on load."""

import numpy as np
import pytest
import torch

from toho_core.data.grab import WINDOW_S
from toho_core.errors import InputError
from toho_core.evaluation.quality import LAYOUTS, make_scene
from toho_core.metrics import apd
from toho_core.motion.gait_bank import GaitBank
from toho_core.pipeline import Pipeline, scene_frame


@pytest.fixture(scope="module")
def pipe():
    return Pipeline.load()


@pytest.fixture(scope="module")
def far(pipe):
    """4 m from a 1.00 m table, starting with the back to it: a long walk with a turn."""
    scene = make_scene("lift", "bottle", LAYOUTS[2])
    return scene, pipe.generate(scene, 3, seed=2)


def test_the_bundled_weights_ship_a_gait_bank(pipe):
    assert pipe.gait_bank is not None and len(pipe.gait_bank) >= 16


def test_a_long_walk_is_several_windows_of_the_trained_length(far):
    _, inters = far
    for it in inters:
        info = it.meta["approach"]
        assert info["windows"] >= 2
        k = it.approach.weights.batch_size
        assert k == info["windows"] == len(it.approach.bounds) - 1
        d = np.diff(it.approach.bounds.numpy()) * it.approach.duration_s
        assert d.min() >= 0.7 * WINDOW_S and d.max() <= 1.75 * WINDOW_S, d


def test_windows_join_without_a_jump(far):
    """At every join the two windows meet: positions continuous, velocity without a pop."""
    _, inters = far
    it = inters[0]
    for tb in it.approach.bounds[1:-1].tolist():
        tau = torch.tensor([tb - 2e-4, tb - 1e-4, tb, tb + 1e-4, tb + 2e-4])
        _, transl = it._segment(it.approach, tau, plant_feet=False)
        step = (transl[1:] - transl[:-1]).norm(dim=-1)
        assert float(step.max()) < 2e-3, step                       # no jump across the join


def test_variants_walk_differently(pipe, far):
    scene, inters = far
    takes = [i.render(with_contact=False) for i in inters]
    n = min(int(t.meta["grasp_frame"]) for t in takes)
    mk = [pipe.body.markers(t.betas.reshape(1, -1).expand(n, -1), t.pose[:n], t.transl[:n]) for t in takes]
    assert float(apd(torch.stack(mk))) > 0.05                       # issue #14: APD of the approach


def test_takes_of_different_tasks_do_not_share_their_walker(pipe):
    walkers = set()
    for task in ("lift", "pass", "inspect"):
        scene = make_scene(task, "bottle", LAYOUTS[2])
        walkers.add(pipe.generate(scene, 1, seed=5)[0].meta["approach"].get("walker"))
    assert len(walkers) > 1


def test_grasp_keyframes_stay_out_of_the_table_top(pipe):
    """The object 35 cm in from the edge: the refinement steps the body back out of the top."""
    scene = make_scene("lift", "bottle", LAYOUTS[2])
    plans = pipe.plan_variants(scene, pipe.sample_variants(scene, 2, 2))
    slab = pipe._table_slab(scene, scene_frame(scene))
    betas = torch.tensor(scene.human.betas, dtype=torch.float32)[None].expand(2, -1)
    for p in plans:
        v = pipe.body(betas, p.grasp_pose.float(), p.grasp_transl.float()).vertices
        assert float(slab.depth(scene_frame(scene).to_scene(v), 0.0).max()) <= 0.005


def test_without_a_gait_bank_the_approach_is_one_window(pipe):
    bare = Pipeline(pipe.body, pipe.sampler, pipe.goalnet, pipe.inbetweener, pipe.weights_dir, None)
    scene = make_scene("lift", "bottle", LAYOUTS[2])
    it = bare.generate(scene, 1, seed=2)[0]
    assert it.approach.bounds is None and it.meta["approach"]["windows"] == 1
    assert torch.isfinite(it.render(with_contact=False).pose).all()


def test_gait_bank_round_trip_and_bad_files(tmp_path, pipe):
    bank = pipe.gait_bank
    bank.save(tmp_path / "bank.npz")
    again = GaitBank.load(tmp_path / "bank.npz")
    assert np.array_equal(again.first_pose, bank.first_pose) and len(again) == len(bank)
    with pytest.raises(InputError, match="does not exist"):
        GaitBank.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", format=np.array("something-else"))
    with pytest.raises(InputError, match="format"):
        GaitBank.load(tmp_path / "other.npz")


def test_a_start_facing_away_walks_with_a_walker_who_turned_on_the_spot(pipe):
    """The first window comes from a corpus walker whose start turned about as much as the path's
    pivot; a bank mined before walkers turned (no 'turn' field) loads with zeros."""
    import dataclasses

    from toho_core.motion.approach import TURN_MATCH_RAD, _walker
    n = len(pipe.gait_bank)
    turns = np.linspace(-np.pi, np.pi, n, endpoint=False).astype(np.float32)
    bank = dataclasses.replace(pipe.gait_bank, turn=turns)
    rng = np.random.default_rng(0)
    for pivot in (0.0, 2.5, -1.2, 3.1):
        picks = {_walker(bank, pivot, rng) for _ in range(40)}
        off = [abs((float(turns[i]) - pivot + np.pi) % (2 * np.pi) - np.pi) for i in picks]
        assert max(off) <= TURN_MATCH_RAD + 1e-6 and len(picks) > 1
    one = dataclasses.replace(pipe.gait_bank, turn=np.zeros(n, np.float32) + np.float32(0.1))
    assert _walker(one, 3.0, rng) in range(n)                  # none near: the nearest (all tie)
    legacy = {k: getattr(pipe.gait_bank, k) for k in GaitBank.__dataclass_fields__ if k != "turn"}
    assert np.array_equal(GaitBank(**legacy).turn, np.zeros(n, np.float32))


def test_a_start_facing_away_turns_on_the_spot_before_the_walk(pipe, far):
    """A start with its back to the table settles in place onto the path's heading (window 0, no
    translation), and the walk's first window starts facing the way it walks. It does so with a
    bank whose walkers turned as much before stepping off too (the bundled one has such turners):
    the INR's own turn-and-go gave more pops than the settle on the quality grid."""
    import dataclasses

    from toho_core.geometry.rotations import rot6d_to_matrix
    from toho_core.motion.approach import plan_chain
    _, inters = far
    it = inters[0]
    info = it.meta["approach"]
    assert info["settle_windows"] == [0] and info["settle_s"] > 1.0, info
    b = it.approach.bounds.numpy()
    tau = torch.linspace(float(b[0]), float(b[1]), 9, dtype=torch.float64).float()
    pose, transl = it._segment(it.approach, tau, plant_feet=False)
    assert float((transl[:, [0, 2]] - transl[0, [0, 2]]).norm(dim=-1).max()) < 0.02   # in place
    yaw = lambda p: float(torch.atan2(rot6d_to_matrix(p[0])[0, 2], rot6d_to_matrix(p[0])[2, 2]))
    turned = abs((yaw(pose[-1]) - yaw(pose[0]) + np.pi) % (2 * np.pi) - np.pi)
    assert turned > np.deg2rad(120), np.rad2deg(turned)                   # the back-to-it start turns
    # a bank of walkers who all turned 3 rad, one of none: both settle a 3 rad turn; a 0.5 rad one
    # is left to the INR's first window (a walker who turned about as much)
    from toho_core.motion.floor_path import FloorPath
    z = np.linspace(0.0, 3.0, 301)
    j0 = pipe.body.rest_joints(torch.zeros(1, 10))[0, 0]
    grasp, at = torch.as_tensor(pipe.gait_bank.last_pose[0]), torch.tensor([0.0, 0.0, 3.0])
    n = len(pipe.gait_bank)
    for turns in (np.full(n, 3.0, np.float32), np.zeros(n, np.float32)):
        bank = dataclasses.replace(pipe.gait_bank, turn=turns)
        for pivot, settles in ((3.0, True), (0.5, False)):
            path = FloorPath(np.stack([np.zeros_like(z), z], -1), np.zeros_like(z), z, pivot=pivot)
            ch = plan_chain(bank, path, None, torch.zeros(3), grasp, at, j0, 1.7, WINDOW_S,
                            np.random.default_rng(0))
            assert (ch.info.get("settle_windows") == [0]) == settles, (pivot, ch.info)


def test_a_gait_bank_file_without_turns_loads(tmp_path, pipe):
    from toho_core.motion.gait_bank import FORMAT
    legacy = {k: getattr(pipe.gait_bank, k) for k in GaitBank.__dataclass_fields__ if k != "turn"}
    np.savez(tmp_path / "old.npz", format=np.array(FORMAT), **legacy)
    old = GaitBank.load(tmp_path / "old.npz")
    assert np.array_equal(old.turn, np.zeros(len(old), np.float32))
    assert np.array_equal(old.first_pose, pipe.gait_bank.first_pose)


def test_a_faster_pace_walks_faster_with_longer_steps(pipe):
    """pace re-plans the walk (longer, quicker steps); the windows keep their trained length."""
    import copy
    scene = make_scene("lift", "bottle", LAYOUTS[2])
    fast = copy.deepcopy(scene)
    fast.human.pace = 1.4
    slow_it = pipe.generate(scene, 1, seed=3)[0]
    fast_it = pipe.generate(fast, 1, seed=3)[0]
    assert fast_it.approach.duration_s < slow_it.approach.duration_s
    assert fast_it.meta["approach"]["speed_ms"] > 1.2 * slow_it.meta["approach"]["speed_ms"]
    # the scene file keeps the pace; an older file (no pace) reads as 1.0, a bad one is refused
    from toho_core.scene import Scene
    assert Scene.from_dict(fast.to_dict()).human.pace == 1.4
    assert "pace" not in scene.to_dict()["human"]
    bad = fast.to_dict()
    bad["human"]["pace"] = 3.0
    with pytest.raises(InputError, match="pace"):
        Scene.from_dict(bad)


def test_a_new_pace_keeps_the_variant_plan(pipe):
    import copy

    from toho_core.variant import plan_key
    scene = make_scene("lift", "bottle", LAYOUTS[2])
    v = pipe.sample_variants(scene, 1, 4)[0]
    fast = copy.deepcopy(scene)
    fast.human.pace = 1.3
    assert plan_key(scene, v) == plan_key(fast, v)
    v.plan = pipe.plan_variants(scene, [v])[0]
    a = pipe.generate_variants(scene, [v])[0]
    b = pipe.generate_variants(fast, [v])[0]         # the saved plan is accepted at the new pace
    assert torch.equal(a.meta["grasp_pose"], b.meta["grasp_pose"])
    assert b.approach.duration_s < a.approach.duration_s

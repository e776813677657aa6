"""The pipeline wired end to end on the fixture body with small untrained networks.

What is tested here is the plumbing (frames, batching, seeds, re-timing without network runs,
errors); the quality of trained networks is measured by `toho eval all` (docs/evaluation.md).
"""

import math

import pytest
import torch
from tiny import tiny_pipeline

from toho_core.errors import InputError
from toho_core.models.inbetween import InbetweenINR
from toho_core.motion.timing import TimingCurve
from toho_core.pipeline import Pipeline, scene_frame
from toho_core.scene import Scene
from toho_core.variant import Variant


class CountingINR(InbetweenINR):
    calls = 0

    def encode(self, *a, **k):
        CountingINR.calls += 1
        return super().encode(*a, **k)


@pytest.fixture(scope="module")
def pipe(fixture_body):
    return tiny_pipeline(fixture_body, inr_cls=CountingINR)


def _scene(**kw):
    s = Scene(task="lift")
    s.object.source = "cylinder"
    s.object.position = (0.0, 0.8, 0.0)
    s.human.position = (0.0, -2.0)
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def test_scene_frame_faces_the_object():
    s = _scene()
    s.table.enabled = False
    s.human.position = (2.0, 0.0)   # no table, start at +X: approach direction is -X
    f = scene_frame(s)
    assert torch.allclose(f.rot @ torch.tensor([0.0, 0, 1]), torch.tensor([-1.0, 0, 0]), atol=1e-6)
    p = torch.tensor([0.3, 0.8, -0.2])
    assert torch.allclose(f.to_world(f.to_scene(p)), p, atol=1e-6)


@pytest.mark.parametrize("obj, start, facing", [
    ((0.0, -0.2), (0.0, -2.0), (0, 1)),     # near the -Z edge, start on that side: across it
    ((0.0, 0.15), (0.0, 3.0), (0, -1)),     # start behind, 15 cm from the far edge: across that one
    ((0.0, 0.0), (0.0, -2.0), (0, 1)),      # in the middle: the start's side
    ((0.0, 0.0), (2.5, 0.1), (-1, 0)),
    ((0.3, 0.0), (0.0, -2.0), (0, 1)),      # 10 cm from the +X edge, 30 from -Z: no walk round
    ((0.2, -0.05), (0.0, -2.0), (0, 1)),    # 20 from +X, 25 from -Z: the start's side
    ((0.3, 0.28), (0.0, -2.0), (-1, 0)),    # 58 cm in from -Z (too far): across the +X edge
    ((0.0, -0.1), (1.3, -0.85), (0, 1)),    # from 60 deg: 20 cm across -Z, not 40 across +X
    ((0.0, -0.05), (-2.0, -2.05), (0, 1)),  # start at 45 deg between two edges: the nearer one
])
def test_scene_frame_faces_across_a_table_edge(obj, start, facing):
    """With a table the frame faces across the edge the person reaches the object from: of the
    edges it is within 40 cm of, the one on the way from the start (geometry/frames.py)."""
    s = _scene()
    s.table.centre, s.table.size = (0.0, 0.0), (0.8, 0.6)
    s.object.position = (obj[0], 0.8, obj[1])
    s.human.position = start
    z = scene_frame(s).rot @ torch.tensor([0.0, 0, 1])
    assert torch.allclose(z, torch.tensor([facing[0], 0.0, facing[1]]), atol=1e-6), z


def test_generate_is_seeded_and_renders_any_timing(pipe):
    s = _scene()
    a = pipe.generate(s, 2, seed=5)
    b = pipe.generate(s, 2, seed=5)
    c = pipe.generate(s, 2, seed=6)
    ta, tb, tc = (x[0].render(40) for x in (a, b, c))
    assert torch.equal(ta.pose, tb.pose) and torch.equal(ta.obj_transl, tb.obj_transl)
    assert a[0].final_obj_pose != c[0].final_obj_pose
    assert a[0].final_obj_pose != a[1].final_obj_pose
    take = a[0].render(64)
    assert take.pose.shape == (64, 55, 6) and take.obj_rot.shape == (64, 3, 3)
    take.validate()
    # the object stays put until the grasp, then moves with the hand
    g = take.meta["grasp_frame"]
    assert 0 < g < 64
    assert torch.allclose(take.obj_transl[:g], take.obj_transl[0].expand(g, 3))
    # the walk starts where the scene put the human
    j0 = pipe.body.rest_joints(take.betas[None])[0, 0]
    start = take.transl[0] + j0
    assert math.hypot(float(start[0]) - 0.0, float(start[2]) + 2.0) < 1e-4


def test_retiming_runs_no_network(pipe):
    inter = pipe.generate(_scene(), 1, seed=1)[0]
    before = CountingINR.calls
    slow = inter.render(200, TimingCurve.preset("slow-to-fast"))
    uni = inter.render(200)
    assert CountingINR.calls == before
    assert not torch.allclose(slow.transl, uni.transl)
    assert torch.allclose(slow.transl[[0, -1]], uni.transl[[0, -1]], atol=1e-5)
    m = inter.metrics(uni)
    assert set(m) >= {"contact_ratio", "penetration_mean_m", "penetration_max_m", "skating_ratio"}


def test_pinned_final_pose_is_used(pipe):
    s = _scene()
    s.object.pinned_final = (0.1, 1.2, 0.3, 0.0, 0.5, 0.0)
    specs = pipe.sample_variants(s, 2, seed=0)
    assert all(sp.pinned and sp.final_obj_pose == list(s.object.pinned_final) for sp in specs)


def test_bad_input_is_clear(pipe):
    with pytest.raises(InputError, match="unknown task 'juggle'"):
        pipe.sample_variants(_scene(task="juggle"), 1, 0)
    s = _scene()
    s.object.position = (0.0, float("nan"), 0.0)
    with pytest.raises(InputError, match="NaN"):
        pipe.sample_variants(s, 1, 0)
    s = _scene()
    s.object.position = (20.0, 0.8, 0.0)
    with pytest.raises(InputError, match="from the start position"):
        pipe.sample_variants(s, 1, 0)
    s = _scene()
    s.object.source = "teapot-that-does-not-exist"
    with pytest.raises(InputError, match="unknown object"):
        pipe.generate_variant(s, Variant(0, None, [0, 1, 0, 0, 0, 0]))
    with pytest.raises(InputError, match="6 finite numbers"):
        pipe.generate_variant(_scene(), Variant(0, None, [0, float("nan"), 0, 0, 0, 0]))


def test_object_track_matches_full_body_markers(pipe):
    """The render skins only the six hand markers; the object must move as the full body's do."""
    from toho_core.motion.object_motion import object_motion
    inter = pipe.generate(_scene(), 1, seed=2)[0]
    take = inter.render(50, TimingCurve.preset("ease-in-out"), with_contact=False, hold_contact=False)
    assert take.contact is None
    man = take.meta["manipulation"]
    g = take.meta["grasp_frame"]
    b = pipe.body
    betas = take.betas[None].expand(take.n_frames, -1)
    mk = b.markers(betas, take.pose, take.transl)                       # (T, 99, 3) full skinning
    gp, gt = inter.meta["grasp_pose"][:1], inter.meta["grasp_transl"][:1]
    mk0 = b.markers(betas[:1], gp, gt)
    mk = torch.cat([mk0, mk[man]])
    tips, palm = mk[:, list(b.fingertip_marker_idx)], mk[:, b.palm_marker_idx]
    rot, t = object_motion(tips, palm, inter.obj_rot0, inter.obj_t0)
    assert torch.allclose(rot[1:], take.obj_rot[g:], atol=1e-4)
    assert torch.allclose(t[1:], take.obj_transl[g:], atol=1e-4)


def test_contact_cull_is_exact():
    """Frames culled by the palm-distance bound must agree with skinning the whole hand
    (bundled weights, so that the hand really reaches the object)."""
    inter = Pipeline.load().generate(_scene(), 1, seed=3)[0]
    take = inter.render(60)
    hand = inter.hand_vertices(take.pose, take.transl)
    d = inter.obj_sdf.query_posed(hand, take.obj_rot, take.obj_transl).min(-1).values
    from toho_core.metrics import HAND_CONTACT_M
    assert HAND_CONTACT_M == 0.005
    assert torch.equal(take.contact, d < HAND_CONTACT_M)
    assert torch.allclose(take.penetration, (-d).clamp_min(0))
    # not trivial: the hand reaches the object (near frames) and starts far from it (culled frames)
    assert float(d.min()) < 0.03 and float(d.max()) > 0.5


def test_contact_hold_keeps_the_grasp_and_only_shifts_the_object():
    """The hold is zero at the grasp frame, small, smooth, and moves the object only."""
    inter = Pipeline.load().generate(_scene(task="drink"), 1, seed=3)[0]
    hold = inter.contact_hold
    assert hold.shape == (33, 3) and float(hold[0].abs().max()) == 0.0
    assert float(hold.norm(dim=-1).max()) <= 0.03 + 1e-6
    assert float((hold[1:] - hold[:-1]).norm(dim=-1).max()) < 0.005      # no jumps between samples
    a, b = inter.render(90), inter.render(90, hold_contact=False)
    assert torch.equal(a.pose, b.pose) and torch.equal(a.obj_rot, b.obj_rot)
    g = a.meta["grasp_frame"]
    assert torch.equal(a.obj_transl[:g], b.obj_transl[:g])
    m = inter.metrics(a)
    assert m["contact_ratio"] >= inter.metrics(b)["contact_ratio"] and m["penetration_max_m"] < 0.005


def test_same_seed_same_motion_whatever_the_thread_count(tmp_path):
    """A process with 1 intra-op thread and one with 2 regenerate a scene bit for bit."""
    import subprocess
    import sys
    code = ("import sys, torch; torch.set_num_threads(int(sys.argv[1]))\n"
            "from toho_core.pipeline import Pipeline\nfrom toho_core.scene import Scene\n"
            "s = Scene(task='drink'); p = Pipeline.load()\n"
            "t = p.generate(s, 1, seed=3)[0].render(40)\n"
            "torch.save({'pose': t.pose, 'obj': t.obj_transl}, sys.argv[2])\n")
    outs = []
    for n in (1, 2):
        f = tmp_path / f"{n}.pt"
        subprocess.run([sys.executable, "-c", code, str(n), str(f)], check=True, timeout=300)
        outs.append(torch.load(f, weights_only=True))
    assert torch.equal(outs[0]["pose"], outs[1]["pose"]) and torch.equal(outs[0]["obj"], outs[1]["obj"])

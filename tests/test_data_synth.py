"""Synthesizer: determinism, planted feet, rigid hold, GRAB-layout round trip, body-size effect, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.data.grab import grab_files, load_grab_sequence
from toho_core.data.synth.motion import Rig, SynthesisFailed, body_frame, synthesize
from toho_core.data.synth.scene import sample_scene, table_mesh
from toho_core.data.synth.tasks import task_keys
from toho_core.data.synth.writer import Job, make_one, subject_betas
from toho_core.geometry.rotations import rot6d_to_matrix


def _motion(body, task="lift", seed=0):
    for attempt in range(20):
        sc = sample_scene(1000 * seed + attempt, task=task, betas=subject_betas(0, 1))
        try:
            return sc, synthesize(sc, Rig(body, sc.betas))
        except SynthesisFailed:
            continue
    pytest.fail("no scene could be synthesized in 20 attempts")


@pytest.fixture(scope="module")
def lift(fixture_body):
    return _motion(fixture_body, "lift")


def test_scene_is_deterministic_and_sane():
    a, b, c = sample_scene(7), sample_scene(7), sample_scene(8)
    np.testing.assert_array_equal(a.obj_pos, b.obj_pos)
    np.testing.assert_array_equal(a.obj.mesh.vertices, b.obj.mesh.vertices)
    assert not np.allclose(a.obj_pos, c.obj_pos)
    for s in (a, c):
        low = (s.obj.mesh.vertices @ s.obj_rot.T + s.obj_pos)[:, 1].min()
        assert abs(low - s.table_height) < 1e-9          # standing on the table top
        assert 0.6 < s.table_height < 1.0
        assert table_mesh(s).bounds[1, 1] == pytest.approx(s.table_height)


def test_planted_feet_do_not_slide_and_ik_reaches(lift, fixture_body):
    sc, m = lift
    rig = Rig(fixture_body, sc.betas)
    g, p = rig.skel.fk(m.rot, m.transl)
    for side, (an, ball) in enumerate(((J["left_ankle"], J["left_foot"]), (J["right_ankle"], J["right_foot"]))):
        np.testing.assert_allclose(p[:, an], m.info["ankle_targets"][:, side], atol=1e-6)
        b = p[:, ball]
        planted = b[:, 1] < b[:, 1].min() + 1e-3
        both = planted[1:] & planted[:-1]
        slide = np.linalg.norm(np.diff(b[:, [0, 2]], axis=0), axis=1)[both]
        assert both.sum() > 20 and slide.max() < 1e-6
    # the person walked: the pelvis covered the path
    assert np.linalg.norm(p[-1, 0, [0, 2]] - p[0, 0, [0, 2]]) > 1.2


def test_object_is_rigid_in_the_hand_and_static_before(lift, fixture_body):
    sc, m = lift
    rig = Rig(fixture_body, sc.betas)
    g, p = rig.skel.fk(m.rot, m.transl)
    w = J["right_wrist"]
    rel_r = np.swapaxes(g[:, w], -1, -2) @ m.obj_rot
    rel_t = np.einsum("tji,tj->ti", g[:, w], m.obj_transl - p[:, w])
    hold = slice(m.grasp_frame, None)
    np.testing.assert_allclose(rel_r[hold], rel_r[m.grasp_frame][None].repeat(len(rel_r[hold]), 0), atol=1e-9)
    np.testing.assert_allclose(rel_t[hold], rel_t[m.grasp_frame][None].repeat(len(rel_t[hold]), 0), atol=1e-9)
    before = slice(0, m.grasp_frame)
    assert np.ptp(m.obj_transl[before], axis=0).max() == 0
    # and it was lifted
    assert m.obj_transl[-1, 1] - m.obj_transl[0, 1] > 0.1
    # the grasp is clean
    assert m.grasp.penetration <= 0.004 and m.grasp.min_distance < 0.005


def test_taller_people_lift_higher(fixture_body):
    sc = sample_scene(3, task="lift")
    finals = []
    for b0 in (-2.0, 2.0):  # fixture beta 0 scales height
        betas = np.zeros(10, np.float32)
        betas[0] = b0
        rig = Rig(fixture_body, betas)
        bf = body_frame(rig, np.zeros(3), 0.0)
        k = task_keys("lift", np.random.default_rng(0), bf, sc.obj.mesh.vertices, np.eye(3),
                      np.array([0.0, 0.8, 0.4]), 0.75, 1.0)
        finals.append(k.pos[-1][1])
        assert rig.height > 1.5
    assert finals[1] > finals[0] + 0.005


def test_grab_layout_round_trip_and_determinism(tmp_path, fixture_body):
    job = Job(str(tmp_path / "a"), 2, 0, 10, "pour")
    r = make_one(job, fixture_body)
    assert r["ok"], r
    r2 = make_one(Job(str(tmp_path / "b"), 2, 0, 10, "pour"), fixture_body)
    assert r2["ok"] and r2["object"] == r["object"], r2
    fa, fb = grab_files(tmp_path / "a"), grab_files(tmp_path / "b")
    assert len(fa) == 1 and fa[0].name == fb[0].name == f"{r['object']}_pour_2.npz"
    sa, sb = load_grab_sequence(fa[0], fixture_body), load_grab_sequence(fb[0], fixture_body)
    np.testing.assert_array_equal(sa.pose, sb.pose)
    assert sa.task == "pour" and sa.subject == "s3" and sa.fps == 30.0
    # the reader gives back the synthesized motion (Y-up, 6D, same root translation)
    from toho_core.data.synth.writer import sequence_seed
    sc = sample_scene(sequence_seed(0, 2, r["attempts"] - 1), task="pour", betas=subject_betas(0, 3))
    m = synthesize(sc, Rig(fixture_body, sc.betas))
    np.testing.assert_allclose(rot6d_to_matrix(torch.as_tensor(sa.pose)).numpy(), m.rot, atol=2e-6)
    np.testing.assert_allclose(sa.transl, m.transl, atol=2e-6)
    np.testing.assert_allclose(sa.obj_transl, m.obj_transl, atol=2e-6)
    assert sa.grasp_frame == m.grasp_frame and sa.table["height"] == pytest.approx(sc.table_height)


def test_cli_synth_and_check(tmp_path, fixture_body):
    from toho_core.cli import main
    out = tmp_path / "c"
    assert main(["data", "synth", "--n", "2", "--seed", "5", "--out", str(out), "--fixture-body",
                 "--no-progress"]) == 0
    summary = json.loads((out / "corpus.json").read_text())
    assert summary["written"] == 2 and summary["body_model"].startswith("fixture")
    (out / "grab" / "s1" / "broken_lift_9.npz").write_bytes(b"garbage")
    rep = tmp_path / "r.json"
    assert main(["data", "check", str(out), "--json", str(rep), "--fixture-body", "--no-progress"]) == 0
    r = json.loads(rep.read_text())
    for k in ("sequences", "per_task", "skating_ratio", "contact_ratio", "penetration_mean_m",
              "penetration_max_m", "float_frames", "unreadable"):
        assert k in r
    assert r["sequences"] == 2 and sum(r["per_task"].values()) == 2
    assert len(r["unreadable"]) == 1 and "broken_lift_9" in r["unreadable"][0]["path"]
    assert r["contact_ratio"] >= 0.95 and r["penetration_max_m"] < 0.01 and r["float_frames"] == 0


def test_no_joint_flips_between_frames(lift):
    """A limb whose IK pole runs along it used to flip 180 deg in one frame; nothing may jump."""
    from scipy.spatial.transform import Rotation
    _, m = lift
    r = m.rot
    rel = np.swapaxes(r[:-1], -1, -2) @ r[1:]                      # (T-1, 55, 3, 3)
    step = np.degrees(np.linalg.norm(Rotation.from_matrix(rel.reshape(-1, 3, 3)).as_rotvec(), axis=1))
    assert step.max() < 45.0, f"largest per-frame joint rotation {step.max():.0f} deg"


def test_offhand_hands_the_object_to_the_left_hand(fixture_body):
    """The corpus's offhand: the right hand holds until the handover frame, the left from there (the
    object rigid in the left wrist's frame, no jump at the handover), the left hand touches the object
    at the end and the right hand has let go."""
    sc, m = _motion(fixture_body, "offhand")
    rig = Rig(fixture_body, sc.betas)
    h = m.release_frame
    assert m.grasp_frame < h < m.n_frames - 10 and m.info["handover_frame"] == h
    g, p = rig.skel.fk(m.rot, m.transl)

    def in_wrist(w: int) -> tuple[np.ndarray, np.ndarray]:
        return (np.swapaxes(g[:, w], -1, -2) @ m.obj_rot,
                np.einsum("tji,tj->ti", g[:, w], m.obj_transl - p[:, w]))
    for w, span in ((J["right_wrist"], slice(m.grasp_frame, h)), (J["left_wrist"], slice(h, None))):
        rel_r, rel_t = in_wrist(w)
        np.testing.assert_allclose(rel_r[span], np.broadcast_to(rel_r[span][:1], rel_r[span].shape), atol=1e-9)
        np.testing.assert_allclose(rel_t[span], np.broadcast_to(rel_t[span][:1], rel_t[span].shape), atol=1e-9)
    assert np.linalg.norm(m.obj_transl[h] - m.obj_transl[h - 1]) < 0.003     # no jump at the handover

    def gap(ids: torch.Tensor, f: int) -> float:
        b = torch.as_tensor(sc.betas)[None]
        with torch.no_grad():
            v = fixture_body.vertices_at(ids, b, torch.as_tensor(m.rot[f:f + 1], dtype=torch.float32),
                                         torch.as_tensor(m.transl[f:f + 1], dtype=torch.float32))[0].double().numpy()
        local = (v - m.obj_transl[f]) @ m.obj_rot[f]
        return float(np.linalg.norm(local[:, None] - np.asarray(sc.obj.mesh.vertices)[None], axis=-1).min())
    assert gap(rig.lhand.ids, m.n_frames - 1) < 0.01                          # the left hand holds it
    assert gap(fixture_body.rhand_ids, m.n_frames - 1) > 0.03                 # the right has let go
    assert gap(rig.lhand.ids, m.grasp_frame) > 0.05                           # and it came to take it

"""The quality suite must be able to fail: for each defect class of issue #13, a take that has it
is flagged and the same take without it is not.

Clean takes are either sequences of the synthesizer (the seed-0 corpus' first ones, made here) or a
standing body built in code; each defect is put in by hand (the body moved into the table, a
one-frame jump, a knee bent backwards, the object sliding in the hand, a lunge, ...).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
import trimesh

from toho_core.body.skeleton import JOINT_INDEX as J
from toho_core.geometry.rotations import axis_angle_to_matrix, axis_angle_to_rot6d, rot6d_to_matrix
from toho_core.motion.take import Take
from toho_core.quality import QualityConfig, Table, evaluate_scene, evaluate_take
from toho_core.quality.anatomy import anatomy
from toho_core.quality.diversity import diversity
from toho_core.quality.gait import gait
from toho_core.quality.hand_object import hand_object
from toho_core.quality.kinematics import take_kinematics
from toho_core.quality.paper import pskl_j_acc, pskl_j_positions, skating_mojo
from toho_core.quality.scene_contact import scene_contact
from toho_core.quality.smoothness import smoothness
from toho_core.quality.tasks import object_points, task_check

CFG = QualityConfig(per_frame=False)


@pytest.fixture(scope="module")
def body():
    from toho_core.body import BodyModel
    return BodyModel.load()


@pytest.fixture(scope="module")
def corpus(body, tmp_path_factory):
    """Sequences 0 (mug lift), 1 (box pass), 2 (offhand) and 3 (wineglass drink) of the seed-0
    synthesized corpus, as (take, table, sdf)."""
    from toho_core.data.grab import grab_files, load_grab_sequence
    from toho_core.data.synth.writer import Job, make_one
    from toho_core.quality import object_sdf
    from toho_core.quality.corpus import sequence_table, sequence_take
    out = tmp_path_factory.mktemp("corpus")
    for i in (0, 1, 2, 3):
        assert make_one(Job(str(out), i, 0, 10, None), body)["ok"]
    seqs = {}
    for f in grab_files(out):
        seq = load_grab_sequence(f, body)
        take = sequence_take(seq)
        seqs[seq.task] = (take, sequence_table(seq), object_sdf(take.obj_mesh))
    return seqs


def _standing(body, frames: int = 40, obj_y: float = 0.8) -> Take:
    """A body standing still at the origin facing +Z, arms down, a box in front (held from frame 30)."""
    aa = torch.zeros(frames, 55, 3)
    aa[:, J["left_shoulder"], 2] = -1.25
    aa[:, J["right_shoulder"], 2] = 1.25
    z = torch.zeros(1, 10)
    j0 = body.rest_joints(z)[0, 0]
    transl = torch.tensor([-float(j0[0]), -float(body.floor_offset(z)[0]) + 0.005, -float(j0[2])])
    man = torch.zeros(frames, dtype=torch.bool)
    man[30:] = True
    return Take("standing", 30.0, torch.zeros(10), axis_angle_to_rot6d(aa), transl.expand(frames, 3).clone(),
                torch.tensor([0.0, obj_y, 0.45]).expand(frames, 3).clone(), torch.eye(3).expand(frames, 3, 3).clone(),
                trimesh.creation.box(extents=(0.06, 0.1, 0.06)), "box",
                meta={"task": "lift", "grasp_frame": 30, "manipulation": man})


def _posed(take: Take, joint: str, aa, frames=slice(None)) -> Take:
    """``take`` with ``joint``'s local rotation turned by axis-angle ``aa`` (rad) in ``frames``."""
    pose = take.pose.clone()
    r = rot6d_to_matrix(pose[frames, J[joint]]) @ axis_angle_to_matrix(torch.tensor(aa, dtype=torch.float32))
    pose[frames, J[joint]] = torch.cat([r[..., 0], r[..., 1]], -1)
    return dataclasses.replace(take, pose=pose)


# ------------------------------------------------------------------------------------ scene contact
def test_body_walking_into_the_table_is_flagged(body):
    take = _standing(body)
    table = Table((0.0, 0.62), (0.8, 0.6), 0.75)
    clean = scene_contact(take_kinematics(take, body), table)
    transl = take.transl.clone()
    transl[10:25, 2] += 0.45                          # hips and thighs through the top
    bad = scene_contact(take_kinematics(dataclasses.replace(take, transl=transl), body), table)
    assert clean["body_table"]["pass"] and clean["body_table_top"]["past_edge_max_m"] == 0.0
    assert not bad["body_table"]["pass"]
    assert set(bad["body_table"]["frames"]) <= set(range(10, 25)) and len(bad["body_table"]["frames"]) == 15
    assert 0.1 < bad["body_table_top"]["past_edge_max_m"] < 0.45


def test_table_leg_through_the_shin_is_flagged(body):
    k = take_kinematics(_standing(body), body)
    shin = 0.5 * (k.joints[0, J["right_knee"]] + k.joints[0, J["right_ankle"]])
    # the front-left leg is centred 4 cm in from the corner: (cx - 0.36, cz - 0.26) for a 0.8 x 0.6 top
    hit = scene_contact(k, Table((float(shin[0]) + 0.36, float(shin[2]) + 0.26), (0.8, 0.6), 0.75))
    far = scene_contact(k, Table((3.0, 3.0), (0.8, 0.6), 0.75))
    assert far["body_table"]["pass"] and far["body_table_legs"]["pass"]
    assert not hit["body_table_legs"]["pass"] and hit["body_table_legs"]["max_m"] > 0.01


def test_floor_and_object_in_table(body):
    take = _standing(body)
    table = Table((0.0, 0.62), (0.8, 0.6), 0.75)
    ok = scene_contact(take_kinematics(take, body), table)
    sunk = dataclasses.replace(take, transl=take.transl - torch.tensor([0.0, 0.04, 0.0]),
                               obj_transl=torch.tensor([0.0, 0.75 + 0.05 - 0.03, 0.45]).expand(40, 3).clone())
    bad = scene_contact(take_kinematics(sunk, body), table)
    assert ok["body_floor"]["pass"] and ok["object_table"]["pass"]
    assert not bad["body_floor"]["pass"] and bad["body_floor"]["max_m"] > 0.03
    # 2 cm down into the 4 cm top: its nearest face (the underside) is 1 cm away
    assert not bad["object_table"]["pass"] and bad["object_table"]["max_m"] == pytest.approx(0.01, abs=1e-3)


# ------------------------------------------------------------------------------------ smoothness
def test_one_frame_jump_is_a_pop(body):
    take = _standing(body)
    t = torch.arange(40, dtype=torch.float32) / 30
    transl = take.transl.clone()
    transl[:, 0] += 0.2 * (1 - torch.cos(math.pi * t / t[-1])) / 2   # smooth 20 cm sway
    smooth = dataclasses.replace(take, transl=transl)
    jump = transl.clone()
    jump[20:, 2] += 0.08                                            # an 8 cm jump at frame 20
    a = smoothness(take_kinematics(smooth, body))
    b = smoothness(take_kinematics(dataclasses.replace(take, transl=jump), body))
    assert a["pass"] and a["pops"] == 0
    assert not b["pass"] and set(b["pop_frames"]) == {19, 20}


# ------------------------------------------------------------------------------------ anatomy
def test_knee_bent_backwards_and_hip_twist_are_flagged(body):
    take = _standing(body)
    rest = body.rest_joints(torch.zeros(1, 10))[0].double().numpy()
    clean = anatomy(take_kinematics(take, body), rest)
    back = _posed(take, "right_knee", (-math.radians(40), 0, 0), slice(10, 15))   # knee bends forward
    twist = _posed(take, "right_hip", (0, math.radians(174), 0), slice(10, 12))
    ok_bend = _posed(take, "right_knee", (math.radians(60), 0, 0), slice(10, 15))  # a normal flexion
    a_back = anatomy(take_kinematics(back, body), rest)
    a_twist = anatomy(take_kinematics(twist, body), rest)
    a_ok = anatomy(take_kinematics(ok_bend, body), rest)
    assert clean["pass"], clean["worst"]
    assert a_ok["pass"], a_ok["worst"]
    assert not a_back["pass"] and a_back["worst_joint"] == "right_knee"
    assert a_back["worst"]["right_knee"]["motion"] == "hyperextension"
    assert a_back["hinges"]["right_knee"]["hyperextension_deg"] == pytest.approx(40, abs=1)
    assert not a_twist["pass"] and a_twist["worst_joint"] == "right_hip"
    assert a_twist["worst"]["right_hip"]["angle_deg"] > 170
    sideways = _posed(take, "left_knee", (0, 0, math.radians(35)), slice(5, 6))
    a_side = anatomy(take_kinematics(sideways, body), rest)
    assert a_side["hinges"]["left_knee"]["sideways_deg"] == pytest.approx(35, abs=1) and not a_side["pass"]


# ------------------------------------------------------------------------------------ gait
def test_lunge_and_fast_steps_are_flagged(body, corpus):
    take, table, _ = corpus["lift"]
    clean = gait(take_kinematics(take, body))
    assert not {"lunge at the start", "snap steps", "fast swing foot", "wide stance",
                "facing away from the walk", "arm out while walking"} & set(clean["flags"]), clean["flags"]
    assert 0.3 < np.median(clean["swing_s"]) < 0.55 and clean["swing_foot_peak_ms"] < 6.3
    # the lunge: the whole body thrown 30 cm forward over frames 1-3 (3 m/s), then as before
    g = take.meta["grasp_frame"]
    d = take.transl[g] - take.transl[0]
    d[1] = 0
    push = torch.zeros(take.n_frames, 3)
    ramp = torch.clamp(torch.arange(take.n_frames, dtype=torch.float32) / 3, 0, 1)
    push += 0.3 * ramp[:, None] * (d / d.norm())
    lunge = gait(take_kinematics(dataclasses.replace(take, transl=take.transl + push), body))
    assert "lunge at the start" in lunge["flags"] and lunge["initiation"]["pelvis_speed_max_ms"] > 2.5
    # the approach played 3x faster: 2-5 frame steps with a fast swing foot
    idx = torch.cat([torch.arange(0, g, 3), torch.arange(g, take.n_frames)])
    fast = dataclasses.replace(take, pose=take.pose[idx], transl=take.transl[idx], obj_transl=take.obj_transl[idx],
                               obj_rot=take.obj_rot[idx],
                               meta={**take.meta, "grasp_frame": int((idx < g).sum()),
                                     "manipulation": take.meta["manipulation"][idx]})
    f = gait(take_kinematics(fast, body))
    assert {"snap steps", "fast swing foot"} <= set(f["flags"]) and f["swing_foot_peak_ms"] > 10


def test_wide_stance_facing_and_arm_are_flagged(body, corpus):
    take, _, _ = corpus["lift"]
    walk = slice(0, take.meta["grasp_frame"] - 40)
    wide = _posed(_posed(take, "left_hip", (0, 0, math.radians(25)), walk),
                  "right_hip", (0, 0, -math.radians(25)), walk)
    assert "wide stance" in gait(take_kinematics(wide, body))["flags"]
    pose = take.pose.clone()
    r = axis_angle_to_matrix(torch.tensor([0.0, math.radians(45), 0.0])) @ rot6d_to_matrix(pose[walk, 0])
    pose[walk, 0] = torch.cat([r[..., 0], r[..., 1]], -1)           # pelvis turned 45 deg off the walk
    turned = gait(take_kinematics(dataclasses.replace(take, pose=pose), body))
    assert "facing away from the walk" in turned["flags"] and turned["facing"]["max_deg"] > 40
    arm = _posed(take, "right_shoulder", (0, 0, -math.radians(80)), walk)     # right arm raised sideways
    a = gait(take_kinematics(arm, body))
    assert "arm out while walking" in a["flags"] and a["arms"]["right_elevation_max_deg"] > 80


def test_crouch_at_the_grasp_is_flagged(body):
    take = _standing(body)
    straight = gait(take_kinematics(take, body))
    bent = take
    for s in ("left", "right"):
        bent = _posed(_posed(bent, f"{s}_hip", (-math.radians(30), 0, 0)), f"{s}_knee", (math.radians(60), 0, 0))
    crouch = gait(take_kinematics(bent, body))
    assert "crouch at the grasp" not in straight["flags"]
    assert "crouch at the grasp" in crouch["flags"]
    assert crouch["grasp_posture"]["knee_flexion_deg"] == pytest.approx(60, abs=1)


# ------------------------------------------------------------------------------------ hand-object
def test_object_sliding_in_the_hand_is_flagged(body, corpus):
    take, _, sdf = corpus["lift"]
    clean = hand_object(take_kinematics(take, body), sdf)
    man = take.meta["manipulation"]
    n = int(man.sum())
    drift = torch.zeros(take.n_frames, 3)
    drift[man, 0] = torch.linspace(0, 0.03, n)                    # 3 cm along x over the hold
    slid = hand_object(take_kinematics(dataclasses.replace(take, obj_transl=take.obj_transl + drift), body), sdf)
    turn = take.obj_rot.clone()
    ang = torch.zeros(take.n_frames)
    ang[man] = torch.linspace(0, math.radians(20), n)
    turn = axis_angle_to_matrix(torch.stack([torch.zeros_like(ang), ang, torch.zeros_like(ang)], -1)) @ turn
    turned = hand_object(take_kinematics(dataclasses.replace(take, obj_rot=turn), body), sdf)
    assert clean["slip"]["pass"] and clean["slip"]["max_mm"] < 1 and clean["holder"] == "right"
    assert not slid["slip"]["pass"] and slid["slip"]["max_mm"] == pytest.approx(30, abs=2)
    assert not turned["slip"]["pass"] and turned["slip"]["max_deg"] == pytest.approx(20, abs=1)


def test_thumb_off_the_object_is_flagged(body, corpus):
    take, _, sdf = corpus["lift"]
    clean = hand_object(take_kinematics(take, body), sdf)
    man = take.meta["manipulation"].nonzero().flatten()
    opened = take
    for j in ("right_thumb1", "right_thumb2"):
        opened = _posed(opened, j, (0, 0, math.radians(40)), man)   # thumb swung away from the mug
    bad = hand_object(take_kinematics(opened, body), sdf)
    assert clean["opposition_ratio"] >= 0.5 and "no thumb opposition" not in clean["flags"]
    assert bad["opposition_ratio"] < 0.5 and "no thumb opposition" in bad["flags"]
    assert bad["thumb_gap_at_grasp_mm"] > 10


def test_object_carried_by_nothing_is_flagged(body, corpus):
    take, _, sdf = corpus["lift"]
    t = take.obj_transl.clone()
    t[take.meta["manipulation"]] += torch.tensor([0.0, 0.3, 0.0])   # it flies 30 cm above the hand
    clean = hand_object(take_kinematics(take, body), sdf)
    bad = hand_object(take_kinematics(dataclasses.replace(take, obj_transl=t), body), sdf)
    assert "object moves untouched" not in clean["flags"]
    assert "object moves untouched" in bad["flags"] and bad["contact_ratio"] == 0.0


# ------------------------------------------------------------------------------------ tasks
def _held_elsewhere(take: Take, shift) -> Take:
    """The object moved by ``shift`` over the manipulation frames (the hand does not follow)."""
    t = take.obj_transl.clone()
    t[take.meta["manipulation"]] += torch.tensor(shift)
    return dataclasses.replace(take, obj_transl=t)


@pytest.mark.parametrize("task,shift", [("drink", (0.0, -0.3, 0.0)), ("pass", (0.0, -0.45, 0.0)),
                                        ("lift", None)])
def test_task_checks(body, corpus, task, shift):
    take, table, _ = corpus[task]
    ok = task_check(take_kinematics(take, body), table)
    if task == "lift":     # the object never leaves the table
        bad_take = dataclasses.replace(take, obj_transl=take.obj_transl[:1].expand(take.n_frames, 3).clone(),
                                       obj_rot=take.obj_rot[:1].expand(take.n_frames, 3, 3).clone())
    else:
        bad_take = _held_elsewhere(take, shift)
    bad = task_check(take_kinematics(bad_take, body), table)
    assert ok["pass"], ok
    assert not bad["pass"], bad


def test_hand_in_the_face_is_flagged(body, corpus):
    """The sign test of face.py: hand points 2 cm under the head's surface are in it, 2 cm above
    are not; the corpus's drinking hand (chin contact) is not in the face."""
    import numpy as np

    from toho_core.geometry.inside import vertex_normals
    from toho_core.quality.face import FACE_TOL_M, hand_in_face
    take, _, _ = corpus["drink"]
    k = take_kinematics(take, body)
    assert hand_in_face(k)["pass"]
    head = torch.as_tensor(k.head)
    n = vertex_normals(head, torch.as_tensor(k.index.head_faces, dtype=torch.long)).double().numpy()
    side = np.argsort(-k.head[0, :, 2])[:200]           # 200 head vertices on one side (any side will do)
    for sign, flagged in ((-1, True), (1, False)):
        hand = k.hands["right"].copy()
        hand[:, :200] = k.head[:, side] + sign * 0.02 * n[:, side]
        res = hand_in_face(dataclasses.replace(k, hands={**k.hands, "right": hand}))
        assert res["pass"] is not flagged, res
        if flagged:
            assert res["max_m"] == pytest.approx(0.02, abs=0.003) and res["max_m"] > FACE_TOL_M
            assert len(res["frames"]) == len(k.hand_frames)


def test_drink_fails_with_the_hand_in_the_face_or_the_cup_upside_down(body, corpus):
    take, table, _ = corpus["drink"]
    k = take_kinematics(take, body)
    assert task_check(k, table, hand={"hand_in_face": {"frames": []}})["pass"]
    every = [int(f) for f in k.hand_frames]
    assert not task_check(k, table, hand={"hand_in_face": {"frames": every}})["pass"]
    # turned upside down about the opening (the rim stays at the mouth, the bottom faces the face)
    man = take.meta["manipulation"]
    u, _, opening = (torch.as_tensor(x, dtype=torch.float32) for x in object_points(k))
    rot, tr = take.obj_rot.clone(), take.obj_transl.clone()
    flip = axis_angle_to_matrix(torch.tensor([math.pi, 0.0, 0.0]))
    op_w = torch.einsum("tij,j->ti", rot[man], opening) + tr[man]
    rot[man] = rot[man] @ flip.T.expand(int(man.sum()), 3, 3)
    tr[man] = op_w - torch.einsum("tij,j->ti", rot[man], flip @ opening)
    bad = task_check(take_kinematics(dataclasses.replace(take, obj_rot=rot, obj_transl=tr), body), table)
    assert not bad["pass"] and bad["facing_at_closest_deg"] > 90, bad


def test_offhand_needs_the_left_hand(body, corpus):
    take, table, sdf = corpus["lift"]
    take = dataclasses.replace(take, meta={**take.meta, "task": "offhand"})
    k = take_kinematics(take, body)
    ho = hand_object(k, sdf)
    assert not task_check(k, table, hand=ho)["pass"]  # the right hand holds it
    # put the object's lowest vertex on the left palm marker (a body vertex) in the last frames
    last = torch.zeros(take.n_frames, dtype=torch.bool)
    last[-5:] = True
    palm = torch.as_tensor(k.markers[-1, k.index.palms["left"]], dtype=torch.float32)
    v = torch.as_tensor(np.asarray(take.obj_mesh.vertices), dtype=torch.float32)
    low = v[(v @ take.obj_rot[-1].T)[:, 1].argmin()]
    t = take.obj_transl.clone()
    t[last] = palm - take.obj_rot[-1] @ low
    moved = dataclasses.replace(take, obj_transl=t)
    k2 = take_kinematics(moved, body)
    ho2 = hand_object(k2, sdf)
    assert ho2["left_touch_end"] and task_check(k2, table, hand=ho2)["pass"]
    # an object that comes to the left palm without ever being held is not handed over
    still = dataclasses.replace(moved, obj_transl=t[-1:].expand(take.n_frames, 3).clone(),
                                obj_rot=take.obj_rot[-1:].expand(take.n_frames, 3, 3).clone())
    k3 = take_kinematics(still, body)
    ho3 = hand_object(k3, sdf)
    assert ho3["left_touch_end"] and ho3["contact_ratio"] < 0.5 and not task_check(k3, table, hand=ho3)["pass"]


# ------------------------------------------------------------------------------------ diversity
def test_identical_variants_are_flagged(body, corpus):
    take, _, _ = corpus["lift"]
    b = take.betas[None].expand(take.n_frames, -1)
    m = body.markers(b, take.pose, take.transl).double().numpy()
    g = take.meta["grasp_frame"]
    same = diversity([m, m.copy(), m.copy()], [g, g, g])
    other = m.copy()
    other[:g] += np.array([0.3, 0.0, 0.0]) * np.linspace(1, 0, g)[:, None, None]   # another path in
    other[g:] += np.array([0.0, 0.1, 0.0])
    diff = diversity([m, other], [g, g])
    assert not same["pass"] and {"identical approach", "identical grasp", "identical whole"} <= set(same["flags"])
    assert diff["pass"] and diff["apd_approach_m"] > 0.05 and diff["apd_grasp_m"] > 0.05


# ------------------------------------------------------------------------------------ paper metrics
def test_pskl_j_on_accelerations_ignores_the_constant_term():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 2, 64)
    base = np.sin(2 * np.pi * t)[None, :, None, None] * rng.uniform(0.5, 1, (8, 1, 4, 3))
    shifted = base + 5.0                                           # same motion, far away
    assert pskl_j_acc(base, shifted) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert pskl_j_positions(base, shifted)[0] > 1e-3             # the earlier variant is fooled
    jitter = base + 0.01 * rng.standard_normal(base.shape)
    assert min(pskl_j_acc(base, jitter)) > 0.1


def test_mojo_skating_needs_both_heels():
    t = 30
    heels = np.zeros((t, 2, 3))
    heels[:, :, 1] = 0.02
    heels[:, 0, 0] = np.arange(t) * 0.01                              # left heel slides 30 cm/s
    assert skating_mojo(heels, 30.0) == 0.0                          # the other heel is planted
    heels[:, 1, 0] = np.arange(t) * 0.01
    assert skating_mojo(heels, 30.0) == 1.0


# ------------------------------------------------------------------------------------ entry points
def test_evaluate_take_and_scene_are_json_and_have_the_headline(body, corpus):
    import json
    take, table, sdf = corpus["lift"]
    res = evaluate_take(take, body, table, sdf, CFG)
    json.dumps(res)
    assert set(res["headline"]) == {"table_penetration", "pops", "slip", "task", "anatomy", "pass"}
    assert res["headline"]["slip"]["pass"] and res["headline"]["task"]["pass"]
    sc = evaluate_scene([take, take], body, table, sdf, CFG)
    json.dumps(sc)
    assert "identical approach" in sc["diversity"]["flags"] and len(sc["takes"]) == 2


def test_a_handover_is_measured_with_the_holding_hand(body, corpus):
    """The corpus's offhand hands the object to the left hand: contact, slip and the task check
    follow whichever hand holds it (the right one's figures alone would call it dropped)."""
    take, table, sdf = corpus["offhand"]
    assert take.meta["left_holds"].any() and not take.meta["left_holds"][take.meta["grasp_frame"]]
    k = take_kinematics(take, body)
    ho = hand_object(k, sdf)
    assert ho["holder"] == "right>left" and ho["left_touch_end"] and not ho["right_touch_end"]
    assert ho["contact_ratio"] >= 0.95 and ho["slip"]["pass"], ho
    assert task_check(k, table, hand=ho)["pass"]
    # measured as if the right hand held it all along, the same take loses the object
    right = dataclasses.replace(take, meta={k: v for k, v in take.meta.items() if k != "left_holds"})
    assert hand_object(take_kinematics(right, body), sdf)["contact_ratio"] < ho["contact_ratio"] - 0.2

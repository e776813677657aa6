"""Datasets: shapes, frames (scene / window), caching that loads with weights_only, splits."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from toho_core.data.datasets import (
    Corpus,
    GraspDataset,
    SamplerDataset,
    WindowDataset,
    canonicalize_window,
    heading,
    scene_frame,
    transform_body,
)
from toho_core.data.synth.writer import Job, make_one
from toho_core.geometry.rotations import axis_angle_to_rot6d, rot6d_to_matrix, rotation_about_y


@pytest.fixture(scope="module")
def corpus(tmp_path_factory, fixture_body):
    out = tmp_path_factory.mktemp("corpus")
    for i, task in ((1, "lift"), (8, "inspect")):   # subjects s2 and s9 (s9 is a test subject)
        r = make_one(Job(str(out), i, 1, 10, task), fixture_body)
        assert r["ok"], r
    return out


def test_shapes_and_what_the_rows_hold(corpus, fixture_body):
    c = Corpus.load(corpus, fixture_body)
    s = SamplerDataset(c)[0]
    assert {k: tuple(v.shape) for k, v in s.items()} == {
        "task": (), "task_onehot": (6,), "betas": (10,), "obj_t0": (3,), "obj_r0": (6,),
        "off_t": (3,), "off_r": (6,)}
    assert float(s["task_onehot"].sum()) == 1.0 and float(s["task_onehot"][int(s["task"])]) == 1.0
    g = GraspDataset(c)
    assert len(g) == 4 and g.rhand99_ids.shape == (99,)
    item = g[1]
    # the sampler's target is the offset from the first grasp keyframe's object pose to the second's
    start, end = g[0], item
    np.testing.assert_allclose((start["obj_t"] + s["off_t"]).numpy(), end["obj_t"].numpy(), atol=1e-4)
    np.testing.assert_allclose((rot6d_to_matrix(s["off_r"]) @ rot6d_to_matrix(start["obj_r"])).numpy(),
                               rot6d_to_matrix(end["obj_r"]).numpy(), atol=1e-4)
    shapes = {k: tuple(v.shape) for k, v in item.items() if torch.is_tensor(v)}
    assert shapes == {"pose": (55, 6), "transl": (3,), "betas": (10,), "obj_t": (3,), "obj_r": (6,),
                      "bps": (1024,), "verts400": (400, 3), "offsets400": (400, 3),
                      "rhand_offsets": (99, 3), "head_dir": (3,), "task": (), "keyframe": ()}
    assert isinstance(item["obj_name"], str) and int(item["keyframe"]) == 1
    w = WindowDataset(c)
    assert len(w) > 4
    x = w[0]
    assert x["pose"].shape == (64, 55, 6) and x["markers"].shape == (64, 99, 3)
    assert x["foot_contact"].shape == (64, 8) and set(x["foot_contact"].unique().tolist()) <= {0.0, 1.0}


def test_scene_frame_contents(corpus, fixture_body):
    c = Corpus.load(corpus, fixture_body)
    s = SamplerDataset(c)[0]
    assert abs(float(s["obj_t0"][0])) < 1e-5 and abs(float(s["obj_t0"][2])) < 1e-5  # origin under it
    assert 0.6 < float(s["obj_t0"][1]) < 1.1
    g = GraspDataset(c)[0]                           # the grasp keyframe: object still at t0
    np.testing.assert_allclose(g["obj_t"].numpy(), s["obj_t0"].numpy(), atol=1e-3)
    assert abs(float(g["head_dir"].norm()) - 1) < 1e-5
    # the person stands at -Z of the object (start was at -Z, +Z = approach) in the scene frame
    assert float(g["verts400"][:, 2].mean()) < 0
    # offsets point from each vertex to the object surface: closest hand vertex is near contact
    assert float((g["rhand_offsets"].norm(dim=-1)).min()) < 0.01
    assert float(g["bps"].min()) >= 0


def test_window_is_canonical_and_markers_match_the_body(corpus, fixture_body):
    c = Corpus.load(corpus, fixture_body)
    w = WindowDataset(c)
    x = w[len(w) // 2]
    j0 = c.data["j0"][int(x["seq"])]
    pel = j0 + x["transl"][0]
    assert abs(float(pel[0])) < 1e-5 and abs(float(pel[2])) < 1e-5
    assert abs(float(heading(rot6d_to_matrix(x["pose"][0, 0])))) < 1e-5
    with torch.no_grad():
        m = fixture_body.markers(x["betas"][None].expand(64, -1), x["pose"], x["transl"])
    np.testing.assert_allclose(m.numpy(), x["markers"].numpy(), atol=2e-5)


def test_transform_body_moves_every_joint_rigidly(fixture_body):
    rng = np.random.default_rng(0)
    pose = axis_angle_to_rot6d(torch.as_tensor(rng.normal(0, 0.3, (3, 55, 3)), dtype=torch.float32))
    transl = torch.as_tensor(rng.normal(0, 1, (3, 3)), dtype=torch.float32)
    betas = torch.zeros(3, 10)
    j0 = fixture_body.rest_joints(betas[:1])[0, 0]
    rot = rotation_about_y(torch.tensor(0.7))
    off = torch.tensor([0.3, 0.0, -1.0])
    p2, t2 = transform_body(pose, transl, j0, rot, off)
    with torch.no_grad():
        a = fixture_body.joints(betas, pose, transl)
        b = fixture_body.joints(betas, p2, t2)
    np.testing.assert_allclose(b.numpy(), (a @ rot.T + off).numpy(), atol=1e-5)
    p3, t3, r, o = canonicalize_window(pose, transl, j0)
    assert abs(float((j0 + t3[0])[0])) < 1e-6


def test_cache_is_weights_only_and_reused(corpus, fixture_body):
    c = Corpus.load(corpus, fixture_body)
    assert c.cache_path is not None and c.cache_path.exists()
    data = torch.load(c.cache_path, weights_only=True)
    assert data["hash"] == c.data["hash"]
    c2 = Corpus.load(corpus, fixture_body)
    assert c2.data["hash"] == c.data["hash"] and len(c2) == 2


def test_splits(corpus, fixture_body):
    c = Corpus.load(corpus, fixture_body)
    tr = SamplerDataset(c, split="train", split_mode="subject")
    te = SamplerDataset(c, split="test", split_mode="subject")
    assert len(tr) == 1 and len(te) == 1
    names = [c.names[i] for i in te.seqs]
    assert names[0].startswith("s9/")
    objs = set(c.data["objects"])
    test_obj = next(iter(objs))
    te_o = GraspDataset(c, split="test", split_mode="object", test_objects=[test_obj])
    assert all(te_o[i]["obj_name"] == test_obj for i in range(len(te_o)))
    with pytest.raises(ValueError):
        SamplerDataset(c, split="val")


def test_scene_frame_math():
    rot, off = scene_frame(np.array([0.0, 0.9, -2.0]), np.array([1.0, 0.8, 0.0]))
    o = rot @ np.array([1.0, 0.8, 0.0]) + off
    p = rot @ np.array([0.0, 0.9, -2.0]) + off
    np.testing.assert_allclose(o, [0, 0.8, 0], atol=1e-12)
    assert abs(p[0]) < 1e-12 and p[2] < 0            # the start is straight behind (-Z)


def test_scene_frame_of_a_synthesized_scene_faces_its_table_edge():
    """A corpus sequence's frame faces across the near edge (where the synthesizer stands the
    body, facing -edge_normal), whichever way its walk started and with the pelvis turned a little."""
    from toho_core.data.synth.scene import sample_scene
    for seed in range(8):
        sc = sample_scene(seed)
        start = sc.obj_pos + np.array([2.0 * np.sin(seed), 0.0, 2.0 * np.cos(seed)])
        c, s_ = np.cos(0.3 * np.sin(seed)), np.sin(0.3 * np.sin(seed))     # pelvis up to 17 deg off
        facing = np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]]) @ -sc.edge_normal
        rot, _ = scene_frame(start, sc.obj_pos, sc.table_dict(), facing)
        np.testing.assert_allclose(rot.T @ np.array([0.0, 0.0, 1.0]), -sc.edge_normal, atol=1e-9)

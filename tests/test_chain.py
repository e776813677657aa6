"""Chained takes (issue #18 item 2 must-show): drink from a standing start, put it down, walk away,
exported as one continuous animation; the quality suite's pop measure passes and the object is
never teleported."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import torch

from toho_core.chain import ChainSpec, join_report, run_chain
from toho_core.errors import InputError
from toho_core.geometry.rotations import rot6d_to_matrix

SPOT = [0.2, 0.8, -0.05, 0.0, 0.0, 0.0]     # on the table top (0.75 m), beside where the mug stood
SPEC = {"toho_chain": 1,
        "scene": {"human": {"start_pose": {"library": "stand"}}},
        "fps": 30, "plant_feet": False,
        "takes": [{"kind": "task", "task": "drink", "seed": 3},
                  {"kind": "put_down", "at": SPOT},
                  {"kind": "walk", "to": [-1.2, -1.8], "heading": -2.4, "end_pose": "relaxed", "seed": 1}]}


@pytest.fixture(scope="module")
def pipe():
    from toho_core.pipeline import Pipeline
    return Pipeline.load()


@pytest.fixture(scope="module")
def chain(pipe):
    return run_chain(pipe, ChainSpec.from_dict(SPEC))


def _angle_deg(a6, b6) -> float:
    r = rot6d_to_matrix(a6.double()).transpose(-1, -2) @ rot6d_to_matrix(b6.double())
    c = ((r.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1)
    return float(torch.rad2deg(torch.arccos(c)).max())


def test_each_take_starts_where_the_previous_ended(chain):
    for a, b in zip(chain.takes, chain.takes[1:]):
        assert _angle_deg(a.pose[-1], b.pose[0]) < 0.05, (a.name, b.name)
        assert float((a.transl[-1] - b.transl[0]).abs().max()) < 1e-4
        assert float((a.obj_transl[-1] - b.obj_transl[0]).abs().max()) < 1e-4      # no teleport
        assert float((a.obj_rot[-1] - b.obj_rot[0]).abs().max()) < 1e-4
    j = chain.joined
    assert j.n_frames == sum(t.n_frames for t in chain.takes) - 2        # each join frame once
    assert chain.joins == [chain.takes[0].n_frames, chain.takes[0].n_frames + chain.takes[1].n_frames - 1]


def test_the_chain_is_continuous_pop_measure(pipe, chain):
    """Position and velocity continuous at the joins: the pop measure (acceleration of every joint
    under its group's threshold) passes over the whole joined take, and a join's step is no larger
    than the steps beside it."""
    from toho_core.quality.kinematics import take_kinematics
    from toho_core.quality.smoothness import smoothness
    k = take_kinematics(chain.joined, pipe.body)
    sm = smoothness(k)
    assert sm["pass"], sm["pop_list"]
    rep = join_report(chain, pipe.body)
    assert rep["pass"] and all(not j["pops_near"] for j in rep["joins"])
    step = np.linalg.norm(np.diff(k.joints, axis=0), axis=-1).max(-1)      # (T-1,) largest joint step
    for f in chain.joins:
        beside = max(step[f - 3:f - 1].max(), step[f:f + 2].max())
        assert step[f - 1] <= 1.5 * beside + 1e-3, (f, step[f - 4:f + 3])


def test_the_object_is_carried_put_down_and_left(pipe, chain):
    drink, put, walk = chain.takes
    obj = chain.joined.obj_transl
    vel = (obj[1:] - obj[:-1]) * 30.0                                      # m/s at 30 fps
    acc = (vel[1:] - vel[:-1]).norm(dim=-1) * 30.0
    # never jumps: a hand's carrying speed (the put-down from the mouth peaks near 1 m/s) and no
    # kick (a teleport of even 1 cm in a frame is 270 m/s^2 here)
    assert float(vel.norm(dim=-1).max()) < 1.5 and float(acc.max()) < 15.0, (vel.norm(dim=-1).max(), acc.max())
    end = put.obj_transl[-1]
    assert float((end - torch.tensor(SPOT[:3])).norm()) < 0.002   # on the pinned spot (arm placed, carried fingers)
    assert float(end[1]) > 0.75                                            # above the table top
    assert float((walk.obj_transl - end).abs().max()) == 0.0               # left there
    assert bool(put.meta["manipulation"].all()) and not bool(walk.meta["manipulation"].any())
    # the walk ends standing at its target, facing its heading
    from toho_core.start_pose import facing
    pel = pipe.body.rest_joints(walk.betas[None].float())[0, 0] + walk.transl[-1].float()
    assert float((pel[[0, 2]] - torch.tensor([-1.2, -1.8])).norm()) < 0.01
    assert abs(facing(walk.pose[-1]) - (-2.4)) < 0.01


def test_exports_as_one_animation(tmp_path, pipe, chain):
    import pygltflib

    from toho_core.export import export_take, load_amass_npz
    (glb,) = export_take(chain.joined, tmp_path / "chain.glb", body=pipe.body)
    g = pygltflib.GLTF2().load(str(glb))
    assert len(g.animations) == 1
    times = g.accessors[g.animations[0].samplers[0].input]
    assert times.count == chain.joined.n_frames
    (npz,) = export_take(chain.joined, tmp_path / "chain.npz", body=pipe.body)
    back = load_amass_npz(npz, pipe.body)
    assert back.n_frames == chain.joined.n_frames
    assert float((back.transl - chain.joined.transl.float()).abs().max()) < 1e-5


def test_planted_feet_keep_the_joins_clean(pipe):
    """With planted feet (the default) the joins stay free of pops too. (Inside a walk, planting
    can still snap a knee on a turn: a limitation of foot planting, not of the joins.)"""
    spec = copy.deepcopy(SPEC)
    spec["plant_feet"] = True
    res = run_chain(pipe, ChainSpec.from_dict(spec))
    rep = join_report(res, pipe.body)
    assert all(not j["pops_near"] for j in rep["joins"]), rep["joins"]
    assert all(j["object_step_m"] < 0.03 for j in rep["joins"])


def test_bad_chains_are_refused():
    for takes, words in [([{"kind": "put_down", "at": SPOT}], "must be a task take"),
                         ([{"kind": "task", "task": "drink"}, {"kind": "walk", "to": [0, 0]}],
                          "needs empty hands"),
                         ([{"kind": "task", "task": "drink"}, {"kind": "put_down", "at": SPOT},
                           {"kind": "put_down", "at": SPOT}], "needs the object in the hand"),
                         ([{"kind": "task", "task": "drink"}, {"kind": "task", "task": "pour"}],
                          "the hand still holds it"),
                         ([{"kind": "task", "task": "offhand"}, {"kind": "put_down", "at": SPOT}],
                          "in the left hand"),
                         ([{"kind": "task", "task": "dance"}], "task must be one of"),
                         ([{"kind": "task", "task": "drink"}, {"kind": "put_down"}], "needs \"at\""),
                         ([{"kind": "fly"}], "\"kind\": one of"),
                         ([{"kind": "task", "task": "drink", "speed": 2}], "unexpected fields: speed")]:
        with pytest.raises(InputError, match=words):
            ChainSpec.from_dict({**SPEC, "takes": takes})
    with pytest.raises(InputError, match="not a TOHO chain"):
        ChainSpec.from_dict({"takes": []})


def test_chain_cli(tmp_path, capsys):
    from toho_core.cli import main
    short = {**SPEC, "takes": SPEC["takes"][:2]}
    spec = tmp_path / "chain.json"
    spec.write_text(json.dumps(short))
    out, rep = tmp_path / "c.glb", tmp_path / "r.json"
    assert main(["chain", str(spec), "--out", str(out), "--report", str(rep)]) == 0
    assert out.is_file() and json.loads(rep.read_text())["joins"][0]["pops_near"] == []
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**SPEC, "takes": [{"kind": "walk", "to": [0, 0]}]}))
    out2 = tmp_path / "d.glb"
    assert main(["chain", str(bad), "--out", str(out2)]) != 0
    assert "must be a task take" in capsys.readouterr().err
    assert not out2.exists()

"""Grasp variety (issue #15 item 4): the goal net's latent is sampled at a temperature the user sets,
so variants differ from their first grasp; samples the refinement cannot make valid are redrawn,
deterministically, and a variant's temperature is saved with it (same file -> same motion)."""

from __future__ import annotations

import pytest
import torch

from toho_core import limits
from toho_core import pipeline as pl
from toho_core.errors import InputError
from toho_core.paths import asset
from toho_core.pipeline import Pipeline
from toho_core.scene import Scene
from toho_core.variant import Variant, plan_key

needs_weights = pytest.mark.skipif(
    not all((asset("weights") / f).is_file() for f in ("sampler.pt", "goalnet.pt", "inbetween.pt")),
    reason="no trained weights in assets/weights")
PINNED = (0.0, 1.05, -0.2, 0.0, 0.0, 0.0)   # one final object pose for every variant


@pytest.fixture(scope="module")
def pipe():
    return Pipeline.load()


def _pinned_scene() -> Scene:
    s = Scene(task="lift")
    s.object.pinned_final = PINNED
    return s


def test_temperature_is_saved_with_the_variant_and_checked():
    v = Variant(3, [0.1] * 16, None, temperature=0.8)
    back = Variant.from_dict(v.to_dict())
    assert back.temperature == 0.8
    assert back.spec_dict() == v.spec_dict()
    # the default is left out of the spec, so plan keys of older files still match
    old = Variant(3, [0.1] * 16, None)
    assert "temperature" not in old.spec_dict() and "temperature" not in old.to_dict()
    assert plan_key(Scene(), old) != plan_key(Scene(), v)
    for bad in (-0.1, 2.5, float("nan"), "hot", True):
        d = v.to_dict()
        d["temperature"] = bad
        with pytest.raises(InputError, match="temperature"):
            Variant.from_dict(d)


@needs_weights
def test_temperature_zero_gives_every_variant_the_mean_grasp(pipe):
    vs = pipe.sample_variants(_pinned_scene(), 2, 5, temperature=0.0)
    plans = pipe.plan_variants(_pinned_scene(), vs)
    assert torch.equal(plans[0].goal_z, torch.zeros_like(plans[0].goal_z))
    # same object poses, same z: the same grasp (the refinement is deterministic)
    assert torch.equal(plans[0].grasp_pose, plans[1].grasp_pose)


@needs_weights
def test_sampled_grasps_differ_and_regenerate_the_same(pipe):
    scene = _pinned_scene()
    vs = pipe.sample_variants(scene, 2, 5)          # the default temperature
    assert limits.GRASP_TEMPERATURE > 0
    plans = pipe.plan_variants(scene, vs)
    assert float((plans[0].grasp_pose - plans[1].grasp_pose).abs().max()) > 1e-2
    again = pipe.plan_variants(scene, [Variant.from_dict(v.to_dict()) for v in vs])
    for a, b in zip(plans, again):
        assert torch.equal(a.grasp_pose, b.grasp_pose) and torch.equal(a.goal_z, b.goal_z)
    # alone or in a batch: the same grasp
    alone = pipe.plan_variants(scene, [vs[1]])[0]
    assert torch.equal(alone.grasp_pose, plans[1].grasp_pose)


@needs_weights
def test_invalid_samples_are_redrawn_then_fall_back_to_the_mean(pipe, monkeypatch):
    scene = _pinned_scene()
    v = pipe.sample_variants(scene, 1, 7, temperature=1.0)[0]
    first = pipe.plan_variants(scene, [v])[0]
    calls = []
    valid = pl._valid_grasps

    def reject_first(ev):       # the first draw of every variant is "invalid"
        calls.append(len(ev.contact))
        return valid(ev) & torch.tensor(len(calls) > 1)

    monkeypatch.setattr(pl, "_valid_grasps", reject_first)
    second = pipe.plan_variants(scene, [v])[0]
    assert len(calls) >= 2
    assert not torch.equal(second.goal_z, first.goal_z)          # another draw
    assert float(second.goal_z.abs().max()) > 0                  # still sampled, not the mean

    monkeypatch.setattr(pl, "_valid_grasps", lambda ev: torch.zeros_like(ev.contact))
    mean = pipe.plan_variants(scene, [v])[0]
    assert torch.equal(mean.goal_z, torch.zeros_like(mean.goal_z))   # every draw refused: the mean grasp


def test_out_of_range_temperature_is_refused(pipe):
    with pytest.raises(InputError, match="temperature"):
        pipe.sample_variants(Scene(), 1, 0, temperature=3.0)


def test_the_studio_keeps_each_variants_temperature(tmp_path, fixture_body):
    from app.model import DocumentModel, files
    doc = DocumentModel()
    doc.set_body(fixture_body)
    hot, plain = Variant(1, [0.0] * 16, [0.0, 1.0, 0.0, 0.0, 0.0, 0.0], temperature=1.2), Variant(2, [0.1] * 16)
    uids = doc.add_variants([hot, plain])
    doc.reroll_variant(uids[1], Variant(9, [0.2] * 16, temperature=0.0))
    p = files.save_document(doc, tmp_path / "t.toho.json")
    doc2 = DocumentModel()
    doc2.set_body(fixture_body)
    files.open_document(doc2, p)
    assert [doc2.variant(u).temperature for u in uids] == [1.2, 0.0]

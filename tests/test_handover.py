"""Offhand's handover with the bundled weights: the left hand takes the object, stage 4 follows it.

The corpus hands the object from the right hand to the left (data/synth/handover.py); generation
finds where the left hand takes it (motion/handover.py) and from there the object keeps its pose
in the left wrist's frame. These tests generate one offhand take of the quality grid's default
layout and check what a viewer would see: the left hand on the object at the end, the right one
off it, no jump where the hands change, and the same handover at any frame count.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from toho_core.evaluation.quality import grid, make_scene
from toho_core.motion.handover import RELEASE_S
from toho_core.pipeline import Pipeline
from toho_core.quality import evaluate_take, object_sdf


@pytest.fixture(scope="module")
def pipe():
    return Pipeline.load()


@pytest.fixture(scope="module")
def offhand(pipe):
    n = next(i for i, (task, obj, _) in enumerate(grid()) if task == "offhand" and obj == "mug")
    scene = make_scene(*grid()[n])
    return scene, pipe.generate(scene, 1, seed=n)[0]


def test_the_left_hand_takes_the_object(pipe, offhand):
    scene, inter = offhand
    assert inter.hands_over and inter.handover_tau is not None
    assert inter.manipulation.duration_s * (1 - inter.handover_tau) == pytest.approx(sum(RELEASE_S), abs=1e-5)
    take = inter.render()
    left = take.meta["left_holds"]
    assert left.any() and not left[: take.meta["grasp_frame"] + 1].any() and bool(left[-1])
    r = evaluate_take(take, pipe.body, scene=scene, sdf=inter.obj_sdf)
    ho = r["hand_object"]
    assert ho["holder"] == "right>left" and ho["left_touch_end"], ho
    assert r["task"]["pass"], r["task"]
    # the contact flags are the holding hand's: the left one's after the handover
    assert bool(take.contact[left].float().mean() > 0.8)


def test_no_jump_where_the_hands_change(offhand):
    _, inter = offhand
    take = inter.render(n_frames=4 * inter.default_frames())
    h = int(take.meta["left_holds"].float().argmax())
    step = (take.obj_transl[1:] - take.obj_transl[:-1]).norm(dim=-1)            # (T-1,) m per frame
    around = step[max(h - 8, 0):h + 8]
    # the step across the handover is no bigger than the object's motion around it (plus 1 mm)
    assert float(step[h - 1]) <= float(torch.median(around)) * 3 + 0.001


def test_the_handover_is_a_tau_not_a_frame(offhand):
    _, inter = offhand
    a = inter.render(n_frames=60)
    b = inter.render(n_frames=240)
    ta = float(a.meta["left_holds"].float().argmax()) / 59
    tb = float(b.meta["left_holds"].float().argmax()) / 239
    assert abs(ta - tb) < 2 / 59


def test_without_the_left_hand_the_object_stays_in_the_right(pipe, offhand):
    """The handover is what puts the object in the left hand: with it off, the right hand keeps it
    and the quality suite's offhand check fails."""
    scene, inter = offhand
    import dataclasses
    right = dataclasses.replace(inter, handover_tau=None)
    take = right.render()
    assert "left_holds" in take.meta and not take.meta["left_holds"].any()
    sdf = object_sdf(take.obj_mesh)
    r = evaluate_take(take, pipe.body, scene=scene, sdf=sdf)
    assert not r["task"]["pass"] and r["hand_object"]["right_touch_end"]
    # and the take's object ends where the right hand left it, away from the left palm
    end = take.obj_transl[-1].numpy()
    assert np.linalg.norm(end - inter.render().obj_transl[-1].numpy()) > 0.01

"""The walking path (toho_core/motion/floor_path.py): around the table, bounded turns, a turn on the
spot for a start facing away, the arrival along the grasp's heading (issue #14 item 2)."""

import math

import numpy as np
import pytest

from toho_core.motion.floor_path import BODY_RADIUS_M, TURN_RADIUS_M, Box, plan_path

TABLE = Box((0.0, 0.0), (0.4, 0.3))          # the default 0.8 x 0.6 m table at the origin
GOAL = np.array([0.05, -0.55])               # standing spot in front of the near edge (z = -0.3)


def _ang(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def test_a_clear_way_is_walked_straight_and_arrives_along_the_grasp_heading():
    p = plan_path(np.array([0.0, -2.5]), 0.0, GOAL, 0.0, TABLE)
    assert p.length == pytest.approx(np.linalg.norm(GOAL - [0.0, -2.5]), abs=0.05)
    assert np.allclose(p.pts[-1], GOAL, atol=1e-6)
    assert _ang(float(p.yaw[-1]), 0.0) < 1e-6
    assert p.pivot == 0.0


@pytest.mark.parametrize("start", [(0.0, 2.5), (1.8, 1.0), (-1.8, 1.0), (2.0, -0.1)])
def test_a_start_behind_or_beside_the_table_walks_around_it(start):
    p = plan_path(np.array(start), math.pi, GOAL, 0.0, TABLE)
    # up to the arrival stretch the body (its radius) stays off the table top's footprint
    assert p.clearance(TABLE, p.length - 0.6) >= BODY_RADIUS_M - 0.02
    assert not TABLE.inside(p.pts).any()
    straight = np.linalg.norm(GOAL - np.array(start))
    assert straight < p.length < 2.5 * straight + 2.0          # a way round, not a loop
    assert _ang(float(p.yaw[-1]), 0.0) < 1e-6


def test_turns_are_bounded_and_the_path_is_continuous():
    p = plan_path(np.array([1.8, 1.0]), 0.3, GOAL, 0.0, TABLE)
    step = np.linalg.norm(np.diff(p.pts, axis=0), axis=1)
    assert step.max() <= 0.0101
    curv = np.abs(np.diff(p.yaw)) / np.maximum(step, 1e-9)
    assert curv.max() <= 1.0 / (0.25 * TURN_RADIUS_M) + 1e-6   # the tightest turn a leg may take


def test_a_start_facing_away_turns_on_the_spot_instead_of_looping():
    start = np.array([0.0, -1.35])                # just behind the arrival point, facing away
    p = plan_path(start, math.pi, GOAL, 0.0, TABLE)
    assert abs(abs(p.pivot) - math.pi) < 0.3
    assert p.length < 1.5


def test_either_side_round_a_symmetric_table_is_natural():
    a = plan_path(np.array([0.0, 2.5]), math.pi, np.array([0.0, -0.55]), 0.0, TABLE, prefer_side=-1)
    b = plan_path(np.array([0.0, 2.5]), math.pi, np.array([0.0, -0.55]), 0.0, TABLE, prefer_side=1)
    # one goes round the left of the table, the other round the right
    assert np.sign(a.pts[len(a.pts) // 2, 0]) != np.sign(b.pts[len(b.pts) // 2, 0])

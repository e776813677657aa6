"""Timing curves: monotone by construction, presets keep their promises, editing keeps invariants."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from toho_core.errors import InputError
from toho_core.motion.timing import PRESETS, TimingCurve, preset, taus


def _intervals(curve, n=64):
    return np.diff(taus(curve, n, dtype=torch.float64).numpy())


def test_taus_shape_ends_and_types():
    c = preset("fast-to-slow")
    t = taus(c, 64)
    assert t.shape == (64,) and t.dtype == torch.float32
    assert float(t[0]) == 0.0 and float(t[-1]) == 1.0
    assert taus(None, 5).tolist() == pytest.approx([0, 0.25, 0.5, 0.75, 1])
    assert isinstance(c.evaluate(0.3), float)
    assert c.evaluate(np.array([0.3, 0.6])).shape == (2,)
    tt = c.evaluate(torch.tensor([0.3, 0.6], dtype=torch.float64))
    assert torch.is_tensor(tt) and tt.dtype == torch.float64
    assert c.evaluate(-1.0) == 0.0 and c.evaluate(2.0) == 1.0   # clamped
    with pytest.raises(InputError):
        taus(c, 0)


def test_uniform_constant_speed():
    d = _intervals(preset("uniform"))
    assert np.allclose(d, 1 / 63, atol=1e-12)


def test_2x_plays_twice_as_fast_in_half_the_samples_then_holds():
    c = preset("2x")
    d = _intervals(c, 65)                 # u step 1/64
    assert np.allclose(d[:32], 2 / 64, atol=1e-12)   # twice the uniform spacing
    assert np.allclose(d[32:], 0, atol=1e-12)        # done at u = 0.5, end pose held
    assert c.evaluate(0.5) == pytest.approx(1.0)


@pytest.mark.parametrize("ratio", [2.0, 4.0, 8.0])
def test_geometric_presets_have_geometric_intervals(ratio):
    n = 64
    f2s, s2f = preset("fast-to-slow", ratio=ratio), preset("slow-to-fast", ratio=ratio)
    d = _intervals(f2s, n)
    assert np.all(np.diff(d) < 0)                                   # always slowing down
    r = d[1:] / d[:-1]
    ideal = ratio ** (-1 / (n - 1))
    assert np.allclose(r, ideal, rtol=0.01 * np.log2(ratio) + 1e-3)  # a geometric sequence
    assert d[0] / d[-1] == pytest.approx(ratio ** ((n - 2) / (n - 1)), rel=0.02)
    e = _intervals(s2f, n)
    assert np.all(np.diff(e) > 0)                                   # always speeding up
    assert e[-1] / e[0] == pytest.approx(ratio ** ((n - 2) / (n - 1)), rel=0.02)
    # mirror images: slow-to-fast(u) = 1 - fast-to-slow(1 - u)
    u = np.linspace(0, 1, 101)
    assert np.allclose(s2f.evaluate(u), 1 - f2s.evaluate(1 - u), atol=1e-9)


def test_ease_in_out_starts_and_ends_at_rest():
    c = preset("ease-in-out")
    u = np.linspace(0, 1, 201)
    assert np.allclose(c.evaluate(u), 3 * u ** 2 - 2 * u ** 3, atol=1e-12)  # smoothstep
    v = c.derivative(u)
    assert v[0] == pytest.approx(0) and v[-1] == pytest.approx(0)
    assert np.argmax(v) == 100 and v[100] == pytest.approx(1.5)
    d = _intervals(c)
    assert np.all(np.diff(d[:31]) > 0) and np.all(np.diff(d[32:]) < 0)


def test_pchip_matches_scipy():
    from scipy.interpolate import PchipInterpolator
    g = np.random.default_rng(0)
    for _ in range(20):
        k = g.integers(3, 8)
        u = np.sort(np.concatenate([[0, 1], g.uniform(0.02, 0.98, k - 2)]))
        t = np.sort(np.concatenate([[0, 1], g.uniform(0, 1, k - 2)]))
        c = TimingCurve(list(zip(u, t)))
        x = np.linspace(0, 1, 500)
        assert np.allclose(c.evaluate(x), PchipInterpolator(u, t)(x), atol=1e-9)


def test_random_edits_stay_monotone():
    g = np.random.default_rng(1)
    c = preset("ease-in-out")
    x = np.linspace(0, 1, 2001)
    for step in range(300):
        op = g.integers(3)
        n = len(c.points)
        if op == 0:
            try:
                c.add_point(g.uniform(0, 1), g.uniform(-0.5, 1.5))
            except InputError:
                pass
        elif op == 1 and n > 2:
            c.move_point(int(g.integers(n)), g.uniform(-0.5, 1.5), g.uniform(-0.5, 1.5))
        elif op == 2 and n > 2:
            i = int(g.integers(1, n - 1)) if n > 2 else 1
            if n > 2:
                c.remove_point(i)
        if g.uniform() < 0.1:
            c.set_end_slopes(g.uniform(0, 5), None)
        y = c.evaluate(x)
        assert np.all(np.diff(y) >= 0), f"rewinds after edit {step}"
        assert y[0] == 0.0 and y[-1] == 1.0
        us = [p[0] for p in c.points]
        assert np.all(np.diff(us) > 0)
        assert c.points[0] == (0.0, 0.0) and c.points[-1] == (1.0, 1.0)


def test_move_is_clamped_between_neighbours_and_ends_are_pinned():
    c = TimingCurve([(0, 0), (0.3, 0.2), (0.6, 0.5), (1, 1)])
    u, t = c.move_point(1, 0.9, 0.9)            # past its right neighbour
    assert u < 0.6 and t == pytest.approx(0.5)
    assert c.points[1] == (u, t)
    u, t = c.move_point(2, 0.0, -1.0)           # past its left neighbour and below 0
    assert u > c.points[1][0] and t == pytest.approx(c.points[1][1])
    assert c.move_point(0, 0.5, 0.5) == (0.0, 0.0)
    assert c.move_point(-1, 0.5, 0.5) == (1.0, 1.0)
    with pytest.raises(InputError):
        c.remove_point(0)
    with pytest.raises(InputError):
        c.remove_point(len(c.points) - 1)
    with pytest.raises(InputError):
        c.move_point(10, 0.5, 0.5)


def test_add_point_keeps_shape_and_rejects_duplicates():
    c = preset("fast-to-slow")
    before = c.evaluate(0.37)
    i = c.add_point(0.37)
    assert c.points[i] == (0.37, pytest.approx(before))
    with pytest.raises(InputError):
        c.add_point(0.37)
    with pytest.raises(InputError):
        c.add_point(1.0)
    j = c.add_point(0.38, 0.0)                  # clamped up to its left neighbour's tau
    assert c.points[j][1] == pytest.approx(c.points[j - 1][1])


def test_serialization_round_trip_and_validation():
    for name in PRESETS:
        c = preset(name)
        c2 = TimingCurve.from_dict(json.loads(json.dumps(c.to_dict())))
        c3 = TimingCurve.from_json(c.to_json())
        x = np.linspace(0, 1, 33)
        assert np.array_equal(c.evaluate(x), c2.evaluate(x))
        assert np.array_equal(c.evaluate(x), c3.evaluate(x))
        assert c2.name == name and c2.interp == c.interp
    with pytest.raises(InputError):
        TimingCurve.from_dict({"points": [[0, 0], [0.5, 0.8], [0.7, 0.4], [1, 1]]})  # rewinds
    with pytest.raises(InputError):
        TimingCurve.from_dict({"points": [[0, 0], [0.5, 0.5], [0.5, 0.6], [1, 1]]})  # same u
    with pytest.raises(InputError):
        TimingCurve.from_dict({"points": [[0.1, 0], [1, 1]]})                       # end not pinned
    with pytest.raises(InputError):
        TimingCurve.from_dict({"nope": 1})
    with pytest.raises(InputError):
        TimingCurve.from_json("{not json")
    with pytest.raises(InputError):
        preset("warp-speed")


def test_sample_at_interpolates_a_uniform_tau_table():
    from toho_core.motion.timing import sample_at
    table = torch.tensor([[0.0, 10.0], [1.0, 20.0], [4.0, 40.0]])          # taus 0, 0.5, 1
    got = sample_at(table, torch.tensor([0.0, 0.25, 0.5, 0.75, 1.0, 1.5, -1.0]))
    want = torch.tensor([[0.0, 10.0], [0.5, 15.0], [1.0, 20.0], [2.5, 30.0], [4.0, 40.0],
                         [4.0, 40.0], [0.0, 10.0]])                          # clamped outside [0, 1]
    assert torch.allclose(got, want)

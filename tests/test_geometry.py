import math

import numpy as np
import pytest
import torch
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from toho_core.geometry import (
    axis_angle_to_matrix,
    axis_angle_to_quaternion,
    bps,
    kabsch,
    matrix_to_axis_angle,
    matrix_to_quaternion,
    matrix_to_rot6d,
    quaternion_to_axis_angle,
    quaternion_to_matrix,
    rigid_fit,
    rot6d_to_matrix,
    rotation_about_y,
    slerp_quaternion,
)
from toho_core.geometry.sdf import ObjectSDF, exact_signed_distance

vec = st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=3, max_size=3)


@settings(max_examples=60, deadline=None)
@given(vec)
def test_axis_angle_matrix_quaternion_round_trips(v):
    aa = torch.tensor(v, dtype=torch.float64)
    m = axis_angle_to_matrix(aa)
    assert torch.allclose(m @ m.T, torch.eye(3, dtype=torch.float64), atol=1e-9)
    assert torch.allclose(rot6d_to_matrix(matrix_to_rot6d(m)), m, atol=1e-9)
    assert torch.allclose(quaternion_to_matrix(matrix_to_quaternion(m)), m, atol=1e-9)
    assert torch.allclose(axis_angle_to_matrix(matrix_to_axis_angle(m)), m, atol=1e-7)
    q = axis_angle_to_quaternion(aa)
    assert torch.allclose(quaternion_to_matrix(q), m, atol=1e-9)
    assert torch.allclose(axis_angle_to_matrix(quaternion_to_axis_angle(q)), m, atol=1e-7)


def test_known_rotations():
    r = axis_angle_to_matrix(torch.tensor([0.0, math.pi / 2, 0.0]))
    assert torch.allclose(r @ torch.tensor([0.0, 0, 1]), torch.tensor([1.0, 0, 0]), atol=1e-6)
    assert torch.allclose(rotation_about_y(torch.tensor(math.pi / 2)), r, atol=1e-6)
    # 6D is the first two columns
    assert torch.allclose(matrix_to_rot6d(r), torch.cat([r[:, 0], r[:, 1]]))
    assert torch.allclose(axis_angle_to_matrix(torch.zeros(3)), torch.eye(3))


def test_rot6d_gram_schmidt_projects_noise():
    m = rot6d_to_matrix(torch.randn(100, 6, generator=torch.Generator().manual_seed(0)))
    assert torch.allclose(m @ m.transpose(-1, -2), torch.eye(3).expand(100, 3, 3), atol=1e-5)
    assert torch.allclose(torch.det(m), torch.ones(100), atol=1e-5)


def test_slerp_halfway():
    q0 = axis_angle_to_quaternion(torch.zeros(3))
    q1 = axis_angle_to_quaternion(torch.tensor([0.0, 0.0, 1.0]))
    mid = slerp_quaternion(q0, q1, torch.tensor(0.5))
    assert torch.allclose(quaternion_to_axis_angle(mid), torch.tensor([0.0, 0.0, 0.5]), atol=1e-6)


def test_kabsch_recovers_rotation_and_guards_reflection():
    g = torch.Generator().manual_seed(3)
    p = torch.randn(8, 10, 3, generator=g, dtype=torch.float64)
    r = axis_angle_to_matrix(torch.randn(8, 3, generator=g, dtype=torch.float64))
    t = torch.randn(8, 3, generator=g, dtype=torch.float64)
    q = (r @ p.transpose(-1, -2)).transpose(-1, -2) + t[:, None]
    r2, t2 = rigid_fit(p, q)
    assert torch.allclose(r2, r, atol=1e-8) and torch.allclose(t2, t, atol=1e-8)
    mirrored = p * torch.tensor([-1.0, 1, 1], dtype=torch.float64)
    rr = kabsch(p - p.mean(-2, keepdim=True), mirrored - mirrored.mean(-2, keepdim=True))
    assert torch.allclose(torch.det(rr), torch.ones(8, dtype=torch.float64), atol=1e-8)


def test_bps_basis_is_fixed_and_in_ball():
    b = bps.basis()
    assert b.shape == (1024, 3) and float(b.norm(dim=1).max()) <= bps.BPS_RADIUS + 1e-6
    np.testing.assert_allclose(b.numpy(), bps.make_basis(), atol=0)  # shipped = regenerated


def test_bps_encoding_of_a_sphere():
    s = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    pts = torch.as_tensor(trimesh.sample.sample_surface(s, 20000, seed=0)[0], dtype=torch.float32)[None]
    d = bps.encode(pts)
    expected = (bps.basis().norm(dim=1) - 0.05).abs()
    assert d.shape == (1, 1024)
    assert float((d[0] - expected).abs().max()) < 4e-3


def test_sdf_grid_matches_exact_distance_on_a_box():
    box = trimesh.creation.box(extents=(0.1, 0.06, 0.04))
    sdf = ObjectSDF(box, resolution=48)
    g = np.random.default_rng(0)
    pts = g.uniform(-0.09, 0.09, size=(400, 3))
    exact = exact_signed_distance(box, pts)
    grid = sdf.query(torch.as_tensor(pts, dtype=torch.float32)).numpy()
    near = np.abs(exact) < 0.03
    assert np.abs(grid - exact)[near].mean() < 1.5e-3
    assert np.all(np.sign(grid[np.abs(exact) > 0.004]) == np.sign(exact[np.abs(exact) > 0.004]))
    far = sdf.query(torch.tensor([[1.0, 0.0, 0.0]]))
    assert float(far) == pytest.approx(0.95, abs=0.01)


def test_sdf_is_differentiable_and_posed():
    s = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    sdf = ObjectSDF(s, resolution=40)
    p = torch.tensor([[[0.3, 1.0, 0.0]]], requires_grad=True)  # 5 cm left of a sphere at (0.35, 1, 0)
    d = sdf.query_posed(p, torch.eye(3)[None], torch.tensor([[0.35, 1.0, 0.0]]))
    assert float(d.detach()) == pytest.approx(0.0, abs=2e-3)
    d.sum().backward()
    assert float(p.grad[0, 0, 0]) < -0.5  # moving left (-x) increases the distance


def test_axis_angle_to_matrix_is_exact_at_tiny_angles():
    """A 3e-9 rad turn about +Z has sin(t) off the diagonal (hypothesis found the old cut-off)."""
    for t in (0.0, 2.869336230297874e-09, 1e-6, 9e-5, 1.1e-4, 0.5):
        m = axis_angle_to_matrix(torch.tensor([0.0, 0.0, t], dtype=torch.float64))
        assert abs(float(m[1, 0]) - math.sin(t)) < 1e-15 and abs(float(m[0, 0]) - math.cos(t)) < 1e-15

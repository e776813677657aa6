"""geometry/inside.py: the nearest-vertex depth test, by the batched and the k-d tree route."""

import numpy as np
import torch
import trimesh

from toho_core.geometry.inside import depth_inside, depth_inside_tree, vertex_normals


def test_depth_inside_a_sphere_both_ways():
    s = trimesh.creation.icosphere(subdivisions=4, radius=0.1)
    v = torch.as_tensor(s.vertices, dtype=torch.float64)[None]
    n = vertex_normals(v, torch.as_tensor(s.faces, dtype=torch.long))
    assert float((n[0] * v[0]).sum(-1).min()) > 0                    # outward
    rng = np.random.default_rng(0)
    d = rng.normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = rng.uniform(0.05, 0.15, size=(500, 1))
    p = d * r
    a = depth_inside(torch.as_tensor(p)[None], v, n, 0.04)[0].numpy()
    b = depth_inside_tree(p, v[0].numpy(), n[0].numpy(), 0.04)
    assert np.allclose(a, b, atol=1e-9)
    # the depth is the distance under the surface where it counts; zero outside and beyond reach
    near = (r[:, 0] < 0.1) & (r[:, 0] > 0.065)
    assert np.allclose(b[near], 0.1 - r[near, 0], atol=1e-3)
    assert (b[r[:, 0] >= 0.101] == 0).all()                           # (flat facets: a hair over the vertices)
    assert (b[r[:, 0] < 0.06] == 0).all()                            # deeper than the reach: not counted

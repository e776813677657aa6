"""A procedural Take with non-trivial motion, for export tests, the benchmark and smoke checks.

Why it exists: exporters must be exercised without the pipeline (networks, data). Every joint
rotates about a different axis with its own frequency (so a mixed-up joint order or a transposed
matrix shows up), the root walks and turns, and the object flies on its own path and spins.
"""

from __future__ import annotations

import numpy as np
import torch
import trimesh

from ..body.skeleton import NUM_JOINTS
from ..geometry.rotations import axis_angle_to_matrix, matrix_to_rot6d
from ..motion.take import Take


def make_demo_take(n_frames: int = 60, fps: float = 30.0, name: str = "demo", seed: int = 0,
                   amplitude: float = 0.6, betas: torch.Tensor | None = None) -> Take:
    """A take of ``n_frames`` frames: sinusoidal joint rotations, a moving root, a moving object."""
    g = np.random.default_rng(seed)
    t = np.arange(n_frames, dtype=np.float64) / fps                     # (T,)
    axes = g.normal(size=(NUM_JOINTS, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)                  # (55, 3)
    freq = g.uniform(0.3, 1.5, size=NUM_JOINTS)                          # Hz
    phase = g.uniform(0, 2 * np.pi, size=NUM_JOINTS)
    ang = amplitude * np.sin(2 * np.pi * freq[None] * t[:, None] + phase[None])  # (T, 55)
    aa = ang[..., None] * axes[None]                                     # (T, 55, 3)
    # the root also turns about +Y by up to ~200 degrees over the take, beyond +-180 (Euler wrap)
    yaw = 3.5 * t / max(t[-1], 1e-9) if n_frames > 1 else np.zeros_like(t)
    rot = axis_angle_to_matrix(torch.as_tensor(aa))                      # (T, 55, 3, 3)
    ry = axis_angle_to_matrix(torch.as_tensor(np.stack([0 * yaw, yaw, 0 * yaw], -1)))
    rot[:, 0] = ry @ rot[:, 0]
    pose = matrix_to_rot6d(rot).float()                                  # (T, 55, 6)
    transl = np.stack([0.4 * np.sin(0.8 * t), 0.03 * np.sin(4 * t), 0.5 * t], -1)  # (T, 3)
    obj_t = np.stack([0.3 + 0.2 * np.cos(1.3 * t), 0.9 + 0.1 * np.sin(2.1 * t), 0.4 + 0.1 * t], -1)
    obj_aa = np.stack([1.1 * t, 0.7 * np.sin(t), 0.4 * t], -1)
    obj_rot = axis_angle_to_matrix(torch.as_tensor(obj_aa)).float()      # (T, 3, 3)
    mesh = trimesh.creation.box(extents=(0.08, 0.12, 0.06))
    if betas is None:
        betas = torch.as_tensor(g.normal(scale=0.8, size=10), dtype=torch.float32)
    return Take(name=name, fps=float(fps), betas=betas.float(), pose=pose,
                transl=torch.as_tensor(transl, dtype=torch.float32),
                obj_transl=torch.as_tensor(obj_t, dtype=torch.float32), obj_rot=obj_rot,
                obj_mesh=mesh, obj_name="box")


def make_blended_fixture_body():
    """The fixture body with skinning weights spread over up to 3 joints (own, parent, grandparent).

    Why: the bare fixture is rigid (one joint per vertex), which would let a wrong JOINTS_0 slot
    order or cluster weight slip through; blended weights with <= 4 influences keep our LBS exact
    in every format, so exported skins can be compared vertex by vertex.
    """
    from ..body import BodyModel, make_fixture_body
    from ..body.skeleton import PARENTS
    data = make_fixture_body()
    w = np.zeros_like(data.weights)
    own = data.weights.argmax(1)
    for v, j in enumerate(own):
        p = PARENTS[j]
        if p < 0:
            w[v, j] = 1.0
            continue
        g = PARENTS[p]
        a = 0.15 + 0.25 * ((v % 8) >= 4)          # the far ring of each box leans less on the parent
        w[v, j] = 1.0 - a
        if g >= 0:
            w[v, p], w[v, g] = 0.7 * a, 0.3 * a
        else:
            w[v, p] = a
    data.weights = w.astype(np.float32)
    return BodyModel(data)

"""A small stand-in for ``toho_core.pipeline.Pipeline`` (tests only) with the same methods.

Deterministic from the seed; produces real ``Take``s on the given body (the fixture body in tests)
so the viewport and the timing editor are exercised. No tests in this module.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np
import torch

from toho_core.geometry.rotations import axis_angle_to_matrix, matrix_to_rot6d
from toho_core.motion.take import Take


@dataclass
class FakeSpec:
    seed: int
    latent: list | None
    final_obj_pose: tuple | None


class FakeCancelled(Exception):
    pass


FakeCancelled.__name__ = "Cancelled"


class FakeInteraction:
    def __init__(self, scene, spec, body) -> None:
        self.scene, self.spec, self.body = scene, spec, body
        self.seed = spec.seed
        rng = np.random.default_rng(spec.seed)
        self.amp = float(rng.uniform(0.6, 1.2))
        import trimesh
        self.mesh = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=16)
        self.renders = 0

    def render(self, n_frames: int = 120, timing=None, fps: float = 30.0) -> Take:
        self.renders += 1
        u = np.linspace(0, 1, n_frames)
        tau = np.asarray(timing.evaluate(u), np.float32) if timing is not None else u.astype(np.float32)
        tau_t = torch.as_tensor(tau)
        h = self.scene.human
        o = self.scene.object
        start = torch.tensor([h.position[0], 0.0, h.position[1]])
        goal = torch.tensor([o.position[0], 0.0, o.position[2] - 0.45])
        walk = torch.clamp(tau_t / 0.5, 0, 1)[:, None]
        transl = start + (goal - start) * walk
        transl[:, 1] = 0.0
        aa = torch.zeros(n_frames, 55, 3)
        aa[:, 0, 1] = h.heading
        aa[:, 17, 2] = -self.amp * torch.sin(math.pi * tau_t)   # right shoulder raises the arm
        aa[:, 19, 1] = 0.8 * torch.sin(2 * math.pi * tau_t)     # right elbow
        pose = matrix_to_rot6d(axis_angle_to_matrix(aa))
        init = torch.tensor(o.position, dtype=torch.float32)
        fin = torch.tensor(self.spec.final_obj_pose[:3], dtype=torch.float32) \
            if self.spec.final_obj_pose is not None else init + torch.tensor([0, 0.3, 0])
        carry = torch.clamp((tau_t - 0.5) / 0.5, 0, 1)[:, None]
        obj_t = init + (fin - init) * carry
        obj_r = torch.eye(3).expand(n_frames, 3, 3).clone()
        contact = tau_t > 0.5
        return Take(name=f"fake-{self.seed}", fps=fps, betas=torch.tensor(h.betas, dtype=torch.float32),
                    pose=pose, transl=transl, obj_transl=obj_t, obj_rot=obj_r, obj_mesh=self.mesh,
                    contact=contact, penetration=torch.zeros(n_frames))

    def metrics(self, take: Take) -> dict:
        return {"contact_ratio": float(take.contact.float().mean()), "penetration_mean_m": 0.001,
                "penetration_max_m": 0.004, "skating_ratio": 0.05 * self.amp}


class FakePipeline:
    """sample_variants / generate_variant like the real pipeline; ``delay`` s of work per variant."""

    def __init__(self, body, delay: float = 0.05, steps: int = 5) -> None:
        self.body = body
        self.delay, self.steps = delay, steps
        self.generated: list[int] = []
        self.gate: threading.Event | None = None  # when set by a test, generation waits for it

    def sample_variants(self, scene, k: int, seed: int) -> list[FakeSpec]:
        out = []
        for i in range(k):
            rng = np.random.default_rng(seed + i)
            lat = rng.normal(size=16).round(6).tolist()
            p = scene.object.position
            final = (p[0] + 0.1 * lat[0], p[1] + 0.35 + 0.05 * lat[1], p[2] - 0.2 + 0.05 * lat[2], 0.0, 0.0, 0.0)
            out.append(FakeSpec(seed=seed + i, latent=lat, final_obj_pose=final))
        return out

    def generate_variant(self, scene, spec, progress=None, cancel=None) -> FakeInteraction:
        for s in range(self.steps):
            if cancel is not None and cancel.is_set():
                raise FakeCancelled("cancelled")
            if self.gate is not None:
                while not self.gate.wait(0.01):
                    if cancel is not None and cancel.is_set():
                        raise FakeCancelled("cancelled")
            time.sleep(self.delay / self.steps)  # stands for network work on the worker thread
            if progress:
                progress((s + 1) / self.steps, ["sampler", "goal net", "grasp", "inbetween", "object"][s % 5])
        self.generated.append(spec.seed)
        return FakeInteraction(scene, spec, self.body)

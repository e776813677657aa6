"""A small stand-in for ``toho_core.pipeline.Pipeline`` (tests only) with the same methods.

Deterministic from the seed; produces real ``Take``s on the given body (the fixture body in tests)
so the viewport and the timing editor are exercised. No tests in this module.
"""

from __future__ import annotations

import copy
import math
import threading
import time

import numpy as np
import torch

from toho_core.errors import Cancelled, InputError
from toho_core.geometry.rotations import axis_angle_to_matrix, matrix_to_rot6d
from toho_core.motion.take import Take
from toho_core.variant import Variant

FakeSpec = Variant


FakeCancelled = Cancelled


class FakeInteraction:
    """``app.pipeline_api.Motion``: renders real Takes; made from no plan."""

    plan = None

    def __init__(self, scene, spec, body) -> None:
        self.scene, self.spec, self.body = scene, spec, body
        self.seed = spec.seed
        self.final_obj_pose = list(spec.final_obj_pose)
        rng = np.random.default_rng(spec.seed)
        self.amp = float(rng.uniform(0.6, 1.2))
        import trimesh
        self.mesh = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=16)
        self.renders = 0

    def render(self, n_frames: int = 120, timing=None, fps: float = 30.0, with_contact: bool = True,
               plant_feet: bool = True, hold_contact: bool = True) -> Take:
        """The Interaction.render signature; without contact the take has none (as the real one)."""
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
                    contact=contact if with_contact else None,
                    penetration=torch.zeros(n_frames) if with_contact else None)

    def metrics(self, take: Take) -> dict:
        return {"contact_ratio": float(take.contact.float().mean()), "penetration_mean_m": 0.001,
                "penetration_max_m": 0.004, "skating_ratio": 0.05 * self.amp}


class FakePipeline:
    """``app.pipeline_api.GenerationPipeline`` like the real pipeline (sample_variants,
    decode_variants, generate_variants, generate_variant); ``delay`` s of work per variant."""

    inbetweener = None   # its motions need none (the generation process runs the real pipeline)

    def __init__(self, body, delay: float = 0.05, steps: int = 5) -> None:
        self.body = body
        self.delay, self.steps = delay, steps
        self.generated: list[int] = []
        self.gate: threading.Event | None = None  # when set by a test, generation waits for it

    def sample_variants(self, scene, k: int, seed: int) -> list[Variant]:
        out = []
        for i in range(k):
            rng = np.random.default_rng(seed + i)
            lat = rng.normal(size=16).round(6).tolist()
            out.append(Variant(seed=seed + i, latent=lat, final_obj_pose=self.decode_variant(scene, lat)))
        return out

    def decode_variant(self, scene, latent) -> list[float]:
        p = scene.object.position
        return [p[0] + 0.1 * latent[0], p[1] + 0.35 + 0.05 * latent[1], p[2] - 0.2 + 0.05 * latent[2],
                0.0, 0.0, 0.0]

    def decode_variants(self, scene, latents) -> list[list[float]]:
        return [self.decode_variant(scene, lat) for lat in latents]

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
        spec = copy.copy(spec)
        if not spec.is_pinned:
            spec.final_obj_pose = self.decode_variant(scene, spec.latent)
        return FakeInteraction(scene, spec, self.body)

    def generate_variants(self, scene, variants, progress=None, cancel=None, names=None) -> list:
        """The real pipeline's one path from variants to motions: one after another."""
        out = []
        if progress is not None:
            progress(0.0, "object")  # as the real pipeline: a first report before any work
        for i, v in enumerate(variants):
            cb = None if progress is None else (lambda f, s="", i=i: progress((i + f) / len(variants), s))
            out.append(self.generate_variant(scene, v, progress=cb, cancel=cancel))
        return out


REFUSAL = "the object is out of the start pose's reach (a test refusal)"


class RefusingPipeline(FakePipeline):
    """Generation refuses every job with an InputError, as the real pipeline refuses a scene."""

    def generate_variants(self, scene, variants, progress=None, cancel=None, names=None) -> list:
        raise InputError(REFUSAL)


def refusing_fixture_pipeline():
    """Recipe target: a RefusingPipeline on the fixture body (in the UI and the generation process)."""
    from toho_core.body import BodyModel, make_fixture_body
    return RefusingPipeline(BodyModel(make_fixture_body()))


def tiny_real_pipeline(body):
    """The real ``toho_core.pipeline.Pipeline`` wired with small untrained networks (as the core's
    own pipeline tests do): real sampler, goal net, refinement, INR and Interaction code, fast."""
    from toho_core.models.goalnet import GoalNet, GoalNetConfig
    from toho_core.models.inbetween import InbetweenConfig, InbetweenINR
    from toho_core.models.sampler import ObjectSampler, SamplerConfig
    from toho_core.optim.grasp import default_rhand99
    from toho_core.pipeline import Pipeline
    torch.manual_seed(0)
    goal = GoalNet(GoalNetConfig(enc_hidden=32, dec_hidden=32, enc_blocks=1, dec_blocks=1),
                   rhand_ids=default_rhand99(body), sample_ids=body.sample_ids)
    return Pipeline(body, ObjectSampler(SamplerConfig(hidden=32, n_blocks=1)).eval(), goal.eval(),
                    InbetweenINR(InbetweenConfig.tiny()).eval())


def tiny_fixture_pipeline():
    """Recipe target (``genproc.Recipe("test_app_fakes", "tiny_fixture_pipeline")``): the tiny real
    pipeline on the fixture body, built identically in the UI process and the generation process."""
    from toho_core.body import BodyModel, make_fixture_body
    return tiny_real_pipeline(BodyModel(make_fixture_body()))


def bundled_weights_available() -> bool:
    from toho_core.paths import asset
    return all((asset("weights") / f).is_file() for f in ("sampler.pt", "goalnet.pt", "inbetween.pt"))

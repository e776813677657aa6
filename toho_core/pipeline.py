"""The whole TOHO pipeline: scene -> k variants -> Interaction (the one call the studio and CLI share).

Per variant: (1) the sampler draws the object's final pose offset (or the user pins it); (2) the goal
net makes grasp keyframes at the object's initial and final poses, refined by the post-optimisation;
(3) the INR inbetweens approach (start -> first grasp) and manipulation (first grasp -> final grasp);
(4) the object follows the fingertips (closed form, in ``Interaction.render``).

Stages 1-2 make a variant's ``VariantPlan`` (final object pose, goal-net latents, refined grasp
keyframes, durations): the results the refinement makes chaotic, which are saved and never
regenerated. ``realize`` turns a plan into an ``Interaction`` with the hypernetwork and the planners
only. A variant's result never depends on which variants share its call (the goal net and the
hypernetwork run per variant; the refinement, measured batch invariant, runs over all of them):
the same seed gives the same bytes alone, in a batch or in any order, and re-timing never re-runs
a network.

Frames (docs/ARCHITECTURE.md): the sampler and the goal net work in the *scene frame*: origin on the
floor under the object's initial position, +Z the horizontal direction from the human's start to
the object. The INR works in world coordinates (it canonicalises internally).
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import trimesh

from . import limits
from .body import BodyModel
from .body.pose_library import standing_aa
from .body.skeleton import JOINT_INDEX as J
from .body.skeleton import JOINT_NAMES
from .data.grab import WINDOW_S
from .errors import Cancelled, InputError
from .geometry.frames import facing_yaw
from .geometry.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_rot6d,
    rot6d_to_matrix,
    rotation_about_y,
)
from .motion.approach import ApproachChain, mark_settle, plan_chain, query_chain
from .motion.contact_hold import plan_contact_hold
from .motion.floor_path import Box, plan_path
from .motion.gait_bank import GaitBank
from .motion.grip import RIGHT_FINGERS
from .motion.handover import RELEASE_S, hold_until, release_keyframes, with_settles
from .motion.interaction import Interaction, Segment
from .motion.timing import sample_at
from .paths import asset
from .scene import Scene
from .tasks import TASKS
from .threads import single_threaded
from .variant import Variant, VariantPlan, plan_key

Tensor = torch.Tensor
Progress = Callable[[float, str], None]
GAIT_BANK_FILE = "gait_bank.npz"   # beside the weights: mined from the corpus they were trained on


@dataclass
class SceneFrame:
    """World <- scene frame: p_world = rot @ p_scene + origin."""

    rot: Tensor     # (3, 3) rotation about +Y
    origin: Tensor  # (3,) floor point under the object

    def to_scene(self, p: Tensor) -> Tensor:
        return (p - self.origin) @ self.rot

    def to_world(self, p: Tensor) -> Tensor:
        return p @ self.rot.T + self.origin


def _add_time(stages: dict[str, float], key: str, t0: float) -> None:
    """Add the time since ``t0`` to ``stages[key]`` (a stage's total over the variants of a call)."""
    stages[key] = stages.get(key, 0.0) + time.perf_counter() - t0


def _stage_log(stages: dict[str, float] | None, step: Callable[[float, str], None] | None,
               first: str) -> tuple[dict[str, float], Callable[[float, str], None]]:
    """A stage-time dict and a progress callback (fresh/no-op ones for None), ``first`` reported."""
    stages = {} if stages is None else stages
    step = step or (lambda f, s: None)
    step(0.0, first)
    return stages, step


def scene_frame(scene: Scene) -> SceneFrame:
    """Origin on the floor under the object, +Z the way the person faces it at the grasp: across
    a table edge (the one on the way from the start that reaches it), or from the start without
    a table (geometry/frames.py)."""
    ox, _, oz = scene.object.position
    t = scene.table
    table = {"centre": t.centre, "size": t.size} if t.enabled else None
    sx, sz = scene.human.position
    yaw = facing_yaw((ox, oz), (ox - sx, oz - sz), table, default=scene.human.heading)
    return SceneFrame(rotation_about_y(torch.tensor(yaw, dtype=torch.float32)),
                      torch.tensor([ox, 0.0, oz], dtype=torch.float32))


def standing_pose(heading: float) -> Tensor:
    """(55, 6) a relaxed standing pose (arms hanging) facing ``heading`` about +Y (the start-pose
    library's "stand")."""
    return matrix_to_rot6d(axis_angle_to_matrix(standing_aa(heading)))


# a sampled grasp is valid when the refined hand touches the object (within metrics.HAND_CONTACT_M),
# is at most GRASP_MAX_PEN_M inside it and both feet are on the floor; one whose right hand stopped
# short of the object is refined once more from a closed-form reach (optim/reach.py); one still
# invalid is redrawn, up to GRASP_TRIES times, then the variant takes the mean grasp (z = 0), which
# the goal net is trained to put in contact
GRASP_TRIES = 3
HANDOVER_TASKS = ("offhand",)   # tasks whose final keyframe the left hand holds (motion/handover.py)
GRASP_MAX_PEN_M = 0.01
# a final grasp carries the first only where the carried arm passes its anatomical ranges by at
# most the quality suite's tolerance (quality/anatomy.py TOLERANCE_DEG; root of the summed squares)
CARRY_MAX_EXCESS_DEG = 10.0
STANCE_MISS_M = 0.01      # a final keyframe whose legs miss the first's ankles by more keeps its own stance
STANCE_TABLE_M = 0.005    # and so does one that the move puts this far into the table top
HIPS_BACK_PASSES = 3      # and how many times it re-solves the legs for the hips' move
HIPS_NEAR_M = 0.6         # only samples whose pelvis is this near the top's footprint are checked


def arm_excess(local_rot: np.ndarray, rest_joints: np.ndarray) -> np.ndarray:
    """(K, 55, 3, 3), (55, 3) -> (K,) the right arm's squared range excess (deg^2): the quality
    suite's range-of-motion table, the cost of a carried arm (optim/carry.py)."""
    from .optim.carry import ARM
    from .quality.anatomy import pose_excess
    return pose_excess(local_rot, rest_joints, ARM)


def _grasp_generator(seed: int, j: int, attempt: int) -> torch.Generator:
    """The stream of a variant's grasp latent ``j`` (0: at the object's initial pose, 1: final) on
    its ``attempt``-th draw. The first draw is the stream earlier versions used."""
    from .models.blocks import latent_generator
    if attempt == 0:
        return latent_generator(int(seed) * 2 + j)
    return latent_generator(int(np.random.SeedSequence([int(seed), j, attempt, 15]).generate_state(1, np.uint64)[0]))


def _table_points(body, betas: Tensor, pose: Tensor, transl: Tensor) -> Tensor:
    """(1, N, 3) a keyframe's points that must stay out of a table: every part but the right hand
    (the refinement's table points), and the hips' and thighs' denser ones."""
    from .optim.grasp import body_parts, hip_ids
    parts = body_parts(body)
    ids = torch.cat([x for x in (parts.body_sub, parts.lhand_sub, hip_ids(body)) if x is not None])
    return body.vertices_at(ids, betas[None].float(), pose[None].float(), transl[None].float())


def _table_depth(body, betas: Tensor, pose: Tensor, transl: Tensor, table) -> float:
    """How far (m) a keyframe's body (every vertex but the right hand's) is past the edge of
    ``table`` (an optim.grasp.TableSlab in the keyframe's frame; 0 without one)."""
    if table is None:
        return 0.0
    pts = _table_points(body, betas, pose, transl)
    return float(torch.maximum(table.depth(pts, 0.0), table.leg_depth(pts, 0.0)).max())


def _object_in_table(surface: Tensor | None, rot: Tensor, t: Tensor, table) -> bool:
    """Whether an object (surface points (M, 3), object frame) at pose (rot, t) has a point in
    ``table``'s top (scene frame): over it and below its surface, within its thickness."""
    if table is None or surface is None:
        return False
    p = surface.to(rot.dtype) @ rot.T + t
    return bool((table.below_top(p[None]) > 0.005).any())


def _table_exit(body, betas: Tensor, pose: Tensor, transl: Tensor, table) -> Tensor:
    """(3,) the horizontal move that takes a keyframe's body the refinement's margin out of
    ``table``'s edge (zeros where it is out already)."""
    from .optim.grasp import RefineConfig
    return table.exit_shift(_table_points(body, betas, pose, transl), RefineConfig.table_margin)[0]


def _valid_grasps(ev) -> Tensor:
    """(B,) bool of a GraspEval: in contact, not too deep, feet on the floor."""
    return ev.contact & (ev.penetration <= GRASP_MAX_PEN_M) & ev.feet_ok


class _ObjectCache:
    """Meshes, SDF grids and surface samples per object source (built once, reused by variants)."""

    def __init__(self):
        self._items: dict[tuple, tuple] = {}

    def put(self, source: str, mesh: trimesh.Trimesh, name: str | None = None, seed: int = 0,
            units: str = "m") -> None:
        """Register a mesh under a source key (e.g. an evaluation sequence's own object)."""
        from .geometry.bps import N_BPS_SAMPLES
        from .models.goalnet import object_surface_samples
        from .optim.grasp import GraspObject
        gobj = GraspObject.from_mesh(mesh)
        gobj.bps_surface = object_surface_samples(mesh, N_BPS_SAMPLES, seed)  # type: ignore[attr-defined]  # the pipeline's own cache field
        self._items[(source, seed, units)] = (name or source, mesh, gobj)

    def get(self, source: str, seed: int, units: str = "m"):
        key = (source, seed, units)
        if key not in self._items:
            from .data.library import resolve_object
            name, mesh = resolve_object(source, seed, units)
            self.put(source, mesh, name, seed, units)  # BPS from as many samples as the training data
        return self._items[key]


def _hull_points(mesh) -> Tensor:
    """(P, 3) the object's convex-hull vertices (its lowest point over any plane is one of them),
    or all its vertices where the hull cannot be built."""
    try:
        v = np.asarray(mesh.convex_hull.vertices)
    except Exception:  # noqa: BLE001 - qhull refuses degenerate (flat) meshes
        v = np.asarray(mesh.vertices)
    return torch.as_tensor(v, dtype=torch.float32)


class Pipeline:
    """The four stages over one body model. Not thread-safe: use one per worker thread."""

    def __init__(self, body: BodyModel, sampler, goalnet, inbetweener, weights_dir: Path | None = None,
                 gait_bank: GaitBank | None = None):
        self.body = body
        self.gait_bank = gait_bank      # walking key poses for chained approach windows (None: one window)
        # the final grasp carries the first (``_carried_final``); False: the paper's two independent grasps
        self.carry_grasp = True
        self.same_stance = True   # the final keyframe stands on the first's feet (motion/stance.py)
        self.task_targets = True  # the object is brought into its task's region (optim/task_target.py)
        # the arm first puts the hand where the goal net's offsets head says (RefineConfig.place); off:
        # measured, not adopted (docs/goalnet_height.md: task checks up, pop-free takes down)
        self.place_hand = False
        self.way_in = True         # the hand kept out of the object on its way in (motion/way_in.py; a
                                   # clean-up in the arm lift: render(clear_table=False) shows the INR's arm)
        self.sampler = sampler
        self.goalnet = goalnet
        self.inbetweener = inbetweener
        self.weights_dir = weights_dir
        self.objects = _ObjectCache()
        for name, net in (("sampler", sampler), ("goal net", goalnet), ("inbetweener", inbetweener)):
            info = getattr(net, "checkpoint_info", None) or {}
            trained = info.get("body_model_id")
            if trained and trained != body.model_id():
                warnings.warn(f"the {name} was trained on body '{trained}' but the body in use is "
                              f"'{body.model_id()}'; results may be off until you retrain "
                              "(toho train all --smplx-dir ...)", stacklevel=2)

    # ------------------------------------------------------------------ construction
    @classmethod
    @single_threaded
    def load(cls, weights_dir: str | Path | None = None, smplx_dir: str | None = None,
             body: BodyModel | None = None) -> Pipeline:
        from .models.goalnet import load_goalnet
        from .models.inbetween import load_inbetween
        from .models.sampler import load_sampler
        wd = Path(weights_dir) if weights_dir else asset("weights")
        for f in ("sampler.pt", "goalnet.pt", "inbetween.pt"):
            if not (wd / f).is_file():
                raise InputError(f"weights folder '{wd}' has no {f}; train the networks with "
                                 f"`toho train all --out {wd}` or point --weights at a trained folder")
        body = body or BodyModel.load(smplx_dir)
        bank = GaitBank.load(wd / GAIT_BANK_FILE) if (wd / GAIT_BANK_FILE).is_file() else None
        if bank is None:
            warnings.warn(f"weights folder '{wd}' has no {GAIT_BANK_FILE}: each approach is one stretched "
                          "INR window from a hand-made standing pose (the walk glides); build the bank with "
                          f"`toho data gait-bank CORPUS --out {wd / GAIT_BANK_FILE}`", stacklevel=2)
        return cls(body, load_sampler(wd / "sampler.pt"), load_goalnet(wd / "goalnet.pt"),
                   load_inbetween(wd / "inbetween.pt"), wd, bank)

    # ------------------------------------------------------------------ stage 1
    def _condition(self, scene: Scene, frame: SceneFrame):
        rot0 = axis_angle_to_matrix(torch.tensor(scene.object.rotation, dtype=torch.float32))
        t0 = torch.tensor(scene.object.position, dtype=torch.float32)
        t0_s = frame.to_scene(t0)
        r0_s = frame.rot.T @ rot0
        task = torch.zeros(len(TASKS))
        task[TASKS.index(scene.task)] = 1
        betas = torch.tensor(scene.human.betas, dtype=torch.float32)
        return task, betas, t0_s, r0_s, t0, rot0

    def _scene_inputs(self, scene: Scene) -> tuple[tuple, SceneFrame, tuple]:
        """The object (name, mesh, GraspObject), the scene frame and the condition of ``scene``."""
        obj = self.objects.get(scene.object.source, scene.object.seed, scene.object.units)
        frame = scene_frame(scene)
        return obj, frame, self._condition(scene, frame)

    def _check_scene(self, scene: Scene) -> None:
        """Fields, reach (``Scene.check_generable``) and the body's height at the scene's betas."""
        scene.check_generable()
        with torch.no_grad():
            h = float(self.body.height(torch.tensor([scene.human.betas], dtype=torch.float32))[0])
        limits.check_body_height(h, "scene.human.betas")

    @single_threaded
    @torch.no_grad()
    def sample_variants(self, scene: Scene, k: int, seed: int, temperature: float | None = None
                        ) -> list[Variant]:
        """k variants with seeds ``seed .. seed+k-1``: each one's sampler latent comes from its own
        seed and decodes on its own, so variant ``s`` is the same whether drawn alone or with others.
        ``temperature``: their grasp temperature (None: the default, ``limits.GRASP_TEMPERATURE``)."""
        self._check_scene(scene)
        k = limits.check_int(k, "the number of variants", 1, limits.MAX_VARIANTS)
        seed = limits.check_int(seed, "seed", 0, limits.SEED_RANGE[1] - (k - 1))
        if temperature is not None:
            temperature = limits.check_number(temperature, "the grasp temperature", *limits.TEMPERATURE_RANGE)
        if scene.object.pinned_final is not None:
            return [Variant(seed + i, None, list(scene.object.pinned_final), True, temperature=temperature)
                    for i in range(k)]
        out = []
        for i in range(k):
            z = self.sampler.latents(1, seed + i)[0]
            latent = z.tolist()
            out.append(Variant(seed + i, latent, self.decode_variant(scene, latent), temperature=temperature))
        return out

    def decode_variant(self, scene: Scene, latent: list[float]) -> list[float]:
        """The final object pose a kept latent decodes to in (possibly edited) ``scene``."""
        return self.decode_variants(scene, [latent])[0]

    @single_threaded
    @torch.no_grad()
    def decode_variants(self, scene: Scene, latents: list[list[float]]) -> list[list[float]]:
        """:meth:`decode_variant` for several latents: the condition is built once, each latent
        still decodes on its own (batch of one), so every pose has the bits it has alone (the
        studio re-decodes every variant's ghost on each scene edit)."""
        frame = scene_frame(scene)
        task, betas, t0_s, r0_s, _, _ = self._condition(scene, frame)
        cond = self.sampler.condition(task[None], betas[None], t0_s[None], matrix_to_rot6d(r0_s)[None])
        return [self._final_pose(frame, t0_s, r0_s,
                                 self.sampler.decode(cond, torch.tensor([z], dtype=torch.float32))[0])
                for z in latents]

    @staticmethod
    def _final_pose(frame: SceneFrame, t0_s: Tensor, r0_s: Tensor, off: Tensor) -> list[float]:
        t_s = t0_s + off[:3]
        t_s[1] = t_s[1].clamp_min(0.02)                      # never under the floor
        r_s = rot6d_to_matrix(off[3:9]) @ r0_s
        t_w = frame.to_world(t_s)
        r_w = frame.rot @ r_s
        return t_w.tolist() + matrix_to_axis_angle(r_w).tolist()

    def final_pose_of(self, scene: Scene, variant: Variant) -> list[float]:
        """The variant's final object pose in ``scene``: pinned, or its latent decoded."""
        if variant.is_pinned:
            if variant.final_obj_pose is None:
                raise InputError(f"variant '{variant.name or variant.seed}' needs a sampler latent "
                                 "or a final object pose")
            fp = list(variant.final_obj_pose)
        else:
            assert variant.latent is not None  # not pinned: it has a latent
            fp = self.decode_variant(scene, variant.latent)
        where = f"variant '{variant.name or variant.seed}'"
        if len(fp) != 6 or not all(math.isfinite(x) for x in fp):
            raise InputError(f"{where}: final object pose must be 6 finite numbers x y z rx ry rz, "
                             f"got {fp}")
        if variant.is_pinned:  # a decoded one is the network's, clamped above the floor
            limits.check_reach(scene.object.position, fp, f"{where}: pinned")
        return fp

    # ------------------------------------------------------------------ stages 2-4
    def generate_variant(self, scene: Scene, variant: Variant, progress: Progress | None = None,
                         cancel: threading.Event | None = None, name: str | None = None) -> Interaction:
        """One variant's Interaction. progress(fraction, stage); cancel.set() aborts (Cancelled)."""
        return self.generate_variants(scene, [variant], progress, cancel, [name] if name else None)[0]

    @single_threaded
    @torch.no_grad()
    def generate_variants(self, scene: Scene, variants: list[Variant],
                          progress: Progress | None = None, cancel: threading.Event | None = None,
                          names: list[str] | None = None) -> list[Interaction]:
        """The Interactions of ``variants``: each one from its saved plan when it has one (checked
        against the scene and the body: PlanError otherwise), else planned now. The one path from
        a variant to a motion: ``toho generate`` calls it, the studio and ``toho export`` through
        ``regenerate.regenerate`` (which first drops plans made for another scene)."""
        self._check_scene(scene)
        k = len(variants)
        names = [(names[i] if names else None) or v.name or f"variant {v.seed}" for i, v in enumerate(variants)]
        stages: dict[str, float] = {}
        t_start = time.perf_counter()

        def step(frac: float, stage: str) -> None:
            if cancel is not None and cancel.is_set():
                raise Cancelled("generation cancelled")
            if progress is not None:
                progress(frac, stage)

        plans: list[VariantPlan | None] = []
        for v, name in zip(variants, names):
            if v.plan is not None:
                v.plan.check(plan_key(scene, v), self.body.model_id(), v.seed, f"variant '{name}'")
            plans.append(v.plan)
        todo = [i for i in range(k) if plans[i] is None]
        if todo:
            made = self.plan_variants(scene, [variants[i] for i in todo],
                                      lambda f, s: step(0.7 * f * len(todo) / k, s), stages)
            for i, plan in zip(todo, made):
                plans[i] = plan
        out = []
        done = 0.7 * len(todo) / k
        for i, (v, plan) in enumerate(zip(variants, plans)):
            out.append(self.realize(scene, v, plan, names[i],
                                    lambda f, s, i=i: step(done + (1 - done) * (i + f) / k, s), stages))
        stages["total_s"] = time.perf_counter() - t_start
        for inter in out:
            inter.stage_s = dict(stages)
        step(1.0, "done")
        return out

    @single_threaded
    @torch.no_grad()
    def plan_variants(self, scene: Scene, variants: list[Variant],
                      step: Callable[[float, str], None] | None = None,
                      stages: dict[str, float] | None = None) -> list[VariantPlan]:
        """Stages 1-2: final object pose, grasp keyframes (goal net + refinement) and segment
        durations of each variant. Batch invariance, measured (tests/test_variant_plan.py): the
        goal net's matrix products round differently with the batch shape, so it runs on each
        variant's two grasps alone; the refinement (per-element ops, per-item tiny bmm, grid
        samples) gives the same bits in any batch, so all grasps refine together (~4x faster for 6
        variants than one by one)."""
        from .models.goalnet import object_bps
        from .optim.grasp import RefineConfig, evaluate_grasps, refine_grasps
        stages, step = _stage_log(stages, step, "object")
        t = time.perf_counter()
        (_, _, gobj), frame, (task, betas, t0_s, r0_s, _, _) = self._scene_inputs(scene)
        finals = [self.final_pose_of(scene, v) for v in variants]
        _add_time(stages, "object_s", t)

        # stage 2: per variant, grasps at the initial and final object poses (scene frame), the goal
        # net's latent drawn at the variant's temperature
        step(0.15, "grasp keyframes")
        n = len(variants)
        b2 = betas[None].expand(2, -1)
        temps = [limits.GRASP_TEMPERATURE if v.temperature is None else float(v.temperature) for v in variants]
        conds = []
        for final in finals:
            fp = torch.tensor(final, dtype=torch.float32)
            obj_t = torch.stack([t0_s, frame.to_scene(fp[:3])])                     # (2, 3)
            obj_r = torch.stack([r0_s, frame.rot.T @ axis_angle_to_matrix(fp[3:])])  # (2, 3, 3)
            conds.append((obj_t, obj_r, object_bps(gobj.bps_surface, obj_r)))
        table = self._table_slab(scene, frame)
        rhand99 = getattr(self.goalnet, "rhand_ids", None)
        # offhand: the left hand takes the object at the final keyframe too (motion/handover.py);
        # the right one carries it there, as in every task
        handing = scene.task in HANDOVER_TASKS
        zs: list[Tensor] = [torch.zeros(0)] * n
        refined: list[tuple[Tensor, Tensor]] = [(torch.zeros(0), torch.zeros(0))] * n
        todo = list(range(n))
        for attempt in range(GRASP_TRIES + 1):
            # a sample the refinement cannot make valid is redrawn (its own seeded stream), and
            # after GRASP_TRIES draws the variant takes the mean grasp (z = 0)
            t = time.perf_counter()
            rows = []
            for i in todo:
                temp = 0.0 if attempt == GRASP_TRIES else temps[i]
                zs[i] = torch.stack([torch.randn(self.goalnet.cfg.latent, generator=_grasp_generator(
                    variants[i].seed, j, attempt)) for j in range(2)]) * temp       # (2, L)
                raw, _ = self.goalnet.generate(b2, conds[i][2], conds[i][0], matrix_to_rot6d(conds[i][1]),
                                               task[None].expand(2, -1), z=zs[i])
                rows.append(raw)
            _add_time(stages, "goalnet_s", t)
            step(0.3, "grasp refinement")
            t = time.perf_counter()
            bb = betas[None].expand(2 * len(todo), -1)
            obj_r = torch.cat([conds[i][1] for i in todo])
            obj_t = torch.cat([conds[i][0] for i in todo])
            left = torch.tensor([handing and j == 1 for _ in todo for j in range(2)])
            r_pose, r_transl, r_off = (torch.cat([getattr(r, f) for r in rows])
                                       for f in ("pose", "transl", "rhand_offsets"))
            ref = refine_grasps(self.body, bb, r_pose, r_transl, r_off, gobj, obj_r, obj_t, rhand99=rhand99,
                                table=table, left=left, cfg=RefineConfig(place=self.place_hand))
            pose, transl = ref.pose.detach(), ref.transl.detach()
            ev = evaluate_grasps(self.body, bb, pose, transl, gobj, obj_r, obj_t, rhand99, left=left)
            ok = _valid_grasps(ev)
            miss = (~ok & ~ev.contact & ~left).nonzero()[:, 0]
            if len(miss):   # a right hand that stopped short: once more, brought to the object first
                ref = refine_grasps(self.body, bb[miss], r_pose[miss], r_transl[miss], r_off[miss], gobj,
                                    obj_r[miss], obj_t[miss], rhand99=rhand99, cfg=RefineConfig(reach=True),
                                    table=table)
                ok2 = _valid_grasps(evaluate_grasps(self.body, bb[miss], ref.pose.detach(), ref.transl.detach(),
                                                    gobj, obj_r[miss], obj_t[miss], rhand99))
                took = miss[ok2]
                pose[took], transl[took] = ref.pose.detach()[ok2], ref.transl.detach()[ok2]
                ok[took] = True
            _add_time(stages, "refine_s", t)
            again = []
            for r, i in enumerate(todo):
                refined[i] = (pose[2 * r:2 * r + 2], transl[2 * r:2 * r + 2])
                if not bool(ok[2 * r:2 * r + 2].all()) and temps[i] > 0 and attempt < GRASP_TRIES:
                    again.append(i)
            if not again:
                break
            todo = again
        if self.carry_grasp:
            t = time.perf_counter()
            carried = [self._carried_final(betas, p, q, conds[i], table, gobj.surface,
                                           move_object=not variants[i].is_pinned, handover=handing)
                       for i, (p, q) in enumerate(refined)]
            if self.task_targets:
                carried = [(p, q, m) if variants[i].is_pinned else
                           self._on_task_target(scene.task, betas, p, q, m, conds[i], table, gobj.surface)
                           for i, (p, q, m) in enumerate(carried)]
            refined = [(p, q) for p, q, _ in carried]
            for i, (_, _, moved) in enumerate(carried):   # the object stays where the body holds it
                finals[i] = [float(x) for x in (torch.tensor(finals[i][:3]) + frame.rot @ moved)] + finals[i][3:]
            _add_time(stages, "refine_s", t)
        grasp_pose, grasp_transl = self._to_world(torch.cat([p for p, _ in refined]),
                                                  torch.cat([q for _, q in refined]), betas, frame)
        plans = []
        for i, v in enumerate(variants):
            gp, gt = grasp_pose[2 * i:2 * i + 2].clone(), grasp_transl[2 * i:2 * i + 2].clone()
            approach_s = self.approach_chain(scene, int(v.seed), gp[0], gt[0], betas).duration_s
            plans.append(VariantPlan(key=plan_key(scene, v), body=self.body.model_id(), seed=int(v.seed),
                                     final_obj_pose=[float(x) for x in finals[i]], goal_z=zs[i].clone(),
                                     grasp_pose=gp, grasp_transl=gt, durations=(approach_s, WINDOW_S)))
        step(1.0, "grasps refined")
        return plans

    def _carried_final(self, betas: Tensor, pose: Tensor, transl: Tensor,
                       cond: tuple[Tensor, Tensor, Tensor], table=None, surface: Tensor | None = None,
                       move_object: bool = False, handover: bool = False) -> tuple[Tensor, Tensor, Tensor]:
        """A variant's two refined grasps (pose (2, 55, 6), transl (2, 3), scene frame) with the
        final one holding the object as the first does: the first grasp's fingers, the right arm
        turned by IK so the wrist-to-object transform is the first grasp's (optim/carry.py). Two
        independent grasps are the paper's; between them the fingers change shape and stage 4
        (the object following the fingertips) slid the object 1-5 cm and turned it 10-30 deg in
        the hand. The final keyframe's body (trunk, the left arm) stays the goal net's; with
        ``same_stance`` it stands on the first keyframe's feet (motion/stance.py) where its legs
        reach them, its arm still carries the object and its body stays out of ``table``; with
        ``move_object`` (a sampled final pose, not a pinned one) the final object pose moves with
        the body (the sampler placed it relative to the body: at the mouth, before the eyes),
        unless that puts it into the table (``surface``: its points, object frame). Returns the
        two keyframes and the final object's move (3,), scene frame (zeros: it stays). Where
        no arm reaches the carried wrist within its ranges (a tilt the shoulder would have to move
        for), the variant keeps the paper's two grasps."""
        from .motion.stance import ankles, stand_on
        from .optim.carry import place_carried_hand
        (obj_t, obj_r, _) = cond
        held = pose[1].clone()
        held[RIGHT_FINGERS] = pose[0][RIGHT_FINGERS]

        def carried(p: Tensor, t: Tensor, moved: Tensor) -> tuple[Tensor, Tensor, float, float]:
            return place_carried_hand(self.body, betas, p, t, pose[0], transl[0],
                                      (obj_r[0], obj_t[0]), (obj_r[1], obj_t[1] + moved), arm_excess)

        still = torch.zeros(3, dtype=obj_t.dtype)
        # the final keyframe on the first one's feet (motion/stance.py); not a handover's: moving
        # its body would take the left hand off the object it was refined onto
        if self.same_stance and not handover:
            feet = ankles(self.body, betas, pose[0], transl[0])
            s_pose, s_transl, miss = stand_on(self.body, betas, held, transl[1], feet)
            if table is not None:   # hips back out of the table's edge, over the same feet
                out = _table_exit(self.body, betas, s_pose, s_transl, table)
                if bool((out != 0).any()):
                    s_pose, s_transl, miss = stand_on(self.body, betas, held, transl[1], feet, out)
            moved = still
            if move_object:
                moved = ((s_transl - transl[1]) * torch.tensor([1.0, 0.0, 1.0])).to(obj_t.dtype)
                if _object_in_table(surface, obj_r[1], obj_t[1] + moved, table):
                    moved = still
            k_pose, k_transl, short, excess = carried(s_pose, s_transl, moved)
            if short > 0 and move_object:
                # out of the arm's reach from this stance: the object comes the step nearer
                # instead of the body stepping off the first keyframe's feet (towards the table)
                nearer = moved - (k_transl - s_transl).to(moved.dtype)
                if not _object_in_table(surface, obj_r[1], obj_t[1] + nearer, table):
                    moved = nearer
                    k_pose, k_transl, short, excess = carried(s_pose, s_transl, moved)
            if miss <= STANCE_MISS_M and short <= 1e-3 and excess <= CARRY_MAX_EXCESS_DEG \
                    and _table_depth(self.body, betas, k_pose, k_transl, table) <= STANCE_TABLE_M:
                return torch.stack([pose[0], k_pose]), torch.stack([transl[0], k_transl]), moved
        if handover and move_object and table is not None:
            # a handover's body stays where the left hand holds the object: the two go back out of
            # the table's edge together (a rigid move keeps the left grasp)
            out = _table_exit(self.body, betas, held, transl[1], table).to(obj_t.dtype)
            if bool((out != 0).any()) and not _object_in_table(surface, obj_r[1], obj_t[1] + out, table):
                k_pose, k_transl, _, excess = carried(held, transl[1] + out.to(transl.dtype), out)
                return torch.stack([pose[0], k_pose]), torch.stack([transl[0], k_transl]), out
        k_pose, k_transl, _, excess = carried(held, transl[1], still)
        # no arm carries it there within its ranges: the paper's grasp; but not in a handover, whose
        # final keyframe from the goal net has let go (the object would leave with the right hand):
        # there the arm strains, and the quality suite's anatomy measure says so
        if excess > CARRY_MAX_EXCESS_DEG and not handover:
            return pose, transl, still
        return torch.stack([pose[0], k_pose]), torch.stack([transl[0], k_transl]), still

    def _on_task_target(self, task: str, betas: Tensor, pose: Tensor, transl: Tensor, moved: Tensor,
                        cond: tuple[Tensor, Tensor, Tensor], table, surface: Tensor
                        ) -> tuple[Tensor, Tensor, Tensor]:
        """A variant's carried keyframes (pose (2, 55, 6), transl (2, 3), scene frame; the final
        object moved by ``moved`` (3,)) with the object brought into the task's target region at
        the final keyframe (optim/task_target.py) and the right arm carrying it there. Only where
        the final keyframe carries the first grasp (its fingers are the first's) and is no
        handover, the arm reaches without a step and within its ranges, and the object stays out
        of the table; the move stops where the hand or the object would touch the face; else half
        of it is tried, then none. A keyframe whose hand is in the face already is moved out of it
        instead."""
        from .optim.carry import place_carried_hand
        from .optim.task_target import clear_of_head, off_the_face, target_shift
        obj_t, obj_r, _ = cond
        # a handover's final keyframe has the left hand refined onto the object where it is
        if task in HANDOVER_TASKS or not torch.equal(pose[1][RIGHT_FINGERS], pose[0][RIGHT_FINGERS]):
            return pose, transl, moved
        shift = off_the_face(self.body, betas, pose[1], transl[1]).to(moved.dtype)
        if float(shift.norm()) == 0.0:
            shift = target_shift(self.body, betas, pose[1], transl[1], task, surface, obj_r[0], obj_t[0],
                                 obj_r[1], obj_t[1] + moved).to(moved.dtype)
            if float(shift.norm()) < 1e-3:
                return pose, transl, moved
            # no further than the hand and the object stay off the face
            shift = shift * clear_of_head(self.body, betas, pose[1], transl[1], surface, obj_r[1],
                                          obj_t[1] + moved, shift)
        if float(shift.norm()) < 1e-3:
            return pose, transl, moved
        for frac in (1.0, 0.5):
            m = moved + frac * shift
            if _object_in_table(surface, obj_r[1], obj_t[1] + m, table):
                continue
            k_pose, k_transl, short, excess = place_carried_hand(
                self.body, betas, pose[1], transl[1], pose[0], transl[0], (obj_r[0], obj_t[0]),
                (obj_r[1], obj_t[1] + m), arm_excess)
            if short <= 1e-3 and excess <= CARRY_MAX_EXCESS_DEG \
                    and _table_depth(self.body, betas, k_pose, k_transl, table) <= STANCE_TABLE_M:
                return torch.stack([pose[0], k_pose]), torch.stack([transl[0], k_transl]), m
        return pose, transl, moved

    def approach_chain(self, scene: Scene, seed: int, grasp_pose: Tensor, grasp_transl: Tensor,
                       betas: Tensor) -> ApproachChain:
        """The approach's INR windows (approach.py): the walking path from the start to the grasp
        keyframe's standing spot, around the table (floor_path.py), and the gait-bank joins on it.
        A function of the scene, the variant's seed and its grasp keyframe: planning and realising
        a variant make the same chain."""
        j0 = self.body.rest_joints(betas[None])[0, 0]
        start_transl = self.start_transl(scene, betas)
        start = (start_transl + j0)[[0, 2]].double().numpy()
        goal = (grasp_transl + j0)[[0, 2]].double().numpy()
        f = rot6d_to_matrix(grasp_pose[0].double())[:, 2]
        goal_yaw = math.atan2(float(f[0]), float(f[2]))
        t = scene.table
        box = Box((t.centre[0], t.centre[1]), (t.size[0] / 2, t.size[1] / 2)) if t.enabled else None
        # seeded by the variant and the task: variants, and takes of different tasks, walk differently
        rng = np.random.default_rng([int(seed), 14, TASKS.index(scene.task)])
        side = int(rng.integers(2)) * 2 - 1
        path = plan_path(start, scene.human.heading, goal, goal_yaw, box, prefer_side=side)
        height = float(self.body.height(betas[None])[0])
        start_pose = None if self.gait_bank is not None else standing_pose(scene.human.heading)
        settle = None
        if scene.human.start_pose is not None:   # a chosen start pose is the chain's first key
            from .start_pose import start_key
            settle = start_key(scene, self.body, betas)
            if self.gait_bank is None:
                start_pose, start_transl = settle  # type: ignore[misc]  # not None here
        chain = plan_chain(self.gait_bank, path, start_pose, start_transl,
                           grasp_pose, grasp_transl, j0, height, WINDOW_S, rng, scene.human.pace, settle)
        return self._grounded(chain, betas, first=1 if settle is not None else 0)

    def _grounded(self, chain: ApproachChain, betas: Tensor, first: int = 0) -> ApproachChain:
        """The chain's walking keys (all but the grasp keyframe) raised or lowered so that their
        lowest sole point is on the floor. The gait bank's pelvis heights are its corpus walkers',
        scaled by body height; legs are not a fixed share of height, and the default body's walk
        stood 2.5 cm into the floor (the quality suite's floor figure: 16 mm median). Keys before
        ``first`` stay (a chosen start pose, a chained take's start: exactly where they are)."""
        from .optim.grasp import floor_sole_ids
        k = chain.poses.shape[0] - 1
        v = self.body.vertices_at(torch.cat(floor_sole_ids(self.body)), betas[None].float().expand(k, -1),
                                  chain.poses[:k].float(), chain.transl[:k].float())   # (K, 2F, 3)
        transl = chain.transl.clone()
        transl[first:k, 1] -= v[first:k, :, 1].amin(-1).to(transl.dtype)
        return dataclasses.replace(chain, transl=transl)

    # ------------------------------------------------------------------ chained takes (chain.py)
    @single_threaded
    @torch.no_grad()
    def put_down(self, scene: Scene, grasp_pose: Tensor, grasp_transl: Tensor, seed: int,
                 name: str = "put down") -> Interaction:
        """Put-down mode (#18): the object is in the hand at ``scene.object``'s pose, held by the
        given first grasp keyframe (pose (55, 6), transl (3,): the previous take's last frame, kept
        exactly: no re-grasp); the hand carries it to ``scene.object.pinned_final``. Only the final
        grasp is made: the goal net at the pinned pose, its right fingers set to the carried grasp's
        and refined to the carried hand-to-object offsets (so the hand holds the object the same
        way), then one manipulation window. The approach is empty (grasp_frame 0). ``seed`` names
        the take (the goal net's latent is its mean: nothing is drawn)."""
        from .models.goalnet import object_bps
        from .optim.carry import place_carried_hand
        from .optim.grasp import current_offsets, refine_grasps
        self._check_scene(scene)
        if scene.object.pinned_final is None:
            raise InputError("a put-down take needs the spot to put the object down "
                             "(scene.object.pinned_final)")
        (obj_name, mesh, gobj), frame, (task, betas, t0_s, r0_s, t0_w, rot0_w) = self._scene_inputs(scene)
        fp = torch.tensor(scene.object.pinned_final, dtype=torch.float32)
        rot_f = axis_angle_to_matrix(fp[3:])
        obj_t, obj_r = frame.to_scene(fp[:3])[None], (frame.rot.T @ rot_f)[None]
        # the mean grasp (z = 0): its fingers and offsets are replaced by the carried grasp's anyway
        z = torch.zeros(1, self.goalnet.cfg.latent)
        raw, _ = self.goalnet.generate(betas[None], object_bps(gobj.bps_surface, obj_r), obj_t,
                                       matrix_to_rot6d(obj_r), task[None], z=z)
        # the carried grasp in the scene frame; its hand-to-object offsets, turned with the object
        first_pose, first_transl = grasp_pose.float()[None].clone(), grasp_transl.float()[None]
        j0 = self.body.rest_joints(betas[None])[:, 0]
        first_pose[:, 0] = matrix_to_rot6d(frame.rot.T @ rot6d_to_matrix(first_pose[:, 0]))
        first_transl_s = frame.to_scene(j0 + first_transl) - j0
        ids = self.goalnet.rhand_ids
        h = self.body.vertices_at(ids, betas[None], first_pose, first_transl_s)           # (1, 99, 3)
        surf0 = gobj.surface @ r0_s.T + t0_s
        off = current_offsets(h, surf0[None])                                               # (1, 99, 3)
        off = off @ r0_s @ obj_r[0].T                                # object frame -> at the final pose
        pose = raw.pose.clone()
        pose[:, RIGHT_FINGERS] = first_pose[:, RIGHT_FINGERS]
        ref = refine_grasps(self.body, betas[None], pose, raw.transl, off, gobj, obj_r, obj_t,
                            rhand99=ids, table=self._table_slab(scene, frame))
        # the refinement leaves the hand centimetres from the carried grasp: the arm is placed so
        # the wrist holds the object at the pinned pose exactly as it holds it now, with the same
        # fingers (the refinement moves them; stage 4 reads the object off the fingertips)
        held = ref.pose.clone()
        held[:, RIGHT_FINGERS] = first_pose[:, RIGHT_FINGERS]
        k_pose, k_transl, _, _ = place_carried_hand(self.body, betas, held[0], ref.transl[0], first_pose[0],
                                                    first_transl_s[0], (r0_s, t0_s), (obj_r[0], obj_t[0]),
                                                    arm_excess)
        end_pose, end_transl = self._to_world(k_pose[None], k_transl[None], betas, frame)
        gp = torch.stack([grasp_pose.float(), end_pose[0]])
        gt = torch.stack([grasp_transl.float(), end_transl[0]])
        weights = self.inbetweener.encode(gp[:1], gp[1:], gt[1:] - gt[:1], gt[:1], torch.zeros(1, 2))
        manipulation = Segment("manipulation", weights, WINDOW_S)
        manipulation.foot_plan = self._foot_plans([manipulation], betas, scene)[0]
        approach = Segment("approach", weights, 0.0)
        plan = VariantPlan(key="put-down", body=self.body.model_id(), seed=int(seed),
                           final_obj_pose=[float(x) for x in fp], goal_z=z.clone(), grasp_pose=gp,
                           grasp_transl=gt, durations=(0.0, WINDOW_S))
        inter = Interaction(
            name=name, task=scene.task, body=self.body, betas=betas, approach=approach,
            manipulation=manipulation, inbetweener=self.inbetweener, obj_mesh=mesh, obj_sdf=gobj.sdf,
            obj_rot0=rot0_w, obj_t0=t0_w, obj_name=obj_name, seed=int(seed),
            final_obj_pose=[float(x) for x in fp], plan=plan,
            meta={"grasp_pose": gp, "grasp_transl": gt, "mode": "put_down"})
        inter.contact_hold = plan_contact_hold(inter)
        return inter

    @single_threaded
    @torch.no_grad()
    def walk_to(self, scene: Scene, end_pose: Tensor, end_transl: Tensor, seed: int,
                arrive: tuple[Tensor, Tensor] | None = None) -> Segment:
        """Walk-away mode (#18): no object interaction; the approach's chain of windows from the
        scene's start (``human.start_pose``, e.g. the previous take's last frame) to ``end_pose``
        (55, 6) standing at ``end_transl`` (3,), along a path around the table. With ``arrive``
        (pose, transl), the INR walks into that pose and a settle (approach.py) takes up the end
        pose in place: the INR only knows how to stop in a plain stand. One Segment with its foot
        plan (rendered by chain.py; the object stays where it is)."""
        from .motion.approach import append_settle
        self._check_walk(scene)
        betas = torch.tensor(scene.human.betas, dtype=torch.float32)
        stop_pose, stop_transl = (end_pose, end_transl) if arrive is None else arrive
        chain = self.approach_chain(scene, int(seed), stop_pose.float(), stop_transl.float(), betas)
        if arrive is not None:
            chain = append_settle(chain, end_pose, end_transl)
        # the keys' fingers are the end pose's: the gait bank's last key is a corpus pose one
        # window before a grasp (the fingers opening to reach), and nothing is reached here
        fingers = [i for i, n in enumerate(JOINT_NAMES) if i > J["right_wrist"] and "eye" not in n
                   and n != "jaw"]
        last = len(chain.durations) - (0 if arrive is None else 1)
        chain.poses[1:last, fingers] = stop_pose.float()[fingers]
        clock = chain.phase
        weights = self.inbetweener.encode(chain.poses[:-1], chain.poses[1:],
                                          chain.transl[1:] - chain.transl[:-1], chain.transl[:-1], clock)
        k = len(chain.durations)
        seg = Segment("walk", mark_settle(weights, chain), chain.duration_s, None,
                      chain.bounds() if k > 1 else None)
        seg.foot_plan = self._foot_plans([seg], betas, scene)[0]
        return seg

    def _check_walk(self, scene: Scene) -> None:
        """Fields and the body's height (a walk has no object to reach)."""
        scene.validate()
        with torch.no_grad():
            h = float(self.body.height(torch.tensor([scene.human.betas], dtype=torch.float32))[0])
        limits.check_body_height(h, "scene.human.betas")

    @staticmethod
    def _table_slab(scene: Scene, frame: SceneFrame):
        """The scene's table top in the scene frame (the refinement keeps the body out of it)."""
        from .optim.grasp import TableSlab
        from .scene import TableSpec
        t = scene.table
        if not t.enabled:
            return None
        c = frame.to_scene(torch.tensor([t.centre[0], t.height, t.centre[1]], dtype=torch.float32))
        return TableSlab(c, frame.rot.clone(), (t.size[0] / 2, t.size[1] / 2), TableSpec.TOP_M, TableSpec.LEG_M)

    def start_transl(self, scene: Scene, betas: Tensor) -> Tensor:
        """(3,) root translation of the start human: feet on the floor at the start position."""
        j0 = self.body.rest_joints(betas[None])[0, 0]
        floor = float(self.body.floor_offset(betas[None])[0])
        sx, sz = scene.human.position
        return torch.tensor([sx - float(j0[0]), -floor, sz - float(j0[2])])

    @single_threaded
    @torch.no_grad()
    def realize(self, scene: Scene, variant: Variant, plan: VariantPlan, name: str | None = None,
                step: Callable[[float, str], None] | None = None,
                stages: dict[str, float] | None = None) -> Interaction:
        """A plan -> its Interaction: the hypernetwork (approach and manipulation), the foot plans
        and the contact hold. No sampling, no refinement: smooth, cheap functions of the plan."""
        stages, step = _stage_log(stages, step, "motion")
        t = time.perf_counter()
        (obj_name, mesh, gobj), frame, (task, betas, t0_s, r0_s, t0_w, rot0_w) = self._scene_inputs(scene)
        grasp_pose, grasp_transl = plan.grasp_pose.float(), plan.grasp_transl.float()
        chain = self.approach_chain(scene, int(variant.seed), grasp_pose[0], grasp_transl[0], betas)
        k = len(chain.durations)
        # one batch: the approach's K windows (start -> keys -> first grasp), then the manipulation
        th1 = torch.cat([chain.poses[:-1], grasp_pose[:1]])                        # (K+1, 55, 6)
        thT = torch.cat([chain.poses[1:], grasp_pose[1:]])
        t_1 = torch.cat([chain.transl[:-1], grasp_transl[:1]])                     # (K+1, 3)
        t_T = torch.cat([chain.transl[1:], grasp_transl[1:]])
        clock = None if chain.phase is None else torch.cat([chain.phase, torch.zeros(1, 2)])  # manipulation: none
        weights = self.inbetweener.encode(th1, thT, t_T - t_1, t_1, clock)
        # offhand: the INR to the handover keyframe (both hands hold), then the release's two keys
        # as settles, the right arm coming down (motion/handover.py)
        release = release_keyframes(self.body, betas, grasp_pose[1], grasp_transl[1], gobj,
                                    plan.final_obj_pose, self._let_go(scene, plan)) \
            if scene.task in HANDOVER_TASKS else None
        man_s = [float(plan.durations[1])] + ([] if release is None else list(RELEASE_S))
        durations = [chain.duration_s, sum(man_s)]
        bounds = chain.bounds() if k > 1 else None
        approach = Segment("approach", mark_settle(weights.select(list(range(k))), chain), durations[0], None,
                           bounds)
        man_w = weights.select([k])
        man_bounds = None
        if release is not None:
            man_w = with_settles(man_w, torch.stack([grasp_pose[1], release[0]]), release,
                                 grasp_transl[1:].expand(2, 3))
            man_bounds = torch.tensor([0.0, *np.cumsum(man_s)[:-1] / durations[1], 1.0], dtype=torch.float32)
        manipulation = Segment("manipulation", man_w, durations[1], bounds=man_bounds)
        approach.foot_plan, manipulation.foot_plan = self._foot_plans([approach, manipulation], betas, scene)
        holding = (gobj.sdf, rot0_w, t0_w) if self.way_in else None
        approach.arm_lift, manipulation.arm_lift = self._arm_lifts([approach, manipulation], betas, scene, holding)
        _add_time(stages, "inbetween_s", t)
        inter = Interaction(
            name=name or variant.name or f"variant {variant.seed}", task=scene.task, body=self.body,
            betas=betas, approach=approach, manipulation=manipulation,
            inbetweener=self.inbetweener, obj_mesh=mesh, obj_sdf=gobj.sdf, obj_rot0=rot0_w,
            obj_t0=t0_w, obj_name=obj_name, seed=int(variant.seed), latent=variant.latent,
            final_obj_pose=list(plan.final_obj_pose), plan=plan,
            meta={"grasp_pose": grasp_pose, "grasp_transl": grasp_transl, "approach": chain.info})
        # stage 4: the object follows the fingertips (in render); its contact hold, once
        step(0.6, "object motion")
        t = time.perf_counter()
        inter.contact_hold = plan_contact_hold(inter)
        if man_bounds is not None:   # the left hand holds it from the handover keyframe on
            inter.hands_over, inter.handover_tau = True, float(man_bounds[1])
            inter.contact_hold = hold_until(inter.contact_hold, inter.handover_tau)
        self._object_lift(inter, scene)
        _add_time(stages, "object_motion_s", t)
        return inter

    @staticmethod
    def _object_lift(inter: Interaction, scene: Scene, passes: int = 2) -> None:
        """The right wrist raised where the held object would sink into the table top
        (clearance.plan_object_lift), added to the manipulation's arm lift. The object follows the
        raised fingertips with the forearm's small turn, so a second pass lifts what is left."""
        from .motion.clearance import TableTop, add_lift, kept_at, plan_object_lift
        from .motion.footplant import N_SAMPLES
        top = TableTop.from_scene(scene)
        if top is None:
            return
        seg = inter.manipulation
        hull = _hull_points(inter.obj_mesh).to(inter.obj_t0)                  # (P, 3) object frame
        tau = torch.linspace(0, 1, N_SAMPLES, dtype=inter.obj_t0.dtype)
        for _ in range(passes):
            with torch.no_grad():
                _, _, rot, t = inter.manipulation_at(tau)
                if inter.contact_hold is not None:
                    t = t + sample_at(inter.contact_hold, tau)
            pts = torch.einsum("sij,pj->spi", rot, hull) + t[:, None]           # (S, P, 3)
            extra = plan_object_lift(pts, top, seg.duration_s, inter.handover_tau)
            if extra is None:
                return
            seg.arm_lift = add_lift(seg.arm_lift, extra)
            if inter.handover_tau is not None:
                seg.arm_lift = kept_at(seg.arm_lift, [inter.handover_tau], seg.duration_s)

    def _let_go(self, scene: Scene, plan: VariantPlan) -> Tensor:
        """(55, 6) the goal net's own final keyframe of a handover (its latent ``plan.goal_z[1]``
        at the plan's final object pose): the right arm as the corpus leaves it once the left hand
        holds the object, hanging (the handover keyframe's right arm carries the object instead).
        Only its local rotations are used, so the scene frame's root is left as it is."""
        from .models.goalnet import object_bps
        (_, _, gobj), frame, (task, betas, _, _, _, _) = self._scene_inputs(scene)
        fp = torch.tensor(plan.final_obj_pose, dtype=torch.float32)
        obj_r = (frame.rot.T @ axis_angle_to_matrix(fp[3:]))[None]
        raw, _ = self.goalnet.generate(betas[None], object_bps(gobj.bps_surface, obj_r), frame.to_scene(fp[:3])[None],
                                       matrix_to_rot6d(obj_r), task[None], z=plan.goal_z[1:2].float())
        return raw.pose[0]

    def _foot_plans(self, segments: list[Segment], betas: Tensor, scene: Scene | None = None) -> list:
        """Planted feet of each segment (footplant.py), from its INR sampled densely; with a
        ``scene`` that has a table, the hips kept back out of its edge (clearance.plan_hips_back)."""
        from .metrics import heel_marker_idx
        from .motion.clearance import TableTop, plan_hips_back
        from .motion.footplant import N_SAMPLES, apply_plan, plan_feet, with_back
        from .optim.grasp import floor_sole_ids, hip_ids
        joints = self.body.rest_joints(betas[None])[0]
        scale = float(self.body.height(betas[None])[0]) / 1.7
        heels = self.body.shaped_vertices(betas[None], self.body.marker_ids[heel_marker_idx()])[0]   # (2, 3)
        left, right = floor_sole_ids(self.body)
        soles = torch.stack([self.body.shaped_vertices(betas[None], ids)[0] for ids in (left, right)])  # (2, F, 3)
        out = []
        top = TableTop.from_scene(scene) if scene is not None else None
        for seg in segments:
            pose, transl = query_chain(self.inbetweener, seg.weights, seg.bounds, torch.linspace(0, 1, N_SAMPLES))
            plan = plan_feet(pose, transl, joints, seg.duration_s, scale, heels, soles)
            # the hips back out of a table's edge; the feet stay, so a thigh point at the top's
            # height moves back by only a share of the pelvis's move: solved a few times over
            back = None
            for _ in range(HIPS_BACK_PASSES):
                if top is None:
                    break
                p2, t2 = apply_plan(plan, torch.linspace(0, 1, N_SAMPLES), pose, transl)
                near = torch.nonzero(top.near(t2 + joints[0], HIPS_NEAR_M))[:, 0]   # samples by the table
                if len(near) == 0:
                    break
                pts = torch.full((N_SAMPLES, len(hip_ids(self.body)), 3), 1e3)          # far: never in it
                pts[near] = self.body.vertices_at(hip_ids(self.body), betas[None].float().expand(len(near), -1),
                                                  p2[near].float(), t2[near].float())   # (S, P, 3)
                more = plan_hips_back(pts, t2 + joints[0], top, seg.duration_s)
                if more is None:
                    break
                back = more if back is None else back + more
                plan = with_back(plan, pose, transl, joints, back, heels, soles)
            out.append(plan)
        return out

    def _arm_lifts(self, segments: list[Segment], betas: Tensor, scene: Scene, holding=None) -> list:
        """The hands' lift over the table top of each segment (clearance.py), from its INR sampled
        densely with its feet planted (None where no hand goes into the top, or no table). The
        hands that reach over the table: the right one, and in the offhand task's manipulation the
        left one too (it takes the object). ``holding``: the object to be grasped (its SDF, world
        rotation (3, 3) and translation (3,)): the approach's right hand is also kept out of it on
        its way into the grasp (:meth:`_way_in`), planned on the same samples."""
        from .motion.clearance import TableTop, kept_at, plan_lift
        from .motion.footplant import N_SAMPLES, apply_plan
        top = TableTop.from_scene(scene)
        if top is None and holding is None:
            return [None] * len(segments)
        joints = self.body.rest_joints(betas[None])[0]
        tau = torch.linspace(0, 1, N_SAMPLES)
        out: list = []
        for seg in segments:
            obj = holding if seg.name == "approach" else None
            if top is None and obj is None:
                out.append(None)
                continue
            pose, transl = query_chain(self.inbetweener, seg.weights, seg.bounds, tau)
            if seg.foot_plan is not None:
                pose, transl = apply_plan(seg.foot_plan, tau, pose, transl)
            lift = None
            if top is not None:
                sides = (0, 1) if scene.task == "offhand" and seg.name == "manipulation" else (0,)
                # a handover: the right hand lets go after the handover keyframe (it comes down by
                # the body, out of the top, not onto it), and that keyframe stays exact
                handover = float(seg.bounds[1]) if seg.name == "manipulation" and seg.bounds is not None else None
                lift = plan_lift(pose, transl, joints, top, seg.duration_s, sides, let_go=handover)
                if handover is not None:
                    lift = kept_at(lift, [handover], seg.duration_s)
            if obj is not None:
                lift = self._way_in(lift, tau, pose, transl, joints, top, seg.duration_s, *obj)
            out.append(lift)
        return out

    @staticmethod
    def _way_in(lift, tau: Tensor, pose: Tensor, transl: Tensor, joints: Tensor, top, duration_s: float,
                sdf, obj_rot: Tensor, obj_t: Tensor):
        """``lift`` (or None) of an approach sampled at ``tau`` (pose (S, 55, 6), transl (S, 3),
        feet planted) with the right hand kept out of the object on its way into the grasp
        (motion/way_in.py), planned on the approach as rendered (with the table lift); then the
        table lift once more, on the hand as moved (a wrist moved out over a hammer lying on the
        top turns the fingers 1-2 cm into it)."""
        from .motion.clearance import add_lift, apply_lift, plan_lift
        from .motion.way_in import add_back, plan_way_in
        j = joints.to(pose.dtype)
        lifted = pose if lift is None else apply_lift(lift, tau, pose, transl, j)
        back = plan_way_in(rot6d_to_matrix(lifted), transl, j, sdf, obj_rot, obj_t, duration_s)
        if back is None:
            return lift
        lift = add_back(lift, back)
        if top is not None:
            more = plan_lift(apply_lift(lift, tau, pose, transl, j), transl, joints, top, duration_s, (0,))
            if more is not None:
                lift = add_lift(lift, more.lift[:, 0])
        return lift

    def _to_world(self, pose: Tensor, transl: Tensor, betas: Tensor, frame: SceneFrame
                  ) -> tuple[Tensor, Tensor]:
        """Scene-frame body params -> world. pose (B,55,6), transl (B,3), betas (10,) of every row."""
        j0 = self.body.rest_joints(betas[None])[:, 0]                            # (1, 3)
        root = frame.rot @ rot6d_to_matrix(pose[:, 0])
        pose = pose.clone()
        pose[:, 0] = matrix_to_rot6d(root)
        pelvis_world = frame.to_world(j0 + transl)
        return pose, pelvis_world - j0

    # ------------------------------------------------------------------ both at once
    def generate(self, scene: Scene, k_variants: int = 1, seed: int = 0,
                 progress: Progress | None = None, cancel: threading.Event | None = None,
                 temperature: float | None = None) -> list[Interaction]:
        """k sampled variants of ``scene``, generated. ``temperature``: the goal net's latent scale
        of each (None: ``limits.GRASP_TEMPERATURE``; 0: every variant takes the mean grasp)."""
        specs = self.sample_variants(scene, k_variants, seed, temperature)
        return self.generate_variants(scene, specs, progress, cancel,
                                      [f"variant {i + 1}" for i in range(len(specs))])

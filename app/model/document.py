"""The headless document: everything the studio edits, with undo/redo and change signals.

Views never change state directly: they call the methods below, which push ``QUndoCommand``s
(``app.model.commands``); the commands call ``_apply`` which updates the state and emits signals.
Qt-core only (QObject, QUndoStack, QTimer): the whole model runs and is tested without a window.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import sys
import uuid
from collections import OrderedDict
from dataclasses import asdict
from typing import Any

import numpy as np
from PySide6.QtCore import QElapsedTimer, QObject, Qt, QTimer, Signal
from PySide6.QtGui import QUndoStack

from toho_core import limits
from toho_core.data.sequence import TASKS
from toho_core.errors import InputError
from toho_core.scene import Scene

from . import assets
from .commands import DocCommand
from toho_core.motion.timing import TimingCurve
from .variant import PALETTE, Variant, VariantRuntime

DEFAULT_FRAMES = 120
DEFAULT_FPS = 30.0
MAX_FRAMES = limits.MAX_FRAMES   # the core's limits (README "Limits")
_token_counter = itertools.count(1)


def new_drag_token() -> int:
    """A token that groups the commands of one drag into a single undo step."""
    return next(_token_counter)


def _rot_from_axis_angle(aa) -> np.ndarray:
    aa = np.asarray(aa, dtype=np.float64)
    th = float(np.linalg.norm(aa))
    if th < 1e-12:
        return np.eye(3)
    k = aa / th
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * kx + (1 - math.cos(th)) * kx @ kx


class MotionCache:
    """LRU of Interactions by motion key (scene + variant spec), so undo brings motions back."""

    def __init__(self, size: int = 48) -> None:
        self.size = size
        self._d: OrderedDict[str, Any] = OrderedDict()

    def get(self, key: str) -> Any:
        if key in self._d:
            self._d.move_to_end(key)
            return self._d[key]
        return None

    def put(self, key: str, value: Any) -> None:
        self._d[key] = value
        self._d.move_to_end(key)
        while len(self._d) > self.size:
            self._d.popitem(last=False)

    def clear(self) -> None:
        self._d.clear()


class Document(QObject):
    """Scene, variants, timing curve, frames/fps, current frame and playback of one studio file."""

    sceneChanged = Signal(str)            # part: task | object | table | human | all
    variantsChanged = Signal()            # list, names, status, chosen
    variantStateChanged = Signal(str)     # uid: runtime state / progress
    takeChanged = Signal(str)             # uid: its take must be re-read
    currentVariantChanged = Signal(str)   # uid or ""
    timingChanged = Signal()
    framesChanged = Signal()              # n_frames or fps
    currentFrameChanged = Signal(int)
    playingChanged = Signal(bool)
    loopChanged = Signal(bool)
    pathChanged = Signal(str)
    bodyChanged = Signal()
    analysisChanged = Signal(str)         # uid: contact/figures of its take arrived
    liveEnded = Signal()
    message = Signal(str)                 # short status-bar text
    changed = Signal()                    # the revision moved: an edit, undo/redo, a load, a new plan

    def __init__(self, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.undo_stack = QUndoStack(self)
        self.undo_stack.setUndoLimit(500)
        self.scene = Scene()
        self.variants: list[Variant] = []
        self.runtime: dict[str, VariantRuntime] = {}
        self.chosen_uid: str | None = None
        self.current_uid: str | None = None
        self.timing = TimingCurve.preset("uniform")
        self.n_frames = DEFAULT_FRAMES
        self.fps = DEFAULT_FPS
        self.frame = 0
        self.playing = False
        self.loop = True
        self.path: str | None = None
        self.sample_seed = 0          # base seed of the next "Sample k"
        self.body: Any = None         # BodyModel used for display (set by the app)
        self._body_id = ""
        self.cache = MotionCache()
        self.revision = 0             # bumps on every state change (autosave watches it)
        self.saved_fingerprints: dict[str, dict] = {}
        self.live = False             # a live edit (drag) is running
        self.undo_stack.indexChanged.connect(self._bump)
        self._timer = QTimer(self)
        self._timer.setTimerType(Qt.TimerType.PreciseTimer)
        self._timer.timeout.connect(self._tick)
        self._clock = QElapsedTimer()
        self._play_start_frame = 0

    # ------------------------------------------------------------------ helpers
    def _bump(self, *_: Any) -> None:
        self.revision += 1
        self.changed.emit()

    def _push(self, key: str, after: Any, text: str, token: int | None = None) -> None:
        if key in ("object", "table", "human"):  # the core's field checks (limits.py), before the
            Scene.from_dict({key: after})        # edit enters the undo stack (InputError otherwise)
        before = self._snapshot(key)
        if before == after:
            return
        self.undo_stack.push(DocCommand(self, key, before, after, text, token))

    def variant(self, uid: str | None) -> Variant | None:
        for v in self.variants:
            if v.uid == uid:
                return v
        return None

    def rt(self, uid: str) -> VariantRuntime:
        if uid not in self.runtime:
            self.runtime[uid] = VariantRuntime()
        return self.runtime[uid]

    def visible_variants(self) -> list[Variant]:
        """Variants not discarded, in order."""
        return [v for v in self.variants if v.status != "discarded"]

    def object_mesh(self):
        o = self.scene.object
        return assets.object_mesh(o.source, o.seed, o.units)

    # ------------------------------------------------------------------ snapshots and apply
    def _snapshot(self, key: str) -> Any:
        s = self.scene
        if key == "task":
            return s.task
        if key == "object":
            return asdict(s.object)
        if key == "table":
            return asdict(s.table)
        if key == "human":
            return asdict(s.human)
        if key == "variants":
            return ([v.to_dict() for v in self.variants], self.chosen_uid)
        if key == "timing":
            return self.timing.to_dict()
        if key == "frames":
            return (int(self.n_frames), float(self.fps))
        if key == "scene":
            return s.to_dict()
        raise KeyError(key)

    def _apply(self, key: str, value: Any) -> None:
        """Set one part of the state (called by commands only) and emit its signal."""
        value = copy.deepcopy(value)
        if key == "task":
            self.scene.task = value
            self._scene_edited("task")
        elif key == "object":
            self.scene.object = Scene.from_dict({"object": value}).object
            self._scene_edited("object")
        elif key == "table":
            self.scene.table = Scene.from_dict({"table": value}).table
            self._scene_edited("table")
        elif key == "human":
            self.scene.human = Scene.from_dict({"human": value}).human
            self._scene_edited("human")
        elif key == "scene":
            self.scene = Scene.from_dict(value)
            self._scene_edited("all")
        elif key == "variants":
            dicts, chosen = value
            self.variants = [Variant.from_dict(d) for d in dicts]
            self.chosen_uid = chosen if self.variant(chosen) else None
            for uid in list(self.runtime):
                if self.variant(uid) is None:
                    del self.runtime[uid]
            if self.current_uid is None or self.variant(self.current_uid) is None \
                    or self.variant(self.current_uid).status == "discarded":
                vis = self.visible_variants()
                self._set_current(vis[0].uid if vis else None)
            self._refresh_runtime()
            self.variantsChanged.emit()
        elif key == "timing":
            self.timing = TimingCurve.from_dict(value)
            self.timingChanged.emit()
            self._takes_changed()
        elif key == "frames":
            old_n = self.n_frames
            self.n_frames, self.fps = int(value[0]), float(value[1])
            if self.playing:
                self._restart_clock()
            self.framesChanged.emit()
            self._takes_changed()
            if old_n != self.n_frames:
                f = round(self.frame * (self.n_frames - 1) / max(old_n - 1, 1))
                self.set_frame(f)
        else:
            raise KeyError(key)

    def _scene_edited(self, part: str) -> None:
        self._refresh_runtime()
        self.sceneChanged.emit(part)

    # ------------------------------------------------------------------ scene edits
    def set_task(self, task: str) -> None:
        if task not in TASKS:
            raise InputError(f"unknown task '{task}'; pick one of {', '.join(TASKS)}")
        self._push("task", task, f"Task: {task}")

    def set_object_source(self, source: str, seed: int = 0, units: str = "m") -> None:
        """Use a library object or a mesh file (read in ``units``); loads it first so a bad file
        never enters the doc."""
        mesh = assets.object_mesh(source, seed, units)  # raises InputError with the reason
        o = asdict(self.scene.object)
        o.update(source=source, seed=int(seed), pinned_final=None,
                 units=units if assets.is_mesh_path(source) else "m")
        rot = _rot_from_axis_angle(o["rotation"])
        x, _, z = o["position"]
        o["position"] = (x, self.surface_height(x, z) - assets.bottom_offset(mesh, rot), z)
        name = source if not assets.is_mesh_path(source) else source.rsplit("/", 1)[-1]
        self._push("object", o, f"Object: {name}")

    def set_object_pose(self, position=None, rotation=None, token: int | None = None) -> None:
        o = asdict(self.scene.object)
        if position is not None:
            o["position"] = tuple(float(v) for v in position)
        if rotation is not None:
            o["rotation"] = tuple(float(v) for v in rotation)
        self._check_finite(list(o["position"]) + list(o["rotation"]), "object pose")
        self._push("object", o, "Move object" if rotation is None else "Place object", token)

    def surface_height(self, x: float, z: float) -> float:
        """Height of what lies under (x, z): the table top inside its footprint, else the floor."""
        t = self.scene.table
        if t.enabled and abs(x - t.centre[0]) <= t.size[0] / 2 and abs(z - t.centre[1]) <= t.size[1] / 2:
            return float(t.height)
        return 0.0

    def move_object_on_surface(self, x: float, z: float, token: int | None = None) -> None:
        """Slide the object to (x, z), resting it on the table or floor below."""
        o = self.scene.object
        rot = _rot_from_axis_angle(o.rotation)
        y = self.surface_height(x, z) - assets.bottom_offset(self.object_mesh(), rot)
        self.set_object_pose(position=(x, y, z), token=token)

    def rotate_object_yaw(self, yaw: float, token: int | None = None) -> None:
        """Set the object's rotation to ``yaw`` rad about +Y (keeps it resting on its surface)."""
        x, _, z = self.scene.object.position
        rot = (0.0, float(yaw), 0.0)
        y = self.surface_height(x, z) - assets.bottom_offset(self.object_mesh(), _rot_from_axis_angle(rot))
        self.set_object_pose(position=(x, y, z), rotation=rot, token=token)

    def set_table(self, token: int | None = None, **fields: Any) -> None:
        t = asdict(self.scene.table)
        unknown = set(fields) - set(t)
        if unknown:
            raise KeyError(f"unknown table fields {unknown}")
        t.update(fields)
        self._push("table", t, "Edit table", token)

    def set_human(self, position=None, heading: float | None = None, betas=None,
                  token: int | None = None, text: str = "Edit start pose") -> None:
        h = asdict(self.scene.human)
        if position is not None:
            h["position"] = (float(position[0]), float(position[1]))
        if heading is not None:
            h["heading"] = float(math.remainder(float(heading), 2 * math.pi))
        if betas is not None:
            if len(betas) != 10:
                raise InputError(f"betas need 10 values, got {len(betas)}")
            h["betas"] = tuple(float(b) for b in betas)
        self._check_finite(list(h["position"]) + [h["heading"]] + list(h["betas"]), "start pose")
        self._push("human", h, text, token)

    def set_beta(self, i: int, value: float, token: int | None = None) -> None:
        b = list(self.scene.human.betas)
        b[i] = float(value)
        self.set_human(betas=b, token=token, text=f"Body shape β{i + 1}")

    def set_scene(self, scene: Scene, text: str = "Replace scene") -> None:
        scene.validate()
        self._push("scene", scene.to_dict(), text)

    @staticmethod
    def _check_finite(vals, what: str) -> None:
        if not all(math.isfinite(v) for v in vals):
            raise InputError(f"the {what} must be finite numbers")

    # ------------------------------------------------------------------ variants
    def _variant_state(self) -> tuple[list[dict], str | None]:
        return ([v.to_dict() for v in self.variants], self.chosen_uid)

    def _push_variants(self, variants: list[Variant], chosen: str | None, text: str,
                       token: int | None = None) -> None:
        self._push("variants", ([v.to_dict() for v in variants], chosen), text, token)

    def _next_colour(self, taken: list[Variant]) -> str:
        used = {v.colour for v in taken}
        for c in PALETTE:
            if c not in used:
                return c
        return PALETTE[len(taken) % len(PALETTE)]

    def _next_name(self, taken: list[Variant]) -> str:
        names = {v.name for v in taken}
        for i in itertools.count(1):
            if f"Variant {i}" not in names:
                return f"Variant {i}"
        raise AssertionError

    def add_variants(self, specs: list[Variant], text: str | None = None) -> list[str]:
        """Add sampled ``Variant``s (one undo step), each with a new id, name and colour. Returns their uids."""
        vs = [copy.deepcopy(v) for v in self.variants]
        uids = []
        for spec in specs:
            final = None if spec.final_obj_pose is None else [float(x) for x in spec.final_obj_pose]
            v = Variant(uid=uuid.uuid4().hex[:10], name=self._next_name(vs), colour=self._next_colour(vs),
                        seed=int(spec.seed), latent=None if spec.latent is None else list(spec.latent),
                        final_obj_pose=final, pinned=bool(spec.pinned), plan=spec.plan)
            vs.append(v)
            uids.append(v.uid)
            if final is not None and not v.pinned:
                self.rt(v.uid).extra.update(decoded_for=self._scene_json(), decoded_pose=list(final))
        self._push_variants(vs, self.chosen_uid, text or f"Sample {len(specs)} variants")
        if uids and (self.current_uid is None or self.variant(self.current_uid) is None):
            self._set_current(uids[0])
        return uids

    def _edit_variant(self, uid: str, text: str, token: int | None = None, **fields: Any) -> None:
        vs = [copy.deepcopy(v) for v in self.variants]
        for v in vs:
            if v.uid == uid:
                for k, val in fields.items():
                    setattr(v, k, val)
                break
        else:
            raise KeyError(f"no variant {uid}")
        chosen = self.chosen_uid
        if fields.get("status") == "discarded" and chosen == uid:
            chosen = None
        self._push_variants(vs, chosen, text, token)

    def rename_variant(self, uid: str, name: str) -> None:
        name = name.strip()
        if not name:
            raise InputError("a variant needs a name")
        self._edit_variant(uid, f"Rename to '{name}'", name=name)

    def keep_variant(self, uid: str, keep: bool = True) -> None:
        v = self.variant(uid)
        self._edit_variant(uid, f"{'Keep' if keep else 'Unkeep'} {v.name}",
                           status="kept" if keep else "candidate")

    def discard_variant(self, uid: str) -> None:
        self._edit_variant(uid, f"Discard {self.variant(uid).name}", status="discarded")

    def restore_variant(self, uid: str) -> None:
        self._edit_variant(uid, f"Restore {self.variant(uid).name}", status="candidate")

    def reroll_variant(self, uid: str, spec: Variant) -> None:
        """Replace a variant's seed/latent/final pose with a freshly sampled one (its plan goes)."""
        self._edit_variant(uid, f"Re-roll {self.variant(uid).name}", seed=int(spec.seed),
                           latent=None if spec.latent is None else list(spec.latent),
                           final_obj_pose=None if spec.final_obj_pose is None else list(spec.final_obj_pose),
                           pinned=False, plan=None)

    def pin_final_pose(self, uid: str | None, pose, token: int | None = None) -> str:
        """Pin a final object pose by hand: on ``uid``, or on a new pinned variant. Returns the uid."""
        pose = [float(x) for x in pose]
        if len(pose) != 6:
            raise InputError("a final object pose needs 6 numbers: x y z rx ry rz")
        self._check_finite(pose, "final object pose")
        if uid is None:
            vs = [copy.deepcopy(v) for v in self.variants]
            seed = self.sample_seed + 10_000 + len(vs)
            v = Variant(uid=uuid.uuid4().hex[:10], name=self._next_name(vs) + " (pinned)",
                        colour=self._next_colour(vs), seed=seed, latent=None, final_obj_pose=pose,
                        pinned=True)
            vs.append(v)
            self._push_variants(vs, self.chosen_uid, "Pin a final object pose", token)
            self._set_current(v.uid)
            return v.uid
        self._edit_variant(uid, "Pin final pose", token=token, final_obj_pose=pose, pinned=True,
                           latent=None, plan=None)
        return uid

    def set_chosen(self, uid: str | None) -> None:
        if uid is not None and self.variant(uid) is None:
            raise KeyError(uid)
        name = self.variant(uid).name if uid else "none"
        vs = [copy.deepcopy(v) for v in self.variants]
        if uid:
            for v in vs:
                if v.uid == uid and v.status == "discarded":
                    v.status = "kept"
        self._push_variants(vs, uid, f"Choose {name} as the take")

    def remove_discarded(self) -> None:
        vs = [copy.deepcopy(v) for v in self.variants if v.status != "discarded"]
        self._push_variants(vs, self.chosen_uid, "Remove discarded variants")

    def clear_variants(self) -> None:
        self._push_variants([], None, "Clear variants")

    def set_current(self, uid: str | None) -> None:
        """Which variant the main viewport, timeline and timing editor show (view state)."""
        self._set_current(uid)

    def _set_current(self, uid: str | None) -> None:
        if uid == self.current_uid:
            return
        self.current_uid = uid
        self.currentVariantChanged.emit(uid or "")

    # ------------------------------------------------------------------ motions (derived state)
    def motion_key(self, v: Variant) -> str:
        """What a variant's motion depends on: the scene and its spec (and the body)."""
        body_id = self._body_id
        return json.dumps({"scene": self.scene.to_dict(), "spec": v.spec_dict(), "body": body_id},
                          sort_keys=True)

    def _refresh_runtime(self) -> None:
        for v in self.variants:
            rt = self.rt(v.uid)
            want = self.motion_key(v)
            if rt.key == want and rt.interaction is not None:
                continue
            hit = self.cache.get(want)
            before = rt.state
            if hit is not None:
                self._attach(v.uid, want, hit)
                continue
            if rt.state in ("queued", "generating") and rt.extra.get("job_key") == want:
                continue
            had = rt.interaction is not None
            rt.interaction, rt.take, rt.take_key, rt.metrics, rt.key = None, None, None, None, None
            rt.state = "outdated" if had or before in ("outdated", "ready") else \
                ("empty" if before not in ("failed",) else "failed")
            rt.progress = 0.0
            if before != rt.state or had:
                self.variantStateChanged.emit(v.uid)
                self.takeChanged.emit(v.uid)

    def _attach(self, uid: str, key: str, interaction: Any) -> None:
        rt = self.rt(uid)
        rt.interaction, rt.key, rt.state, rt.progress, rt.error = interaction, key, "ready", 1.0, ""
        rt.extra.pop("plan_error", None)
        v = self.variant(uid)
        plan = getattr(interaction, "plan", None)
        if v is not None and plan is not None and plan.fits(self.scene, v):
            if v.plan is not plan:
                v.plan = plan   # derived, not an edit: what a save writes, so a reopen shows this motion
                self._bump()    # ...and what an autosave should keep
        rt.take, rt.take_key, rt.metrics = None, None, None
        self.variantStateChanged.emit(uid)
        self.takeChanged.emit(uid)

    def final_pose(self, uid: str) -> list[float] | None:
        """The variant's final object pose in the current scene (pinned, or its latent decoded)."""
        v = self.variant(uid)
        if v is None:
            return None
        if v.pinned or v.latent is None:
            return v.final_obj_pose
        rt = self.rt(uid)
        if rt.extra.get("decoded_for") == self._scene_json():
            return rt.extra["decoded_pose"]
        if rt.interaction is not None and rt.key == self.motion_key(v):
            fp = getattr(rt.interaction, "final_obj_pose", None)
            if fp is not None:
                return [float(x) for x in fp]
        return v.final_obj_pose

    def set_decoded_pose(self, uid: str, pose: list[float]) -> None:
        """Where the variant's latent puts the object in the current scene (from the sampler)."""
        rt = self.rt(uid)
        rt.extra["decoded_for"] = self._scene_json()
        rt.extra["decoded_pose"] = [float(x) for x in pose]
        self.variantStateChanged.emit(uid)

    def _scene_json(self) -> str:
        return json.dumps(self.scene.to_dict(), sort_keys=True)

    def needs_generation(self) -> list[str]:
        """uids of visible variants with no up-to-date motion and no job running (a variant whose
        saved plan could not be read waits for the user: regenerating it would replace the take
        that was approved)."""
        return [v.uid for v in self.visible_variants()
                if self.rt(v.uid).state in ("empty", "outdated", "failed")
                and "plan_error" not in self.rt(v.uid).extra]

    def job_variant(self, v: Variant) -> Variant:
        """What to hand the pipeline for ``v``: a copy that keeps its plan only when the plan was
        made for the current scene and variant (else it is regenerated). A plan made with another
        body raises PlanError (the user must load that body or regenerate on purpose)."""
        out = copy.deepcopy(v)
        if out.plan is not None:
            if not out.plan.fits(self.scene, out):
                out.plan = None
            elif self._body_id and out.plan.body != self._body_id:
                out.plan.check(out.plan.key, self._body_id, out.seed, f"variant '{v.name}'")
        return out

    def set_plan_error(self, uid: str, message: str) -> None:
        """The variant's saved plan is unusable: it shows as failed with ``message`` until the user
        regenerates it (``clear_plan_error``)."""
        rt = self.rt(uid)
        rt.extra["plan_error"] = message
        rt.state, rt.error = "failed", message
        self.variantStateChanged.emit(uid)

    def clear_plan_error(self, uid: str) -> None:
        """Regenerate from the seed on purpose: drop the unusable plan and its error."""
        rt = self.rt(uid)
        rt.extra.pop("plan_error", None)
        v = self.variant(uid)
        if v is not None:
            v.plan = None

    def set_job_state(self, uid: str, key: str, state: str, progress: float = 0.0,
                      stage: str = "", error: str = "") -> None:
        """A worker reports on the job for ``uid`` at motion ``key`` (ignored if outdated)."""
        v = self.variant(uid)
        if v is None or self.motion_key(v) != key:
            return
        rt = self.rt(uid)
        rt.state, rt.progress, rt.stage, rt.error = state, float(progress), stage, error
        rt.extra["job_key"] = key
        self.variantStateChanged.emit(uid)

    def store_motion(self, uid: str, key: str, interaction: Any) -> None:
        """A finished job: cache the Interaction and attach it if the variant still wants it."""
        self.cache.put(key, interaction)
        v = self.variant(uid)
        if v is not None and self.motion_key(v) == key:
            self._attach(uid, key, interaction)
        else:
            for w in self.variants:  # another variant (e.g. after undo) may want it
                if self.motion_key(w) == key:
                    self._attach(w.uid, key, interaction)

    def _takes_changed(self) -> None:
        for v in self.variants:
            rt = self.rt(v.uid)
            if rt.interaction is not None:
                self.takeChanged.emit(v.uid)

    def take_key(self) -> tuple:
        return (json.dumps(self.timing.to_dict(), sort_keys=True), self.n_frames, self.fps)

    def take(self, uid: str | None = None, full: bool = False) -> Any:
        """The variant's Take at the current timing/frames/fps (rendered lazily, no network run).

        The displayed take skips the hand-contact pass (the costly part of a render) so re-timing
        stays interactive; contact and figures arrive from the analysis worker (``set_analysis``).
        ``full=True`` computes the contact here and now (tools, tests).
        """
        uid = uid or self.current_uid
        if uid is None:
            return None
        rt = self.runtime.get(uid)
        if rt is None or rt.interaction is None:
            return None
        key = self.take_key()
        inter = rt.interaction
        if rt.take is None or rt.take_key != key:
            take = inter.render(n_frames=self.n_frames, timing=self.timing, fps=self.fps, with_contact=False)
            v = self.variant(uid)
            if v is not None:
                take.name = v.name
            rt.take, rt.take_key = take, key
        if full and rt.take.contact is None:
            t = inter.render(n_frames=self.n_frames, timing=self.timing, fps=self.fps)
            self.set_analysis(uid, key, t.contact, t.penetration, None)
        return rt.take

    def analysis_pending(self, uid: str) -> bool:
        """True if the variant's current take still lacks its contact/figures."""
        rt = self.runtime.get(uid)
        return bool(rt is not None and rt.interaction is not None
                    and (rt.metrics is None or rt.metrics_key != self.take_key()))

    def set_analysis(self, uid: str, key: tuple, contact: Any, penetration: Any, metrics: dict | None) -> None:
        """Contact flags, penetration and figures of the take at ``key`` (ignored if outdated)."""
        rt = self.runtime.get(uid)
        if rt is None or rt.take is None or rt.take_key != key:
            return
        if contact is not None:
            rt.take.contact, rt.take.penetration = contact, penetration
        if metrics is not None:
            rt.metrics, rt.metrics_key = dict(metrics), key
        self.analysisChanged.emit(uid)

    def metrics(self, uid: str, wait: bool = False) -> dict | None:
        """contact_ratio, penetration_mean_m, penetration_max_m, skating_ratio of the current take;
        None while the analysis worker has not delivered them (``wait=True`` computes them now)."""
        rt = self.runtime.get(uid)
        if rt is None or rt.interaction is None:
            return None
        if rt.metrics is not None and rt.metrics_key == self.take_key():
            return rt.metrics
        if not wait:
            return None
        take = self.take(uid, full=True)
        rt.metrics, rt.metrics_key = dict(rt.interaction.metrics(take)), rt.take_key
        return rt.metrics

    def begin_live(self) -> None:
        """A continuous edit starts (e.g. a timing-point drag): analysis waits until it ends."""
        self.live = True

    def end_live(self) -> None:
        if self.live:
            self.live = False
            self.liveEnded.emit()

    def set_body(self, body: Any) -> None:
        self.body = body
        # model_id() hashes the body's arrays (~20 ms): once per body, not per motion key
        self._body_id = body.model_id() if body is not None and hasattr(body, "model_id") else ""
        self._refresh_runtime()
        self.bodyChanged.emit()

    # ------------------------------------------------------------------ timing and frames
    def begin_drag(self) -> int:
        return new_drag_token()

    def set_timing(self, curve: TimingCurve, text: str = "Edit timing", token: int | None = None) -> None:
        self._push("timing", curve.to_dict(), text, token)

    def apply_preset(self, name: str) -> None:
        self.set_timing(TimingCurve.preset(name), f"Timing preset: {name}")

    def _curve_copy(self) -> TimingCurve:
        return TimingCurve.from_dict(self.timing.to_dict())

    def move_timing_point(self, i: int, u: float, tau: float, token: int | None = None) -> None:
        c = self._curve_copy()
        c.move_point(i, float(u), float(tau))
        self.set_timing(c, "Drag timing point", token)

    def add_timing_point(self, u: float, tau: float | None = None) -> int:
        c = self._curve_copy()
        i = c.add_point(float(u), None if tau is None else float(tau))
        self.set_timing(c, "Add timing point")
        return int(i) if i is not None else -1

    def remove_timing_point(self, i: int) -> None:
        c = self._curve_copy()
        c.remove_point(i)
        self.set_timing(c, "Remove timing point")

    def set_frames(self, n_frames: int | None = None, fps: float | None = None) -> None:
        n = int(self.n_frames if n_frames is None else n_frames)
        f = float(self.fps if fps is None else fps)
        n = limits.check_frames(n, "frame count")
        f = limits.check_fps(f)
        self._push("frames", (n, f), f"Frames: {n} at {f:g} fps")

    # ------------------------------------------------------------------ current frame, playback
    def set_frame(self, i: int) -> None:
        i = int(min(max(i, 0), self.n_frames - 1))
        if i != self.frame:
            self.frame = i
            self.currentFrameChanged.emit(i)
        if self.playing:
            self._restart_clock()

    def step(self, delta: int) -> None:
        n = self.n_frames
        f = self.frame + delta
        self.set_frame(f % n if self.loop else f)

    def set_loop(self, loop: bool) -> None:
        if loop != self.loop:
            self.loop = bool(loop)
            self.loopChanged.emit(self.loop)

    def play(self) -> None:
        if self.playing:
            return
        if self.frame >= self.n_frames - 1 and not self.loop:
            self.set_frame(0)
        self.playing = True
        self._restart_clock()
        self._timer.start(max(1, int(1000 / self.fps / 2)))
        self.playingChanged.emit(True)

    def pause(self) -> None:
        if not self.playing:
            return
        self.playing = False
        self._timer.stop()
        self.playingChanged.emit(False)

    def toggle_play(self) -> None:
        self.pause() if self.playing else self.play()

    def _restart_clock(self) -> None:
        self._play_start_frame = self.frame
        self._clock.restart()

    def _tick(self) -> None:
        """Advance by wall-clock time (frames are dropped if drawing is slower than fps)."""
        target = self._play_start_frame + int(self._clock.elapsed() * self.fps / 1000.0)
        n = self.n_frames
        if target >= n:
            if self.loop:
                target %= n
                self._play_start_frame = target
                self._clock.restart()
            else:
                target = n - 1
                if target != self.frame:
                    self.frame = target
                    self.currentFrameChanged.emit(target)
                self.pause()
                return
        if target != self.frame:
            self.frame = target
            self.currentFrameChanged.emit(target)

    # ------------------------------------------------------------------ whole-document state
    def reset(self, scene: Scene | None = None) -> None:
        """A fresh document (not undoable: clears the undo stack)."""
        self.load_state({"scene": (scene or Scene()).to_dict(), "variants": [], "chosen": None,
                         "timing": TimingCurve.preset("uniform").to_dict(),
                         "n_frames": DEFAULT_FRAMES, "fps": DEFAULT_FPS}, path=None)

    def load_state(self, state: dict, path: str | None) -> None:
        """Replace everything from a parsed file dict (see ``app.model.files``); clears undo."""
        self.pause()
        self.undo_stack.clear()
        self.scene = Scene.from_dict(state["scene"])
        self.variants = [Variant.from_dict(d) for d in state.get("variants", [])]
        self.chosen_uid = state.get("chosen") if self.variant(state.get("chosen")) else None
        self.timing = TimingCurve.from_dict(state["timing"])
        self.n_frames, self.fps = int(state["n_frames"]), float(state["fps"])
        self.sample_seed = int(state.get("sample_seed", 0))
        self.saved_fingerprints = dict(state.get("fingerprints", {}))
        self.runtime = {}
        plan_errors = dict(state.get("plan_errors") or {})
        self.frame = 0
        self.path = path
        cur = state.get("current")
        vis = self.visible_variants()
        self.current_uid = cur if self.variant(cur) else (vis[0].uid if vis else None)
        self._refresh_runtime()
        for uid, msg in plan_errors.items():
            if self.variant(uid) is not None:
                self.set_plan_error(uid, msg)
        self.undo_stack.setClean()
        self._bump()
        where = f"'{path}'" if path else "the scene"
        notes = ([f"{where} {state['legacy']}"] if state.get("legacy") else []) \
            + [f"{where}: {m}" for m in plan_errors.values()]
        if notes:
            for n in notes:
                print(n, file=sys.stderr)
            self.message.emit(" | ".join(notes))
        self.sceneChanged.emit("all")
        self.variantsChanged.emit()
        self.timingChanged.emit()
        self.framesChanged.emit()
        self.currentVariantChanged.emit(self.current_uid or "")
        self.currentFrameChanged.emit(0)
        self.pathChanged.emit(path or "")
        self._takes_changed()

    def set_path(self, path: str | None) -> None:
        self.path = path
        self.pathChanged.emit(path or "")

    @property
    def dirty(self) -> bool:
        return not self.undo_stack.isClean()

    def start_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(pose (55,6), transl (3,)) of the start human: the pipeline's standing pose (arms
        hanging) turned to the heading, feet on the floor at the start position."""
        import torch

        from toho_core.pipeline import standing_pose
        h = self.scene.human
        pose = standing_pose(float(h.heading)).numpy().astype(np.float32)
        transl = np.array([h.position[0], 0.0, h.position[1]], np.float32)
        if self.body is not None:
            b = torch.tensor([h.betas], dtype=torch.float32)
            j0 = self.body.rest_joints(b)[0, 0].detach().numpy()
            foot = float(self.body.floor_offset(b)[0])
            transl = np.array([h.position[0] - j0[0], -foot, h.position[1] - j0[2]], np.float32)
        return pose, transl

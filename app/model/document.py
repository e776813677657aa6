"""The headless document: everything the studio edits, with undo/redo and change events. No Qt.

Four sub-models hold the state, each with its own plain-Python events (``app.model.events``):
``scene_model`` (scene and timing curve), ``variant_list`` (variants, chosen, current),
``runtime_model`` (job state, motions, takes, the take cache, the display body) and ``playback``
(frames/fps, current frame, play/loop flags; the clock is the Qt layer's). ``DocumentModel`` is
the edit API over them: views never change state directly, they call the methods below, which
push ``DocCommand``s on a plain-Python ``UndoStack``; a command calls ``_apply``, which sets one
part through its sub-model. ``app.qt.document.Document`` re-emits the events as Qt signals.
"""

from __future__ import annotations

import copy
import itertools
import sys
import uuid
from typing import Any

import numpy as np

from toho_core import limits
from toho_core.errors import InputError
from toho_core.motion.timing import TimingCurve
from toho_core.scene import Scene
from toho_core.tasks import TASKS

from .commands import DocCommand
from .events import Event, EventGroup
from .playback import DEFAULT_FPS, DEFAULT_FRAMES, PlaybackState
from .runtime import MotionCache, RuntimeModel
from .scene_model import SCENE_KEYS, SceneModel, check_finite
from .undo import UndoStack
from .variant import Variant, VariantRuntime
from .variant_list import VariantList

__all__ = ["DEFAULT_FPS", "DEFAULT_FRAMES", "MAX_FRAMES", "DocumentModel", "MotionCache",
           "new_drag_token"]

MAX_FRAMES = limits.MAX_FRAMES   # the core's limits (README "Limits")
UNDO_LIMIT = 500
_token_counter = itertools.count(1)


def new_drag_token() -> int:
    """A token that groups the commands of one drag into a single undo step."""
    return next(_token_counter)


class DocumentEvents(EventGroup):
    changed: Event   # () the revision moved: an edit, undo/redo, a load, a new plan
    path: Event      # (path: str) the file the document is saved to ("" for none)
    message: Event   # (text: str) short status-bar text


class DocumentModel:
    """Scene, variants, timing curve, frames/fps, current frame and playback of one studio file."""

    def __init__(self) -> None:
        self.scene_model = SceneModel()
        self.variant_list = VariantList()
        self.playback = PlaybackState()
        self.runtime_model = RuntimeModel(self.scene_model, self.variant_list, self.playback)
        self.undo_stack = UndoStack(limit=UNDO_LIMIT)
        self.events = DocumentEvents()
        self.path: str | None = None
        self.sample_seed = 0          # base seed of the next "Sample k"
        self.grasp_temperature: float | None = None  # of the next sampled variants (None: the default)
        self.revision = 0             # bumps on every state change (autosave watches it)
        self.saved_fingerprints: dict[str, dict] = {}
        self.undo_stack.events.index.connect(self._bump)
        self.runtime_model.events.plan_adopted.connect(self._bump)

    # ------------------------------------------------------------------ the sub-models' state
    @property
    def scene(self) -> Scene:
        return self.scene_model.scene

    @property
    def timing(self) -> TimingCurve:
        return self.scene_model.timing

    @property
    def variants(self) -> list[Variant]:
        return self.variant_list.variants

    @property
    def chosen_uid(self) -> str | None:
        return self.variant_list.chosen_uid

    @property
    def current_uid(self) -> str | None:
        return self.variant_list.current_uid

    @property
    def runtime(self) -> dict[str, VariantRuntime]:
        return self.runtime_model.runtime

    @property
    def cache(self) -> MotionCache:
        return self.runtime_model.cache

    @property
    def body(self) -> Any:
        return self.runtime_model.body

    @property
    def body_id(self) -> str:
        return self.runtime_model.body_id

    @property
    def live(self) -> bool:
        return self.runtime_model.live

    @property
    def n_frames(self) -> int:
        return self.playback.n_frames

    @property
    def fps(self) -> float:
        return self.playback.fps

    @property
    def frame(self) -> int:
        return self.playback.frame

    @property
    def playing(self) -> bool:
        return self.playback.playing

    @property
    def loop(self) -> bool:
        return self.playback.loop

    @property
    def plant_feet(self) -> bool:
        return self.playback.plant_feet

    @property
    def dirty(self) -> bool:
        return not self.undo_stack.is_clean()

    # ------------------------------------------------------------------ helpers
    def _bump(self, *_: Any) -> None:
        self.revision += 1
        self.events.changed.emit()

    def _snapshot(self, key: str) -> Any:
        if key in SCENE_KEYS or key == "timing":
            return self.scene_model.snapshot(key)
        if key == "variants":
            return self.variant_list.snapshot()
        if key == "frames":
            return self.playback.snapshot()
        if key == "plant_feet":
            return self.playback.plant_feet
        raise KeyError(key)

    def _apply(self, key: str, value: Any) -> None:
        """Set one part of the state (called by commands only); its sub-model tells listeners."""
        if key in SCENE_KEYS or key == "timing":
            self.scene_model.apply(key, value)
        elif key == "variants":
            self.variant_list.apply(copy.deepcopy(value))
        elif key == "frames":
            self.playback.apply(value)
        elif key == "plant_feet":
            self.playback.apply_plant_feet(value)
        else:
            raise KeyError(key)

    def _push(self, key: str, after: Any, text: str, token: int | None = None) -> None:
        self.scene_model.check(key, after)   # InputError before the edit enters the undo stack
        before = self._snapshot(key)
        if before == after:
            return
        self.undo_stack.push(DocCommand(self, key, before, after, text, token))

    def variant(self, uid: str | None) -> Variant | None:
        return self.variant_list.variant(uid)

    def rt(self, uid: str) -> VariantRuntime:
        return self.runtime_model.rt(uid)

    def visible_variants(self) -> list[Variant]:
        """Variants not discarded, in order."""
        return self.variant_list.visible()

    def object_mesh(self) -> Any:
        return self.scene_model.object_mesh()

    def surface_height(self, x: float, z: float) -> float:
        """Height of what lies under (x, z): the table top inside its footprint, else the floor."""
        return self.scene_model.surface_height(x, z)

    # ------------------------------------------------------------------ scene edits
    def set_task(self, task: str) -> None:
        if task not in TASKS:
            raise InputError(f"unknown task '{task}'; pick one of {', '.join(TASKS)}")
        self._push("task", task, f"Task: {task}")

    def set_object_source(self, source: str, seed: int = 0, units: str = "m") -> None:
        """Use a library object or a mesh file (read in ``units``); loads it first so a bad file
        never enters the doc."""
        o = self.scene_model.object_with_source(source, seed, units)  # InputError with the reason
        from . import assets
        name = source if not assets.is_mesh_path(source) else source.rsplit("/", 1)[-1]
        self._push("object", o, f"Object: {name}")

    def set_object_pose(self, position: Any = None, rotation: Any = None, token: int | None = None) -> None:
        o = self.scene_model.object_with_pose(position, rotation)
        self._push("object", o, "Move object" if rotation is None else "Place object", token)

    def move_object_on_surface(self, x: float, z: float, token: int | None = None) -> None:
        """Slide the object to (x, z), resting it on the table or floor below."""
        y = self.scene_model.resting_height(x, z, self.scene.object.rotation)
        self.set_object_pose(position=(x, y, z), token=token)

    def rotate_object_yaw(self, yaw: float, token: int | None = None) -> None:
        """Set the object's rotation to ``yaw`` rad about +Y (keeps it resting on its surface)."""
        x, _, z = self.scene.object.position
        rot = (0.0, float(yaw), 0.0)
        y = self.scene_model.resting_height(x, z, rot)
        self.set_object_pose(position=(x, y, z), rotation=rot, token=token)

    def set_table(self, token: int | None = None, **fields: Any) -> None:
        self._push("table", self.scene_model.table_with(**fields), "Edit table", token)

    def set_human(self, position: Any = None, heading: float | None = None, betas: Any = None,
                  token: int | None = None, text: str = "Edit start pose", pace: float | None = None) -> None:
        self._push("human", self.scene_model.human_with(position, heading, betas, pace), text, token)

    def set_start_pose(self, spec: dict | None, text: str = "Start pose") -> None:
        """The pose the approach starts from (#18; ``Scene.human.start_pose``): None (the walker's
        stand), ``{"library": NAME}`` or ``{"file": PATH, "frame": N}``. A file's frame is read now
        (InputError, nothing changes, when it cannot be) and, with a body, the start position and
        heading move to where that frame stands: one undo step."""
        position = heading = None
        if spec is not None:
            from toho_core.scene import check_start_pose
            spec = check_start_pose(spec)
            if spec is not None and "file" in spec and self.body is not None:
                import torch

                from toho_core.start_pose import pose_root, source_pose
                betas = torch.tensor(self.scene.human.betas, dtype=torch.float32)
                position, heading = pose_root(source_pose(spec, self.body, betas), self.body, betas)
        self._push("human", self.scene_model.human_with(position, heading, start_pose=spec), text)

    def set_beta(self, i: int, value: float, token: int | None = None) -> None:
        b = list(self.scene.human.betas)
        b[i] = float(value)
        self.set_human(betas=b, token=token, text=f"Body shape β{i + 1}")

    def set_scene(self, scene: Scene, text: str = "Replace scene") -> None:
        scene.validate()
        self._push("scene", scene.to_dict(), text)

    # ------------------------------------------------------------------ variants
    def _push_variants(self, variants: list[Variant], chosen: str | None, text: str,
                       token: int | None = None) -> None:
        self._push("variants", ([v.to_dict() for v in variants], chosen), text, token)

    def add_variants(self, specs: list[Variant], text: str | None = None) -> list[str]:
        """Add sampled ``Variant``s (one undo step), each with a new id, name and colour. Returns their uids."""
        vl = self.variant_list
        vs = [copy.deepcopy(v) for v in self.variants]
        uids = []
        for spec in specs:
            final = None if spec.final_obj_pose is None else [float(x) for x in spec.final_obj_pose]
            v = Variant(uid=uuid.uuid4().hex[:10], name=vl.next_name(vs), colour=vl.next_colour(vs),
                        seed=int(spec.seed), latent=None if spec.latent is None else list(spec.latent),
                        final_obj_pose=final, pinned=bool(spec.pinned), plan=spec.plan,
                        temperature=spec.temperature)
            vs.append(v)
            uids.append(v.uid)
            if final is not None and not v.pinned:
                self.rt(v.uid).extra.update(decoded_for=self.scene_model.to_json(), decoded_pose=list(final))
        self._push_variants(vs, self.chosen_uid, text or f"Sample {len(specs)} variants")
        if uids and (self.current_uid is None or self.variant(self.current_uid) is None):
            vl.set_current(uids[0])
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

    def _name(self, uid: str) -> str:
        v = self.variant(uid)
        if v is None:
            raise KeyError(f"no variant {uid}")
        return v.name

    def rename_variant(self, uid: str, name: str) -> None:
        name = name.strip()
        if not name:
            raise InputError("a variant needs a name")
        self._edit_variant(uid, f"Rename to '{name}'", name=name)

    def keep_variant(self, uid: str, keep: bool = True) -> None:
        self._edit_variant(uid, f"{'Keep' if keep else 'Unkeep'} {self._name(uid)}",
                           status="kept" if keep else "candidate")

    def discard_variant(self, uid: str) -> None:
        self._edit_variant(uid, f"Discard {self._name(uid)}", status="discarded")

    def restore_variant(self, uid: str) -> None:
        self._edit_variant(uid, f"Restore {self._name(uid)}", status="candidate")

    def reroll_variant(self, uid: str, spec: Variant) -> None:
        """Replace a variant's seed/latent/final pose with a freshly sampled one (its plan goes)."""
        self._edit_variant(uid, f"Re-roll {self._name(uid)}", seed=int(spec.seed),
                           latent=None if spec.latent is None else list(spec.latent),
                           final_obj_pose=None if spec.final_obj_pose is None else list(spec.final_obj_pose),
                           pinned=False, plan=None, temperature=spec.temperature)

    def pin_final_pose(self, uid: str | None, pose: Any, token: int | None = None) -> str:
        """Pin a final object pose by hand: on ``uid``, or on a new pinned variant. Returns the uid."""
        pose = [float(x) for x in pose]
        if len(pose) != 6:
            raise InputError("a final object pose needs 6 numbers: x y z rx ry rz")
        check_finite(pose, "final object pose")
        if uid is None:
            vl = self.variant_list
            vs = [copy.deepcopy(v) for v in self.variants]
            seed = self.sample_seed + 10_000 + len(vs)
            v = Variant(uid=uuid.uuid4().hex[:10], name=vl.next_name(vs) + " (pinned)",
                        colour=vl.next_colour(vs), seed=seed, latent=None, final_obj_pose=pose,
                        pinned=True)
            vs.append(v)
            self._push_variants(vs, self.chosen_uid, "Pin a final object pose", token)
            vl.set_current(v.uid)
            return v.uid
        self._edit_variant(uid, "Pin final pose", token=token, final_obj_pose=pose, pinned=True,
                           latent=None, plan=None)
        return uid

    def set_chosen(self, uid: str | None) -> None:
        name = self._name(uid) if uid is not None else "none"
        vs = [copy.deepcopy(v) for v in self.variants]
        if uid:
            for v in vs:
                if v.uid == uid and v.status == "discarded":
                    v.status = "kept"
        self._push_variants(vs, uid, f"Choose {name} as the take")

    # ------------------------------------------------------------------ key poses (toho_core.keypose)
    def key_pose_editor(self) -> Any:
        """The IK on the display body at the scene's betas (None before the body is loaded)."""
        if self.body is None:
            return None
        from toho_core.keypose import KeyPoseEditor
        k = (id(self.body), tuple(self.scene.human.betas))
        if getattr(self, "_kp_editor", (None, None))[0] != k:
            self._kp_editor = (k, KeyPoseEditor(self.body, self.scene.human.betas))
        return self._kp_editor[1]

    def editable_plan(self, uid: str | None) -> Any:
        """The variant's plan if its key poses can be edited now (it was made for this scene and
        body), else None."""
        v = self.variant(uid)
        if v is None or v.plan is None or not v.plan.fits(self.scene, v):
            return None
        if self.body_id and v.plan.body != self.body_id:
            return None
        return v.plan

    def key_pose_handles(self, uid: str | None, key: int) -> dict | None:
        """Handle name -> (3,) world position on the variant's keyframe ``key`` (or None)."""
        plan, ed = self.editable_plan(uid), self.key_pose_editor()
        return None if plan is None or ed is None else ed.handles(plan, int(key))

    def edit_key_pose(self, uid: str, edit: dict, token: int | None = None, base: Any = None) -> None:
        """Apply a key-pose edit (``toho_core.keypose``) to the variant's plan: one undoable
        step (a drag's moves, pushed with one ``token`` and the plan the drag began on as
        ``base``, merge into one). The variant's motion then needs a realise of the edited plan
        (the studio queues it; the shown take stays until it arrives). KeyPoseError / InputError,
        and nothing changes, when the edit cannot be made."""
        from toho_core.keypose import KeyPoseError
        plan = self.editable_plan(uid) if base is None else base
        ed = self.key_pose_editor()
        if plan is None or ed is None:
            raise KeyPoseError("this variant has no motion made for the current scene yet: "
                               "generate it before editing its key poses")
        new = ed.apply(plan, edit, self.scene)
        from toho_core.keypose import HANDLE_NAMES, KEY_NAMES
        what = HANDLE_NAMES.get(edit.get("kind", ""), f"rotate {edit.get('joint', '')}")
        self._edit_variant(uid, f"Key pose: {what} ({KEY_NAMES[int(edit['key'])]})", token, plan=new)

    def start_pose_key(self, human: Any = None) -> Any:
        """(pose (55, 6), transl (3,)) tensors of the chosen start pose where the approach starts
        (``toho_core.start_pose.start_key``; ``human`` a ``scene.human`` dict, default the scene's),
        or None: the default start (the walker's stand) or no body yet."""
        import torch

        from toho_core.start_pose import placed, source_pose
        h = human or {"start_pose": self.scene.human.start_pose, "position": self.scene.human.position,
                      "heading": self.scene.human.heading}
        if h["start_pose"] is None or self.body is None:
            return None
        betas = torch.tensor(self.scene.human.betas, dtype=torch.float32)
        j0 = self.body.rest_joints(betas[None])[0, 0]
        return placed(source_pose(h["start_pose"], self.body, betas), tuple(h["position"]), float(h["heading"]), j0)

    def start_pose_handles(self) -> dict | None:
        """Handle name -> (3,) world position on the chosen start pose (None: none chosen)."""
        key, ed = self.start_pose_key(), self.key_pose_editor()
        return None if key is None or ed is None else ed.pose_handles(*key)

    def start_pose_base(self) -> dict:
        """What a start-pose drag begins on (its moves apply to this, and merge into one step)."""
        h = self.scene.human
        return {"start_pose": copy.deepcopy(h.start_pose), "position": tuple(h.position), "heading": h.heading}

    def edit_start_pose(self, edit: dict, token: int | None = None, base: dict | None = None) -> None:
        """Apply a key-pose edit to the chosen start pose (no object in the hands: both are free,
        the feet stay planted); the result becomes an inline start pose, one undoable step (a
        drag's moves with one ``token`` and ``base``, ``start_pose_base``, merge). A pelvis move
        also moves the start position; every other edit keeps the variants' plans (the start pose
        is not part of a plan's key), so the motions are only realised again. KeyPoseError when
        no start pose is chosen or the edit cannot be made; nothing changes then."""
        from toho_core.keypose import HANDLE_NAMES, KeyPoseError
        from toho_core.start_pose import SourcePose, inline_spec, pose_root
        base = base or self.start_pose_base()
        key, ed = self.start_pose_key(base), self.key_pose_editor()
        if key is None or ed is None:
            raise KeyPoseError("choose a start pose first (Scene tab, Start pose): the walker's "
                               "default stand is picked by the walk planner and has no handles")
        pose, transl = ed.apply_to_pose(key[0], key[1], edit)
        position, heading = base["position"], base["heading"]
        if edit.get("kind") == "pelvis" or edit.get("joint") == "pelvis":
            import torch
            position, heading = pose_root(SourcePose(pose, transl, "edited"), self.body,
                                          torch.tensor(self.scene.human.betas, dtype=torch.float32))
        what = HANDLE_NAMES.get(edit.get("kind", ""), f"rotate {edit.get('joint', '')}")
        self._push("human", self.scene_model.human_with(position, heading, None, None,
                                                        start_pose=inline_spec(pose, transl)),
                   f"Start pose: {what}", token)

    def reset_key_poses(self, uid: str) -> None:
        """Undo every key-pose edit of the variant at once (one undoable step)."""
        from toho_core.keypose import reset
        v = self.variant(uid)
        if v is None or v.plan is None or v.plan.keypose is None:
            return
        self._edit_variant(uid, f"Reset key poses of {v.name}", plan=reset(v.plan))

    def clear_variants(self) -> None:
        self._push_variants([], None, "Clear variants")

    def set_current(self, uid: str | None) -> None:
        """Which variant the main viewport, timeline and timing editor show (view state)."""
        self.variant_list.set_current(uid)

    # ------------------------------------------------------------------ motions (the runtime sub-model)
    def motion_key(self, v: Variant) -> str:
        return self.runtime_model.motion_key(v)

    def final_pose(self, uid: str) -> list[float] | None:
        return self.runtime_model.final_pose(uid)

    def set_decoded_pose(self, uid: str, pose: list[float]) -> None:
        self.runtime_model.set_decoded_pose(uid, pose)

    def needs_generation(self) -> list[str]:
        return self.runtime_model.needs_generation()

    def job_variant(self, v: Variant) -> Variant:
        return self.runtime_model.job_variant(v)

    def set_plan_error(self, uid: str, message: str) -> None:
        self.runtime_model.set_plan_error(uid, message)

    def clear_plan_error(self, uid: str) -> None:
        self.runtime_model.clear_plan_error(uid)

    def set_job_state(self, uid: str, key: str, state: str, progress: float = 0.0,
                      stage: str = "", error: str = "") -> None:
        self.runtime_model.set_job_state(uid, key, state, progress, stage, error)

    def store_motion(self, uid: str, key: str, interaction: Any) -> None:
        self.runtime_model.store_motion(uid, key, interaction)

    def take_key(self) -> tuple:
        return self.runtime_model.take_key()

    def take(self, uid: str | None = None, full: bool = False) -> Any:
        return self.runtime_model.take(uid, full)

    def bake_args(self) -> dict:
        return self.runtime_model.bake_args()

    def stale_takes(self) -> list[tuple[str, Any]]:
        return self.runtime_model.stale_takes()

    def put_take(self, uid: str, key: tuple, take: Any, interaction: Any = None) -> bool:
        return self.runtime_model.put_take(uid, key, take, interaction)

    def analysis_pending(self, uid: str) -> bool:
        return self.runtime_model.analysis_pending(uid)

    def set_analysis(self, uid: str, key: tuple, contact: Any, penetration: Any, metrics: dict | None) -> None:
        self.runtime_model.set_analysis(uid, key, contact, penetration, metrics)

    def metrics(self, uid: str, wait: bool = False) -> dict | None:
        return self.runtime_model.metrics(uid, wait)

    def begin_live(self) -> None:
        self.runtime_model.begin_live()

    def end_live(self) -> None:
        self.runtime_model.end_live()

    def set_body(self, body: Any) -> None:
        self.runtime_model.set_body(body)

    # ------------------------------------------------------------------ timing and frames
    def begin_drag(self) -> int:
        return new_drag_token()

    def set_timing(self, curve: TimingCurve, text: str = "Edit timing", token: int | None = None) -> None:
        self._push("timing", curve.to_dict(), text, token)

    def apply_preset(self, name: str) -> None:
        self.set_timing(TimingCurve.preset(name), f"Timing preset: {name}")

    def move_timing_point(self, i: int, u: float, tau: float, token: int | None = None) -> None:
        c = self.scene_model.timing_copy()
        c.move_point(i, float(u), float(tau))
        self.set_timing(c, "Drag timing point", token)

    def add_timing_point(self, u: float, tau: float | None = None) -> int:
        c = self.scene_model.timing_copy()
        i = c.add_point(float(u), None if tau is None else float(tau))
        self.set_timing(c, "Add timing point")
        return int(i) if i is not None else -1

    def remove_timing_point(self, i: int) -> None:
        c = self.scene_model.timing_copy()
        c.remove_point(i)
        self.set_timing(c, "Remove timing point")

    def set_frames(self, n_frames: int | None = None, fps: float | None = None) -> None:
        n = int(self.n_frames if n_frames is None else n_frames)
        f = float(self.fps if fps is None else fps)
        n = limits.check_frames(n, "frame count")
        f = limits.check_fps(f)
        self._push("frames", (n, f), f"Frames: {n} at {f:g} fps")

    def set_plant_feet(self, on: bool) -> None:
        """Foot planting on (a contact clean-up of the network's legs) or off (its own legs)."""
        self._push("plant_feet", bool(on), f"Planted feet {'on' if on else 'off'}")

    # ------------------------------------------------------------------ current frame, playback
    def set_frame(self, i: int) -> None:
        self.playback.set_frame(i)

    def step(self, delta: int) -> None:
        self.playback.step(delta)

    def set_loop(self, loop: bool) -> None:
        self.playback.set_loop(loop)

    def play(self) -> None:
        self.playback.play()

    def pause(self) -> None:
        self.playback.pause()

    def toggle_play(self) -> None:
        self.playback.toggle()

    # ------------------------------------------------------------------ whole-document state
    def reset(self, scene: Scene | None = None) -> None:
        """A fresh document (not undoable: clears the undo stack)."""
        self.load_state({"scene": (scene or Scene()).to_dict(), "variants": [], "chosen": None,
                         "timing": TimingCurve.preset("uniform").to_dict(),
                         "n_frames": DEFAULT_FRAMES, "fps": DEFAULT_FPS}, path=None)

    def load_state(self, state: dict, path: str | None) -> None:
        """Replace everything from a parsed file dict (see ``toho_core.scenefile``); clears undo."""
        self.pause()
        self.undo_stack.clear()
        self.scene_model.load(Scene.from_dict(state["scene"]), TimingCurve.from_dict(state["timing"]))
        self.variant_list.load(state.get("variants", []), state.get("chosen"), state.get("current"))
        self.playback.load(state["n_frames"], state["fps"], state.get("plant_feet", True))
        self.sample_seed = int(state.get("sample_seed", 0))
        self.saved_fingerprints = dict(state.get("fingerprints", {}))
        self.runtime_model.reset()
        plan_errors = dict(state.get("plan_errors") or {})
        self.path = path
        self.runtime_model.refresh()
        for uid, msg in plan_errors.items():
            if self.variant(uid) is not None:
                self.set_plan_error(uid, msg)
        self.undo_stack.set_clean()
        self._bump()
        where = f"'{path}'" if path else "the scene"
        notes = ([f"{where} {state['legacy']}"] if state.get("legacy") else []) \
            + [f"{where}: {m}" for m in plan_errors.values()]
        if notes:
            for n in notes:
                print(n, file=sys.stderr)
            self.events.message.emit(" | ".join(notes))
        self.runtime_model.quiet = True   # refreshed above: the parts' events need no runtime work
        try:
            self.scene_model.events.changed.emit("all")
            self.variant_list.events.changed.emit()
            self.scene_model.events.timing.emit()
            self.playback.events.frames.emit()
            self.variant_list.events.current.emit(self.current_uid or "")
            self.playback.events.frame.emit(0)
            self.events.path.emit(path or "")
        finally:
            self.runtime_model.quiet = False
        self.runtime_model.takes_changed()

    def set_path(self, path: str | None) -> None:
        self.path = path
        self.events.path.emit(path or "")

    def start_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(pose (55,6), transl (3,)) of the start human: the pipeline's standing pose (arms
        hanging) turned to the heading, feet on the floor at the start position."""
        import torch

        from toho_core.pipeline import standing_pose
        h = self.scene.human
        if h.start_pose is not None and self.body is not None:   # the chosen start pose (#18)
            from toho_core.errors import InputError
            from toho_core.start_pose import start_key
            try:
                key = start_key(self.scene, self.body, torch.tensor(h.betas, dtype=torch.float32))
            except InputError:
                key = None   # a file gone since it was chosen: the generation says so
            if key is not None:
                return key[0].numpy().astype(np.float32), key[1].numpy().astype(np.float32)
        pose = standing_pose(float(h.heading)).numpy().astype(np.float32)
        transl = np.array([h.position[0], 0.0, h.position[1]], np.float32)
        if self.body is not None:
            b = torch.tensor([h.betas], dtype=torch.float32)
            j0 = self.body.rest_joints(b)[0, 0].detach().numpy()
            foot = float(self.body.floor_offset(b)[0])
            transl = np.array([h.position[0] - j0[0], -foot, h.position[1] - j0[2]], np.float32)
        return pose, transl

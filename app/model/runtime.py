"""The runtime sub-model: what the studio knows about each variant's motion at run time (job
state and progress, the generated Interaction, the displayed Take, contact and figures), the
take cache that lets undo bring motions back, and the display body. No Qt; never saved.

It follows the scene, variants and playback sub-models: an edit that changes what a motion
depends on outdates it (or attaches a cached one), a re-timing re-renders the takes lazily.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from typing import Any

from toho_core.regenerate import job_variant
from toho_core.variant import keypose_edit_dict

from .events import Event, EventGroup
from .playback import PlaybackState
from .scene_model import SceneModel
from .variant import Variant, VariantRuntime
from .variant_list import VariantList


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


class RuntimeEvents(EventGroup):
    state: Event         # (uid) runtime state / progress of a variant
    take: Event          # (uid) its take must be re-read
    analysis: Event      # (uid) contact/figures of its take arrived
    body: Event          # () the display body changed
    live_ended: Event    # () a continuous edit (drag) ended
    plan_adopted: Event  # (uid) a generated plan became the variant's (what a save writes)


class RuntimeModel:
    """Per-variant runtime state, the motion cache and the display body."""

    def __init__(self, scene: SceneModel, variants: VariantList, playback: PlaybackState) -> None:
        self.scene_model, self.variant_list, self.playback = scene, variants, playback
        self.runtime: dict[str, VariantRuntime] = {}
        self.cache = MotionCache()
        self.body: Any = None      # BodyModel used for display (set by the app)
        self.body_id = ""
        self.live = False          # a live edit (drag) is running
        self.quiet = False         # a whole-document load: it refreshes once itself (``follow``)
        self.events = RuntimeEvents()
        # connected first: runtime state is current before any view hears of an edit
        scene.events.changed.connect(self.follow(lambda _part: self.refresh()))
        scene.events.timing.connect(self.follow(self.takes_changed))
        playback.events.frames.connect(self.follow(self.takes_changed))
        variants.events.changed.connect(self.follow(self._variants_changed))

    def follow(self, fn: Any) -> Any:
        """``fn`` as a listener that does nothing while ``quiet``."""
        def listener(*args: Any) -> None:
            if not self.quiet:
                fn(*args)
        return listener

    def rt(self, uid: str) -> VariantRuntime:
        if uid not in self.runtime:
            self.runtime[uid] = VariantRuntime()
        return self.runtime[uid]

    def reset(self) -> None:
        """Forget every variant's runtime state (a new document); the cache stays."""
        self.runtime = {}

    def _variants_changed(self) -> None:
        for uid in list(self.runtime):
            if self.variant_list.variant(uid) is None:
                del self.runtime[uid]
        self.refresh()

    # ---------------------------------------------------------------- motions
    def motion_key(self, v: Variant) -> str:
        """What a variant's motion depends on: the scene and its spec (and the body), and its
        key-pose edits when it has any (a variant without edits keeps the key it always had)."""
        d: dict[str, Any] = {"scene": self.scene_model.scene.to_dict(), "spec": v.spec_dict(),
                             "body": self.body_id}
        if v.plan is not None and v.plan.keypose is not None:
            d["keypose"] = [keypose_edit_dict(e) for e in v.plan.keypose.edits]
        return json.dumps(d, sort_keys=True)

    @staticmethod
    def _only_key_poses_differ(a: str | None, b: str) -> bool:
        """Whether motion keys ``a`` and ``b`` differ in the key-pose edits only."""
        if a is None or ('"keypose"' not in a and '"keypose"' not in b):
            return False
        da, db = json.loads(a), json.loads(b)
        da.pop("keypose", None)
        db.pop("keypose", None)
        return bool(da == db)

    def refresh(self) -> None:
        """Attach cached motions that fit again; outdate the ones that no longer do."""
        for v in self.variant_list.variants:
            rt = self.rt(v.uid)
            want = self.motion_key(v)
            if rt.key == want and rt.interaction is not None and not rt.extra.get("keypose_preview"):
                continue
            hit = self.cache.get(want)
            before = rt.state
            if hit is not None:
                self.attach(v.uid, want, hit)
                continue
            if rt.state in ("queued", "generating") and rt.extra.get("job_key") == want:
                continue
            if rt.interaction is not None and rt.state == "ready" and self._only_key_poses_differ(rt.key, want):
                # a key-pose edit: the take on show stays (a preview) until the edited plan's
                # realised motion arrives (``store_motion``); ``needs_generation`` asks for it
                if rt.extra.get("keypose_pending") != want:
                    rt.extra["keypose_pending"] = want
                    self._preview_key_poses(v, rt)
                    self.events.state.emit(v.uid)
                continue
            had = rt.interaction is not None
            rt.extra.pop("keypose_preview", None)
            rt.interaction, rt.take, rt.take_key, rt.metrics, rt.key = None, None, None, None, None
            rt.state = "outdated" if had or before in ("outdated", "ready") else \
                ("empty" if before not in ("failed",) else "failed")
            rt.progress = 0.0
            if before != rt.state or had:
                self.events.state.emit(v.uid)
                self.events.take.emit(v.uid)

    def _preview_key_poses(self, v: Variant, rt: Any) -> None:
        """Show an edited final grasp at once: the motion on show re-inbetweened to it by the
        hypernetwork alone (``Interaction.rekeyed``, ~10 ms), until the realised motion arrives.
        Nothing when the first grasp changed (the approach must be re-planned) or the motion has
        no preview (a test fake). The preview is never cached: undo attaches the cached original."""
        quick = getattr(rt.interaction, "rekeyed", None)
        preview = quick(v.plan) if quick is not None and v.plan is not None else None
        if preview is None:
            return
        rt.interaction, rt.take, rt.take_key, rt.metrics = preview, None, None, None
        rt.extra["keypose_preview"] = True
        self.events.take.emit(v.uid)

    def attach(self, uid: str, key: str, interaction: Any) -> None:
        rt = self.rt(uid)
        rt.extra.pop("keypose_pending", None)
        rt.extra.pop("keypose_preview", None)
        rt.interaction, rt.key, rt.state, rt.progress, rt.error = interaction, key, "ready", 1.0, ""
        rt.extra.pop("plan_error", None)
        v = self.variant_list.variant(uid)
        plan = interaction.plan   # an ``app.pipeline_api.Motion``
        if v is not None and plan is not None and v.plan is not plan and plan.fits(self.scene_model.scene, v):
            v.plan = plan   # derived, not an edit: what a save writes, so a reopen shows this motion
            self.events.plan_adopted.emit(uid)   # ...and what an autosave should keep
        rt.take, rt.take_key, rt.metrics = None, None, None
        self.events.state.emit(uid)
        self.events.take.emit(uid)

    def final_pose(self, uid: str) -> list[float] | None:
        """The variant's final object pose in the current scene (pinned, or its latent decoded)."""
        v = self.variant_list.variant(uid)
        if v is None:
            return None
        if v.plan is not None and v.plan.keypose is not None and v.plan.fits(self.scene_model.scene, v):
            return [float(x) for x in v.plan.final_obj_pose]   # where the edited grasp carries it
        if v.pinned or v.latent is None:
            return v.final_obj_pose
        rt = self.rt(uid)
        if rt.extra.get("decoded_for") == self.scene_model.to_json():
            return rt.extra["decoded_pose"]
        if rt.interaction is not None and rt.key == self.motion_key(v):
            fp = rt.interaction.final_obj_pose
            if fp is not None:
                return [float(x) for x in fp]
        return v.final_obj_pose

    def set_decoded_pose(self, uid: str, pose: list[float]) -> None:
        """Where the variant's latent puts the object in the current scene (from the sampler)."""
        rt = self.rt(uid)
        rt.extra["decoded_for"] = self.scene_model.to_json()
        rt.extra["decoded_pose"] = [float(x) for x in pose]
        self.events.state.emit(uid)

    def needs_generation(self) -> list[str]:
        """uids of visible variants with no up-to-date motion and no job running (a variant whose
        saved plan could not be read waits for the user: regenerating it would replace the take
        that was approved)."""
        return [v.uid for v in self.variant_list.visible()
                if (self.rt(v.uid).state in ("empty", "outdated", "failed") or self.key_pose_pending(v.uid))
                and "plan_error" not in self.rt(v.uid).extra]

    def key_pose_pending(self, uid: str) -> bool:
        """The variant shows its previous take while its edited key poses are realised."""
        v = self.variant_list.variant(uid)
        rt = self.runtime.get(uid)
        return v is not None and rt is not None and rt.extra.get("keypose_pending") == self.motion_key(v)

    def job_variant(self, v: Variant) -> Variant:
        """What to hand the pipeline for ``v`` (``toho_core.regenerate.job_variant``, the rule
        ``toho export`` uses): its plan only while it fits the current scene and variant; a plan
        made with another body raises PlanError (the user must load that body or regenerate)."""
        return job_variant(self.scene_model.scene, v, self.body_id or None)

    def set_plan_error(self, uid: str, message: str) -> None:
        """The variant's saved plan is unusable: it shows as failed with ``message`` until the user
        regenerates it (``clear_plan_error``)."""
        rt = self.rt(uid)
        rt.extra["plan_error"] = message
        rt.state, rt.error = "failed", message
        self.events.state.emit(uid)

    def clear_plan_error(self, uid: str) -> None:
        """Regenerate from the seed on purpose: drop the unusable plan and its error."""
        self.rt(uid).extra.pop("plan_error", None)
        v = self.variant_list.variant(uid)
        if v is not None:
            v.plan = None

    def set_job_state(self, uid: str, key: str, state: str, progress: float = 0.0,
                      stage: str = "", error: str = "") -> None:
        """A worker reports on the job for ``uid`` at motion ``key`` (ignored if outdated)."""
        v = self.variant_list.variant(uid)
        if v is None or self.motion_key(v) != key:
            return
        rt = self.rt(uid)
        rt.extra["job_key"] = key
        if rt.extra.get("keypose_pending") == key and state in ("queued", "generating", "empty"):
            rt.progress, rt.stage = float(progress), stage   # the preview take stays on show
            self.events.state.emit(uid)
            return
        rt.state, rt.progress, rt.stage, rt.error = state, float(progress), stage, error
        self.events.state.emit(uid)

    def store_motion(self, uid: str, key: str, interaction: Any) -> None:
        """A finished job: cache the Interaction and attach it if the variant still wants it."""
        self.cache.put(key, interaction)
        v = self.variant_list.variant(uid)
        if v is not None and self.motion_key(v) == key:
            self.attach(uid, key, interaction)
        else:
            for w in self.variant_list.variants:  # another variant (e.g. after undo) may want it
                if self.motion_key(w) == key:
                    self.attach(w.uid, key, interaction)

    # ---------------------------------------------------------------- takes
    def takes_changed(self) -> None:
        for v in self.variant_list.variants:
            if self.rt(v.uid).interaction is not None:
                self.events.take.emit(v.uid)

    def take_key(self) -> tuple:
        p = self.playback
        return (json.dumps(self.scene_model.timing.to_dict(), sort_keys=True), p.n_frames, p.fps, p.plant_feet)

    def take(self, uid: str | None = None, full: bool = False) -> Any:
        """The variant's Take at the current timing/frames/fps (rendered lazily, no network run).

        The displayed take skips the hand-contact pass (the costly part of a render) so re-timing
        stays interactive; contact and figures arrive from the analysis worker (``set_analysis``).
        ``full=True`` computes the contact here and now (tools, tests).
        """
        uid = uid or self.variant_list.current_uid
        if uid is None:
            return None
        rt = self.runtime.get(uid)
        if rt is None or rt.interaction is None:
            return None
        key = self.take_key()
        inter = rt.interaction
        args = self.bake_args(copy=False)
        if rt.take is None or rt.take_key != key:
            self.put_take(uid, key, inter.render(**args))
        if full and rt.take.contact is None:
            t = inter.render(**{**args, "with_contact": True})
            self.set_analysis(uid, key, t.contact, t.penetration, None)
        return rt.take

    def bake_args(self, copy: bool = True) -> dict:
        """``Interaction.render`` arguments of the displayed takes at the current key; ``copy``:
        with a copy of the timing, safe to hand to another thread."""
        p, timing = self.playback, self.scene_model.timing
        if copy:
            timing = type(timing).from_dict(timing.to_dict())
        return {"n_frames": p.n_frames, "timing": timing, "fps": p.fps, "with_contact": False,
                "plant_feet": p.plant_feet}

    def stale_takes(self) -> list[tuple[str, Any]]:
        """(uid, Interaction) of every variant with a motion whose take at the current key is not
        baked yet (after a re-timing only the displayed ones are: a save bakes the rest)."""
        key = self.take_key()
        out = []
        for v in self.variant_list.variants:
            rt = self.runtime.get(v.uid)
            if rt is not None and rt.interaction is not None and (rt.take is None or rt.take_key != key):
                out.append((v.uid, rt.interaction))
        return out

    def put_take(self, uid: str, key: tuple, take: Any, interaction: Any = None) -> bool:
        """Keep ``take`` (baked at ``key``, without contact) as the variant's displayed take; False
        (and nothing kept) if the key or, when given, the motion it was baked from is outdated."""
        rt = self.runtime.get(uid)
        if rt is None or rt.interaction is None or key != self.take_key():
            return False
        if interaction is not None and rt.interaction is not interaction:
            return False
        v = self.variant_list.variant(uid)
        if v is not None:
            take.name = v.name
        rt.take, rt.take_key = take, key
        return True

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
        self.events.analysis.emit(uid)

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

    # ---------------------------------------------------------------- live edits, body
    def begin_live(self) -> None:
        """A continuous edit starts (e.g. a timing-point drag): analysis waits until it ends."""
        self.live = True

    def end_live(self) -> None:
        if self.live:
            self.live = False
            self.events.live_ended.emit()

    def set_body(self, body: Any) -> None:
        self.body = body
        # model_id() hashes the body's arrays (~20 ms): once per body, not per motion key
        self.body_id = body.model_id() if body is not None else ""
        self.refresh()
        self.events.body.emit()

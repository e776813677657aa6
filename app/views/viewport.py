"""The 3D viewport widget: a pyvistaqt QtInteractor showing the document through a SceneRenderer.

It shows the current variant's take at the current frame, or (no motion yet / motion outdated)
the scene as set up: the start human, the object at its initial pose and the final-pose ghosts.
Placement by mouse: drag the object (slides on the table or floor), its yellow ring (turns it about
+Y), the green start disc (moves the human), the green arrow (heading), a ghost (pins that final
pose). Every drag is one undo step. Renders are coalesced into one per event-loop turn.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import torch
import vtk
from PySide6.QtCore import QPoint, QTimer, Signal
from PySide6.QtWidgets import QVBoxLayout, QWidget
from pyvistaqt import QtInteractor

from toho_core.geometry.rotations import np_axis_angle_to_matrix

from ..model.frames import FrameSource
from ..qt.document import Document
from ..workers import FrameBaker
from .render import DisplayOptions, SceneRenderer, _matrix, display_point, pose6_matrix, ray_plane_y, world_ray

RIGHT_WRIST = 21
START_KEY = -1          # ``set_key_pose_editing``: the chosen start pose's handles
RENDER_BREATH_MS = 10   # a render queued right behind another waits this long
DEFAULT_VIEW = (np.array([-2.6, 1.9, 1.7]), np.array([0.0, 0.75, -0.9]))  # camera position, focal point


class _PickStyle(vtk.vtkInteractorStyleTrackballCamera):
    """Trackball camera, except that a left press on a handle starts a placement drag."""

    def __init__(self, viewport: Viewport) -> None:
        super().__init__()
        self.vp = viewport
        self.AddObserver("LeftButtonPressEvent", self._press)
        self.AddObserver("LeftButtonReleaseEvent", self._release)
        self.AddObserver("MouseMoveEvent", self._move)
        self.AddObserver("CharEvent", lambda *_: None)  # no VTK key defaults (e.g. 'q' quits, 'e' exits)

    def _press(self, *_: Any) -> None:
        x, y = self.GetInteractor().GetEventPosition()
        if not self.vp.begin_drag(x, y):
            self.OnLeftButtonDown()

    def _move(self, *_: Any) -> None:
        if self.vp.dragging:
            x, y = self.GetInteractor().GetEventPosition()
            self.vp.drag_to(x, y)
        else:
            self.OnMouseMove()

    def _release(self, *_: Any) -> None:
        if self.vp.dragging:
            self.vp.end_drag()
        else:
            self.OnLeftButtonUp()


class Viewport(QWidget):
    """One 3D view of the document (``variant_uid`` None: follows the current variant)."""

    frameRendered = Signal(float)   # perf_counter() after the render
    dragStarted = Signal(str)       # role
    dragFinished = Signal(str)
    keyPoseEdited = Signal(str)     # uid: its plan's key poses changed (realise it); "": the start pose
    keyPoseRefused = Signal(str)    # why a handle stopped (out of reach, past a joint's range)

    def __init__(self, doc: Document, parent: QWidget | None = None, interactive: bool = True,
                 variant_uid: str | None = None, options: DisplayOptions | None = None,
                 camera: Any = None, baker: FrameBaker | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.variant_uid = variant_uid
        self.interactive = interactive
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        self.plotter = QtInteractor(self, auto_update=False, multi_samples=0)
        lay.addWidget(self.plotter)
        self.plotter.iren.clear_key_event_callbacks()  # our QActions own the keys
        self.options = options or DisplayOptions()
        self.renderer = SceneRenderer(self.plotter, options=self.options, interactive_handles=interactive)
        # software GL (llvmpipe) budget: no FXAA pass, plain alpha blending for the ghosts (no OIT)
        self.plotter.renderer.SetUseOIT(False)
        self.plotter.renderer.SetUseFXAA(False)
        self.camera = camera
        if camera is not None:
            self.plotter.renderer.SetActiveCamera(camera)
        else:
            self.reset_view()
        self.style = _PickStyle(self) if interactive else vtk.vtkInteractorStyleTrackballCamera()
        if not interactive:
            self.style.AddObserver("CharEvent", lambda *_: None)
        self.plotter.iren.interactor.SetInteractorStyle(self.style)
        self.picker = vtk.vtkCellPicker()  # ray casting: no GPU read-back (works on any visual depth)
        self.picker.SetTolerance(0.003)
        self.baker = baker
        self._sources: dict[int, FrameSource] = {}
        self._start_cache: tuple[Any, Any] | None = None
        self._pending = False
        self._rendering = False
        self._drag: dict | None = None
        self.keypose_key: int | None = None   # the grasp keyframe whose IK handles are shown
        self.follow_hand: float | None = None  # a camera distance: the camera follows the right hand
        self._ik_shown: dict[str, np.ndarray] = {}
        self.render_count = 0
        self.last_render_s = 0.0
        self._last_render_end = 0.0
        self._bake_timer = QTimer(self)
        self._bake_timer.setSingleShot(True)
        self._bake_timer.setInterval(300)
        self._bake_timer.timeout.connect(self._bake_current)
        self._clip_dirty = True
        self._static_dirty = True
        self._static_src: Any = "none"
        for sig in (doc.sceneChanged, doc.variantsChanged, doc.currentVariantChanged,
                    doc.bodyChanged, doc.playingChanged):
            sig.connect(self._changed)
        doc.takeChanged.connect(self._take_shown_changed)
        doc.variantStateChanged.connect(self._state_changed)
        doc.analysisChanged.connect(self._analysis_changed)
        doc.currentFrameChanged.connect(self.schedule)
        doc.liveEnded.connect(self.schedule)
        self._seen_state: dict[str, tuple] = {}
        doc.takeChanged.connect(self._take_changed)

    # ------------------------------------------------------------------ camera
    def reset_view(self) -> None:
        cam = self.plotter.renderer.GetActiveCamera()
        pos, foc = DEFAULT_VIEW
        cam.SetPosition(*pos)
        cam.SetFocalPoint(*foc)
        cam.SetViewUp(0, 1, 0)
        cam.SetViewAngle(35)
        self._clip_dirty = True

    def frame_scene(self, include_start: bool = True) -> None:
        """Fit the table, object and human in view, keeping the view direction ('F');
        ``include_start=False`` fits the interaction only (table, object, the body as shown)."""
        if not getattr(self.plotter, "_closed", False):
            self._sync_actors()  # the body actor at the current frame (rendered once, below)
        lo, hi = self.renderer.scene_bounds(self.doc.scene, include_start)
        centre = (lo + hi) / 2
        radius = max(float(np.linalg.norm(hi - lo)) / 2, 0.5)
        cam = self.plotter.renderer.GetActiveCamera()
        d = np.array(cam.GetPosition()) - np.array(cam.GetFocalPoint())
        d /= max(np.linalg.norm(d), 1e-9)
        dist = radius / math.sin(math.radians(cam.GetViewAngle()) / 2) * 1.05
        cam.SetFocalPoint(*centre)
        cam.SetPosition(*(centre + d * dist))
        cam.SetViewUp(0, 1, 0)
        self._clip_dirty = True
        self.schedule()

    # ------------------------------------------------------------------ updating
    def uid(self) -> str | None:
        return self.variant_uid or self.doc.current_uid

    def _state_changed(self, uid: str) -> None:
        """Redraw for a state change of the shown variant or a moved ghost, not per progress tick."""
        rt = self.doc.rt(uid)
        shown = uid == self.uid()
        sig = (rt.state if shown else rt.state == "ready", tuple(self.doc.final_pose(uid) or ()))
        if self._seen_state.get(uid) != sig:
            self._seen_state[uid] = sig
            self._clip_dirty = True
            self._static_dirty = True
            self.schedule(later=True)   # not the edit being dragged: never a render inside it

    def _take_shown_changed(self, uid: str) -> None:
        if uid == self.uid():
            self.schedule()  # new frames of the same scene: no static update, no clipping reset

    def _analysis_changed(self, uid: str) -> None:
        if uid == self.uid():
            self.schedule()  # the contact highlight arrived (read per frame)

    def _changed(self, *_: Any) -> None:
        self._clip_dirty = True
        self._static_dirty = True
        self.schedule()

    def schedule(self, *_: Any, later: bool = False) -> None:
        """Ask for a redraw at the next event-loop turn (several changes -> one render). During a
        live edit (a timing drag) and playback the change renders at once instead, so the frame
        goes out with the same window flush as the edited curve or the moved playhead; ``later``:
        a change from elsewhere (a ghost's pose, another variant's state) waits its turn."""
        if (self.doc.live or self.doc.playing) and self.isVisible() and not self._rendering \
                and not later:
            self._rendering = True
            try:
                self.render_now()
            finally:
                self._rendering = False
            return
        if not self._pending:
            self._pending = True
            # a 1 ms timer, not a 0 ms one: zero timers run in the same pass as the event that
            # queued them, so a click handler and the render it asks for would block as one
            QTimer.singleShot(1, self._scheduled_render)

    def _scheduled_render(self) -> None:
        """A queued render; one that comes right behind another render waits a moment first, so
        input and timers get a turn (queued renders back to back hold the UI thread for their sum)."""
        if not self._pending:
            return
        if (time.perf_counter() - self._last_render_end < 0.005 and not self.doc.live
                and not self.doc.playing):
            QTimer.singleShot(RENDER_BREATH_MS, self.render_now)
            return
        self.render_now()

    def _take_changed(self, uid: str) -> None:
        if uid == self.uid():
            self._sources.clear()
            if self.baker is not None:
                self._bake_timer.start()

    def _bake_current(self) -> None:
        src = self.current_source()
        if src is not None and self.baker is not None and not src.complete:
            self.baker.bake(src)

    def current_take(self) -> Any:
        uid = self.uid()
        if uid is None or self.doc.rt(uid).state != "ready":
            return None
        return self.doc.take(uid)

    def current_source(self) -> FrameSource | None:
        take = self.current_take()
        if take is None or self.doc.body is None:
            return None
        src = self._sources.get(id(take))
        if src is None:
            self._sources.clear()
            src = FrameSource(take, self.doc.body)
            self._sources[id(take)] = src
        return src

    def _start_body(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        body = self.doc.body
        if body is None:
            return None, None
        key = (id(body), tuple(self.doc.scene.human.betas), tuple(self.doc.scene.human.position),
               self.doc.scene.human.heading)
        if self._start_cache is not None and self._start_cache[0] == key:
            return self._start_cache[1]
        pose, transl = self.doc.start_pose()
        with torch.no_grad():
            out = body(torch.tensor([self.doc.scene.human.betas], dtype=torch.float32),
                       torch.as_tensor(pose)[None], torch.as_tensor(transl)[None])
        res = (out.vertices[0].numpy(), out.joints[0].numpy())
        self._start_cache = (key, res)
        return res

    def render_now(self) -> None:
        """Bring the actors up to date with the document and render once. Only the body points,
        normals and the object matrix change per frame; the rest only when the scene, the
        variants or the shown take change."""
        self._pending = False
        if getattr(self.plotter, "_closed", False):
            return
        self._sync_actors()
        if self._clip_dirty:  # not per frame: bounds of every actor cost a few ms
            self._clip_dirty = False
            ren = self.plotter.renderer
            ren.ResetCameraClippingRange()
            near, far = ren.GetActiveCamera().GetClippingRange()
            ren.GetActiveCamera().SetClippingRange(near * 0.5, far * 1.5)  # room for the motion
        t0 = time.perf_counter()
        self.plotter._render()
        now = time.perf_counter()
        self._last_render_end = now
        self.last_render_s = now - t0
        self.render_count += 1
        self.frameRendered.emit(now)

    def _sync_actors(self) -> None:
        """The actors up to date with the document (what a render draws), without rendering."""
        doc, r = self.doc, self.renderer
        src = self.current_source()
        skey = None if src is None else (src.n, float(src.take.fps))
        if self._static_dirty or skey != self._static_src:
            self._static_dirty = False
            self._static_src = skey
            self._update_static(src)
        r.set_decorations(not (doc.live or doc.playing))  # mid-drag / playing: no ghosts, handles
        if src is not None:
            f = min(doc.frame, src.n - 1)
            verts, joints = src.frame(f)
            r.show_body(verts, joints, contact=src.contact(f), normals=src.normals(f))
            r.set_object_matrix(src.object_matrix(f))
        else:
            joints = self._start_body()[1]
        if self.follow_hand is not None and joints is not None:
            self._aim_at(np.asarray(joints[RIGHT_WRIST], dtype=np.float64), self.follow_hand)

    def _aim_at(self, point: np.ndarray, dist: float) -> None:
        """Keep the view direction, look at ``point`` from ``dist`` metres (the hand close-up)."""
        cam = self.plotter.renderer.GetActiveCamera()
        d = np.array(cam.GetPosition()) - np.array(cam.GetFocalPoint())
        d /= max(np.linalg.norm(d), 1e-9)
        cam.SetFocalPoint(*point)
        cam.SetPosition(*(point + d * dist))
        self._clip_dirty = True

    def _update_static(self, src: FrameSource | None) -> None:
        doc, r = self.doc, self.renderer
        scene = doc.scene
        try:
            mesh = doc.object_mesh()
            o = scene.object
            r.set_object_mesh(mesh, key=(o.source, o.seed) + ((o.units,) if o.units != "m" else ()))
        except Exception:  # noqa: BLE001 - a bad mesh never reaches the doc; keep drawing the rest
            pass
        r.set_table(scene.table)
        r.set_body(doc.body)
        init = _matrix(scene.object.position, scene.object.rotation)
        uid = self.uid()
        v = doc.variant(uid)
        if src is not None:
            r.set_text(f"{v.name if v else ''}   {src.n} frames at {src.take.fps:g} fps"
                       if self.interactive else "")
        else:
            verts, joints = self._start_body()
            r.show_body(verts, joints, contact=False)
            r.set_object_matrix(init)
            state = doc.rt(uid).state if uid else ""
            label = {"outdated": "scene changed: motion outdated (Generate)", "generating": "generating…",
                     "queued": "queued…", "failed": "generation failed"}.get(
                state, "scene set-up: pick a task, then Sample")
            r.set_text(f"{v.name + ':  ' if v and self.interactive else ''}{label}")
        r.set_handles(scene, init, visible=self.interactive and not doc.playing)
        if self.interactive:
            ghosts = [(w.uid, pose6_matrix(fp), w.colour, w.uid == uid)
                      for w in doc.visible_variants() if (fp := doc.final_pose(w.uid)) is not None]
        else:
            fp = doc.final_pose(v.uid) if v is not None else None
            ghosts = [(v.uid, pose6_matrix(fp), v.colour, True)] if fp is not None and src is None else []
        if self.interactive:
            labels = [self._ghost_label(w) for w in doc.visible_variants() if doc.final_pose(w.uid) is not None]
        else:
            labels = [self._ghost_label(v)] if ghosts else []
        r.set_ghosts(ghosts, labels)
        self._update_ik_handles()

    def _ghost_label(self, v: Any) -> str:
        plan = v.plan
        edited = plan is not None and plan.keypose is not None
        return f"final object pose, {v.name}" + (" (edited grasp)" if edited else "")

    def _update_ik_handles(self) -> None:
        """The IK handles of the edited keyframe (none when editing is off or not possible)."""
        handles = joints = None
        key = self.keypose_key
        if key == START_KEY and self.interactive and not self.doc.playing:
            sk, ed = self.doc.start_pose_key(), self.doc.key_pose_editor()
            if sk is not None and ed is not None:
                handles = ed.pose_handles(*sk)
                joints = self._start_body()[1]
        elif key is not None and self.interactive and not self.doc.playing:
            uid = self.uid()
            handles = self.doc.key_pose_handles(uid, key)
            plan, ed = self.doc.editable_plan(uid), self.doc.key_pose_editor()
            if handles is not None and plan is not None and ed is not None:
                joints = ed.joints(plan, key)
        self._ik_shown = handles or {}
        active = self._drag["role"][3:] if self._drag and self._drag["role"].startswith("ik:") else None
        self.renderer.set_ik_handles(handles, joints, active)

    def set_key_pose_editing(self, key: int | None) -> None:
        """Show the IK handles of grasp keyframe ``key`` (0 initial, 1 final, ``START_KEY`` the
        chosen start pose; None: hide them)."""
        self.keypose_key = None if key is None else int(key)
        self._static_dirty = True
        self.schedule()

    def ik_handle_positions(self) -> dict[str, np.ndarray]:
        """Handle name -> world position of the IK handles on show (tests, tools)."""
        return dict(self._ik_shown)

    def apply_options(self) -> None:
        self.renderer.apply_options()
        self._start_cache = None
        self._static_dirty = True
        self.schedule()

    # ------------------------------------------------------------------ placement drags
    @property
    def dragging(self) -> bool:
        return self._drag is not None

    def _floor_hit(self, x: float, y: float, height: float) -> np.ndarray | None:
        o, d = world_ray(self.plotter.renderer, x, y)
        return ray_plane_y(o, d, height)

    def begin_drag(self, x: int, y: int) -> bool:
        """Left press at VTK display (x, y): start a drag if a handle is under it."""
        if not self.interactive:
            return False
        if self._begin_ik_drag(x, y):
            return True
        self.picker.Pick(x, y, 0, self.plotter.renderer)
        actor = self.picker.GetActor()
        role = self.renderer.actor_role(actor) if actor is not None else None
        if role is None:
            return False
        showing_motion = self.current_source() is not None
        if role == "body" and showing_motion:
            return False  # the posed body of a motion is not a handle
        hit = np.array(self.picker.GetPickPosition())
        sc = self.doc.scene
        d: dict[str, Any] = {"role": role, "token": self.doc.begin_drag(), "moved": False}
        if role == "object":
            d["plane"] = hit[1]
            d["offset"] = np.array(sc.object.position) - hit
        elif role == "yaw_ring":
            c = np.array(sc.object.position)
            d["plane"] = hit[1]
            d["a0"] = math.atan2(hit[0] - c[0], hit[2] - c[2])
            rot = np_axis_angle_to_matrix(sc.object.rotation)
            d["yaw0"] = math.atan2(rot[0, 2], rot[2, 2])
        elif role in ("start", "body"):
            g = self._floor_hit(x, y, 0.0)
            if g is None:
                return False
            d["plane"] = 0.0
            d["offset"] = np.array([sc.human.position[0], 0, sc.human.position[1]]) - g
        elif role == "heading":
            d["plane"] = 0.0
        elif role.startswith("ghost:"):
            v = self.doc.variant(role[6:])
            fp = self.doc.final_pose(v.uid) if v is not None else None
            if fp is None:
                return False
            d["uid"] = v.uid
            d["plane"] = float(fp[1])
            d["pose0"] = list(fp)
            g = self._floor_hit(x, y, d["plane"])
            d["offset"] = np.array(fp[:3]) - (g if g is not None else hit)
        self._drag = d
        self.dragStarted.emit(role)
        return True

    IK_PICK_PX = 14

    def _begin_ik_drag(self, x: float, y: float) -> bool:
        """A press within ``IK_PICK_PX`` of an IK handle's centre (on screen: a handle inside the
        body is still picked) starts dragging it."""
        if not self._ik_shown or self.keypose_key is None:
            return False
        ren = self.plotter.renderer
        best, best_d = None, self.IK_PICK_PX * self.plotter.devicePixelRatioF()
        for name, p in self._ik_shown.items():
            px, py = display_point(ren, p)
            dd = math.hypot(px - x, py - y)
            if dd <= best_d:
                best, best_d = name, dd
        uid = self.uid()
        base = self.doc.start_pose_base() if self.keypose_key == START_KEY else self.doc.editable_plan(uid)
        if best is None or base is None:
            return False
        cam = ren.GetActiveCamera()
        normal = np.array(cam.GetFocalPoint()) - np.array(cam.GetPosition())
        normal /= max(np.linalg.norm(normal), 1e-12)
        p0 = np.asarray(self._ik_shown[best], dtype=np.float64)
        hit = self._view_plane_hit(x, y, p0, normal)
        self._drag = {"role": f"ik:{best}", "token": self.doc.begin_drag(), "moved": False, "uid": uid,
                      "key": self.keypose_key, "base": base, "p0": p0, "normal": normal,
                      "offset": p0 - (hit if hit is not None else p0)}
        self.doc.begin_live()   # a continuous edit: each move draws at once, the analysis waits
        self.dragStarted.emit(f"ik:{best}")
        return True

    def _view_plane_hit(self, x: float, y: float, point: np.ndarray, normal: np.ndarray) -> np.ndarray | None:
        o, d = world_ray(self.plotter.renderer, x, y)
        den = float(d @ normal)
        if abs(den) < 1e-9:
            return None
        return o + d * float((point - o) @ normal) / den

    def _ik_drag_to(self, d: dict, x: float, y: float) -> None:
        from toho_core.errors import InputError
        hit = self._view_plane_hit(x, y, d["p0"], d["normal"])
        if hit is None:
            return
        target = hit + d["offset"]
        edit = {"key": d["key"], "kind": d["role"][3:], "target": [float(v) for v in target]}
        try:
            if d["key"] == START_KEY:
                edit["key"] = 0
                self.doc.edit_start_pose(edit, d["token"], d["base"])
                d["moved"] = True
                self.keyPoseEdited.emit("")   # the start of every variant's motion
                return
            self.doc.edit_key_pose(d["uid"], edit, d["token"], d["base"])
        except InputError as e:   # out of reach, past a joint's range: the last allowed pose stays
            self.keyPoseRefused.emit(str(e))
            return
        d["moved"] = True
        self.keyPoseEdited.emit(d["uid"])

    def drag_to(self, x: int, y: int) -> None:
        d = self._drag
        if d is None:
            return
        if d["role"].startswith("ik:"):
            self._ik_drag_to(d, x, y)
            return
        p = self._floor_hit(x, y, d["plane"])
        if p is None:
            return
        role, tok = d["role"], d["token"]
        doc = self.doc
        d["moved"] = True
        if role == "object":
            q = p + d["offset"]
            doc.move_object_on_surface(float(q[0]), float(q[2]), tok)
        elif role == "yaw_ring":
            c = np.array(doc.scene.object.position)
            a = math.atan2(p[0] - c[0], p[2] - c[2])
            doc.rotate_object_yaw(d["yaw0"] + (a - d["a0"]), tok)
        elif role in ("start", "body"):
            q = p + d["offset"]
            doc.set_human(position=(float(q[0]), float(q[2])), token=tok, text="Move start position")
        elif role == "heading":
            h = doc.scene.human.position
            dx, dz = p[0] - h[0], p[2] - h[1]
            if dx * dx + dz * dz > 1e-4:
                doc.set_human(heading=math.atan2(dx, dz), token=tok, text="Turn heading")
        elif role.startswith("ghost:"):
            q = p + d["offset"]
            pose = [float(q[0]), d["pose0"][1], float(q[2])] + d["pose0"][3:]
            doc.pin_final_pose(d["uid"], pose, token=tok)

    def end_drag(self) -> None:
        d, self._drag = self._drag, None
        if d is not None:
            if d["role"].startswith("ik:"):
                self._static_dirty = True   # the handle back to its normal size
                self.doc.end_live()
            self.dragFinished.emit(d["role"])

    # ------------------------------------------------------------------ test / tool helpers
    def widget_point(self, world) -> QPoint:
        """Qt widget coordinates of a world point (for tests and tools that drive the mouse)."""
        x, y = display_point(self.plotter.renderer, np.asarray(world, dtype=np.float64))
        dpr = self.plotter.devicePixelRatioF()
        h = self.plotter.render_window.GetSize()[1]
        return QPoint(int(round(x / dpr)), int(round((h - y) / dpr)))

    def look_from(self, focus: Any, direction: Any, dist: float) -> np.ndarray:
        """Look at ``focus`` from ``dist`` m along ``direction`` (world), render; returns the
        screen's up direction in the world (3,) (tests, tools and the benchmark drag along it)."""
        cam = self.plotter.renderer.GetActiveCamera()
        d = np.asarray(direction, dtype=np.float64) / np.linalg.norm(direction)
        cam.SetFocalPoint(*focus)
        cam.SetPosition(*(np.asarray(focus, dtype=np.float64) + dist * d))
        cam.SetViewUp(0, 1, 0)
        self.plotter.renderer.ResetCameraClippingRange()
        self.render_now()
        up = np.array([0.0, 1.0, 0.0]) - d[1] * d
        return up / np.linalg.norm(up)

    def screenshot(self) -> np.ndarray:
        self.render_now()
        return self.plotter.screenshot(return_img=True)

    def close_plotter(self) -> None:
        self._bake_timer.stop()
        try:
            self.plotter.close()
        except Exception:  # noqa: BLE001
            pass

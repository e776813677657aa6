"""All 3D drawing of the studio: builds pyvista actors once and updates them in place per frame.

One ``SceneRenderer`` draws one viewport (one pyvista renderer): the floor grid, the table, the
object, the body (smooth-shaded, with per-vertex normals recomputed in numpy into the same VTK
arrays), optional skeleton and markers, the contact highlight on the right hand and the object,
final-pose ghosts, and the placement handles. Per frame only points/normals arrays and actor
matrices change; meshes are rebuilt only when their topology changes (new body, object or table).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyvista as pv
import trimesh
import vtk
from vtk.util.numpy_support import vtk_to_numpy

from toho_core.scene import Scene

from ..model import assets
from ..model.frames import NormalsOp

BODY_RGB = np.array([196, 170, 150], np.uint8)
HAND_CONTACT_RGB = np.array([255, 70, 50], np.uint8)
OBJECT_COLOUR = "#7fa7d9"
OBJECT_CONTACT_COLOUR = "#ff7a50"
TABLE_COLOUR = "#b08d68"
FLOOR_COLOUR = "#e9e9ec"
GRID_COLOUR = "#b8b8c0"
HANDLE_COLOUR = "#ffcc33"
START_COLOUR = "#33aa66"
BACKGROUND = ("#fdfdff", "#c9d3e0")
RIGHT_WRIST = 21
# key-pose IK handles (toho_core.keypose): colour and radius per handle
IK_COLOURS = {"hand_r": "#ff1f5a", "hand_l": "#00a0e0", "foot_r": "#7cc242", "foot_l": "#7cc242",
              "pelvis": "#ffcc33", "look": "#9e4cd6"}
IK_RADIUS_M = 0.04
IK_BODY_OPACITY = 0.5   # the body while its key pose is edited: the handles and skeleton show through
KEYFRAME_COLOUR = "#6b4c9a"


@dataclass
class DisplayOptions:
    skeleton: bool = False
    markers: bool = False
    contact: bool = True
    ghosts: bool = True
    handles: bool = True


def _faces_vtk(faces: np.ndarray) -> np.ndarray:
    f = np.asarray(faces, dtype=np.int64)
    return np.hstack([np.full((len(f), 1), 3, np.int64), f]).ravel()


def pv_mesh(mesh: trimesh.Trimesh) -> pv.PolyData:
    """A pyvista copy of a trimesh (geometry only; no metadata)."""
    return pv.PolyData(np.asarray(mesh.vertices, dtype=np.float32), _faces_vtk(mesh.faces))


def _matrix(position, rotation_aa) -> np.ndarray:
    m = np.eye(4)
    aa = np.asarray(rotation_aa, dtype=np.float64)
    th = float(np.linalg.norm(aa))
    if th > 1e-12:
        m[:3, :3] = trimesh.transformations.rotation_matrix(th, aa / th)[:3, :3]
    m[:3, 3] = position
    return m


def pose6_matrix(pose6) -> np.ndarray:
    """x y z rx ry rz (axis-angle) -> 4x4."""
    return _matrix(pose6[:3], pose6[3:6])


class _LiveMesh:
    """A PolyData whose points (and normals, colours) are numpy views into its VTK arrays."""

    def __init__(self, points: np.ndarray, faces: np.ndarray | None = None, lines: np.ndarray | None = None,
                 normals: bool = False, colours: np.ndarray | None = None) -> None:
        pts = np.ascontiguousarray(points, dtype=np.float32)
        if faces is not None:
            self.mesh = pv.PolyData(pts.copy(), _faces_vtk(faces))
        else:
            self.mesh = pv.PolyData(pts.copy())
            if lines is not None:
                self.mesh.lines = lines
        self.points = vtk_to_numpy(self.mesh.GetPoints().GetData())
        self.normals = None
        self.normal_op = None
        if normals and faces is not None:
            self.normal_op = NormalsOp(faces, len(pts))
            arr = self.normal_op(pts)
            self.mesh.point_data["Normals"] = arr
            self.mesh.point_data.active_normals_name = "Normals"
            self.normals = vtk_to_numpy(self.mesh.GetPointData().GetNormals())
        self.colours = None
        if colours is not None:
            self.mesh.point_data["rgb"] = np.ascontiguousarray(colours, dtype=np.uint8)
            self.colours = vtk_to_numpy(self.mesh.GetPointData().GetArray("rgb"))

    def update(self, points: np.ndarray, normals: np.ndarray | None = None) -> None:
        """New points; normals given (baked) or computed here."""
        self.points[:] = points
        self.mesh.GetPoints().Modified()
        if self.normal_op is not None:
            if normals is not None:
                self.normals[:] = normals
            else:
                self.normal_op(self.points, out=self.normals)
            self.mesh.GetPointData().GetNormals().Modified()
        self.mesh.Modified()

    def colours_modified(self) -> None:
        self.mesh.GetPointData().GetArray("rgb").Modified()
        self.mesh.Modified()


class SceneRenderer:
    """Draws the scene (and optionally a take's frame) into one pyvista renderer of ``plotter``."""

    def __init__(self, plotter: Any, subplot: tuple[int, int] | None = None,
                 options: DisplayOptions | None = None, interactive_handles: bool = True) -> None:
        self.plotter = plotter
        self.subplot = subplot
        self.options = options or DisplayOptions()
        self.interactive_handles = interactive_handles
        self.actors: dict[str, Any] = {}
        self.body_key: Any = None
        self.body_mesh: _LiveMesh | None = None
        self.skel_mesh: _LiveMesh | None = None
        self.marker_mesh: _LiveMesh | None = None
        self.rhand_ids: np.ndarray | None = None
        self.marker_ids: np.ndarray | None = None
        self.parents: np.ndarray | None = None
        self.object_key: Any = None
        self.object_mesh: trimesh.Trimesh | None = None
        self.ghosts: dict[str, Any] = {}
        self._ghost_mapper: Any = None
        self._contact_on = False
        self._handles_on = False
        self._decorations = True
        self._table_key: Any = None
        self._text = None
        self._ghost_labels: Any = None
        self._ghost_label_key: Any = None
        self.ghost_label_texts: list[str] = []
        self.ik_handles: dict[str, Any] = {}
        self._build_static()

    # ------------------------------------------------------------------ plumbing
    @property
    def renderer(self) -> Any:
        if self.subplot is None:
            return self.plotter.renderer
        return self.plotter.renderers[self.plotter.renderers.loc_to_index(self.subplot)]

    def _activate(self) -> None:
        if self.subplot is not None:
            self.plotter.subplot(*self.subplot)

    def _add(self, name: str, mesh: Any, **kw: Any) -> Any:
        self._activate()
        kw.setdefault("reset_camera", False)
        kw.setdefault("render", False)
        kw.setdefault("pickable", False)
        actor = self.plotter.add_mesh(mesh, name=f"{name}-{id(self)}", **kw)
        self.actors[name] = actor
        return actor

    def _remove(self, name: str) -> None:
        actor = self.actors.pop(name, None)
        if actor is not None:
            self.renderer.RemoveActor(actor)

    def _visible(self, name: str, on: bool) -> None:
        a = self.actors.get(name)
        if a is not None:
            a.SetVisibility(bool(on))

    # ------------------------------------------------------------------ static parts
    def _lights(self) -> None:
        """Two lights (a headlight and a key light from above) instead of pyvista's five-light
        kit: every lit fragment pays per light on a software renderer."""
        ren = self.renderer
        ren.RemoveAllLights()
        head = vtk.vtkLight()
        head.SetLightTypeToHeadlight()
        head.SetIntensity(0.55)
        key = vtk.vtkLight()
        key.SetLightTypeToSceneLight()
        key.SetPosition(-2.0, 4.0, 3.0)
        key.SetFocalPoint(0.0, 0.5, -1.0)
        key.SetIntensity(0.6)
        ren.AddLight(head)
        ren.AddLight(key)

    def _build_static(self) -> None:
        self._activate()
        self.plotter.set_background(BACKGROUND[0], top=BACKGROUND[1])
        self._lights()
        floor = pv.Plane(center=(0, -0.002, 0), direction=(0, 1, 0), i_size=12, j_size=12)
        self._add("floor", floor, color=FLOOR_COLOUR, lighting=False)  # flat: cheap and calm
        lines = []
        for k in np.arange(-6, 6.01, 0.5):
            lines += [[-6, 0, k], [6, 0, k], [k, 0, -6], [k, 0, 6]]
        pts = np.asarray(lines, np.float32)
        cells = np.hstack([[2, 2 * i, 2 * i + 1] for i in range(len(pts) // 2)])
        grid = pv.PolyData(pts, lines=cells)
        self._add("grid", grid, color=GRID_COLOUR, line_width=1, lighting=False)
        axes = pv.PolyData(np.array([[0, 0.001, 0], [0.5, 0.001, 0], [0, 0.001, 0], [0, 0.001, 0.5]],
                                    np.float32), lines=np.array([2, 0, 1, 2, 2, 3]))
        axes.point_data["c"] = np.array([[220, 60, 60], [220, 60, 60], [60, 90, 220], [60, 90, 220]],
                                        np.uint8)
        self._add("axes", axes, scalars="c", rgb=True, line_width=3, lighting=False, show_scalar_bar=False)
        self._text = self.plotter.add_text(" ", position="upper_left", font_size=10, color="#303040",
                                           name=f"text-{id(self)}", render=False)

    def set_text(self, text: str) -> None:
        t = self._text
        if t is None:
            return
        if isinstance(t, vtk.vtkCornerAnnotation):
            t.SetText(2, text)  # 2 = upper left
        else:
            t.SetInput(text)

    def style_text(self, font_size: int, box: bool = False) -> None:
        """The corner text at ``font_size`` points, on a framed light box when ``box`` (preview
        videos: legible over any background, and the box is where the frame counter is)."""
        t = self._text
        if t is None:
            return
        if isinstance(t, vtk.vtkCornerAnnotation):
            t.SetMinimumFontSize(int(font_size))
            t.SetMaximumFontSize(int(font_size))
        prop = t.GetTextProperty()
        prop.SetFontSize(int(font_size))
        prop.SetBackgroundColor(1.0, 1.0, 1.0)
        prop.SetBackgroundOpacity(0.8 if box else 0.0)
        prop.SetFrame(bool(box))
        prop.SetFrameColor(0.6, 0.6, 0.7)

    # ------------------------------------------------------------------ scene parts
    def set_table(self, table: Any) -> None:
        key = (table.enabled, tuple(table.centre), tuple(table.size), table.height)
        if key == self._table_key:
            return
        self._table_key = key
        self._remove("table_top")
        self._remove("table_legs")
        if not table.enabled:
            return
        top, legs = assets.table_meshes(table.centre, table.size, table.height)
        self._add("table_top", pv_mesh(top), color=TABLE_COLOUR, specular=0.2, pickable=True)
        self._add("table_legs", pv_mesh(legs), color="#8c6e52")

    def set_object_mesh(self, mesh: trimesh.Trimesh, key: Any = None) -> None:
        key = key if key is not None else id(mesh)
        if key == self.object_key:
            return
        self.object_key = key
        self.object_mesh = mesh
        self._remove("object")
        pm = pv_mesh(mesh)
        self._add("object", pm, color=OBJECT_COLOUR, smooth_shading=True, specular=0.4,
                  pickable=self.interactive_handles)
        for uid in list(self.ghosts):  # ghosts share the object's shape
            self._remove(f"ghost:{uid}")
        self.ghosts.clear()
        # one mapper for every ghost: a new variant's ghost is a bare actor (no mesh copy, no new
        # mapper; a few hundred microseconds instead of ~4 ms each)
        gm = pm.compute_normals(auto_orient_normals=False, split_vertices=False)
        self._ghost_mapper = vtk.vtkPolyDataMapper()
        self._ghost_mapper.SetInputData(gm)
        self._ghost_mapper.ScalarVisibilityOff()
        self._build_handles(mesh)

    def set_object_matrix(self, m: np.ndarray) -> None:
        a = self.actors.get("object")
        if a is not None:
            a.user_matrix = m

    def _build_handles(self, mesh: trimesh.Trimesh) -> None:
        self._remove("yaw_ring")
        if not self.interactive_handles:
            return
        r = float(max(mesh.extents[0], mesh.extents[2]) * 0.75 + 0.05)
        ring = pv.ParametricTorus(ringradius=r, crosssectionradius=0.008)
        ring.rotate_x(90, inplace=True)  # torus lies in the xz plane
        self._add("yaw_ring", ring, color=HANDLE_COLOUR, pickable=True, ambient=0.5)

    def set_handles(self, scene: Scene, object_matrix: np.ndarray, visible: bool) -> None:
        """Yaw ring at the object's base; start disc and heading arrow at the start human."""
        on = visible and self.options.handles and self.interactive_handles
        self._handles_on = on
        on = on and self._decorations
        ring = self.actors.get("yaw_ring")
        if ring is not None and self.object_mesh is not None:
            m = np.eye(4)
            m[:3, 3] = object_matrix[:3, 3]
            low = (np.asarray(self.object_mesh.vertices) @ object_matrix[:3, :3].T)[:, 1].min()
            m[1, 3] += low + 0.01
            ring.user_matrix = m
            ring.SetVisibility(on)
        if "start_disc" not in self.actors and self.interactive_handles:
            disc = pv.Disc(inner=0.22, outer=0.28, normal=(0, 1, 0), c_res=48)
            self._add("start_disc", disc, color=START_COLOUR, pickable=True, lighting=False)
            arrow = pv.Arrow(start=(0, 0, 0), direction=(0, 0, 1), scale=0.55, tip_length=0.3,
                             tip_radius=0.12, shaft_radius=0.04)
            self._add("heading_arrow", arrow, color=START_COLOUR, pickable=True)
        h = scene.human
        m = np.eye(4)
        c, s = math.cos(h.heading), math.sin(h.heading)
        m[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
        m[:3, 3] = (h.position[0], 0.01, h.position[1])
        for name in ("start_disc", "heading_arrow"):
            a = self.actors.get(name)
            if a is not None:
                a.user_matrix = m
                a.SetVisibility(on)

    def set_decorations(self, on: bool) -> None:
        """Show or hide the ghosts and handles together (hidden during a live timing drag)."""
        on = bool(on)
        if on == self._decorations:
            return
        self._decorations = on
        for a in self.ghosts.values():
            a.SetVisibility(on and self.options.ghosts)
        if self._ghost_labels is not None:
            self._ghost_labels.SetVisibility(on and self.options.ghosts)
        for name in ("yaw_ring", "start_disc", "heading_arrow"):
            a = self.actors.get(name)
            if a is not None:
                a.SetVisibility(on and self._handles_on)

    # ------------------------------------------------------------------ ghosts
    def set_ghosts(self, ghosts: list[tuple[str, np.ndarray, str, bool]],
                   labels: list[str] | None = None) -> None:
        """(uid, 4x4 final pose, colour, current) per variant; drawn translucent, each with its
        label above it (``labels``, e.g. "final object pose, Variant 3") when given."""
        if self.object_mesh is None:
            return
        self._set_ghost_labels(ghosts if self.options.ghosts else [], labels)
        want = {g[0] for g in ghosts} if self.options.ghosts else set()
        for uid in list(self.ghosts):
            if uid not in want:
                self._remove(f"ghost:{uid}")
                del self.ghosts[uid]
        if not self.options.ghosts:
            return
        for uid, m, colour, current in ghosts:
            a = self.ghosts.get(uid)
            if a is None:
                a = pv.Actor(mapper=self._ghost_mapper)
                a.prop.interpolation = "gouraud"
                a.SetPickable(self.interactive_handles)
                self._activate()
                self.renderer.AddActor(a)
                self.actors[f"ghost:{uid}"] = a
                self.ghosts[uid] = a
            a.user_matrix = m
            a.prop.color = colour
            a.prop.opacity = 0.55 if current else 0.3
            a.SetVisibility(self._decorations)

    def _set_ghost_labels(self, ghosts: list[tuple[str, np.ndarray, str, bool]],
                          labels: list[str] | None) -> None:
        """One text label over each ghost (rebuilt only when a label or a ghost moves)."""
        if not labels or self.object_mesh is None:
            pts, texts = np.zeros((0, 3)), []
        else:
            top = float(np.asarray(self.object_mesh.vertices)[:, 1].max())
            # stacked 5 cm apart: the final poses of one task's variants lie close together
            pts = np.array([m[:3, 3] + m[:3, :3] @ np.array([0.0, top, 0.0]) + [0, 0.04 + 0.05 * i, 0]
                            for i, (_, m, _, _) in enumerate(ghosts)]) if ghosts else np.zeros((0, 3))
            texts = list(labels[:len(ghosts)])
        key = (tuple(texts), np.round(pts, 4).tobytes())
        if key == self._ghost_label_key:
            return
        self._ghost_label_key = key
        self.ghost_label_texts = texts
        if self._ghost_labels is not None:
            self.renderer.RemoveActor(self._ghost_labels)
            self._ghost_labels = None
        if not texts:
            return
        self._activate()
        self._ghost_labels = self.plotter.add_point_labels(
            pts, texts, name=f"ghost-labels-{id(self)}", font_size=11, point_size=1,
            show_points=False, shape_opacity=0.6, shape_color="white", text_color="#303040",
            always_visible=True, render=False, reset_camera=False)
        self._ghost_labels.SetVisibility(self._decorations)

    # ------------------------------------------------------------------ key-pose handles
    def set_ik_handles(self, handles: dict[str, np.ndarray] | None, joints: np.ndarray | None = None,
                       active: str | None = None) -> None:
        """Spheres at the IK handles of the keyframe being edited (``handles``: name -> (3,)
        world position; None hides them), its skeleton (``joints`` (55, 3)) as purple lines and a
        line from the head to the look-at handle; ``active`` is drawn larger (being dragged)."""
        on = handles is not None and self.interactive_handles
        if on and not self.ik_handles:
            for name, colour in IK_COLOURS.items():
                a = self._add(f"ik:{name}", pv.Sphere(radius=IK_RADIUS_M, theta_resolution=16,
                                                     phi_resolution=12),
                              color=colour, pickable=True, ambient=0.35)
                self.ik_handles[name] = a
        for name, a in self.ik_handles.items():
            if not on or name not in handles:
                a.SetVisibility(False)
                continue
            m = np.eye(4) * (1.4 if name == active else 1.0)
            m[3, 3] = 1.0
            m[:3, 3] = handles[name]
            a.user_matrix = m
            a.SetVisibility(True)
        body = self.actors.get("body")
        if body is not None:
            body.prop.opacity = IK_BODY_OPACITY if on else 1.0
        self._remove("ik_skeleton")
        self._remove("ik_look_line")
        if on and joints is not None and self.parents is not None:
            nj = min(len(self.parents), len(joints))
            lines = np.hstack([[2, self.parents[j], j] for j in range(1, nj)])
            self._add("ik_skeleton", pv.PolyData(np.asarray(joints[:nj], np.float32), lines=lines),
                      color=KEYFRAME_COLOUR, line_width=3, lighting=False)
            if "look" in handles:
                self._add("ik_look_line", pv.Line(joints[15], handles["look"]),
                          color=IK_COLOURS["look"], line_width=1, lighting=False)

    # ------------------------------------------------------------------ body
    def set_body(self, body: Any) -> None:
        """Create the body, skeleton and marker actors for ``body`` (once per body model)."""
        key = (id(body), body.num_vertices if body is not None else 0)
        if key == self.body_key:
            return
        self.body_key = key
        for n in ("body", "skeleton", "joints", "markers"):
            self._remove(n)
        self.body_mesh = self.skel_mesh = self.marker_mesh = None
        if body is None:
            return
        faces = np.asarray(body.faces)
        nv = body.num_vertices
        rest = body.shaped_vertices(__import__("torch").zeros(1, 10))[0].detach().numpy()
        cols = np.tile(BODY_RGB, (nv, 1))
        self.body_mesh = _LiveMesh(rest, faces=faces, normals=True, colours=cols)
        a = self._add("body", self.body_mesh.mesh, scalars="rgb", rgb=True, show_scalar_bar=False,
                      specular=0.25, specular_power=20, pickable=self.interactive_handles)
        a.prop.interpolation = "phong"
        self.rhand_ids = np.asarray(body.rhand_ids.detach().cpu().numpy(), dtype=np.int64)
        self.marker_ids = np.asarray(body.marker_ids.detach().cpu().numpy(), dtype=np.int64)
        self.parents = np.asarray(body.parents.detach().cpu().numpy() if hasattr(body.parents, "numpy")
                                  else body.parents, dtype=np.int64)
        nj = len(self.parents)
        lines = np.hstack([[2, self.parents[j], j] for j in range(1, nj)])
        self.skel_mesh = _LiveMesh(np.zeros((nj, 3)), lines=lines)
        self._add("skeleton", self.skel_mesh.mesh, color="#1f3b73", line_width=3, lighting=False)
        self.joint_mesh = self.skel_mesh.mesh
        self._add("joints", self.skel_mesh.mesh, color="#1f3b73", point_size=7,
                  render_points_as_spheres=True, style="points")
        self.marker_mesh = _LiveMesh(np.zeros((len(self.marker_ids), 3)))
        self._add("markers", self.marker_mesh.mesh, color="#d62728", point_size=5,
                  render_points_as_spheres=True, style="points")
        self._contact_on = False
        self.apply_options()

    def show_body(self, vertices: np.ndarray | None, joints: np.ndarray | None,
                  contact: bool = False, normals: np.ndarray | None = None) -> None:
        """Move the body to ``vertices`` (V,3) / ``joints`` (55,3) (``normals`` (V,3) if baked);
        hide it if None."""
        if self.body_mesh is None:
            return
        if vertices is None:
            for n in ("body", "skeleton", "joints", "markers"):
                self._visible(n, False)
            return
        self.body_mesh.update(vertices, normals)
        self._visible("body", True)
        if self.options.skeleton and joints is not None:
            self.skel_mesh.update(joints)
        if self.options.markers:
            self.marker_mesh.update(vertices[self.marker_ids])
        self._visible("skeleton", self.options.skeleton and joints is not None)
        self._visible("joints", self.options.skeleton and joints is not None)
        self._visible("markers", self.options.markers)
        self.set_contact(contact)

    def set_contact(self, on: bool) -> None:
        on = bool(on) and self.options.contact
        if on == self._contact_on or self.body_mesh is None:
            return
        self._contact_on = on
        self.body_mesh.colours[self.rhand_ids] = HAND_CONTACT_RGB if on else BODY_RGB
        self.body_mesh.colours_modified()
        a = self.actors.get("object")
        if a is not None:
            a.prop.color = OBJECT_CONTACT_COLOUR if on else OBJECT_COLOUR

    def apply_options(self) -> None:
        self._visible("skeleton", self.options.skeleton)
        self._visible("joints", self.options.skeleton)
        self._visible("markers", self.options.markers)
        if not self.options.contact:
            self.set_contact(False)
        for a in self.ghosts.values():
            a.SetVisibility(self.options.ghosts)
        if self._ghost_labels is not None:
            self._ghost_labels.SetVisibility(self.options.ghosts)

    # ------------------------------------------------------------------ picking helpers
    def actor_role(self, actor: Any) -> str | None:
        """'object' | 'yaw_ring' | 'start' | 'heading' | 'ghost:<uid>' | 'ik:<handle>' | 'body' | None."""
        for name, a in self.actors.items():
            if a is actor:
                if name == "start_disc":
                    return "start"
                if name == "heading_arrow":
                    return "heading"
                if name in ("object", "yaw_ring", "body") or name.startswith(("ghost:", "ik:")):
                    return name
        return None

    def scene_bounds(self, scene: Scene, include_start: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Box around the table, object, shown body and (unless not wanted) the start position."""
        pts = [np.array(scene.object.position)]
        if include_start:
            pts += [[scene.human.position[0], 0, scene.human.position[1]],
                    [scene.human.position[0], 1.8, scene.human.position[1]]]
        t = scene.table
        if t.enabled:
            pts += [[t.centre[0] - t.size[0] / 2, 0, t.centre[1] - t.size[1] / 2],
                    [t.centre[0] + t.size[0] / 2, t.height, t.centre[1] + t.size[1] / 2]]
        if self.body_mesh is not None and self.actors.get("body") is not None \
                and self.actors["body"].GetVisibility():
            b = self.body_mesh.mesh.bounds
            pts += [[b[0], b[2], b[4]], [b[1], b[3], b[5]]]
        p = np.asarray(pts, dtype=np.float64)
        return p.min(0), p.max(0)


def world_ray(renderer: Any, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
    """Ray (origin, direction) through display pixel (x, y) (VTK coordinates: origin bottom-left)."""
    renderer.SetDisplayPoint(x, y, 0.0)
    renderer.DisplayToWorld()
    p0 = np.array(renderer.GetWorldPoint()[:4], dtype=np.float64)
    renderer.SetDisplayPoint(x, y, 1.0)
    renderer.DisplayToWorld()
    p1 = np.array(renderer.GetWorldPoint()[:4], dtype=np.float64)
    p0 = p0[:3] / p0[3]
    p1 = p1[:3] / p1[3]
    d = p1 - p0
    return p0, d / max(np.linalg.norm(d), 1e-12)


def ray_plane_y(origin: np.ndarray, direction: np.ndarray, y: float) -> np.ndarray | None:
    """Where the ray meets the horizontal plane at height ``y`` (None if parallel/behind)."""
    if abs(direction[1]) < 1e-9:
        return None
    t = (y - origin[1]) / direction[1]
    if t < 0:
        return None
    return origin + t * direction


def display_point(renderer: Any, world: np.ndarray) -> tuple[float, float]:
    """World point -> VTK display pixel (origin bottom-left)."""
    renderer.SetWorldPoint(float(world[0]), float(world[1]), float(world[2]), 1.0)
    renderer.WorldToDisplay()
    x, y, _ = renderer.GetDisplayPoint()
    return x, y

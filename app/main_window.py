"""TOHO Studio's main window: the viewport (or the side-by-side grid), docks for the scene, task,
body shape, variants, timeline and timing curve, menus, toolbar, shortcuts, status bar, settings.

A thin shell: every edit goes to the document (``app.model``), long work to ``app.workers``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from PySide6.QtCore import QByteArray, QSettings, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QCloseEvent, QDragEnterEvent, QDropEvent, QKeySequence
from PySide6.QtWidgets import (
    QDockWidget,
    QFileDialog,
    QLabel,
    QMainWindow,
    QMessageBox,
    QPushButton,
    QScrollArea,
    QStackedWidget,
    QTabWidget,
    QVBoxLayout,
    QWidget,
)

from toho_core.data.objects import UnitError
from toho_core.errors import BodyLoadError, InputError
from toho_core.export import format_options

from .model import assets, files
from .qt.autosave import Autosaver
from .qt.document import Document
from .qt.gc import MainThreadCollector
from .threads import wait_off_ui
from .views.dialogs import ask, choose, describe, error_box
from .views.export_dialog import ExportDialog
from .views.panels import BodyPanel, KeyPosePanel, ScenePanel, TaskPicker
from .views.render import DisplayOptions
from .views.side_by_side import SideBySide
from .views.timeline import Timeline
from .views.timing_editor import TimingPanel
from .views.variants_panel import VariantsPanel
from .views.viewport import Viewport
from .views.widgets import ProgressStrip
from .workers import Analyzer, FrameBaker, Generator, PipelineHost, bake_stale_takes, default_loader

APP_NAME = "TOHO Studio"
MAX_RECENT = 8
REPRO_TOL = 1e-4
MESH_FILTER = "Meshes (*.obj *.ply *.stl *.off *.glb *.gltf);;All files (*)"
SCENE_FILTER = "TOHO scenes (*.toho.json *.json);;All files (*)"


def settings() -> QSettings:
    return QSettings("TOHO", "TOHO Studio")


UNIT_NAMES = {"m": "Metres", "dm": "Decimetres", "cm": "Centimetres", "mm": "Millimetres",
              "in": "Inches"}


class MainWindow(QMainWindow):
    """The studio window over one Document."""

    errorShown = Signal(str, str)   # title, message (for tests and logs)
    _body_loaded = Signal(object)

    def __init__(self, loader: Callable[[], Any] | None = None, qsettings: QSettings | None = None,
                 autosave_s: float = 60.0, confirm_close: bool = True,
                 weights_dir: str | None = None, smplx_dir: str | None = None,
                 generate_in_process: bool = True) -> None:
        super().__init__()
        self.setObjectName("mainWindow")
        self.settings = qsettings or settings()
        self.confirm_close = confirm_close
        self.weights_dir = weights_dir
        self.doc = Document(self)
        self.options = DisplayOptions(
            skeleton=self._bool("view/skeleton", False), markers=self._bool("view/markers", False),
            contact=self._bool("view/contact", True), ghosts=self._bool("view/ghosts", True))
        smplx = smplx_dir if smplx_dir is not None else (self.settings.value("smplx_dir", "") or None)
        self.smplx_dir: str | None = smplx
        self._custom_loader = loader is not None
        self.host = PipelineHost(loader or default_loader(weights_dir, smplx), self)
        self.generator = Generator(self.doc, self.host, self, use_process=generate_in_process)
        self.baker = FrameBaker(self)
        self.analyzer = Analyzer(self.doc, parent=self)
        self.collector = MainThreadCollector(self)   # cyclic GC on this thread only (app/qt/gc.py)
        self.collector.start()
        self.autosaver = Autosaver(self.doc, autosave_s, parent=self)
        self.repro: dict[str, float] = {}
        self._last_progress_text = ""
        self.last_error: tuple[str, str] | None = None
        self.export_dialog: ExportDialog | None = None
        format_options("glb")  # the exporters load now (~0.1 s of imports), not on the UI
        self._build_central()   # thread when the export dialog first opens
        self._build_docks()
        self._build_actions()
        self._build_status()
        self._connect()
        self.setAcceptDrops(True)
        self.resize(1280, 800)
        geo = self.settings.value("window/geometry")
        if isinstance(geo, QByteArray):
            self.restoreGeometry(geo)
        st = self.settings.value("window/state")
        if isinstance(st, QByteArray):
            self.restoreState(st)
        self._update_title()
        self.autosaver.start()

    # ------------------------------------------------------------------ construction
    def _bool(self, key: str, default: bool) -> bool:
        v = self.settings.value(key, default)
        return v in (True, "true", "1", 1)

    def _build_central(self) -> None:
        self.stack = QStackedWidget()
        self.viewport = Viewport(self.doc, options=self.options, baker=self.baker)
        self.side = SideBySide(self.doc, options=self.options)  # its own camera, shared by its cards
        self.stack.addWidget(self.viewport)
        self.stack.addWidget(self.side)
        self.timeline = Timeline(self.doc)
        central = QWidget()
        cl = QVBoxLayout(central)
        cl.setContentsMargins(0, 0, 0, 0)
        cl.setSpacing(0)
        cl.addWidget(self.stack, 1)
        cl.addWidget(self.timeline)
        self.setCentralWidget(central)
        self.setCorner(Qt.Corner.BottomLeftCorner, Qt.DockWidgetArea.LeftDockWidgetArea)
        self.setCorner(Qt.Corner.BottomRightCorner, Qt.DockWidgetArea.BottomDockWidgetArea)

    def _dock(self, title: str, widget: QWidget, area: Qt.DockWidgetArea, name: str) -> QDockWidget:
        d = QDockWidget(title, self)
        d.setObjectName(name)
        d.setWidget(widget)
        d.setFeatures(QDockWidget.DockWidgetFeature.DockWidgetMovable
                      | QDockWidget.DockWidgetFeature.DockWidgetFloatable
                      | QDockWidget.DockWidgetFeature.DockWidgetClosable)
        self.addDockWidget(area, d)
        return d

    def _build_docks(self) -> None:
        doc = self.doc
        self.scene_panel = ScenePanel(doc)
        self.task_picker = TaskPicker(doc)
        self.body_panel = BodyPanel(doc)
        self.variants_panel = VariantsPanel(doc)
        self.timing_panel = TimingPanel(doc)
        self.keypose_panel = KeyPosePanel(doc)
        left = QWidget()
        ll = QVBoxLayout(left)
        ll.setContentsMargins(0, 0, 0, 0)
        self.tabs = QTabWidget()
        sc = QScrollArea()
        sc.setWidgetResizable(True)
        sc.setWidget(self.scene_panel)
        self.tabs.addTab(self.task_picker, "Task")
        self.tabs.addTab(sc, "Scene")
        self.tabs.addTab(self.body_panel, "Body")
        self.tabs.addTab(self.keypose_panel, "Key poses")
        ll.addWidget(self.tabs)
        self.setup_dock = self._dock("Set-up", left, Qt.DockWidgetArea.LeftDockWidgetArea, "setupDock")
        self.variants_dock = self._dock("Variants", self.variants_panel, Qt.DockWidgetArea.RightDockWidgetArea,
                                        "variantsDock")
        self.timing_dock = self._dock("Timing curve", self.timing_panel, Qt.DockWidgetArea.BottomDockWidgetArea,
                                      "timingDock")
        self.setup_dock.setMinimumWidth(300)
        self.variants_dock.setMinimumWidth(290)
        self.timing_panel.setMinimumHeight(230)
        self.resizeDocks([self.setup_dock, self.variants_dock], [300, 300], Qt.Orientation.Horizontal)
        self.resizeDocks([self.timing_dock], [265], Qt.Orientation.Vertical)

    def _act(self, text: str, slot: Callable, shortcut: Any = None, tip: str = "",
             checkable: bool = False, checked: bool = False, name: str = "") -> QAction:
        a = QAction(text, self)
        if shortcut is not None:
            if isinstance(shortcut, (list, tuple)):
                a.setShortcuts([QKeySequence(s) for s in shortcut])
            else:
                a.setShortcut(QKeySequence(shortcut))
            a.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
        if tip:
            a.setStatusTip(tip)
            a.setToolTip(f"{tip} ({a.shortcut().toString()})" if a.shortcut().toString() else tip)
        if checkable:
            a.setCheckable(True)
            a.setChecked(checked)
            a.toggled.connect(slot)
        else:
            a.triggered.connect(lambda *_: slot())
        if name:
            a.setObjectName(name)
        self.addAction(a)
        return a

    def _build_actions(self) -> None:
        doc = self.doc
        A = self._act
        self.a_new = A("&New scene", self.new_scene, QKeySequence.StandardKey.New, "Start an empty scene")
        self.a_demo = A("Open &demo scene", self.open_demo, None, "A mug on a table, task 'drink'")
        self.a_open = A("&Open…", self.open_dialog, QKeySequence.StandardKey.Open, "Open a .toho.json scene")
        self.a_save = A("&Save", self.save, "Ctrl+S", "Save the scene", name="actionSave")
        self.a_save_as = A("Save &as…", self.save_as_dialog, "Ctrl+Shift+S", "Save under a new name")
        self.a_import = A("&Import object mesh…", self.import_dialog, "Ctrl+I", "Use a mesh file as the object")
        self.a_export = A("&Export…", self.export, "Ctrl+E",
                          "Export takes to glTF, FBX, BVH or npz, or render a preview video (MP4, GIF)",
                          name="actionExport")
        self.a_quit = A("&Quit", self.close, QKeySequence.StandardKey.Quit)
        self.a_undo = doc.undo_action(self, "&Undo")
        self.a_undo.setShortcut(QKeySequence("Ctrl+Z"))
        self.a_redo = doc.redo_action(self, "&Redo")
        self.a_redo.setShortcuts([QKeySequence("Ctrl+Shift+Z"), QKeySequence("Ctrl+Y")])
        for a in (self.a_undo, self.a_redo):
            a.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
            self.addAction(a)
        self.a_smplx = A("Set &SMPL-X directory…", self.smplx_dialog, None,
                         "Use real SMPL-X body files instead of the bundled default body")
        self.a_side = A("&Side by side", self.set_side_by_side, "Ctrl+T", "Compare the variants in a grid",
                        checkable=True, name="actionSideBySide")
        self.a_frame = A("&Frame scene", self.frame_scene, "F", "Fit the scene in view")
        self.a_reset_view = A("Reset &view", self.viewport.reset_view, None)
        self.a_skel = A("Show s&keleton", lambda on: self._option("skeleton", on), "K", checkable=True,
                        checked=self.options.skeleton)
        self.a_markers = A("Show &markers", lambda on: self._option("markers", on), "M", checkable=True,
                           checked=self.options.markers)
        self.a_contact = A("&Contact highlight", lambda on: self._option("contact", on), None, checkable=True,
                           checked=self.options.contact)
        self.a_ghosts = A("Final-pose &ghosts", lambda on: self._option("ghosts", on), "G", checkable=True,
                          checked=self.options.ghosts)
        self.a_sample = A("&Sample variants", lambda: self.sample(self.variants_panel.k.value()), "Ctrl+R",
                          "Draw k variants and generate them", name="actionSample")
        self.a_generate = A("&Generate missing/outdated", self.generator.generate, "Ctrl+G")
        self.a_cancel = A("&Cancel generation", self.generator.cancel, "Esc")
        self.a_keep = A("&Keep current", lambda: self._on_current(lambda u: doc.keep_variant(u)))
        self.a_discard = A("&Discard current", lambda: self._on_current(doc.discard_variant), "Del")
        self.a_reroll = A("&Re-roll current", lambda: self._on_current(self.generator.reroll))
        self.a_choose = A("Mark current as the c&hosen take", lambda: self._on_current(doc.set_chosen), "Ctrl+K")
        self.a_next = A("Next variant", lambda: self._cycle(1), "]")
        self.a_play = A("&Play / pause", doc.toggle_play, "Space", name="actionPlay")
        self.a_prev_frame = A("Previous frame", lambda: doc.step(-1), "Left")
        self.a_next_frame = A("Next frame", lambda: doc.step(1), "Right")
        self.a_first = A("First frame", lambda: doc.set_frame(0), "Home")
        self.a_last = A("Last frame", lambda: doc.set_frame(doc.n_frames - 1), "End")
        self.a_loop = A("&Loop", doc.set_loop, "L", checkable=True, checked=doc.loop)
        self.a_plant = A("Planted &feet", doc.set_plant_feet, None,
                         "Hold the feet still while they carry weight (off: the network's own legs)",
                         checkable=True, checked=doc.plant_feet)
        self.a_about = A("&About", self.about)
        self.a_keys = A("&Keyboard shortcuts", self.shortcuts_help, "F1")

        mb = self.menuBar()
        m = mb.addMenu("&File")
        for a in (self.a_new, self.a_demo, self.a_open):
            m.addAction(a)
        self.recent_menu = m.addMenu("Open &recent")
        m.addSeparator()
        for a in (self.a_save, self.a_save_as):
            m.addAction(a)
        m.addSeparator()
        m.addAction(self.a_import)
        m.addAction(self.a_export)
        m.addSeparator()
        m.addAction(self.a_quit)
        m = mb.addMenu("&Edit")
        m.addAction(self.a_undo)
        m.addAction(self.a_redo)
        m.addSeparator()
        m.addAction(self.a_smplx)
        m = mb.addMenu("&View")
        for a in (self.a_side, self.a_frame, self.a_reset_view):
            m.addAction(a)
        m.addSeparator()
        for a in (self.a_skel, self.a_markers, self.a_contact, self.a_ghosts):
            m.addAction(a)
        m.addSeparator()
        for d in (self.setup_dock, self.variants_dock, self.timing_dock):
            m.addAction(d.toggleViewAction())
        m = mb.addMenu("Va&riants")
        for a in (self.a_sample, self.a_generate, self.a_cancel):
            m.addAction(a)
        m.addSeparator()
        for a in (self.a_keep, self.a_choose, self.a_reroll, self.a_discard, self.a_next):
            m.addAction(a)
        m = mb.addMenu("&Playback")
        for a in (self.a_play, self.a_prev_frame, self.a_next_frame, self.a_first, self.a_last, self.a_loop,
                  self.a_plant):
            m.addAction(a)
        m = mb.addMenu("&Help")
        m.addAction(self.a_keys)
        m.addAction(self.a_about)
        tb = self.addToolBar("Main")
        tb.setObjectName("mainToolbar")
        tb.setMovable(False)
        self.tb_undo = QAction("Undo", self)
        self.tb_undo.setToolTip("Undo (Ctrl+Z)")
        self.tb_undo.triggered.connect(lambda *_: doc.undo_stack.undo())
        self.tb_redo = QAction("Redo", self)
        self.tb_redo.setToolTip("Redo (Ctrl+Shift+Z)")
        self.tb_redo.triggered.connect(lambda *_: doc.undo_stack.redo())
        doc.canUndoChanged.connect(self.tb_undo.setEnabled)
        doc.canRedoChanged.connect(self.tb_redo.setEnabled)
        self.tb_undo.setEnabled(False)
        self.tb_redo.setEnabled(False)
        for a in (self.a_open, self.a_save, self.tb_undo, self.tb_redo):
            tb.addAction(a)
        tb.addSeparator()
        for a in (self.a_sample, self.a_side, self.a_frame):
            tb.addAction(a)
        tb.addSeparator()
        tb.addAction(self.a_play)
        tb.addAction(self.a_export)
        self._rebuild_recent()

    def _build_status(self) -> None:
        sb = self.statusBar()
        self.pipe_label = QLabel("loading models…")
        self.pipe_label.setObjectName("pipelineState")
        self.progress = ProgressStrip(height=16, show_text=True)
        self.progress.setObjectName("generationProgress")
        self.progress.setFixedWidth(200)
        self.progress.setVisible(False)
        self.cancel_btn = QPushButton("Cancel")
        self.cancel_btn.setVisible(False)
        self.cancel_btn.clicked.connect(self.generator.cancel)
        sb.addPermanentWidget(self.progress)
        sb.addPermanentWidget(self.cancel_btn)
        sb.addPermanentWidget(self.pipe_label)

    def _connect(self) -> None:
        doc = self.doc
        for p in (self.scene_panel, self.task_picker, self.body_panel, self.variants_panel, self.timeline,
                  self.timing_panel, self.keypose_panel):
            p.errorOccurred.connect(lambda title, e: self.report_error(title, e))
        self.scene_panel.importRequested.connect(self.import_dialog)
        self.variants_panel.sampleRequested.connect(self.sample)
        self.variants_panel.generateRequested.connect(self.generator.generate)
        self.variants_panel.cancelRequested.connect(self.generator.cancel)
        self.variants_panel.rerollRequested.connect(self.generator.reroll)
        self.generator.busyChanged.connect(self._busy)
        self.generator.busyChanged.connect(self.analyzer.hold)
        self.generator.progress.connect(self._gen_progress)
        self.generator.variantFailed.connect(self._variant_failed)
        self.generator.variantDone.connect(self._variant_done)
        self.host.ready.connect(self._pipeline_ready)
        self.host.failed.connect(self._pipeline_failed)
        doc.cleanChanged.connect(self._update_title)
        doc.pathChanged.connect(self._update_title)
        doc.message.connect(self._message)
        doc.undoIndexChanged.connect(self._undo_status)
        doc.loopChanged.connect(self.a_loop.setChecked)
        doc.framesChanged.connect(lambda: self.a_plant.setChecked(doc.plant_feet))
        self.autosaver.failed.connect(self._autosave_failed)
        self._body_loaded.connect(self._set_display_body)
        self.keypose_panel.keyChanged.connect(self.edit_key_pose_of)
        self.keypose_panel.keyPoseEdited.connect(self.realise_key_poses)
        self.viewport.keyPoseEdited.connect(self.realise_key_poses)
        self.viewport.keyPoseRefused.connect(lambda m: self.statusBar().showMessage(f"Key pose: {m}", 5000))
        doc.undoIndexChanged.connect(lambda *_: QTimer.singleShot(1, self._realise_pending_key_poses))

    # ------------------------------------------------------------------ key poses
    def edit_key_pose_of(self, key: int | None) -> None:
        """Show the IK handles of grasp keyframe ``key`` (0, 1; None: off), the playhead on it."""
        if self.keypose_panel.current_key() != key:
            self.keypose_panel.set_key(key)   # comes back here once
            return
        self.doc.pause()
        self.viewport.set_key_pose_editing(key)
        take = self.viewport.current_take()
        if key is not None and take is not None:
            frame = {-1: 0, 0: int(take.meta.get("grasp_frame", 0))}.get(key, take.n_frames - 1)
            self.doc.set_frame(frame)

    def realise_key_poses(self, uid: str) -> None:
        """The variant's key poses changed: rebuild its motion from the edited plan (hypernetwork
        and planners only, off the UI thread; the shown take stays until it arrives). ``uid`` ""
        (the start pose changed): every variant's motion, from its plan."""
        if not uid:
            self.generator.generate()
        elif self.doc.runtime_model.key_pose_pending(uid):
            self.generator.generate([uid])

    def _realise_pending_key_poses(self) -> None:
        """After an undo/redo: edited plans whose motion is not in the cache any more."""
        for v in self.doc.visible_variants():
            if self.doc.runtime_model.key_pose_pending(v.uid):
                self.generator.generate([v.uid])

    # ------------------------------------------------------------------ pipeline
    def start_pipeline(self) -> None:
        self.pipe_label.setText("loading models…")
        self.host.start()

    def _pipeline_ready(self) -> None:
        pipe = self.host.pipeline
        body = getattr(pipe, "body", None)
        name = getattr(body, "name", "") or "body"
        self.pipe_label.setText(f"models ready · {name}")
        if body is not None and body is not self.doc.body:
            self.doc.set_body(body)
            self.viewport.frame_scene()
        self.viewport.schedule()

    def _pipeline_failed(self, msg: str) -> None:
        self.pipe_label.setText("models not loaded")
        hint = "Generation is unavailable until this is fixed; you can still edit and save the scene."
        body_problem = isinstance(self.host.failure, BodyLoadError)
        if self.smplx_dir and body_problem:
            hint = (f"The SMPL-X directory '{self.smplx_dir}' is set in Edit > Set SMPL-X directory. Choose "
                    "the folder that holds SMPLX_NEUTRAL.npz (download it from smpl-x.is.tue.mpg.de), or "
                    "clear the setting to use the bundled default body. Falling back to the default body now.")
            self.report_error("Could not load the body model", msg, hint)
            self.smplx_dir = None
            if not self._custom_loader:
                self.host.set_loader(default_loader(self.weights_dir, None))
                QTimer.singleShot(0, self.host.start)
            return
        self.report_error("Could not load the generation models", msg, hint)
        if self.doc.body is None:
            self._load_display_body()

    def _load_display_body(self) -> None:
        """Without a pipeline, still show the body (for placement and framing)."""
        from .threads import Task

        def work() -> None:
            from toho_core.body import BodyModel
            for d in ([self.smplx_dir] if self.smplx_dir else []) + [None]:
                try:
                    self._body_loaded.emit(BodyModel.load(d))
                    return
                except Exception:  # noqa: BLE001 - try the bundled body next
                    continue
        self.host.pool.start(Task(work))

    def _set_display_body(self, body: Any) -> None:
        if self.doc.body is None:
            self.doc.set_body(body)
            self.viewport.frame_scene()

    def set_smplx_dir(self, path: str | None) -> bool:
        """Use real SMPL-X files from ``path`` (None/'' = bundled default body). False if refused."""
        path = path or None
        if path is not None:
            try:
                from toho_core.body.data import find_smplx_file
                find_smplx_file(path)
            except (InputError, OSError) as e:
                self.report_error(
                    "SMPL-X directory not usable", describe(e),
                    "Choose the folder that holds SMPLX_NEUTRAL.npz (or models/smplx/…); SMPL-X is "
                    "downloaded from smpl-x.is.tue.mpg.de under its own licence. The current body stays in use.")
                return False
        self.smplx_dir = path
        self.settings.setValue("smplx_dir", path or "")
        if not self._custom_loader:
            self.host.set_loader(default_loader(self.weights_dir, path))
            self.start_pipeline()
        return True

    def smplx_dialog(self) -> None:
        d = QFileDialog.getExistingDirectory(self, "SMPL-X directory (cancel keeps the current body)",
                                             self.smplx_dir or str(Path.home()))
        if d:
            self.set_smplx_dir(d)

    # ------------------------------------------------------------------ generation
    def sample(self, k: int) -> None:
        try:
            self.generator.sample(int(k))
        except InputError as e:
            self.report_error("Sample variants", e)
            return
        if self.host.pipeline is None:
            self.statusBar().showMessage("Loading models; sampling starts when they are ready…", 5000)

    def _busy(self, busy: bool) -> None:
        self.progress.setVisible(busy)
        self.cancel_btn.setVisible(busy)
        self.variants_panel.set_busy(busy)
        if not busy:
            self.statusBar().showMessage("Generation finished", 3000)

    def _gen_progress(self, frac: float, text: str) -> None:
        self.progress.setValue(int(100 * frac))
        self.progress.setFormat(f"{100 * frac:.0f}%")
        if text != self._last_progress_text:  # the status line repaints synchronously too
            self._last_progress_text = text
            self.statusBar().showMessage(text)

    def _variant_failed(self, uid: str, msg: str) -> None:
        v = self.doc.variant(uid)
        box = getattr(self, "last_error_box", None)
        if self.last_error and self.last_error[1].endswith(msg) and box is not None and box.isVisible():
            return  # a batch failed: one dialog, not one per variant
        self.report_error("Generation failed", f"{v.name + ': ' if v else ''}{msg}",
                          "The scene may be out of reach (move the object or the start position closer), or "
                          "re-roll the variant.")

    def _variant_done(self, uid: str) -> None:
        saved = self.doc.saved_fingerprints.get(uid)
        if saved is None:
            return
        take = self.doc.take(uid)
        d = files.fingerprint_distance(saved, files.take_fingerprint(take)) if take is not None else math.inf
        self.repro[uid] = d
        if d > REPRO_TOL:
            v = self.doc.variant(uid)
            self.statusBar().showMessage(
                f"{v.name if v else uid}: regenerated motion differs from the saved one by {d:.3g} "
                "(other weights or body model?)", 10000)

    # ------------------------------------------------------------------ files
    def _message(self, m: str) -> None:
        self.statusBar().showMessage(m, 5000)

    def _autosave_failed(self, m: str) -> None:
        self.statusBar().showMessage(f"Autosave failed: {m}", 8000)

    def _update_title(self, *_: Any) -> None:
        name = Path(self.doc.path).name if self.doc.path else "untitled"
        self.setWindowTitle(f"{name}[*] — {APP_NAME}")
        self.setWindowModified(self.doc.dirty)

    def _undo_status(self, *_: Any) -> None:
        st = self.doc.undo_stack
        if st.index() > 0:
            self.statusBar().showMessage(st.text(st.index() - 1), 2000)

    def new_scene(self) -> None:
        self.generator.cancel()
        self.doc.reset()
        self.statusBar().showMessage("New scene", 3000)

    def open_demo(self, generate: bool = True, k: int = 1) -> None:
        """The ready demo: default body, a mug on the table, task 'drink' (and generate it)."""
        self.generator.cancel()
        from toho_core.scene import Scene
        self.doc.reset(Scene())
        try:
            o = self.doc.scene.object
            self.doc.move_object_on_surface(o.position[0], o.position[2])
        except InputError:
            pass
        self.doc.undo_stack.clear()
        self.doc.undo_stack.set_clean()
        self.viewport.frame_scene()
        if generate:
            self.sample(k)

    def open_dialog(self) -> None:
        start = str(Path(self.doc.path).parent) if self.doc.path else str(Path.cwd())
        p, _ = QFileDialog.getOpenFileName(self, "Open scene", start, SCENE_FILTER)
        if p:
            self.open_file(p)

    def open_file(self, path: str, generate: bool = True) -> bool:
        """Open a scene file; on error show why and keep the current document."""
        try:
            state = files.read_document_file(path)
        except InputError as e:
            self.report_error("Could not open the scene", e,
                              "Your current scene is unchanged. Pick another file, or restore a backup.")
            return False
        self.generator.cancel()
        self.repro.clear()
        self.doc.load_state(state, path=str(path))
        # 1 ms, not 0: a zero timer runs in the same pass as this handler (viewport.schedule)
        QTimer.singleShot(1, self.viewport.frame_scene)   # next turn: the UI answers in between
        self._add_recent(str(path))
        self.statusBar().showMessage(f"Opened {path}", 4000)
        if generate and self.doc.needs_generation():
            QTimer.singleShot(1, self.generator.generate)   # a turn of its own, as the reframe
        return True

    def save(self) -> bool:
        if self.doc.path:
            return self.save_to(self.doc.path)
        return self.save_as_dialog()

    def save_as_dialog(self) -> bool:
        start = self.doc.path or str(Path.cwd() / ("untitled" + files.SUFFIX))
        p, _ = QFileDialog.getSaveFileName(self, "Save scene", start, SCENE_FILTER)
        return self.save_to(p) if p else False

    def save_to(self, path: str) -> bool:
        """Save the scene to ``path``; the slow parts (baking the motions' fingerprints, writing and
        fsyncing the file) run off the UI thread while the window keeps painting."""
        try:
            bake_stale_takes(self.doc)
            p = files.save_document(self.doc, path, run=lambda write: wait_off_ui(write, "toho-save"))
        except (InputError, OSError) as e:
            self.report_error("Could not save the scene", e,
                              "Nothing was lost: the scene is still open and autosaved. Save to a folder "
                              "you can write to (File > Save as…).")
            return False
        self._add_recent(str(p))
        self.statusBar().showMessage(f"Saved {p}", 4000)
        return True

    def _add_recent(self, path: str) -> None:
        rec = [p for p in self._recent() if p != path]
        rec.insert(0, path)
        self.settings.setValue("recent", rec[:MAX_RECENT])
        self._rebuild_recent()

    def _recent(self) -> list[str]:
        v = self.settings.value("recent", [])
        if isinstance(v, str):
            v = [v]
        return [str(x) for x in (v or [])]

    def _rebuild_recent(self) -> None:
        self.recent_menu.clear()
        rec = self._recent()
        for p in rec:
            a = self.recent_menu.addAction(p)
            a.triggered.connect(lambda *_, p=p: self.open_file(p))
        self.recent_menu.setEnabled(bool(rec))

    def import_dialog(self) -> None:
        p, _ = QFileDialog.getOpenFileName(self, "Import object mesh", str(Path.cwd()), MESH_FILTER)
        if p:
            self.import_mesh(p)

    def import_mesh(self, path: str, units: str | None = None) -> bool:
        """Use a mesh file as the object, read in metres unless ``units`` says otherwise; a size
        that another unit makes hand-sized asks which unit the file is in (``units_box``)."""
        p = os.path.abspath(path)
        if units is None and assets.is_mesh_path(p) and os.path.isfile(p):
            self.statusBar().showMessage(f"Reading {os.path.basename(p)}...")
            self.statusBar().repaint()     # shown before a big mesh loads (and is decimated)
        try:
            self.doc.set_object_source(p, units=units or "m")
        except UnitError as e:
            if units is None and e.fits:
                self.units_box = choose(
                    self, "Which unit is this mesh in?",
                    f"{os.path.basename(p)} is {e.extent:g} units across: too big for a hand-held "
                    "object in metres. Which unit was it modelled in?",
                    [(f"{UNIT_NAMES.get(u, u)} ({m:.3g} m)", u) for u, m in e.fits],
                    lambda u: self.import_mesh(path, str(u)))
                return False
            self.report_error("Could not use that mesh", e, "The scene keeps its current object.")
            return False
        except InputError as e:
            self.report_error("Could not use that mesh", e,
                              "The scene keeps its current object. Export the mesh as OBJ, PLY, STL or GLB "
                              "(a hand-sized object), then import it again.")
            return False
        notes = assets.mesh_warnings(p, units=units or "m")
        self.statusBar().showMessage("; ".join(notes) if notes else
                                     f"Imported {os.path.basename(p)} ({units or 'm'})", 8000)
        return True

    def export(self) -> None:
        if self.export_dialog is None:
            self.export_dialog = ExportDialog(self.doc, self)
            self.export_dialog.exported.connect(lambda p: self.statusBar().showMessage(f"Exported {p}", 5000))
        self.export_dialog.reset_defaults()
        self.export_dialog.show()
        self.export_dialog.raise_()

    # ------------------------------------------------------------------ recovery
    def offer_recovery(self, state: dict | None = None, on_done: Callable[[bool], None] | None = None) -> bool:
        """If a previous session left unsaved work, ask to restore it. True if there was something."""
        state = state or files.pending_recovery()
        if state is None:
            return False
        src = (state.get("recovery") or {}).get("source_path") or "an unsaved scene"

        def yes() -> None:
            files.restore_recovery(self.doc, state)
            self.autosaver.autosave()        # now in this session's own autosave...
            files.drop_recovery(state)       # ...so the old one can go
            self.statusBar().showMessage("Restored unsaved work from the last session", 5000)
            if self.doc.needs_generation():
                self.generator.generate()
            if on_done:
                on_done(True)

        def no() -> None:
            files.drop_recovery(state)
            if on_done:
                on_done(False)
        self.recovery_box = ask(self, "Restore unsaved work?",
                                f"TOHO Studio did not close properly last time. Restore the unsaved work on {src}?",
                                yes, no, yes="Restore", no="Discard",
                                informative="Discard deletes the recovered copy.")
        return True

    # ------------------------------------------------------------------ view
    def set_side_by_side(self, on: bool) -> None:
        self.doc.pause()
        if self.a_side.isChecked() != on:
            self.a_side.setChecked(on)
            return
        if on:  # start from the main view's direction, framed for the smaller cards
            self.side.camera.DeepCopy(self.viewport.plotter.renderer.GetActiveCamera())
        self.side.set_active(on)
        self.stack.setCurrentWidget(self.side if on else self.viewport)
        if on and self.side.cards:  # small cards: fit the interaction, not the walk from the start
            next(iter(self.side.cards.values())).viewport.frame_scene(include_start=False)
            self.side.sync(None)
        if not on:
            self.viewport.schedule()

    def frame_scene(self) -> None:
        self.viewport.frame_scene()
        for vp in self.side.viewports():
            vp.schedule()

    def _option(self, key: str, on: bool) -> None:
        setattr(self.options, key, bool(on))
        self.settings.setValue(f"view/{key}", bool(on))
        self.viewport.apply_options()
        for vp in self.side.viewports():
            vp.apply_options()

    def _on_current(self, fn: Callable[[str], Any]) -> None:
        uid = self.doc.current_uid
        if uid is None:
            self.statusBar().showMessage("No current variant", 3000)
            return
        try:
            fn(uid)
        except (InputError, KeyError) as e:
            self.report_error("Variant", e)

    def _cycle(self, d: int) -> None:
        vis = self.doc.visible_variants()
        if not vis:
            return
        uids = [v.uid for v in vis]
        i = uids.index(self.doc.current_uid) if self.doc.current_uid in uids else -1
        self.doc.set_current(uids[(i + d) % len(uids)])

    def about(self) -> None:
        QMessageBox.about(self, APP_NAME, "<b>TOHO Studio</b><br>Task-oriented human-object interaction "
                          "generation with implicit neural representations.")

    def shortcuts_help(self) -> None:
        rows = [(a.text().replace("&", ""), a.shortcut().toString()) for a in self.actions() if a.shortcut().toString()]
        html = "<table>" + "".join(f"<tr><td>{t}</td><td><b>{s}</b></td></tr>" for t, s in rows) + "</table>"
        box = QMessageBox(QMessageBox.Icon.Information, "Keyboard shortcuts", html, QMessageBox.StandardButton.Ok, self)
        box.open()

    # ------------------------------------------------------------------ errors
    def report_error(self, title: str, error: BaseException | str, hint: str = "") -> None:
        msg = describe(error) if isinstance(error, BaseException) else str(error)
        self.last_error = (title, msg)
        self.statusBar().showMessage(f"{title}: {msg}", 8000)
        self.errorShown.emit(title, msg)
        self.last_error_box = error_box(self, title, msg, hint)

    # ------------------------------------------------------------------ drag and drop
    def dragEnterEvent(self, e: QDragEnterEvent) -> None:
        if e.mimeData().hasUrls():
            e.acceptProposedAction()

    def dropEvent(self, e: QDropEvent) -> None:
        for url in e.mimeData().urls():
            p = url.toLocalFile()
            if not p:
                continue
            if p.endswith(".json"):
                self.open_file(p)
            else:
                self.import_mesh(p)
            e.acceptProposedAction()
            return

    # ------------------------------------------------------------------ closing
    def closeEvent(self, e: QCloseEvent) -> None:
        if self.confirm_close and self.doc.dirty:
            r = QMessageBox.question(self, APP_NAME, "Save changes before closing?",
                                     QMessageBox.StandardButton.Save | QMessageBox.StandardButton.Discard
                                     | QMessageBox.StandardButton.Cancel)
            if r == QMessageBox.StandardButton.Cancel or (r == QMessageBox.StandardButton.Save and not self.save()):
                e.ignore()
                return
        self.shutdown()
        e.accept()

    def shutdown(self) -> None:
        """Stop timers and workers, keep the layout, remove the recovery file (clean exit)."""
        self.settings.setValue("window/geometry", self.saveGeometry())
        self.settings.setValue("window/state", self.saveState())
        self.doc.pause()
        self.autosaver.stop()
        self.autosaver.discard()
        self.baker.cancel()
        self.analyzer.enabled = False
        self.generator.shutdown()
        self.analyzer.wait(30)
        self.host.wait(30)
        self.side.close_all()
        self.collector.stop()
        self.viewport.close_plotter()

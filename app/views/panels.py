"""Side panels over the document: scene (object, table, start human, pinned final pose), task
picker and body-shape sliders. Widgets call document methods (undo commands); document signals
refresh the widgets (with their signals blocked, so nothing loops)."""

from __future__ import annotations

import math
from collections.abc import Callable

from PySide6.QtCore import QSignalBlocker, Qt, Signal
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QDoubleSpinBox,
    QFormLayout,
    QGridLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QListWidget,
    QListWidgetItem,
    QPushButton,
    QSlider,
    QSpinBox,
    QVBoxLayout,
    QWidget,
)

from toho_core.errors import InputError
from toho_core.limits import PACE_RANGE
from toho_core.tasks import TASK_DESCRIPTIONS, TASKS

from ..model import assets
from ..qt.document import Document

ErrorFn = Callable[[str, BaseException], None]


def _form(group: QGroupBox) -> QFormLayout:
    """Labels above their fields: three spin boxes per row fit a 300 px panel."""
    f = QFormLayout(group)
    f.setRowWrapPolicy(QFormLayout.RowWrapPolicy.WrapLongRows)
    f.setFieldGrowthPolicy(QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
    return f


def _spin(lo: float, hi: float, step: float, decimals: int = 3, suffix: str = "") -> QDoubleSpinBox:
    s = QDoubleSpinBox()
    s.setMinimumWidth(60)
    s.setRange(lo, hi)
    s.setSingleStep(step)
    s.setDecimals(decimals)
    s.setKeyboardTracking(False)  # one edit per Enter/arrow step, not per keystroke
    s.setAccelerated(True)
    if suffix:
        s.setSuffix(suffix)
    return s


def _row(*widgets: QWidget) -> QWidget:
    w = QWidget()
    lay = QHBoxLayout(w)
    lay.setContentsMargins(0, 0, 0, 0)
    lay.setSpacing(4)
    for x in widgets:
        lay.addWidget(x)
    return w


class _Panel(QWidget):
    errorOccurred = Signal(str, object)  # title, exception

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc

    def guard(self, title: str, fn: Callable[[], object]) -> None:
        try:
            fn()
        except InputError as e:
            self.errorOccurred.emit(title, e)
            self.refresh()

    def refresh(self, *_: object) -> None:  # pragma: no cover - overridden
        pass


class ScenePanel(_Panel):
    """Object (library or file), its pose, the table, the start position/heading, a pinned final pose."""

    importRequested = Signal()

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(doc, parent)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(6, 6, 6, 6)
        # --- object
        g = QGroupBox("Object")
        f = _form(g)
        self.library = QComboBox()
        self.library.setObjectName("objectLibrary")
        for name in assets.library_objects():
            self.library.addItem(name, name)
        self.library.activated.connect(self._library_picked)
        self.import_btn = QPushButton("Import mesh…")
        self.import_btn.setToolTip("Load an OBJ/PLY/STL/GLB file as the object (or drop it on the window)")
        self.import_btn.clicked.connect(self.importRequested)
        f.addRow("Library", _row(self.library, self.import_btn))
        self.obj_seed = QSpinBox()
        self.obj_seed.setRange(0, 9999)
        self.obj_seed.setKeyboardTracking(False)
        self.obj_seed.setToolTip("Size variation of the library object")
        self.obj_seed.valueChanged.connect(
            lambda s: self.guard("Object", lambda: self.doc.set_object_source(self.doc.scene.object.source, s)))
        self.source_label = QLabel()
        self.source_label.setWordWrap(True)
        f.addRow("Variation", _row(self.obj_seed, self.source_label))
        self.pos = [_spin(-5, 5, 0.01) for _ in range(3)]
        self.rot = [_spin(-180, 180, 5, 1, "°") for _ in range(3)]
        for s in self.pos:
            s.valueChanged.connect(self._pose_edited)
        for s in self.rot:
            s.valueChanged.connect(self._pose_edited)
            s.setWrapping(True)
        f.addRow("Position x y z (m)", _row(*self.pos))
        f.addRow("Rotation x y z", _row(*self.rot))
        drop = QPushButton("Drop onto surface")
        drop.setToolTip("Rest the object on the table top (or the floor) below it")
        drop.clicked.connect(lambda: self.guard("Object", lambda: self.doc.move_object_on_surface(
            self.doc.scene.object.position[0], self.doc.scene.object.position[2])))
        f.addRow("", drop)
        lay.addWidget(g)
        # --- table
        g = QGroupBox("Table")
        f = _form(g)
        self.table_on = QCheckBox("Table in the scene")
        self.table_on.toggled.connect(lambda on: self.guard("Table", lambda: self.doc.set_table(enabled=on)))
        f.addRow(self.table_on)
        self.table_centre = [_spin(-5, 5, 0.05, 2) for _ in range(2)]
        self.table_size = [_spin(0.2, 3, 0.05, 2) for _ in range(2)]
        self.table_height = _spin(0.3, 1.3, 0.01, 2)
        for s in self.table_centre + self.table_size + [self.table_height]:
            s.valueChanged.connect(self._table_edited)
        f.addRow("Centre x z (m)", _row(*self.table_centre))
        f.addRow("Size x z (m)", _row(*self.table_size))
        f.addRow("Height (m)", self.table_height)
        lay.addWidget(g)
        # --- start human
        g = QGroupBox("Start human")
        f = _form(g)
        self.human_pos = [_spin(-6, 6, 0.05, 2) for _ in range(2)]
        self.heading = _spin(-180, 180, 5, 1, "°")
        self.heading.setWrapping(True)
        for s in self.human_pos + [self.heading]:
            s.valueChanged.connect(self._human_edited)
        f.addRow("Position x z (m)", _row(*self.human_pos))
        f.addRow("Heading", self.heading)
        self.pace = _spin(*PACE_RANGE, 0.05, 2, " x")
        self.pace.setObjectName("walkingPace")
        self.pace.setToolTip("Walking speed x the walker's own. A faster pace takes longer and quicker steps; "
                             "the timing curve only plays the same steps faster or slower.")
        self.pace.valueChanged.connect(self._pace_edited)
        f.addRow("Walking pace", self.pace)
        # the pose the approach starts from (#18): the walker's stand, a library pose or a frame of
        # a motion file (a take .npz, AMASS-style .npz, BVH); the start ghost shows it
        self.start_pose = QComboBox()
        self.start_pose.setObjectName("startPose")
        self.start_pose.addItem("Walker's stand (default)", None)
        from toho_core.body.pose_library import DESCRIPTIONS
        for name, text in DESCRIPTIONS.items():
            self.start_pose.addItem(name, name)
            self.start_pose.setItemData(self.start_pose.count() - 1, text, Qt.ItemDataRole.ToolTipRole)
        self.start_pose.addItem("From a motion file…", "file")
        self.start_pose.setToolTip("The pose the person starts in: they settle from it into a stand, "
                                   "then walk. A file's frame also sets where they start.")
        self.start_pose.activated.connect(self._start_pose_picked)
        self.start_frame = QSpinBox()
        self.start_frame.setObjectName("startPoseFrame")
        self.start_frame.setRange(-100000, 99999)
        self.start_frame.setToolTip("Frame of the motion file (negative: from the end; -1 the last)")
        self.start_frame.valueChanged.connect(self._start_frame_edited)
        self.start_file = QLabel("")
        self.start_file.setStyleSheet("color: #666;")
        f.addRow("Start pose", self.start_pose)
        self._start_form, self._start_file_row = f, _row(self.start_file, self.start_frame)
        f.addRow("File, frame", self._start_file_row)
        hint = QLabel("Drag the green disc / arrow in the viewport to move / turn.")
        hint.setWordWrap(True)
        hint.setStyleSheet("color: #666;")
        f.addRow(hint)
        lay.addWidget(g)
        # --- pinned final pose
        g = QGroupBox("Pin a final object pose")
        f = _form(g)
        self.pin_pos = [_spin(-5, 5, 0.01) for _ in range(3)]
        self.pin_rot = [_spin(-180, 180, 5, 1, "°") for _ in range(3)]
        f.addRow("Position x y z (m)", _row(*self.pin_pos))
        f.addRow("Rotation x y z", _row(*self.pin_rot))
        b1 = QPushButton("From current")
        b1.setToolTip("Copy the current variant's final pose (or the object's pose) into the fields")
        b1.clicked.connect(self._pin_from_current)
        self.pin_btn = QPushButton("Pin as new variant")
        self.pin_btn.setObjectName("pinButton")
        self.pin_btn.setToolTip("Add a variant whose final object pose is these numbers instead of a sample")
        self.pin_btn.clicked.connect(self._pin)
        f.addRow(_row(b1, self.pin_btn))
        lay.addWidget(g)
        lay.addStretch(1)
        doc.sceneChanged.connect(self.refresh)
        self.refresh()

    # ------------------------------------------------------------------ doc -> widgets
    def refresh(self, *_: object) -> None:
        sc = self.doc.scene
        widgets = self.pos + self.rot + self.table_centre + self.table_size + [self.table_height] \
            + self.human_pos + [self.heading, self.pace, self.table_on, self.library, self.obj_seed]
        blockers = [QSignalBlocker(w) for w in widgets]
        for s, v in zip(self.pos, sc.object.position):
            s.setValue(v)
        for s, v in zip(self.rot, sc.object.rotation):
            s.setValue(math.degrees(v))
        src = sc.object.source
        i = self.library.findData(src)
        if i >= 0:
            self.library.setCurrentIndex(i)
            self.source_label.setText("")
        else:
            self.library.setCurrentIndex(-1)
            self.source_label.setText(src.rsplit("/", 1)[-1])
            self.source_label.setToolTip(src)
        self.obj_seed.setValue(sc.object.seed)
        self.obj_seed.setEnabled(i >= 0)
        t = sc.table
        self.table_on.setChecked(t.enabled)
        for s, v in zip(self.table_centre, t.centre):
            s.setValue(v)
        for s, v in zip(self.table_size, t.size):
            s.setValue(v)
        self.table_height.setValue(t.height)
        for s, v in zip(self.human_pos, sc.human.position):
            s.setValue(v)
        self.heading.setValue(math.degrees(sc.human.heading))
        self.pace.setValue(sc.human.pace)
        self._refresh_start_pose(sc.human.start_pose)
        del blockers

    def _refresh_start_pose(self, sp: dict | None) -> None:
        blockers = [QSignalBlocker(self.start_pose), QSignalBlocker(self.start_frame)]
        is_file = sp is not None and "file" in sp
        key = None if sp is None else sp.get("library", "file")
        i = self.start_pose.findData(key)
        self.start_pose.setCurrentIndex(max(i, 0))
        if sp is not None and "pose" in sp:   # an inline pose (a chained take's start)
            self.start_file.setText("a pose of its own")
        else:
            self.start_file.setText(sp["file"].replace("\\", "/").rsplit("/", 1)[-1] if is_file else "")
        self.start_file.setToolTip(sp["file"] if is_file else "")
        self.start_frame.setEnabled(is_file)
        self._start_form.setRowVisible(self._start_file_row, is_file or (sp is not None and "pose" in sp))
        self.start_frame.setValue(int(sp["frame"]) if is_file else -1)
        del blockers

    # ------------------------------------------------------------------ widgets -> doc
    def _library_picked(self, index: int) -> None:
        name = self.library.itemData(index)
        self.guard("Object", lambda: self.doc.set_object_source(name, self.obj_seed.value()))

    def _pose_edited(self, *_: object) -> None:
        pos = [s.value() for s in self.pos]
        rot = [math.radians(s.value()) for s in self.rot]
        self.guard("Object pose", lambda: self.doc.set_object_pose(position=pos, rotation=rot))

    def _table_edited(self, *_: object) -> None:
        self.guard("Table", lambda: self.doc.set_table(
            centre=tuple(s.value() for s in self.table_centre),
            size=tuple(s.value() for s in self.table_size), height=self.table_height.value()))

    def _human_edited(self, *_: object) -> None:
        self.guard("Start human", lambda: self.doc.set_human(
            position=[s.value() for s in self.human_pos], heading=math.radians(self.heading.value())))

    def _start_pose_picked(self, index: int) -> None:
        key = self.start_pose.itemData(index)
        if key == "file":
            from PySide6.QtWidgets import QFileDialog
            path, _ = QFileDialog.getOpenFileName(self, "Start from a frame of a motion file", "",
                                                  "Motion files (*.npz *.bvh)")
            if not path:
                self.refresh()
                return
            self.choose_start_file(path, self.start_frame.value())
            return
        spec = None if key is None else {"library": key}
        self.guard("Start pose", lambda: self.doc.set_start_pose(spec))

    def choose_start_file(self, path: str, frame: int = -1) -> None:
        """Start from frame ``frame`` of the motion file ``path`` (the file dialog's choice)."""
        self.guard("Start pose", lambda: self.doc.set_start_pose({"file": path, "frame": frame}))

    def _start_frame_edited(self, frame: int) -> None:
        sp = self.doc.scene.human.start_pose
        if sp is not None and "file" in sp:
            self.choose_start_file(sp["file"], frame)

    def _pace_edited(self, value: float) -> None:
        self.guard("Walking pace", lambda: self.doc.set_human(pace=value, text="Walking pace"))

    def pin_values(self) -> list[float]:
        return [s.value() for s in self.pin_pos] + [math.radians(s.value()) for s in self.pin_rot]

    def set_pin_values(self, pose) -> None:
        for s, v in zip(self.pin_pos, pose[:3]):
            s.setValue(v)
        for s, v in zip(self.pin_rot, pose[3:6]):
            s.setValue(math.degrees(v))

    def _pin_from_current(self) -> None:
        v = self.doc.variant(self.doc.current_uid)
        if v is not None and v.final_obj_pose is not None:
            self.set_pin_values(v.final_obj_pose)
        else:
            o = self.doc.scene.object
            self.set_pin_values(list(o.position[:1]) + [o.position[1] + 0.3] + [o.position[2]]
                                + list(o.rotation))

    def _pin(self) -> None:
        self.guard("Pin final pose", lambda: self.doc.pin_final_pose(None, self.pin_values()))


class TaskPicker(_Panel):
    """The six tasks with a line on what each means."""

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(doc, parent)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(6, 6, 6, 6)
        self.list = QListWidget()
        self.list.setObjectName("taskList")
        self.list.setWordWrap(True)
        self.list.setAlternatingRowColors(True)
        for t in TASKS:
            it = QListWidgetItem(f"{t}\n    {TASK_DESCRIPTIONS.get(t, '')}")
            it.setData(Qt.ItemDataRole.UserRole, t)
            it.setToolTip(TASK_DESCRIPTIONS.get(t, ""))
            self.list.addItem(it)
        self.list.currentItemChanged.connect(self._picked)
        lay.addWidget(self.list)
        doc.sceneChanged.connect(self.refresh)
        self.refresh()

    def refresh(self, *_: object) -> None:
        with QSignalBlocker(self.list):
            i = TASKS.index(self.doc.scene.task)
            self.list.setCurrentRow(i)

    def _picked(self, item: QListWidgetItem | None, *_: object) -> None:
        if item is not None:
            t = item.data(Qt.ItemDataRole.UserRole)
            self.guard("Task", lambda: self.doc.set_task(t))

    def pick(self, task: str) -> None:
        """Select ``task`` as a user would (click in the list)."""
        self.list.setCurrentRow(TASKS.index(task))


class BodyPanel(_Panel):
    """Ten shape sliders (betas, -3..3). A slider drag is one undo step."""

    SCALE = 100

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(doc, parent)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(6, 6, 6, 6)
        grid = QGridLayout()
        self.sliders: list[QSlider] = []
        self.labels: list[QLabel] = []
        self._tokens: dict[int, int | None] = {}
        names = ["height/size", "weight", "shoulders", "hips", "torso", "legs", "arms", "chest",
                 "neck", "build"]
        for i in range(10):
            s = QSlider(Qt.Orientation.Horizontal)
            s.setObjectName(f"beta{i}")
            s.setRange(-3 * self.SCALE, 3 * self.SCALE)
            s.setSingleStep(5)
            s.setPageStep(50)
            s.setToolTip(f"Shape coefficient β{i + 1} (principal component {i + 1}, roughly {names[i]})")
            lab = QLabel("0.00")
            lab.setMinimumWidth(38)
            s.sliderPressed.connect(lambda i=i: self._tokens.__setitem__(i, self.doc.begin_drag()))
            s.sliderReleased.connect(lambda i=i: self._tokens.__setitem__(i, None))
            s.valueChanged.connect(lambda v, i=i: self._changed(i, v))
            grid.addWidget(QLabel(f"β{i + 1}"), i, 0)
            grid.addWidget(s, i, 1)
            grid.addWidget(lab, i, 2)
            self.sliders.append(s)
            self.labels.append(lab)
        lay.addLayout(grid)
        reset = QPushButton("Average body")
        reset.clicked.connect(lambda: self.guard("Body shape", lambda: self.doc.set_human(
            betas=[0.0] * 10, text="Average body shape")))
        lay.addWidget(reset)
        lay.addStretch(1)
        doc.sceneChanged.connect(self.refresh)
        self.refresh()

    def _changed(self, i: int, v: int) -> None:
        val = v / self.SCALE
        self.labels[i].setText(f"{val:+.2f}")
        self.guard("Body shape", lambda: self.doc.set_beta(i, val, self._tokens.get(i)))

    def refresh(self, *_: object) -> None:
        for i, (s, lab) in enumerate(zip(self.sliders, self.labels)):
            b = float(self.doc.scene.human.betas[i])
            with QSignalBlocker(s):
                s.setValue(int(round(b * self.SCALE)))
            lab.setText(f"{b:+.2f}")


class KeyPosePanel(_Panel):
    """Key-pose editing of the current variant (``toho_core.keypose``): which grasp
    keyframe shows its IK handles in the viewport, and a joint's local rotation as three angle
    boxes (XYZ Euler degrees; a small panel instead of a 3D rotation gizmo). Every change is an
    undoable edit of the variant's plan; the studio then realises the edited plan."""

    keyChanged = Signal(object)     # 0 | 1 | None: the keyframe whose handles the viewport shows
    keyPoseEdited = Signal(str)     # uid

    KEYS = (("Off", None), ("Start pose", -1), ("Grasp at the initial object pose", 0),
            ("Grasp at the final object pose", 1))

    def __init__(self, doc: Document, parent: QWidget | None = None) -> None:
        super().__init__(doc, parent)
        from toho_core.keypose import EDITABLE_JOINTS
        lay = QVBoxLayout(self)
        g = QGroupBox("Edit key poses")
        f = _form(g)
        self.key = QComboBox()
        self.key.setObjectName("keyPoseKey")
        for text, k in self.KEYS:
            self.key.addItem(text, k)
        self.key.setToolTip("Show IK handles on a grasp keyframe: drag the hands, feet, pelvis or the "
                            "head's look-at point (purple) in the viewport")
        f.addRow("Keyframe", self.key)
        self.joint = QComboBox()
        self.joint.setObjectName("keyPoseJoint")
        for name in EDITABLE_JOINTS:
            self.joint.addItem(name.replace("_", " "), name)
        f.addRow("Joint", self.joint)
        self.angles = [_spin(-180, 180, 2.0, 1, " °") for _ in range(3)]
        for a, axis in zip(self.angles, "XYZ"):
            a.setToolTip(f"the joint's local rotation, Euler angle about {axis} (X, then Y, then Z)")
        f.addRow("Rotation X Y Z", _row(*self.angles))
        self.reset_btn = QPushButton("Reset key poses")
        self.reset_btn.setToolTip("Back to the keyframes the goal net and the refinement made (undoable)")
        f.addRow(self.reset_btn)
        self.note = QLabel()
        self.note.setWordWrap(True)
        self.note.setStyleSheet("color: #505060;")
        f.addRow(self.note)
        lay.addWidget(g)
        lay.addStretch(1)
        self._token: int | None = None
        self._base = None   # the plan the current angle edit began on (its steps merge)
        self.key.currentIndexChanged.connect(self._key_changed)
        self.joint.currentIndexChanged.connect(lambda *_: self.refresh())
        for a in self.angles:
            a.valueChanged.connect(self._angles_edited)
        self.reset_btn.clicked.connect(self._reset)
        for sig in (doc.variantsChanged, doc.currentVariantChanged, doc.bodyChanged, doc.sceneChanged):
            sig.connect(lambda *_: self.refresh())
        self.refresh()

    def current_key(self) -> int | None:
        return self.key.currentData()

    def set_key(self, key: int | None) -> None:
        self.key.setCurrentIndex(self.key.findData(key))

    def _key_changed(self, *_: object) -> None:
        self._token = None
        self.keyChanged.emit(self.current_key())
        self.refresh()

    def refresh(self) -> None:
        doc, key = self.doc, self.current_key()
        uid = doc.current_uid
        if key == -1:
            self._refresh_start()
            return
        plan, ed = doc.editable_plan(uid), doc.key_pose_editor()
        ok = key is not None and plan is not None and ed is not None
        for w in self.angles + [self.joint]:
            w.setEnabled(ok)
        v = doc.variant(uid)
        self.reset_btn.setEnabled(v is not None and v.plan is not None and v.plan.keypose is not None)
        if key is None:
            self.note.setText("Pick a keyframe to edit its pose.")
        elif plan is None:
            self.note.setText("Generate the variant first: its key poses come from its plan.")
        else:
            n = len(plan.keypose.edits) if plan.keypose is not None else 0
            self.note.setText("Drag a handle in the viewport. The right hand holds the object: "
                              + ("it is locked to the object's placement here." if key == 0 else
                                 "dragging it carries the object.") + (f" {n} edit(s)." if n else ""))
        if ok:
            vals = ed.local_angles(plan, key, self.joint.currentData())
            for a, x in zip(self.angles, vals):
                with QSignalBlocker(a):
                    a.setValue(float(x))
        self._token = self._base = None   # the next change is a new undo step

    def _refresh_start(self) -> None:
        """The start pose: its handles need a chosen start pose (not the walker's default)."""
        doc = self.doc
        sk, ed = doc.start_pose_key(), doc.key_pose_editor()
        ok = sk is not None and ed is not None
        for w in self.angles + [self.joint]:
            w.setEnabled(ok)
        self.reset_btn.setEnabled(False)
        self.note.setText("Drag a handle on the start pose; both hands are free, the feet stay planted. "
                          "The edited pose is saved in the scene (undo restores the one chosen)."
                          if ok else "Choose a start pose first (Scene tab, Start pose).")
        if ok:
            from toho_core.body.skeleton import JOINT_INDEX
            from toho_core.geometry.rotations import rot6d_to_matrix
            from toho_core.keypose import euler_xyz_deg
            r = rot6d_to_matrix(sk[0][JOINT_INDEX[self.joint.currentData()]].double()).numpy()
            for a, x in zip(self.angles, euler_xyz_deg(r)):
                with QSignalBlocker(a):
                    a.setValue(float(x))
        self._token = self._base = None

    def _angles_edited(self, *_: object) -> None:
        doc, key, uid = self.doc, self.current_key(), self.doc.current_uid
        if key == -1:
            self._start_angles_edited()
            return
        if key is None or uid is None:
            return
        if self._token is None:
            self._token, self._base = doc.begin_drag(), doc.editable_plan(uid)
        tok, base = self._token, self._base
        edit = {"key": key, "kind": "rotate", "joint": self.joint.currentData(),
                "angles_deg": [a.value() for a in self.angles]}
        try:
            doc.edit_key_pose(uid, edit, tok, base)
        except InputError as e:
            self.errorOccurred.emit("Key pose", e)
            self.refresh()
            return
        # refresh() (on the doc's signal) dropped them: the joint's steps stay one undo step
        self._token, self._base = tok, base
        self.keyPoseEdited.emit(uid)

    def _start_angles_edited(self) -> None:
        doc = self.doc
        if self._token is None:
            self._token, self._base = doc.begin_drag(), doc.start_pose_base()
        tok, base = self._token, self._base
        edit = {"key": 0, "kind": "rotate", "joint": self.joint.currentData(),
                "angles_deg": [a.value() for a in self.angles]}
        try:
            doc.edit_start_pose(edit, tok, base)
        except InputError as e:
            self.errorOccurred.emit("Start pose", e)
            self.refresh()
            return
        self._token, self._base = tok, base
        self.keyPoseEdited.emit("")

    def _reset(self) -> None:
        uid = self.doc.current_uid
        if uid is not None:
            self.doc.reset_key_poses(uid)
            self.keyPoseEdited.emit(uid)

"""File > Export: format, which takes, options, output path; runs the core's exporter on a worker
thread with a progress bar. Failures (e.g. a read-only folder) show a dialog; nothing is lost.

The MP4/GIF formats are preview videos (``app.video``, what ``toho render`` writes): the takes
rendered off-screen in a child process (``VideoJob``), with progress and a Cancel button."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from PySide6.QtCore import Signal
from PySide6.QtWidgets import (
    QButtonGroup,
    QCheckBox,
    QComboBox,
    QDialog,
    QDialogButtonBox,
    QFileDialog,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QProgressBar,
    QPushButton,
    QRadioButton,
    QVBoxLayout,
    QWidget,
)

from ..qt.document import Document
from ..video import CAMERAS, VIDEO_FORMATS
from ..workers import ExportJob, VideoJob
from .dialogs import error_box

FORMATS = {
    "glb": "glTF binary (.glb): skinned body + object, one animation per take",
    "gltf": "glTF (.gltf + embedded buffers)",
    "fbx": "FBX 7.4 binary (.fbx): Blender, Unity, Unreal",
    "bvh": "BVH skeleton motion (.bvh): body only",
    "npz": "AMASS-style NumPy archive (.npz): poses, trans, betas",
    "mp4": "Preview video (.mp4, H.264): rendered off-screen, task and frame counter on each frame",
    "gif": "Preview video (.gif): looping, for chats and issue trackers",
}
VIDEO_SIZES = ("960x540", "1280x720", "640x360", "480x270")


class ExportDialog(QDialog):
    rig_detected = Signal(str, str)     # rig path, what was found (from the detection thread)
    exported = Signal(str)

    def __init__(self, doc: Document, parent: QWidget | None = None, exporter: Callable | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.exporter = exporter
        self.setWindowTitle("Export")
        self.setObjectName("exportDialog")
        self.job = ExportJob(self)
        self.job.progress.connect(self._progress)
        self.job.finished.connect(self._finished)
        self.job.failed.connect(self._failed)
        self.video_job = VideoJob(self)
        self.video_job.progress.connect(self._progress)
        self.video_job.finished.connect(self._finished)
        self.video_job.failed.connect(self._failed)
        self.video_job.cancelled.connect(self._cancelled)
        lay = QVBoxLayout(self)
        form = QFormLayout()
        self.format = QComboBox()
        self.format.setObjectName("exportFormat")
        for k, desc in FORMATS.items():
            self.format.addItem(f"{k}  —  {desc}", k)
        self.format.currentIndexChanged.connect(self._format_changed)
        form.addRow("Format", self.format)
        self.path = QLineEdit()
        self.path.setObjectName("exportPath")
        browse = QPushButton("Browse…")
        browse.clicked.connect(self._browse)
        row = QHBoxLayout()
        row.addWidget(self.path, 1)
        row.addWidget(browse)
        form.addRow("File", row)
        self.which = QButtonGroup(self)
        self.r_chosen = QRadioButton("Chosen take")
        self.r_current = QRadioButton("Current variant")
        self.r_all = QRadioButton("All kept variants (or all, if none kept)")
        box = QVBoxLayout()
        for i, r in enumerate((self.r_chosen, self.r_current, self.r_all)):
            self.which.addButton(r, i)
            box.addWidget(r)
        form.addRow("Takes", box)
        self.multiple = QComboBox()
        self.multiple.addItem("as the format suits (one file for glTF/FBX, one per take for BVH/npz)", "auto")
        self.multiple.addItem("all takes in one file (glTF/FBX)", "one")
        self.multiple.addItem("one file per take", "files")
        form.addRow("Several takes", self.multiple)
        self.bake_shape = QCheckBox("Bake the body shape into the rest mesh/skeleton")
        self.bake_shape.setChecked(True)
        self.compress = QCheckBox("Compress arrays (FBX)")
        self.compress.setChecked(True)
        self.root_motion = QCheckBox("Root motion (root bone under the pelvis)")
        self.root_motion.setObjectName("exportRootMotion")
        self.root_motion.setToolTip("glTF/FBX: a 'root' bone on the floor carries the horizontal travel "
                                    "and heading, as game engines want; off: in place, the pelvis on top")
        self.root_motion.setChecked(False)
        self.unit = QComboBox()
        self.unit.addItem("metres", "m")
        self.unit.addItem("centimetres", "cm")
        self.gender = QComboBox()
        for g in ("neutral", "male", "female"):
            self.gender.addItem(g, g)
        self.up = QComboBox()
        self.up.addItem("+Y up (ours)", "y")
        self.up.addItem("+Z up (AMASS)", "z")
        # target rig (glb/gltf/fbx): retarget onto the user's skeleton; the preset is detected off
        # the UI thread (an FBX is read in a child process) and shown under the chooser
        self.rig_path = QLineEdit()
        self.rig_path.setObjectName("exportRigPath")
        self.rig_path.setPlaceholderText("none: our 55-joint skeleton with the body mesh")
        self.rig_path.setToolTip("A .fbx/.glb/.gltf character: the take is retargeted onto its "
                                 "skeleton (Mixamo, Unreal mannequin, CMU-style names are detected; "
                                 "the mapping is saved beside it as RIG.toho-map.json to edit)")
        rig_browse = QPushButton("Browse…")
        rig_browse.clicked.connect(self._browse_rig)
        self.rig_map = QLineEdit()
        self.rig_map.setObjectName("exportRigMap")
        self.rig_map.setPlaceholderText("optional: a mapping JSON (default: the one saved for the rig)")
        self.rig_info = QLabel("")
        self.rig_info.setObjectName("exportRigInfo")
        self.rig_info.setWordWrap(True)
        rig_box = QWidget()
        rl = QVBoxLayout(rig_box)
        rl.setContentsMargins(0, 0, 0, 0)
        r1 = QHBoxLayout()
        r1.addWidget(self.rig_path, 1)
        r1.addWidget(rig_browse)
        rl.addLayout(r1)
        rl.addWidget(self.rig_map)
        rl.addWidget(self.rig_info)
        self.rig_box = rig_box
        self.rig_path.editingFinished.connect(self._detect_rig)
        self.rig_map.editingFinished.connect(self._detect_rig)
        self.rig_detected.connect(self._rig_detected)
        form.addRow("Target rig", rig_box)
        form.addRow("Options", self.bake_shape)
        form.addRow("", self.compress)
        form.addRow("", self.root_motion)
        form.addRow("BVH unit", self.unit)
        form.addRow("npz gender", self.gender)
        form.addRow("npz up axis", self.up)
        self.camera = QComboBox()
        self.camera.setObjectName("exportCamera")
        for c in CAMERAS:
            self.camera.addItem(c, c)
        self.video_size = QComboBox()
        self.video_size.setObjectName("exportVideoSize")
        for sz in VIDEO_SIZES:
            self.video_size.addItem(sz, sz)
        form.addRow("Video camera", self.camera)
        form.addRow("Video size", self.video_size)
        self._opt_rows = {"bake_shape": self.bake_shape, "compress": self.compress,
                          "root_motion": self.root_motion, "unit": self.unit, "gender": self.gender,
                          "up": self.up, "camera": self.camera, "size": self.video_size,
                          "multiple": self.multiple, "rig": self.rig_box}
        self._form = form
        lay.addLayout(form)
        self.status = QLabel()
        self.status.setWordWrap(True)
        self.bar = QProgressBar()
        self.bar.setRange(0, 100)
        self.bar.setVisible(False)
        lay.addWidget(self.status)
        lay.addWidget(self.bar)
        self.buttons = QDialogButtonBox()
        self.export_btn = self.buttons.addButton("Export", QDialogButtonBox.ButtonRole.AcceptRole)
        self.export_btn.setObjectName("exportButton")
        self.cancel_btn = self.buttons.addButton("Cancel rendering", QDialogButtonBox.ButtonRole.ActionRole)
        self.cancel_btn.setObjectName("exportCancelButton")
        self.cancel_btn.setVisible(False)
        self.cancel_btn.clicked.connect(self.video_job.cancel)
        self.buttons.addButton(QDialogButtonBox.StandardButton.Close)
        self.export_btn.clicked.connect(self.start)
        self.buttons.rejected.connect(self.reject)
        lay.addWidget(self.buttons)
        self.resize(600, 380)
        self.reset_defaults()
        self._format_changed()

    def reset_defaults(self) -> None:
        doc = self.doc
        (self.r_chosen if doc.chosen_uid else self.r_current).setChecked(True)
        self.r_chosen.setEnabled(doc.chosen_uid is not None)
        if not self.path.text():
            base = Path(doc.path).parent if doc.path else Path.cwd()
            stem = Path(doc.path).name.split(".")[0] if doc.path else "take"
            self.path.setText(str(base / f"{stem}.{self.format.currentData()}"))
        self.status.setText("")
        self.bar.setVisible(False)

    def _format_changed(self, *_: Any) -> None:
        fmt = self.format.currentData()
        p = self.path.text()
        if p:
            root, ext = os.path.splitext(p)
            self.path.setText(root + "." + fmt)
        allowed = self.allowed_options(fmt)
        self.export_btn.setText("Render video" if fmt in VIDEO_FORMATS else "Export")
        for k, w in self._opt_rows.items():
            w.setEnabled(k in allowed)
            lab = self._form.labelForField(w)
            if lab is not None:
                lab.setEnabled(k in allowed)

    def _browse(self) -> None:
        fmt = self.format.currentData()
        p, _ = QFileDialog.getSaveFileName(self, "Export to", self.path.text(), f"{fmt.upper()} (*.{fmt})")
        if p:
            self.path.setText(p)

    def _browse_rig(self) -> None:
        p, _ = QFileDialog.getOpenFileName(self, "Target rig", self.rig_path.text(),
                                           "Rigs (*.fbx *.glb *.gltf)")
        if p:
            self.rig_path.setText(p)
            self._detect_rig()

    def _detect_rig(self) -> None:
        """Read the rig and its mapping on a thread; the answer comes back as ``rig_detected``."""
        import threading
        path, mapping = self.rig_path.text().strip(), self.rig_map.text().strip() or None
        if not path:
            self.rig_info.setText("")
            return
        self.rig_info.setText("reading the rig…")

        def work() -> None:
            from toho_core.errors import InputError
            from toho_core.export.retarget import load_rig
            try:
                d = load_rig(path, mapping).describe()
                text = (f"{d['bones']} bones, {d['preset_title']} "
                        f"({'detected' if d['mapping_source'] == 'detected' else 'mapping ' + str(d['mapping'])}), "
                        f"{d['mapped_joints']} of our joints mapped")
            except InputError as e:
                text = f"cannot use this rig: {e}"
            self.rig_detected.emit(path, text)
        threading.Thread(target=work, daemon=True).start()

    def _rig_detected(self, path: str, text: str) -> None:
        if path == self.rig_path.text().strip():
            self.rig_info.setText(text)

    def takes(self) -> list[Any]:
        doc = self.doc
        i = self.which.checkedId()
        if i == 0 and doc.chosen_uid:
            uids = [doc.chosen_uid]
        elif i == 1 and doc.current_uid:
            uids = [doc.current_uid]
        else:
            vis = doc.visible_variants()
            kept = [v.uid for v in vis if v.status == "kept"]
            uids = kept or [v.uid for v in vis]
        return [t for t in (doc.take(u) for u in uids) if t is not None]

    @staticmethod
    def allowed_options(fmt: str) -> set[str]:
        """The options the core's exporter accepts for ``fmt`` (and how several takes go); a
        preview video's: its camera and size."""
        if fmt in VIDEO_FORMATS:
            return {"camera", "size"}
        from toho_core.export import format_options
        return set(format_options(fmt)) | {"multiple"}

    def video_options(self) -> Any:
        from ..video import VideoOptions, parse_size
        return VideoOptions(camera=self.camera.currentData(), size=parse_size(self.video_size.currentData()))

    def options(self) -> dict:
        fmt = self.format.currentData()
        vals = {"bake_shape": self.bake_shape.isChecked(), "compress": self.compress.isChecked(),
                "root_motion": self.root_motion.isChecked(), "unit": self.unit.currentData(),
                "gender": self.gender.currentData(), "up": self.up.currentData()}
        if self.rig_path.text().strip():
            vals["rig"] = self.rig_path.text().strip()
            if self.rig_map.text().strip():
                vals["rig_map"] = self.rig_map.text().strip()
        opts = {k: v for k, v in vals.items() if k in self.allowed_options(fmt)}
        return {"body": self.doc.body, "multiple": self.multiple.currentData(), **opts}

    def start(self) -> None:
        if self.job.running or self.video_job.running:
            return
        takes = self.takes()
        if not takes:
            error_box(self, "Nothing to export", "The selected takes have no generated motion yet.",
                      "Sample variants (or wait until they finish generating), then export.")
            return
        path = self.path.text().strip()
        if not path:
            error_box(self, "Export", "Choose a file to export to.")
            return
        fmt = self.format.currentData()
        self.bar.setVisible(True)
        self.bar.setValue(0)
        self.export_btn.setEnabled(False)
        if fmt in VIDEO_FORMATS:
            self.status.setText(f"Rendering {len(takes)} take(s) to {path}…")
            self.cancel_btn.setVisible(True)
            self.cancel_btn.setEnabled(True)
            scene = self.doc.scene
            self.video_job.start(takes, path, self.doc.body, self.video_options(), table=scene.table,
                                 task=scene.task)
            return
        self.status.setText(f"Exporting {len(takes)} take(s) to {path}…")
        self.job.start(takes, path, fmt, self.options(), exporter=self.exporter)

    def _progress(self, f: float, stage: str) -> None:
        if f <= 0 and stage in ("exporting", "starting the renderer"):
            self.bar.setRange(0, 0)  # busy until the exporter reports (or finishes)
        else:
            self.bar.setRange(0, 100)
            self.bar.setValue(int(100 * f))

    def _finished(self, path: str) -> None:
        self.bar.setRange(0, 100)
        self.bar.setValue(100)
        self.export_btn.setEnabled(True)
        self.cancel_btn.setVisible(False)
        self.status.setText(f"Exported to {path}")
        self.exported.emit(path)

    def _cancelled(self) -> None:
        self.bar.setVisible(False)
        self.export_btn.setEnabled(True)
        self.cancel_btn.setVisible(False)
        self.status.setText("Rendering cancelled; nothing was written.")

    def reject(self) -> None:
        """Closing the dialog stops a video being rendered (an export of bytes just finishes)."""
        if self.video_job.running:
            self.video_job.shutdown()
            self._cancelled()
        super().reject()

    def _failed(self, msg: str) -> None:
        self.bar.setVisible(False)
        self.export_btn.setEnabled(True)
        self.cancel_btn.setVisible(False)
        self.status.setText("Export failed.")
        hint = ("Pick a folder you can write to (e.g. your home or Documents folder), then export again."
                if not _writable_folder(self.path.text())
                else "Check the options and the file name, then try again.")
        self.last_error = error_box(self, "Export failed", msg, hint)


def _writable_folder(path: str) -> bool:
    """Whether a file can be made where ``path`` would go (the core's probe: permission bits
    alone do not say, root passes them everywhere), not a guess from the error's wording."""
    from toho_core.errors import InputError
    from toho_core.io_utils import check_writable_folder
    try:
        check_writable_folder(path, probe=True)
    except (InputError, OSError):
        return False
    return True

"""Error and question dialogs. Non-blocking (``open()``, window-modal) so the app, its timers and
workers keep running while a dialog is up; every error dialog says what went wrong and what to do."""

from __future__ import annotations

from collections.abc import Callable

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QMessageBox, QWidget

from toho_core.errors import user_message

_open_boxes: list[QMessageBox] = []


def error_box(parent: QWidget | None, title: str, message: str, hint: str = "") -> QMessageBox:
    """Show a warning with the problem (``message``) and what to do (``hint``); returns the box."""
    box = QMessageBox(QMessageBox.Icon.Warning, title, message, QMessageBox.StandardButton.Ok, parent)
    box.setObjectName("errorBox")
    if hint:
        box.setInformativeText(hint)
    box.setWindowModality(Qt.WindowModality.WindowModal)
    _open_boxes.append(box)
    box.finished.connect(lambda *_: _open_boxes.remove(box) if box in _open_boxes else None)
    box.open()
    return box


def describe(exc: BaseException) -> str:
    """The message to show for an exception (the core's InputError carries a readable one)."""
    if isinstance(exc, OSError):
        return f"{exc.strerror or exc} ({exc.filename})" if exc.filename else str(exc)
    return user_message(exc)


def ask(parent: QWidget | None, title: str, text: str, on_yes: Callable[[], None],
        on_no: Callable[[], None] | None = None, yes: str = "Yes", no: str = "No",
        informative: str = "") -> QMessageBox:
    """A non-blocking yes/no question."""
    box = QMessageBox(QMessageBox.Icon.Question, title, text, QMessageBox.StandardButton.NoButton, parent)
    box.setObjectName("questionBox")
    if informative:
        box.setInformativeText(informative)
    by = box.addButton(yes, QMessageBox.ButtonRole.AcceptRole)
    box.addButton(no, QMessageBox.ButtonRole.RejectRole)

    def done(*_: object) -> None:
        if box.clickedButton() is by:
            on_yes()
        elif on_no is not None:
            on_no()
        if box in _open_boxes:
            _open_boxes.remove(box)
    box.finished.connect(done)
    _open_boxes.append(box)
    box.open()
    return box


def choose(parent: QWidget | None, title: str, text: str, options: list[tuple[str, object]],
           on_pick: Callable[[object], None], informative: str = "") -> QMessageBox:
    """A non-blocking question with one button per option (and Cancel); ``on_pick(value)``."""
    box = QMessageBox(QMessageBox.Icon.Question, title, text, QMessageBox.StandardButton.NoButton, parent)
    box.setObjectName("chooseBox")
    if informative:
        box.setInformativeText(informative)
    buttons = {box.addButton(label, QMessageBox.ButtonRole.AcceptRole): value for label, value in options}
    box.addButton("Cancel", QMessageBox.ButtonRole.RejectRole)

    def done(*_: object) -> None:
        if box in _open_boxes:
            _open_boxes.remove(box)
        if box.clickedButton() in buttons:
            on_pick(buttons[box.clickedButton()])
    box.finished.connect(done)
    _open_boxes.append(box)
    box.open()
    return box


def open_boxes() -> list[QMessageBox]:
    return list(_open_boxes)

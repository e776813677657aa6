"""Exceptions the core raises on purpose. Each message says what was wrong and what was expected.

Callers tell them apart with ``isinstance`` (never by class name or message text). An error that
crosses a process boundary travels as ``(error_kind(e), message)`` and is rebuilt with
``error_from_kind``, so the receiving side can still ``isinstance`` it.
"""

from __future__ import annotations


class TohoError(Exception):
    """Base class of every error the core raises on purpose."""


class InputError(TohoError, ValueError):
    """A user-supplied value (file, pose, mesh, option) is not what the core expects."""


class UnsafeFileError(InputError):
    """A file would need pickle (code execution) to load and the user did not say they trust it."""


class BodyLoadError(InputError):
    """The body model (SMPL-X files or the bundled default body) could not be loaded."""


class Cancelled(TohoError):
    """The user cancelled a generation (the cancel event was set while it ran)."""


class WorkerError(TohoError):
    """An unexpected error in a worker process, carried across as its type name and message."""


# error kinds that cross process boundaries (the most specific class first)
ERROR_KINDS: dict[str, type[TohoError]] = {
    "cancelled": Cancelled,
    "body": BodyLoadError,
    "unsafe-file": UnsafeFileError,
    "input": InputError,
    "toho": TohoError,
}


def error_kind(exc: BaseException) -> str:
    """The kind of ``exc`` for :data:`ERROR_KINDS`; "other" for an error the core did not raise on purpose."""
    for kind, cls in ERROR_KINDS.items():
        if isinstance(exc, cls):
            return kind
    return "other"


def error_parts(exc: BaseException) -> tuple[str, str]:
    """(kind, message) of ``exc``, what crosses a process boundary (``error_from_kind`` rebuilds it)."""
    kind = error_kind(exc)
    return kind, (f"{type(exc).__name__}: {exc}" if kind == "other" else str(exc))


def error_from_kind(kind: str, message: str) -> TohoError:
    """The error ``error_kind`` named, rebuilt with ``message`` (a WorkerError for "other")."""
    return ERROR_KINDS.get(kind, WorkerError)(message)


def user_message(exc: BaseException) -> str:
    """The text to show a person for ``exc``: a TohoError's own message (it says what was wrong
    and what was expected, or is already a carried worker error), anything else with its type."""
    if isinstance(exc, (InputError, WorkerError)):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"

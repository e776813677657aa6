"""Exceptions the core raises for bad input. Each message says what was wrong and what was expected."""


class TohoError(Exception):
    """Base class of every error the core raises on purpose."""


class InputError(TohoError, ValueError):
    """A user-supplied value (file, pose, mesh, option) is not what the core expects."""


class UnsafeFileError(InputError):
    """A file would need pickle (code execution) to load and the user did not say they trust it."""


def user_message(exc: BaseException) -> str:
    """The text to show a person for ``exc``: an InputError's own message (it says what was wrong
    and what was expected), anything else with its type."""
    if isinstance(exc, InputError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"

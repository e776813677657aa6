"""Exceptions the core raises for bad input. Each message says what was wrong and what was expected."""


class TohoError(Exception):
    """Base class of every error the core raises on purpose."""


class InputError(TohoError, ValueError):
    """A user-supplied value (file, pose, mesh, option) is not what the core expects."""


class UnsafeFileError(InputError):
    """A file would need pickle (code execution) to load and the user did not say they trust it."""

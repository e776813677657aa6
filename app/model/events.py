"""Plain-Python change events for the Qt-free model (in the spirit of napari's evented models).

A model owns an :class:`EventGroup`; each :class:`Event` in it calls its connected callbacks, in
the order they were connected, synchronously on ``emit``. The Qt layer (``app.qt``) connects
Qt signals' ``emit`` to them, so views keep receiving Qt signals; tests connect plain lists.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, get_type_hints

Callback = Callable[..., Any]


class Event:
    """One kind of change; ``emit(*args)`` calls every connected callback with ``args``."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._callbacks: list[Callback] = []

    def connect(self, callback: Callback) -> Callback:
        """Call ``callback`` on every emit (returned, so this works as a decorator)."""
        self._callbacks.append(callback)
        return callback

    def disconnect(self, callback: Callback) -> None:
        """Stop calling ``callback`` (a callback that is not connected is ignored)."""
        try:
            self._callbacks.remove(callback)
        except ValueError:
            pass

    def emit(self, *args: Any) -> None:
        for cb in list(self._callbacks):   # a callback may connect or disconnect others
            cb(*args)

    def __repr__(self) -> str:
        return f"Event({self.name!r}, {len(self._callbacks)} callbacks)"


class EventGroup:
    """The events of one model: a subclass declares them as ``name: Event`` annotations (with the
    arguments each carries in a comment); an instance holds one fresh Event per annotation."""

    def __init__(self) -> None:
        for name, tp in get_type_hints(type(self)).items():
            if tp is Event:
                setattr(self, name, Event(name))

    def names(self) -> list[str]:
        return [k for k, v in vars(self).items() if isinstance(v, Event)]

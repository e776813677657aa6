"""The variants sub-model: the sampled (or pinned) variants of the scene in order, which one is
the chosen take and which one the views show. No Qt.

The list and the chosen id are document state (edited through undo snapshots, ``apply``); the
current id is view state (``set_current``, not undoable). Names and colours of new variants
are picked here so that undo/redo and a reload give them back unchanged.
"""

from __future__ import annotations

import itertools
from typing import Any

from .events import Event, EventGroup
from .variant import PALETTE, Variant


class VariantEvents(EventGroup):
    changed: Event   # () list, names, status or the chosen one
    current: Event   # (uid: str) the variant the views show ("" for none)


class VariantList:
    """Variants, the chosen one and the current one."""

    def __init__(self) -> None:
        self.variants: list[Variant] = []
        self.chosen_uid: str | None = None
        self.current_uid: str | None = None
        self.events = VariantEvents()

    def variant(self, uid: str | None) -> Variant | None:
        for v in self.variants:
            if v.uid == uid:
                return v
        return None

    def visible(self) -> list[Variant]:
        """Variants not discarded, in order."""
        return [v for v in self.variants if v.status != "discarded"]

    def snapshot(self) -> tuple[list[dict], str | None]:
        return ([v.to_dict() for v in self.variants], self.chosen_uid)

    def apply(self, value: tuple[list[dict], str | None]) -> None:
        """Set the list and the chosen id from a snapshot; the current one moves to the first
        visible variant when it went away or was discarded."""
        dicts, chosen = value
        self.variants = [Variant.from_dict(d) for d in dicts]
        self.chosen_uid = chosen if self.variant(chosen) else None
        cur = self.variant(self.current_uid)
        if cur is None or cur.status == "discarded":
            vis = self.visible()
            self.set_current(vis[0].uid if vis else None)
        self.events.changed.emit()

    def load(self, dicts: list[dict], chosen: Any, current: Any) -> None:
        """Replace everything without events (a whole-document load announces itself)."""
        self.variants = [Variant.from_dict(d) for d in dicts]
        self.chosen_uid = chosen if self.variant(chosen) else None
        vis = self.visible()
        self.current_uid = current if self.variant(current) else (vis[0].uid if vis else None)

    def set_current(self, uid: str | None) -> None:
        if uid == self.current_uid:
            return
        self.current_uid = uid
        self.events.current.emit(uid or "")

    @staticmethod
    def next_colour(taken: list[Variant]) -> str:
        used = {v.colour for v in taken}
        for c in PALETTE:
            if c not in used:
                return c
        return PALETTE[len(taken) % len(PALETTE)]

    @staticmethod
    def next_name(taken: list[Variant]) -> str:
        names = {v.name for v in taken}
        for i in itertools.count(1):
            if f"Variant {i}" not in names:
                return f"Variant {i}"
        raise AssertionError

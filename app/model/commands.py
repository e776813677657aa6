"""Undo commands. One generic command covers every edit: it swaps a snapshot of one part of the
document (task, object, table, human, variants, timing, frames, scene) between before and after.

Commands pushed with the same drag ``token`` on the same part merge (``merge_with``), so a whole
slider or viewport drag is one undo step; a merged command that ends where it began is dropped.
"""

from __future__ import annotations

from typing import Any, Protocol

from .undo import Command

_KEY_IDS = {"task": 1, "object": 2, "table": 3, "human": 4, "variants": 5, "timing": 6,
            "frames": 7, "scene": 8}


class Snapshots(Protocol):
    """What a DocCommand edits: the document sets one part of its state from a snapshot."""

    def _apply(self, key: str, value: Any) -> None: ...


class DocCommand(Command):
    """Set one part of the document from ``before`` to ``after``."""

    def __init__(self, doc: Snapshots, key: str, before: Any, after: Any, text: str,
                 token: int | None = None) -> None:
        super().__init__(text)
        self.doc, self.key, self.before, self.after, self.token = doc, key, before, after, token

    def id(self) -> int:
        return _KEY_IDS[self.key] if self.token is not None else -1

    def merge_with(self, other: Command) -> bool:
        if not isinstance(other, DocCommand) or other.key != self.key or other.token != self.token \
                or self.token is None:
            return False
        self.after = other.after
        if self.after == self.before:
            self.obsolete = True
        return True

    def redo(self) -> None:
        self.doc._apply(self.key, self.after)

    def undo(self) -> None:
        self.doc._apply(self.key, self.before)

"""A small undo stack with merging commands, in plain Python (no Qt).

It keeps the behaviour of Qt's ``QUndoStack`` that the studio relied on: ``push`` runs the
command's ``redo`` and drops the redo history; a command whose ``id()`` is not -1 merges into the
one on top with the same id (``merge_with``) unless the top is the clean state; a merged command
that became ``obsolete`` (it ends where it began) is removed; the oldest commands go past
``limit``; a clean index marks the saved state. Its events tell the Qt layer what to show.
"""

from __future__ import annotations

from .events import Event, EventGroup


class Command:
    """One undoable step. Subclasses implement ``redo``/``undo``; those that merge return an id
    other than -1 from ``id()`` and implement ``merge_with``."""

    def __init__(self, text: str = "") -> None:
        self.text = text
        self.obsolete = False

    def id(self) -> int:
        return -1

    def merge_with(self, other: Command) -> bool:
        """Take ``other`` (pushed after this one) into this command; True if merged."""
        return False

    def redo(self) -> None:
        raise NotImplementedError

    def undo(self) -> None:
        raise NotImplementedError


class UndoEvents(EventGroup):
    index: Event        # (index: int) the current index moved (or a merge changed the top command)
    clean: Event        # (clean: bool) the stack reached or left the clean (saved) state
    can_undo: Event     # (bool)
    can_redo: Event     # (bool)
    undo_text: Event    # (str) text of the command an undo would revert
    redo_text: Event    # (str)


class UndoStack:
    """Commands in order; ``index`` of them are applied (the rest can be redone)."""

    def __init__(self, limit: int = 0) -> None:
        self.limit = limit                 # 0: unlimited
        self.events = UndoEvents()
        self._commands: list[Command] = []
        self._index = 0
        self._clean_index: int | None = 0  # None: the clean state is gone (its command dropped)

    # ---------------------------------------------------------------- queries
    def count(self) -> int:
        return len(self._commands)

    def index(self) -> int:
        return self._index

    def can_undo(self) -> bool:
        return self._index > 0

    def can_redo(self) -> bool:
        return self._index < len(self._commands)

    def text(self, i: int) -> str:
        return self._commands[i].text if 0 <= i < len(self._commands) else ""

    def undo_text(self) -> str:
        return self.text(self._index - 1)

    def redo_text(self) -> str:
        return self.text(self._index)

    def is_clean(self) -> bool:
        return self._clean_index == self._index

    # ---------------------------------------------------------------- changes
    def push(self, cmd: Command) -> None:
        """Run ``cmd`` and put it on top (merged into the top command when they share an id)."""
        if not cmd.obsolete:
            cmd.redo()
        cur = self._commands[self._index - 1] if self._index > 0 else None
        del self._commands[self._index:]
        if self._clean_index is not None and self._clean_index > self._index:
            self._clean_index = None       # the saved state was in the dropped redo history
        if cur is not None and cur.id() != -1 and cur.id() == cmd.id() \
                and self._index != self._clean_index and cur.merge_with(cmd):
            if cur.obsolete:
                self._commands.pop()
                self._set_index(self._index - 1)
            else:
                self._emit_state()
            return
        if cmd.obsolete:
            return
        self._commands.append(cmd)
        if self.limit > 0 and len(self._commands) > self.limit:
            drop = len(self._commands) - self.limit
            del self._commands[:drop]
            self._index -= drop
            if self._clean_index is not None:
                self._clean_index = None if self._clean_index < drop else self._clean_index - drop
        self._set_index(self._index + 1)

    def undo(self) -> None:
        if self._index == 0:
            return
        i = self._index - 1
        cmd = self._commands[i]
        if not cmd.obsolete:
            cmd.undo()
        if cmd.obsolete:
            del self._commands[i]
            if self._clean_index is not None and self._clean_index > i:
                self._clean_index -= 1
        self._set_index(i)

    def redo(self) -> None:
        if self._index >= len(self._commands):
            return
        cmd = self._commands[self._index]
        if not cmd.obsolete:
            cmd.redo()
        if cmd.obsolete:
            del self._commands[self._index]
            if self._clean_index is not None and self._clean_index > self._index:
                self._clean_index -= 1
            self._set_index(self._index)
            return
        self._set_index(self._index + 1)

    def clear(self) -> None:
        """Forget every command; the empty stack is clean."""
        was_clean = self.is_clean()
        self._commands.clear()
        self._index, self._clean_index = 0, 0
        self._emit_state()
        if not was_clean:
            self.events.clean.emit(True)

    def set_clean(self) -> None:
        """The current state is the saved one."""
        was_clean = self.is_clean()
        self._clean_index = self._index
        if not was_clean:
            self.events.clean.emit(True)

    def reset_clean(self) -> None:
        """No state is the saved one (e.g. restored work that was never saved)."""
        was_clean = self.is_clean()
        self._clean_index = None
        if was_clean:
            self.events.clean.emit(False)

    # ---------------------------------------------------------------- internals
    def _set_index(self, i: int) -> None:
        was_clean = self.is_clean()
        if i != self._index:
            self._index = i
            self._emit_state()
        if self.is_clean() != was_clean:
            self.events.clean.emit(self.is_clean())

    def _emit_state(self) -> None:
        ev = self.events
        ev.index.emit(self._index)
        ev.can_undo.emit(self.can_undo())
        ev.undo_text.emit(self.undo_text())
        ev.can_redo.emit(self.can_redo())
        ev.redo_text.emit(self.redo_text())

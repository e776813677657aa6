"""Typed messages between the generator and its backends (a worker thread, or the generation
process through its queues): what a job is, what comes back. Qt-free and picklable.

Errors travel as ``(kind, message)`` (``toho_core.errors.error_parts``) and come back as the same
class (``Failed.error()``), so the receiver tells a cancel from a failure with ``isinstance``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import ClassVar

from toho_core.errors import TohoError, error_from_kind, error_parts
from toho_core.scene import Scene
from toho_core.variant import Variant


# ---------------------------------------------------------------- jobs (in this process)
@dataclass(frozen=True)
class JobItem:
    """One variant of a job: whose motion (``uid``) at which motion key, from which variant spec."""

    uid: str
    key: str
    variant: Variant


@dataclass
class Job:
    """Variants generated together through ``generate_variants`` for one scene."""

    id: int
    scene: Scene
    items: list[JobItem]
    cancel: threading.Event = field(default_factory=threading.Event)


# ---------------------------------------------------------------- messages
@dataclass(frozen=True)
class Message:
    """Base of every message; ``kind`` names it (in logs and across the process pipe)."""

    kind: ClassVar[str] = ""


@dataclass(frozen=True)
class GenerateRequest(Message):
    """Generate ``variants`` (Variant dicts) in ``scene`` (a Scene dict) as job ``job``."""

    kind: ClassVar[str] = "gen"
    job: int
    scene: dict
    variants: list[dict]


@dataclass(frozen=True)
class Quit(Message):
    kind: ClassVar[str] = "quit"


@dataclass(frozen=True)
class Ready(Message):
    """The generation process built its pipeline and waits for jobs."""

    kind: ClassVar[str] = "ready"
    pid: int


class _CarriesError:
    """A message with an error as ``(error_kind, message)``; ``error()`` is the same class again."""

    error_kind: str
    message: str

    def error(self) -> TohoError:
        return error_from_kind(self.error_kind, self.message)


@dataclass(frozen=True)
class Fatal(Message, _CarriesError):
    """The generation process could not build its pipeline, or died: its jobs go elsewhere."""

    kind: ClassVar[str] = "fatal"
    error_kind: str
    message: str

    @classmethod
    def of(cls, exc: BaseException) -> Fatal:
        return cls(*error_parts(exc))


@dataclass(frozen=True)
class Progress(Message):
    kind: ClassVar[str] = "progress"
    job: int
    fraction: float
    stage: str


@dataclass(frozen=True)
class Done(Message):
    """Job ``job`` finished: one result per variant, in order (an Interaction, or from the
    process its fields without the shared body and inbetweener: ``genproc.lean``)."""

    kind: ClassVar[str] = "done"
    job: int
    results: list


@dataclass(frozen=True)
class Failed(Message, _CarriesError):
    """Job ``job`` ended without motions: cancelled (``error()`` is a ``Cancelled``) or failed."""

    kind: ClassVar[str] = "error"
    job: int
    error_kind: str
    message: str

    @classmethod
    def of(cls, job: int, exc: BaseException) -> Failed:
        return cls(job, *error_parts(exc))

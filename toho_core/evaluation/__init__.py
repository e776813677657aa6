"""Evaluation: paper-style tables per stage (``toho eval <stage>``), one module per stage."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError


@dataclass
class EvalInputs:
    """What every ``toho eval <stage>`` reads from its arguments."""

    data: str
    weights: Path
    body: Any           # BodyModel
    split: str          # object | subject | none
    seed: int
    limit: int | None

    @property
    def part(self) -> str:
        """The corpus part evaluated: the held-out one, or everything for split 'none'."""
        return "test" if self.split != "none" else "train"


def eval_inputs(args, command: str, data_help: str = "a corpus folder") -> EvalInputs:
    """Check and load the common arguments of ``toho eval <command>`` (a clear error without --data)."""
    from ..body import BodyModel
    from ..paths import asset
    if not getattr(args, "data", None):
        raise InputError(f"toho eval {command} needs --data ({data_help})")
    return EvalInputs(args.data,
                      Path(args.weights) if getattr(args, "weights", None) else asset("weights"),
                      BodyModel.load(getattr(args, "smplx_dir", None)),
                      getattr(args, "split", "object") or "object",
                      int(getattr(args, "seed", 0) or 0), getattr(args, "limit", None))


def note_trained_body(name: str, trained_on: str | None, body) -> None:
    """Say so when a checkpoint was trained on another body than the one evaluating it."""
    if trained_on and trained_on != body.model_id():
        print(f"note: {name} was trained with body {trained_on}, evaluating with {body.model_id()}")


def write_report(path: str | None, obj: dict) -> None:
    """Write the figures atomically to ``path`` (its folder made if needed), if one was given."""
    if not path:
        return
    from ..io_utils import atomic_write_json
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, obj)
    print(f"wrote {path}")

"""Checkpoints: weights + config + format version + body-model id + data hash, loaded safely.

Saved with ``torch.save`` of plain containers (tensors, numbers, strings, lists, dicts) so that
``torch.load(weights_only=True)`` reads them: nothing a user loads can run code.
"""

from __future__ import annotations

import dataclasses
import io
import os
from pathlib import Path
from typing import Any

import torch

from ..errors import InputError
from ..io_utils import atomic_write_bytes

FORMAT_VERSION = 1


def save_checkpoint(path: str | os.PathLike, *, kind: str, config: Any, model: torch.nn.Module,
                    body_model_id: str, data_hash: str, step: int = 0,
                    optimizer: torch.optim.Optimizer | None = None,
                    metrics: dict | None = None, extra: dict | None = None) -> Path:
    """Write a checkpoint atomically. ``config`` is a dataclass (stored as a dict)."""
    cfg = dataclasses.asdict(config) if dataclasses.is_dataclass(config) else dict(config)
    state = model.module.state_dict() if hasattr(model, "module") else model.state_dict()
    blob = {"format_version": FORMAT_VERSION, "kind": kind, "config": cfg,
            "state_dict": {k: v.detach().cpu() for k, v in state.items()},
            "body_model_id": body_model_id, "data_hash": data_hash, "step": int(step),
            "metrics": metrics or {}, "extra": extra or {}}
    if optimizer is not None:
        blob["optimizer"] = optimizer.state_dict()
    buf = io.BytesIO()
    torch.save(blob, buf)
    return atomic_write_bytes(path, buf.getvalue())


def load_checkpoint(path: str | os.PathLike, kind: str | None = None) -> dict:
    """Read a checkpoint with ``weights_only=True``; check its format version and kind."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: checkpoint not found")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # pickle.UnpicklingError, RuntimeError for a bad zip, ...
        raise InputError(f"{path}: not a TOHO checkpoint that can be loaded safely ({e})") from e
    if not isinstance(blob, dict) or "format_version" not in blob:
        raise InputError(f"{path}: not a TOHO checkpoint (no format_version)")
    if blob["format_version"] > FORMAT_VERSION:
        raise InputError(f"{path}: checkpoint format {blob['format_version']} is newer than this "
                         f"TOHO Studio understands ({FORMAT_VERSION}); update the software")
    if kind is not None and blob.get("kind") != kind:
        raise InputError(f"{path}: holds a '{blob.get('kind')}' network, expected '{kind}'")
    return blob


def config_from_dict(cls, d: dict):
    """Rebuild a config dataclass, ignoring unknown keys (older/newer checkpoints stay loadable)."""
    names = {f.name for f in dataclasses.fields(cls)}
    return cls(**{k: v for k, v in d.items() if k in names})

"""Checkpoints: weights + config + format version + body-model id + data hash, loaded safely.

The one place networks are read from and written to files: the models load with
:func:`load_network` (one config reader, one metadata convention: ``model.checkpoint_info``),
training writes with :func:`save_checkpoint`. Saved with ``torch.save`` of plain containers (tensors,
numbers, strings, lists, dicts) so that
``torch.load(weights_only=True)`` reads them: nothing a user loads can run code.
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
import pickle
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import torch

from .. import limits
from ..errors import InputError
from ..io_utils import atomic_write_bytes

FORMAT_VERSION = 1
INFO_KEYS = ("body_model_id", "data_hash", "step", "metrics", "format_version")
M = TypeVar("M", bound=torch.nn.Module)


def save_checkpoint(path: str | os.PathLike, *, kind: str, config: Any, model: torch.nn.Module,
                    body_model_id: str, data_hash: str, step: int = 0,
                    optimizer: torch.optim.Optimizer | None = None,
                    metrics: dict | None = None, extra: dict | None = None) -> Path:
    """Write a checkpoint atomically. ``config`` is a dataclass (stored as a dict)."""
    is_instance = dataclasses.is_dataclass(config) and not isinstance(config, type)
    cfg = dataclasses.asdict(config) if is_instance else dict(config)
    inner = getattr(model, "module", model)    # a DistributedDataParallel wrapper's network
    state = inner.state_dict()
    blob = {"format_version": FORMAT_VERSION, "kind": kind, "config": cfg,
            "state_dict": {k: v.detach().cpu() for k, v in state.items()},
            "body_model_id": body_model_id, "data_hash": data_hash, "step": int(step),
            "metrics": metrics or {}, "extra": extra or {}}
    if optimizer is not None:
        blob["optimizer"] = optimizer.state_dict()
    buf = io.BytesIO()
    torch.save(blob, buf)
    return atomic_write_bytes(path, buf.getvalue())


def _unsafe_detail(e: BaseException) -> str:
    """What torch refused, without its advice (re-running with weights_only=False, allow-listing
    globals): a file that needs either is exactly what must not be loaded."""
    text = str(e)
    m = re.search(r"GLOBAL ([\w.]+)", text)
    if m:
        return (f"it needs the Python object '{m.group(1)}', and loading that could run code; "
                "it was not loaded")
    if "Unsupported operand" in text or "invalid load key" in text or not isinstance(
            e, pickle.UnpicklingError):
        return "truncated, or not a torch file"
    return "its contents are not plain tensors, numbers and strings; it was not loaded"


def load_checkpoint(path: str | os.PathLike, kind: str | None = None) -> dict:
    """Read a checkpoint with ``weights_only=True``; check its size, format version, kind, and
    that it holds a config dict and a state dict of finite tensors (InputError naming the file)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: checkpoint not found")
    size = path.stat().st_size
    if size > limits.MAX_CHECKPOINT_BYTES:
        raise InputError(f"{path}: {size / 2 ** 30:.1f} GB; checkpoints are read up to "
                         f"{limits.MAX_CHECKPOINT_BYTES / 2 ** 30:g} GB")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except MemoryError:
        raise InputError(f"{path}: too large to load") from None
    except Exception as e:  # noqa: BLE001 - pickle.UnpicklingError, RuntimeError for a bad zip, ...
        raise InputError(f"{path}: not a TOHO checkpoint that can be loaded safely: "
                         f"{_unsafe_detail(e)}") from None
    if not isinstance(blob, dict) or "format_version" not in blob:
        raise InputError(f"{path}: not a TOHO checkpoint (no format_version)")
    fv = blob["format_version"]
    if isinstance(fv, bool) or not isinstance(fv, int) or fv < 1:
        raise InputError(f"{path}: format_version must be a positive integer, got {fv!r}")
    if fv > FORMAT_VERSION:
        raise InputError(f"{path}: checkpoint format {fv} is newer than this "
                         f"TOHO Studio understands ({FORMAT_VERSION}); update the software")
    if kind is not None and blob.get("kind") != kind:
        raise InputError(f"{path}: holds a '{blob.get('kind')}' network, expected '{kind}'")
    cfg, state = blob.get("config"), blob.get("state_dict")
    if not isinstance(cfg, dict) or not all(isinstance(k, str) for k in cfg):
        raise InputError(f"{path}: 'config' must be a dict of settings, got {type(cfg).__name__}")
    if not isinstance(state, dict) or not state or not all(
            isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()):
        raise InputError(f"{path}: 'state_dict' must map parameter names to tensors")
    for k, v in state.items():
        if v.is_floating_point() and not bool(torch.isfinite(v).all()):
            raise InputError(f"{path}: weights '{k}' hold NaN or infinite values; the network "
                             "diverged or the file is damaged: retrain or restore it")
    return blob


def build_network(make: Callable[[], M], blob: dict, path: str | os.PathLike) -> M:
    """``make()`` (a network from the checkpoint's config) with the checkpoint's weights.

    The network is first built on the meta device (no memory): a config that cannot build one,
    would need more than ``limits.MAX_NETWORK_PARAMS`` parameters, or whose parameter names or
    shapes differ from the saved weights is refused naming the file and the first keys, before
    anything is allocated."""
    try:
        with torch.device("meta"):
            probe = make()
    except Exception as e:  # noqa: BLE001 - any bad setting: TypeError, ValueError, RuntimeError
        raise InputError(f"{path}: its config cannot build the network ({type(e).__name__}: "
                         f"{str(e)[:200]})") from None
    want = {k: tuple(v.shape) for k, v in probe.state_dict().items()}
    n = sum(math.prod(s) for s in want.values())
    if n > limits.MAX_NETWORK_PARAMS:
        raise InputError(f"{path}: its config builds a network of {n:.3g} parameters; at most "
                         f"{limits.MAX_NETWORK_PARAMS:.3g}")
    have = {k: tuple(v.shape) for k, v in blob["state_dict"].items()}
    missing = sorted(set(want) - set(have))
    extra = sorted(set(have) - set(want))
    wrong = sorted(k for k in set(want) & set(have) if want[k] != have[k])
    if missing or extra or wrong:
        parts = ([f"missing {', '.join(missing[:3])}"] if missing else []) + \
                ([f"unexpected {', '.join(extra[:3])}"] if extra else []) + \
                [f"'{k}' has shape {have[k]}, the config needs {want[k]}" for k in wrong[:3]]
        raise InputError(f"{path}: the weights do not fit the network its config describes ("
                         + "; ".join(parts) + ")")
    model = make()
    model.load_state_dict(blob["state_dict"])
    return model


def config_from_dict(cls, d: dict, where: str | os.PathLike = "checkpoint"):
    """Rebuild a config dataclass, ignoring unknown keys (older/newer checkpoints stay loadable).
    A value of another type than the field's default (a string for a width, a float for a
    count) is refused: the network would be built from it."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.name not in d:
            continue
        v, default = d[f.name], getattr(cls(), f.name)
        if isinstance(default, bool) or default is None:
            ok = default is None or isinstance(v, bool)
        elif isinstance(default, int):
            ok = isinstance(v, int) and not isinstance(v, bool)
        elif isinstance(default, float):
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        else:
            ok = isinstance(v, type(default))
        if not ok:
            raise InputError(f"{where}: config '{f.name}' must be like {default!r}, got {v!r}")
        out[f.name] = v
    return cls(**out)


def load_network(path: str | os.PathLike, kind: str, config_cls: type, make: Callable[[Any], M]) -> M:
    """An eval-mode network from the checkpoint at ``path``: checked (:func:`load_checkpoint`), its
    config read by :func:`config_from_dict`, built by ``make(config)`` with the saved weights
    (:func:`build_network`). ``model.checkpoint_info`` holds the body-model id, data hash, step,
    final training losses and format version (what the pipeline checks the body against)."""
    blob = load_checkpoint(path, kind)
    cfg = config_from_dict(config_cls, blob["config"], path)
    model = build_network(lambda: make(cfg), blob, path)
    model.checkpoint_info = {k: blob.get(k) for k in INFO_KEYS}  # type: ignore[assignment]  # not a tensor
    model.eval()
    return model

"""The studio's document model, Qt-free: state in sub-models with plain-Python events, a merging
undo stack, scene files. The Qt adapter that views use is ``app.qt.document.Document``."""

from __future__ import annotations

from typing import Any

from .document import DocumentModel, new_drag_token
from .variant import Variant, VariantRuntime

__all__ = ["Document", "DocumentModel", "Variant", "VariantRuntime", "new_drag_token"]


def __getattr__(name: str) -> Any:
    """``app.model.Document``: the Qt adapter, imported only when asked for (importing this
    package must not import Qt)."""
    if name == "Document":
        from ..qt.document import Document
        return Document
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

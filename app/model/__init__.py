"""The studio's document model, Qt-free: state in sub-models with plain-Python events, a merging
undo stack, scene files. The Qt adapter that views use is ``app.qt.document.Document``."""

from __future__ import annotations

from .document import DocumentModel, new_drag_token
from .variant import Variant, VariantRuntime

__all__ = ["DocumentModel", "Variant", "VariantRuntime", "new_drag_token"]

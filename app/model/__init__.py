"""The studio's headless document model (Qt-core only): state, undo commands, scene files."""

from .document import Document, new_drag_token
from .variant import Variant, VariantRuntime

__all__ = ["Document", "Variant", "VariantRuntime", "new_drag_token"]

"""Many takes at once (``toho batch``): a JSONL scene list or a grid, on all cores or a Ray cluster.

``spec`` reads and expands what to make, ``take`` makes one take atomically, ``runner`` drives
local worker processes, ``ray_backend`` Ray actors (optional), ``sheet`` the thumbnails and the
contact sheet.
"""

from .runner import run_batch
from .spec import TakeSpec, expand_grid, read_spec

__all__ = ["TakeSpec", "expand_grid", "read_spec", "run_batch"]

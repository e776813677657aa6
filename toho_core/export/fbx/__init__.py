"""Binary FBX 7.4 export with our own encoder (see :mod:`.binary` for the format, :mod:`.scene`
for the content and conventions)."""

from .binary import Node, decode
from .scene import KTIME_PER_SECOND, UNIT_SCALE_FACTOR, build_scene, encode

__all__ = ["KTIME_PER_SECOND", "UNIT_SCALE_FACTOR", "Node", "build_scene", "decode", "encode"]

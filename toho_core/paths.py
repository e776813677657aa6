"""Where shipped assets live, and the cache/config directories the core may write to."""

from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent
ASSETS = Path(os.environ.get("TOHO_ASSETS", PROJECT_ROOT / "assets"))


def asset(*parts: str) -> Path:
    """Path of a shipped asset, e.g. ``asset("body", "default_body.npz")``."""
    return ASSETS.joinpath(*parts)


def cache_dir() -> Path:
    """A writable cache directory (honours ``XDG_CACHE_HOME``)."""
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    d = base / "toho"
    d.mkdir(parents=True, exist_ok=True)
    return d

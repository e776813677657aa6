"""Where shipped assets live, and the cache/config directories the core may write to.

The assets (default body, bundled weights, BPS basis) sit in the repository's top-level ``assets/``
folder; ``toho_core/_assets`` is a symlink to it, so the package finds them as package data in a
checkout, an editable install and an installed wheel alike (the wheel carries a copy under
``toho_core/_assets``). ``TOHO_ASSETS`` points elsewhere.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent


def _bundled_assets() -> Path:
    """The package's ``_assets`` folder; the checkout's ``assets/`` where the symlink is missing
    (a checkout made with ``core.symlinks=false`` holds a text file in its place)."""
    bundled = Path(str(files("toho_core").joinpath("_assets")))
    return bundled.resolve() if bundled.is_dir() else PROJECT_ROOT / "assets"


ASSETS = Path(os.environ["TOHO_ASSETS"]) if os.environ.get("TOHO_ASSETS") else _bundled_assets()


def asset(*parts: str) -> Path:
    """Path of a shipped asset, e.g. ``asset("body", "default_body.npz")``."""
    return ASSETS.joinpath(*parts)


def cache_dir() -> Path:
    """A writable cache directory (honours ``XDG_CACHE_HOME``)."""
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    d = base / "toho"
    d.mkdir(parents=True, exist_ok=True)
    return d

"""CLI command groups: one module each, with ``add_parser(subparsers)``."""

from __future__ import annotations

import importlib
from typing import Callable


def module_runner(module: str) -> Callable[[object], int]:
    """A subcommand's ``func``: import ``module`` when the command runs (the CLI starts fast) and
    call its ``run(args)``."""
    def run(args) -> int:
        return int(importlib.import_module(module).run(args) or 0)
    return run

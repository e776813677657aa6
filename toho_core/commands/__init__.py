"""CLI command groups: one module each, with ``add_parser(subparsers)``."""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from typing import Any

from .. import limits
from ..errors import InputError


def module_runner(module: str) -> Callable[[object], int]:
    """A subcommand's ``func``: import ``module`` when the command runs (the CLI starts fast) and
    call its ``run(args)``."""
    def run(args) -> int:
        return int(importlib.import_module(module).run(args) or 0)
    return run


def checked(parse: Callable[[str], Any], check: Callable[[Any], Any], what: str) -> Callable[[str], Any]:
    """An argparse ``type``: ``parse`` the text, then ``check`` it (a ``toho_core.limits`` check).

    Why at parse time: a bad value fails in milliseconds, before torch is imported or a network
    loaded, with argparse's one line ``argument --fps: must be ...``."""
    def convert(text: str) -> Any:
        try:
            value = parse(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        try:
            return check(value)
        except InputError as e:
            raise argparse.ArgumentTypeError(str(e).strip()) from None
    convert.__name__ = what  # argparse names the type in some messages
    return convert


def count_arg(lo: int, hi: int) -> Callable[[str], int]:
    """A whole number in [lo, hi]."""
    return checked(int, lambda v: limits.check_int(v, "", lo, hi), f"a whole number in [{lo}, {hi}]")


def number_arg(lo: float, hi: float, unit: str = "") -> Callable[[str], float]:
    """A finite number in [lo, hi]."""
    return checked(float, lambda v: limits.check_number(v, "", lo, hi, unit=unit), "a number")


FRAMES = checked(int, lambda v: limits.check_frames(v, ""), "a whole number of frames")
FPS = checked(float, lambda v: limits.check_fps(v, ""), "a number of frames per second")
SEED = checked(int, lambda v: limits.check_seed(v, ""), "a whole number")
COORD = number_arg(-limits.WORLD_EXTENT_M, limits.WORLD_EXTENT_M, "m")
BETA = number_arg(-limits.BETA_ABS_MAX, limits.BETA_ABS_MAX, "std")
WORKERS = count_arg(1, 256)

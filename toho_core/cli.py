"""The ``toho`` command line: headless access to everything the studio does.

Each command group lives in ``toho_core/commands/<group>.py`` and exposes ``add_parser(subparsers)``;
its parser sets ``func`` to the function that runs it (taking the parsed args, returning an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .errors import TohoError

COMMAND_MODULES = ("body", "data", "train", "eval", "generate", "export", "batch", "catalog")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="toho", description="TOHO Studio, headless: bodies, data, "
                                "training, generation and export of human-object interactions.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"toho_core.commands.{name}").add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except TohoError as e:
        print(f"toho: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("toho: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

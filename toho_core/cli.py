"""The ``toho`` command line: headless access to everything the studio does.

Each command group lives in ``toho_core/commands/<group>.py`` and exposes ``add_parser(subparsers)``;
its parser sets ``func`` to the function that runs it (taking the parsed args, returning an exit code).

Installed packages add commands the same way through the entry point group ``toho.commands``
(``NAME = "module:add_parser"``): the studio's ``toho render`` draws with pyvista, which the core
never imports, so the app registers it (pyproject.toml) and the core only finds it by name.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .errors import TohoError

COMMAND_MODULES = ("body", "data", "train", "eval", "generate", "export", "batch", "catalog", "chain")
PLUGIN_GROUP = "toho.commands"
# plugin commands this distribution declares: what to install when one cannot be loaded
PLUGIN_HINTS = {"render": "toho render (preview videos) draws with the studio's renderer: "
                          "pip install 'toho-studio[gui]'"}


def _plugin_stub(sub, name: str, why: str) -> None:
    """A command that cannot run here: it parses anything and fails with ``why``."""
    p = sub.add_parser(name, help=f"(unavailable: {why})", add_help=False)
    p.add_argument("rest", nargs=argparse.REMAINDER)

    def fail(args) -> int:
        raise TohoError(f"'toho {name}' is not available here: {why}")
    p.set_defaults(func=fail)


def _add_plugins(sub) -> None:
    """Commands of the ``toho.commands`` entry points (never one that shadows a core command); one
    that fails to load, or a declared one that is not installed, becomes a stub that says why."""
    from importlib.metadata import entry_points
    seen = set(sub.choices)
    for ep in sorted(entry_points(group=PLUGIN_GROUP), key=lambda e: e.name):
        if ep.name in seen:
            continue
        seen.add(ep.name)
        try:
            add = ep.load()
        except Exception as e:  # noqa: BLE001 - a broken plugin must not break the other commands
            _plugin_stub(sub, ep.name, f"{ep.value} could not be loaded ({type(e).__name__}: {e}). "
                         + PLUGIN_HINTS.get(ep.name, ""))
            continue
        add(sub)
    for name, hint in PLUGIN_HINTS.items():
        if name not in seen:
            _plugin_stub(sub, name, hint)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="toho", description="TOHO Studio, headless: bodies, data, "
                                "training, generation and export of human-object interactions.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"toho_core.commands.{name}").add_parser(sub)
    _add_plugins(sub)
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

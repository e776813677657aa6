"""CLI command groups: one module each, with ``add_parser(subparsers)``."""

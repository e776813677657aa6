"""The one way every benchmark script reports: JSON on stdout, and the same in the --json file."""

from __future__ import annotations

import json
from pathlib import Path


def emit(res: dict, path: str | Path | None) -> None:
    """Print ``res`` as JSON; with a path, also write it there (atomically, its folder made)."""
    from toho_core.io_utils import atomic_write_json
    print(json.dumps(res, indent=2))
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path, res)


def cpu_model() -> str:
    """The processor's model name (benchmarks differ by CPU family: every figure says which)."""
    import platform
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown cpu"

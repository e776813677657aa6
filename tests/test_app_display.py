"""GUI tests cannot pass by skipping: without a display they fail and say why, unless the run
opts out on purpose (TOHO_ALLOW_NO_DISPLAY=1, then they skip with that reason)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GUI_TEST = "tests/test_app_qt.py::test_undo_and_redo_actions_follow_the_stack"


def _run(**env: str) -> subprocess.CompletedProcess:
    e = {k: v for k, v in os.environ.items()
         if k not in ("DISPLAY", "WAYLAND_DISPLAY", "TOHO_ALLOW_NO_DISPLAY", "PYTEST_ADDOPTS")}
    e.update(env)
    # -p no:xvfb stands for a machine without Xvfb: nothing starts a display
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:xvfb", "-p", "no:cacheprovider",
                           GUI_TEST], cwd=ROOT, env=e, capture_output=True, text=True, timeout=300)


def test_gui_tests_fail_without_a_display():
    out = _run()
    assert out.returncode != 0, out.stdout
    assert "GUI test cannot run: no display" in out.stdout and "TOHO_ALLOW_NO_DISPLAY=1" in out.stdout
    assert "passed" not in out.stdout.splitlines()[-1] and "skipped" not in out.stdout.splitlines()[-1]


def test_gui_tests_skip_only_when_asked_to():
    out = _run(TOHO_ALLOW_NO_DISPLAY="1")
    assert out.returncode == 0, out.stdout
    assert "1 skipped" in out.stdout and "skipped on request (TOHO_ALLOW_NO_DISPLAY=1)" in out.stdout


def test_offscreen_qt_is_not_a_display():
    out = _run(DISPLAY=":99", QT_QPA_PLATFORM="offscreen")
    assert out.returncode != 0 and "offscreen cannot host the 3D viewport" in out.stdout

"""Shared test setup: no writes into $HOME, small thread counts, the fixture body, and GUI tests
that fail (never skip quietly) when no display could be started."""

from __future__ import annotations

import os
import tempfile

_CACHE = tempfile.mkdtemp(prefix="toho-test-cache-")
os.environ.setdefault("XDG_CACHE_HOME", _CACHE)
os.environ.setdefault("ANNY_CACHE_DIR", os.path.join(_CACHE, "anny"))
os.environ.setdefault("XDG_CONFIG_HOME", os.path.join(_CACHE, "config"))
os.environ.pop("TOHO_SMPLX_DIR", None)

import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(min(2, os.cpu_count() or 1))


@pytest.fixture(scope="session")
def fixture_body():
    """The tiny made-in-code SMPL-X-layout body (a few hundred vertices)."""
    from toho_core.body import BodyModel, make_fixture_body
    return BodyModel(make_fixture_body())


NO_DISPLAY_OPT_OUT = "TOHO_ALLOW_NO_DISPLAY"


def display_problem() -> str | None:
    """Why the studio window cannot be shown here, or None. pytest-xvfb starts Xvfb and sets
    DISPLAY before tests are collected; without Xvfb (or with ``-p no:xvfb``/``--no-xvfb`` and
    no display of one's own) DISPLAY is unset."""
    if os.environ.get("QT_QPA_PLATFORM") == "offscreen":
        return "QT_QPA_PLATFORM=offscreen cannot host the 3D viewport"
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return ("no display: DISPLAY is not set (Xvfb is not installed, so pytest-xvfb could not "
                "start one: apt-get install xvfb; or pytest-xvfb was disabled)")
    return None


def pytest_runtest_setup(item: pytest.Item) -> None:
    """A test marked ``gui`` fails without a display, with the reason; it is skipped only when
    the run says so (TOHO_ALLOW_NO_DISPLAY=1), so a CI machine without Xvfb cannot pass the GUI
    tests by skipping them all."""
    if item.get_closest_marker("gui") is None:
        return
    why = display_problem()
    if why is None:
        return
    if os.environ.get(NO_DISPLAY_OPT_OUT) == "1":
        pytest.skip(f"GUI test skipped on request ({NO_DISPLAY_OPT_OUT}=1): {why}")
    pytest.fail(f"GUI test cannot run: {why}. Run the tests under pytest-xvfb (the default) or "
                f"xvfb-run, or set {NO_DISPLAY_OPT_OUT}=1 to skip the GUI tests on purpose.",
                pytrace=False)

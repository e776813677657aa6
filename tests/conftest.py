"""Shared test setup: no writes into $HOME, small thread counts, the fixture body."""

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

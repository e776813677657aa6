"""The built wheel runs on its own: ``pip wheel .``, installed into a fresh venv, generates with the
bundled defaults and takes the studio's screenshot, from a folder outside the checkout.

No network: the wheel is built without build isolation (the .venv's setuptools) and installed with
``--no-deps --no-index``; the dependencies (torch, PySide6, ...) come from the project's .venv through
a ``.pth`` line added *after* the wheel is installed, so they sit behind the new site-packages. That
line is a plain path, not a site directory: the .venv's editable-install finder (which maps
``toho_core`` to the checkout) is not run, and the test checks the code and the assets it used are
the new venv's.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]

# what the build must not see: environments, caches, build outputs, the validator's node_modules
_SKIP = shutil.ignore_patterns(".venv", ".git", ".cache", "build", "dist", "*.egg-info", "node_modules",
                               "__pycache__", ".pytest_cache", ".mypy_cache", ".ruff_cache", "runs", "tmp")


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{cmd[:3]} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory) -> dict:
    """Build the wheel from a copy of the working tree, install it into a fresh venv."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    # a copy, so setuptools' build/ and egg-info never land in (or stale files leak from) the checkout
    shutil.copytree(ROOT, src, symlinks=True, ignore=_SKIP)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "TOHO_ASSETS", "PYTHONHOME")}
    env.update(PYTHONNOUSERSITE="1", PIP_NO_INDEX="1", PIP_DISABLE_PIP_VERSION_CHECK="1",
               XDG_CACHE_HOME=str(tmp / "cache"))
    _run([sys.executable, "-m", "pip", "wheel", ".", "--no-deps", "--no-build-isolation", "--no-index",
          "-w", str(tmp / "dist"), "-q"], src, env, 120)
    wheels = list((tmp / "dist").glob("toho_studio-*.whl"))
    assert len(wheels) == 1, wheels

    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], tmp, env, 120)
    py = venv / "bin" / "python"
    _run([str(py), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheels[0])], tmp, env, 120)
    purelib = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                        tmp, env, 60).stdout.strip())
    (purelib / "_toho_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run_dir = tmp / "run"
    run_dir.mkdir()
    return {"wheel": wheels[0], "venv": venv, "py": py, "purelib": purelib, "env": env, "cwd": run_dir}


def test_wheel_carries_the_assets(wheel_venv):
    names = set(zipfile.ZipFile(wheel_venv["wheel"]).namelist())
    for need in ("toho_core/_assets/body/default_body.npz", "toho_core/_assets/body/smplx_markers.json",
                 "toho_core/_assets/bps_basis_1024.npy", "toho_core/_assets/weights/sampler.pt",
                 "toho_core/_assets/weights/goalnet.pt", "toho_core/_assets/weights/inbetween.pt",
                 "toho_core/cli.py", "app/main.py"):
        assert need in names, need
    assert not any(n.startswith(("assets/", "tests/", "toho_core/_assets/_assets")) for n in names)


def test_installed_code_and_assets_are_the_venvs(wheel_venv):
    """Neither the checkout nor the .venv's editable install leaks in."""
    r = _run([str(wheel_venv["py"]), "-c",
              "import json, toho_core, app, torch; from toho_core.paths import ASSETS, asset; "
              "print(json.dumps([toho_core.__file__, app.__file__, str(ASSETS), "
              "str(asset('weights', 'sampler.pt').resolve()), torch.__file__]))"],
             wheel_venv["cwd"], wheel_venv["env"], 120)
    core, app_init, assets, sampler, torch_file = json.loads(r.stdout)
    site = str(wheel_venv["purelib"].resolve())
    for p in (core, app_init, assets, sampler):
        assert Path(p).resolve().is_relative_to(site), (p, site)
        assert not Path(p).resolve().is_relative_to(ROOT), p
    assert Path(sampler).is_file()
    assert not Path(torch_file).resolve().is_relative_to(site)   # the deps: the .venv's, via the .pth


def test_installed_toho_generate_runs_on_the_bundled_defaults(wheel_venv):
    cwd = wheel_venv["cwd"]
    _run([str(wheel_venv["venv"] / "bin" / "toho"), "generate", "--task", "lift", "--variants", "1",
          "--frames", "24", "--out", "take.glb", "--report", "report.json"], cwd, wheel_venv["env"], 180)
    assert (cwd / "take.glb").stat().st_size > 10_000
    rep = json.loads((cwd / "report.json").read_text())
    assert rep["variants"] and len(rep["variants"]) == 1, rep.keys()


def test_installed_toho_render_reaches_the_studio_renderer(wheel_venv):
    """``toho render`` is the studio's plugin (the wheel's ``toho.commands`` entry point): a
    motion made by the installed ``toho generate`` is filmed to an MP4 off-screen."""
    cwd, env = wheel_venv["cwd"], dict(wheel_venv["env"])
    env.pop("DISPLAY", None)   # no display needed
    toho = str(wheel_venv["venv"] / "bin" / "toho")
    _run([toho, "generate", "--task", "lift", "--variants", "1", "--frames", "8", "--out", "r.npz"],
         cwd, env, 180)
    r = _run([toho, "render", "r.npz", "--out", "r.mp4", "--size", "64x48", "--no-progress"], cwd, env, 180)
    assert "wrote" in r.stdout and (cwd / "r.mp4").stat().st_size > 1000
    assert (cwd / "r.mp4").read_bytes()[4:8] == b"ftyp"   # an MP4 container


@pytest.mark.gui
def test_installed_studio_screenshot_mode(wheel_venv):
    """The studio from the wheel opens the demo scene, generates it and saves a screenshot (on the
    test display: the ``gui`` marker fails the test where there is none, see conftest.py)."""
    cwd = wheel_venv["cwd"]
    r = _run([str(wheel_venv["venv"] / "bin" / "toho-studio"), "--screenshot", "shot.png",
              "--size", "760x540", "--timeout", "120"], cwd, wheel_venv["env"], 200)
    assert "models not loaded" not in r.stderr and "did not finish" not in r.stderr, r.stderr[-2000:]
    png = cwd / "shot.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000

"""Faults, with real processes killed by SIGKILL: nothing is left behind and nothing is lost.

- an export killed between writing its temporary file and the rename: the next export to that
  folder removes the stray temporary file (io_utils.clean_stale_temp_files);
- the studio killed: its generation worker exits within 5 s (genproc.exit_with_parent), and the
  last edit, autosaved one debounce after it was made, is offered back by the next session.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import torch

from toho_core.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _env(tmp_path: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "tests"), env.get("PYTHONPATH", "")])
    env["XDG_CONFIG_HOME"] = str(tmp_path / "config")
    return env


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (not yet reaped) counts as gone
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def _motion(tmp_path: Path, fixture_body) -> Path:
    import trimesh

    from toho_core.export import export_take
    from toho_core.geometry.rotations import identity_rot6d
    from toho_core.motion.take import Take
    t = 30
    take = Take(name="m", fps=30.0, betas=torch.zeros(10), pose=identity_rot6d(t, 55),
                transl=torch.zeros(t, 3), obj_transl=torch.zeros(t, 3),
                obj_rot=torch.eye(3).expand(t, 3, 3).clone(),
                obj_mesh=trimesh.creation.box(extents=(0.05, 0.05, 0.05)))
    p = tmp_path / "in.npz"
    export_take(take, p, body=fixture_body)
    return p


def test_killed_export_leaves_no_temp_file_after_the_next_export(tmp_path, fixture_body):
    out = tmp_path / "out"
    out.mkdir()
    script = textwrap.dedent(f"""
        import os, sys, time
        import toho_core.io_utils as io
        def stuck(src, dst):             # killed between the temporary file and the rename
            print("written", flush=True)
            time.sleep(60)
        io.os.replace = stuck
        io.atomic_write_bytes({str(out / 'take.glb')!r}, b"x" * 2_000_000)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                            env=_env(tmp_path))
    assert proc.stdout.readline().strip() == "written"
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    stray = [p.name for p in out.iterdir()]
    assert len(stray) == 1 and stray[0].startswith(".take.glb.toho-") and stray[0].endswith(".tmp")
    src = _motion(tmp_path, fixture_body)
    assert main(["export", str(src), "--out", str(out / "take.glb"), "--body-npz",
                 str(_body_npz(tmp_path, fixture_body))]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["take.glb"]    # the stray file is gone


def _body_npz(tmp_path: Path, fixture_body) -> Path:
    from toho_core.body import save_body_npz
    p = tmp_path / "body.npz"
    if not p.exists():
        save_body_npz(fixture_body.data, p)
    return p


STUDIO = """
import sys


def run() -> None:
    from PySide6.QtCore import QSettings, QTimer
    from PySide6.QtWidgets import QApplication
    from app.genproc import Recipe
    from app.main_window import MainWindow
    app = QApplication([])
    w = MainWindow(loader=Recipe("test_app_fakes", "tiny_fixture_pipeline"),
                   qsettings=QSettings(sys.argv[1], QSettings.Format.IniFormat), confirm_close=False,
                   generate_in_process=True)
    w.show()
    w.start_pipeline()
    state = {"asked": False}

    def poll():
        g = w.generator
        if g.proc is not None and g.process_mode and not state["asked"]:
            state["asked"] = True
            w.doc.set_task("pour")                       # the last change before the kill
            w.doc.set_beta(0, 1.5)
        if state["asked"] and not w.autosaver.debounce.isActive() and w.autosaver.path.exists():
            print("ready", g.proc.proc.pid, flush=True)
            timer.stop()
    timer = QTimer()
    timer.timeout.connect(poll)
    timer.start(50)
    app.exec()


if __name__ == "__main__":   # the spawned generation worker imports this file too
    run()
"""


@pytest.mark.gui
def test_killed_studio_leaves_no_worker_and_its_last_edit_is_recovered(tmp_path):
    if not os.environ.get("DISPLAY"):
        pytest.skip("the studio window needs a display (pytest-xvfb)")
    (tmp_path / "studio.py").write_text(STUDIO)
    proc = subprocess.Popen([sys.executable, str(tmp_path / "studio.py"), str(tmp_path / "s.ini")],
                            stdout=subprocess.PIPE, text=True, env=_env(tmp_path), cwd=ROOT)
    try:
        line = proc.stdout.readline().split()
        assert line and line[0] == "ready", line
        worker = int(line[1])
        assert _alive(worker)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        t0 = time.monotonic()
        while _alive(worker) and time.monotonic() - t0 < 5.0:
            time.sleep(0.05)
        gone_s = time.monotonic() - t0
        assert not _alive(worker), "the generation worker outlived the studio by 5 s"
    finally:
        if proc.poll() is None:
            proc.kill()
    env = _env(tmp_path)
    out = subprocess.run([sys.executable, "-c", "import json; from app.model.files import "
                          "pending_recovery; s = pending_recovery(); print(json.dumps(s['scene']))"],
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    import json
    scene = json.loads(out.stdout.strip().splitlines()[-1])
    assert scene["task"] == "pour" and scene["human"]["betas"][0] == pytest.approx(1.5)
    print(f"worker gone {gone_s:.2f} s after the kill")


WORKER_FROM_A_THREAD = """
import sys, threading, time


def run() -> None:
    from app.genproc import GenerationProcess, Recipe
    from app.messages import Ready
    box = {}

    def start() -> None:   # not the main thread: no PR_SET_PDEATHSIG, the pipe watch must do it
        box["gp"] = GenerationProcess(Recipe("builtins", "dict"),
                                      lambda m: print("ready", m.pid, flush=True) if isinstance(m, Ready) else None)
    t = threading.Thread(target=start)
    t.start()
    t.join()
    time.sleep(120)


if __name__ == "__main__":
    run()
"""


def test_worker_exits_with_its_parent_without_the_parent_death_signal(tmp_path):
    (tmp_path / "parent.py").write_text(WORKER_FROM_A_THREAD)
    proc = subprocess.Popen([sys.executable, str(tmp_path / "parent.py")], stdout=subprocess.PIPE,
                            text=True, env=_env(tmp_path), cwd=ROOT)
    try:
        line = proc.stdout.readline().split()
        assert line and line[0] == "ready", line
        worker = int(line[1])
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        t0 = time.monotonic()
        while _alive(worker) and time.monotonic() - t0 < 5.0:
            time.sleep(0.05)
        assert not _alive(worker), "the worker outlived its parent by 5 s"
    finally:
        if proc.poll() is None:
            proc.kill()

"""``toho batch``: the same bytes on 1 and 2 workers and on Ray, resume after a SIGKILL, bad lines
reported while the other takes finish, and specs that expand the same way every time."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from toho_core.batch import read_spec, run_batch
from toho_core.cli import main
from toho_core.errors import InputError
from toho_core.paths import asset

needs_weights = pytest.mark.skipif(
    not all((asset("weights") / f).is_file() for f in ("sampler.pt", "goalnet.pt", "inbetween.pt")),
    reason="no trained weights in assets/weights")

GRID = {"tasks": ["lift", "pass", "offhand", "drink", "pour", "inspect"], "objects": ["mug", "bottle"],
        "seeds": [2], "variants": 1, "frames": 16, "formats": ["glb", "npz"]}


def _grid(tmp: Path, grid: dict = GRID) -> Path:
    p = tmp / "grid.json"
    p.write_text(json.dumps(grid))
    return p


def _files(out: Path) -> dict[str, bytes]:
    """Every take file (take folders only: summaries carry timings)."""
    return {str(p.relative_to(out)): p.read_bytes() for d in sorted(out.iterdir())
            if d.is_dir() for p in sorted(d.iterdir())}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The 12-take grid on one worker."""
    tmp = tmp_path_factory.mktemp("batch")
    specs = read_spec(_grid(tmp))
    summary = run_batch(specs, tmp / "one", workers=1, progress=False)
    return tmp, specs, summary, _files(tmp / "one")


def test_grids_expand_the_same_way_every_time(tmp_path):
    a, b = read_spec(_grid(tmp_path)), read_spec(_grid(tmp_path))
    assert [s.to_dict() for s in a] == [s.to_dict() for s in b] and len(a) == 12
    assert [s.id for s in a[:3]] == ["0000-lift-mug-s2", "0001-lift-bottle-s2", "0002-pass-mug-s2"]
    y = tmp_path / "grid.yaml"
    y.write_text("tasks: [lift, pass]\nobjects: [mug]\nseeds: [0, 1]\nframes: 20\n")
    assert [s.id for s in read_spec(y)] == ["0000-lift-mug-s0", "0001-lift-mug-s1", "0002-pass-mug-s0",
                                            "0003-pass-mug-s1"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**GRID, "colours": ["red"]}))
    with pytest.raises(InputError, match=r"unknown grid field\(s\) \['colours'\]"):
        read_spec(bad)


@needs_weights
def test_one_and_two_workers_write_the_same_bytes(reference):
    tmp, specs, summary, files = reference
    assert summary["ok"] == 12 and summary["failed"] == 0
    assert len([k for k in files if k.endswith(".glb")]) == 12
    two = run_batch(specs, tmp / "two", workers=2, progress=False)
    assert two["ok"] == 12 and _files(tmp / "two") == files
    rows = json.loads((tmp / "one" / "summary.json").read_text())["rows"]
    assert [r["id"] for r in rows] == [s.id for s in specs]             # spec order, not finish order
    assert (tmp / "one" / "summary.csv").read_text().count("\n") == 13
    assert (tmp / "one" / "contact_sheet.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    scene = json.loads((tmp / "one" / specs[0].id / "scene.toho.json").read_text())
    assert scene["version"] == 2 and all(v["plan"] is not None for v in scene["variants"])


@needs_weights
def test_resume_after_sigkill_completes_without_duplicates(reference):
    tmp, specs, _, files = reference
    out = tmp / "killed"
    env = {**os.environ, "XDG_CACHE_HOME": os.environ.get("XDG_CACHE_HOME", str(tmp / "cache"))}
    proc = subprocess.Popen([sys.executable, "-m", "toho_core.cli", "batch", str(_grid(tmp)), "--out",
                             str(out), "--no-progress"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and len([d for d in out.glob("0*") if d.is_dir()]) < 3:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len([d for d in out.glob("0*") if d.is_dir()])
    assert 3 <= done < 12                                                # killed mid-run
    with pytest.raises(InputError, match="--resume"):
        run_batch(specs, out, progress=False)                            # no silent overwrite
    summary = run_batch(specs, out, resume=True, progress=False)
    assert summary["ok"] == 12 and summary["resumed"] == done
    assert not list(out.glob(".partial-*"))                              # nothing half-written left
    assert _files(out) == files


@needs_weights
def test_a_bad_line_is_reported_and_the_others_finish(tmp_path, capsys):
    spec = tmp_path / "takes.jsonl"
    spec.write_text("\n".join([
        json.dumps({"task": "lift", "object": "mug", "frames": 12, "formats": "npz"}),
        json.dumps({"task": "juggle"}),
        "{not json",
        json.dumps({"scene": {"task": "pour", "object": {"source": "bottle", "position": [0.1, 0.85, 0]}},
                    "frames": 12, "formats": ["bvh"]}),
    ]) + "\n")
    assert main(["batch", str(spec), "--out", str(tmp_path / "out"), "--no-progress"]) == 1
    rows = json.loads((tmp_path / "out" / "summary.json").read_text())["rows"]
    assert [r["status"] for r in rows] == ["ok", "failed", "failed", "ok"]
    assert "unknown task 'juggle'" in rows[1]["error"] and "line 3 is not JSON" in rows[2]["error"]
    assert "take 0001-bad failed: unknown task 'juggle'" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "out" / rows[3]["id"]).iterdir()) == [
        "report.json", "scene.toho.json", "take.bvh", "thumb.png"]


def test_ray_stays_out_of_the_core_import_path():
    code = "import sys, toho_core.batch, toho_core.cli; toho_core.cli.build_parser(); print('ray' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip() == "False"


@needs_weights
def test_ray_writes_the_same_bytes_as_local_workers(reference):
    ray = pytest.importorskip("ray")
    tmp, specs, _, files = reference
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        summary = run_batch(specs[:6], tmp / "ray", workers=2, ray="auto", progress=False)
    finally:
        ray.shutdown()
    assert summary["ok"] == 6 and summary["engine"] == "ray"
    assert _files(tmp / "ray") == {k: v for k, v in files.items() if k.split("/")[0] in {s.id for s in specs[:6]}}

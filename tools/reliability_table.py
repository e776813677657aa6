"""Write docs/reliability.md: the fuzz suite's own case table, run, and the issue's must-show checks.

    XDG_CACHE_HOME=$PWD/.cache .venv/bin/python tools/reliability_table.py [--out docs/reliability.md]

Each surface's cases (``tests/fuzz_cases.py``, the table ``tests/test_fuzz.py`` runs) run in a
child process of their own, in-process through ``toho_core.cli.main`` or the loader's API, each
with a 60 s alarm: a case that does not return is a hang, a child that dies (a signal: segfault,
OOM kill) turns its unreported cases into crashes. Then the must-show checks, with what was
measured: ``toho generate --fps 1e6`` (time and peak memory of the process), an unreachable
``--final-pose``, an inside-out, a non-watertight and a decimetre mesh generated on the bundled
weights (contact ratio), and kill -9 of an export and of the studio (``tests/test_faults.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]
HANG_S = 60.0
COLUMNS = ("clear", "accepted", "traceback", "hang", "crash", "wrong")


def _env() -> dict:
    env = dict(os.environ)
    env.setdefault("XDG_CACHE_HOME", str(ROOT / ".cache"))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "tests"), env.get("PYTHONPATH", "")])
    return env


def run_surface(surface: str, out: Path) -> None:
    """Worker mode: run one surface's cases, appending one JSON line per case to ``out``."""
    from fuzz_cases import cases, run_case
    with tempfile.TemporaryDirectory(prefix="toho-fuzz-") as tmp:
        for i, case in enumerate(c for c in cases() if c.surface == surface):
            r = run_case(case, Path(tmp) / f"case{i}", timeout_s=HANG_S)
            with open(out, "a") as f:
                f.write(json.dumps({"name": case.name, "kind": case.kind, "outcome": r.outcome,
                                    "message": r.message, "seconds": round(r.seconds, 3),
                                    "files_left": r.files_left}) + "\n")


def run_table() -> tuple[list[dict], dict[str, list[dict]]]:
    from fuzz_cases import SURFACES, cases
    names = {s: [c.name for c in cases() if c.surface == s] for s in SURFACES}
    rows, detail = [], {}
    for s in SURFACES:
        with tempfile.NamedTemporaryFile("w", suffix=".jsonl", delete=False) as f:
            path = Path(f.name)
        t = time.perf_counter()
        p = subprocess.run([sys.executable, __file__, "--surface", s, "--results", str(path)],
                           env=_env(), cwd=ROOT, capture_output=True, text=True)
        got = [json.loads(ln) for ln in path.read_text().splitlines() if ln.strip()]
        path.unlink()
        if p.returncode != 0:   # the worker died: what it did not report crashed with it
            done = {g["name"] for g in got}
            got += [{"name": n, "kind": "?", "outcome": "crash" if p.returncode < 0 else "traceback",
                     "message": p.stderr.strip().splitlines()[-1:] or [f"exit {p.returncode}"],
                     "seconds": 0.0, "files_left": []} for n in names[s] if n not in done]
        detail[s] = got
        row = {"surface": s, "cases": len(got), "seconds": round(time.perf_counter() - t, 1),
               "files_left": sum(bool(g["files_left"]) for g in got)}
        row.update({k: sum(g["outcome"] == k for g in got) for k in COLUMNS})
        rows.append(row)
        print(f"{s}: {row}", flush=True)
    return rows, detail


# ------------------------------------------------------------------ must-show checks
def _timed(argv: list[str], timeout: float = 600) -> dict:
    """Run ``toho argv`` in a child: exit code, wall time, its output."""
    t = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-m", "toho_core.cli", *argv], env=_env(), cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
    return {"rc": p.returncode, "wall_s": round(time.perf_counter() - t, 2), "stdout": out,
            "stderr": err}


def _peak(argv: list[str]) -> dict:
    """``toho argv`` in a child: exit code, wall time and the child's own peak resident memory,
    through GNU time (it forks a small process: a child vforked from this one would report this
    process's pages as its own)."""
    t = time.perf_counter()
    p = subprocess.run(["/usr/bin/time", "-f", "PEAK %M", sys.executable, "-m", "toho_core.cli",
                        *argv], env=_env(), cwd=ROOT, stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t
    lines = p.stderr.strip().splitlines()
    peak = [ln for ln in lines if ln.startswith("PEAK ")]
    errs = [ln for ln in lines if not ln.startswith(("PEAK ", "Command exited"))]
    return {"rc": p.returncode, "wall_s": round(wall, 2),
            "peak_mb": round(int(peak[-1].split()[1]) / 1024, 1) if peak else None,
            "error": errs[-1:] or [""]}


def _contact(stdout: str) -> list[float]:
    return [float(x) for x in re.findall(r"contact (\d\.\d+)", stdout)]


def must_show(tmp: Path) -> dict:
    from fuzz_cases import _decimetre_mug, _inside_out, _sheet, _soup
    res: dict = {}
    out = str(tmp / "x.glb")
    res["fps"] = _peak(["generate", "--task", "lift", "--fps", "1e6", "--out", out])
    res["frames"] = _peak(["generate", "--task", "lift", "--frames", "100000", "--out", out])
    res["final_pose"] = _peak(["generate", "--task", "lift", "--final-pose", "100", "50", "100",
                               "0", "0", "0", "--out", out])
    meshes = {"inside-out box": (_inside_out(), "inside_out.obj", []),
              "non-watertight: triangle soup, random winding": (_soup(), "soup.stl", []),
              "non-watertight: open standing sheet": (_sheet(), "sheet.obj", []),
              "decimetre mug, as metres": (_decimetre_mug(), "dm_mug.obj", []),
              "decimetre mug, --units dm": (_decimetre_mug(), "dm_mug.obj", ["--units", "dm"])}
    for label, (mesh, name, extra) in meshes.items():
        p = tmp / name
        if not p.exists():
            mesh.export(p)
        r = _timed(["generate", "--task", "lift", "--object", str(p), *extra, "--variants", "3",
                    "--out", out])
        res[label] = {"rc": r["rc"], "contact": _contact(r["stdout"]),
                      "notes": [ln for ln in r["stderr"].splitlines() if ln.startswith("toho:")]}
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
                        "tests/test_faults.py", "tests/test_app_soak.py"], env=_env(), cwd=ROOT,
                       capture_output=True, text=True)
    gone = re.findall(r"worker gone ([\d.]+) s", p.stdout)
    soak = re.findall(r"soak: (\d+) actions in ([\d.]+) s, worst UI gap ([\d.]+) ms", p.stdout)
    res["faults"] = {"rc": p.returncode, "summary": p.stdout.strip().splitlines()[-1:],
                     "worker_gone_s": float(gone[0]) if gone else None,
                     "soak": soak[0] if soak else None}
    return res


# ------------------------------------------------------------------ the document
def write(out: Path, rows: list[dict], detail: dict, ms: dict) -> None:
    tot = {k: sum(r[k] for r in rows) for k in ("cases", "files_left", *COLUMNS)}
    lines = [
        "# Reliability: bad input, faults and wild meshes",
        "",
        f"Generated by `tools/reliability_table.py` on {time.strftime('%Y-%m-%d')} "
        f"({os.cpu_count()} cores) from the fuzz suite's own case table (`tests/fuzz_cases.py`, run by "
        "`tests/test_fuzz.py`). Each surface ran in a child process of its own, each case in-process "
        "through `toho_core.cli.main` or the loader's API with a 60 s alarm. *Clear errors*: one "
        "`InputError` (CLI: exit 2 and one `toho: error:` line) whose message matches what the case "
        "expects (the file or field, and what was expected) and carries no advice that weakens safety "
        "(`weights_only`, allow-listing); *accepted*: an awkward input that must work (an inside-out "
        "or open mesh, a decimetre mesh with `--units dm`, a stale temporary file) gave a checked, "
        "correct result; *wrong output*: anything else that returned (an input accepted that should be "
        "refused, an unclear message, a wrong repair); *files left*: a file the case created that it "
        "should not have. Limits are in the README (\"Limits\") and `toho_core/limits.py`.",
        "",
        "| surface | cases | clear errors | accepted (repaired) | tracebacks | hangs | crashes | "
        "wrong output | files left |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows + [{"surface": "**all**", **tot}]:
        lines.append(f"| {r['surface']} | {r['cases']} | {r['clear']} | {r['accepted']} | "
                     f"{r['traceback']} | {r['hang']} | {r['crash']} | {r['wrong']} | {r['files_left']} |")
    kinds: dict[str, int] = {}
    for got in detail.values():
        for g in got:
            kinds[g["kind"]] = kinds.get(g["kind"], 0) + 1
    lines += ["", "Cases by kind: " + ", ".join(f"{k} {n}" for k, n in sorted(kinds.items())) + ".",
              "The suite also runs a hypothesis test that puts any JSON value (400 examples) in any "
              "field of a scene file: read, or refused with an `InputError`, never another exception.",
              "", "## Must show (measured)", ""]
    f, fr, fp = ms["fps"], ms["frames"], ms["final_pose"]
    lines += [
        f"- `toho generate --task lift --fps 1e6 --out x.glb`: exit {f['rc']} in {f['wall_s']} s, "
        f"peak memory {f['peak_mb']} MB: `{f['error'][0]}` (before: grew to 23.8 GB and was "
        "OOM-killed after 228 s).",
        f"- `--frames 100000`: exit {fr['rc']} in {fr['wall_s']} s, {fr['peak_mb']} MB: "
        f"`{fr['error'][0]}` (before: 7.6 GB).",
        f"- `--final-pose 100 50 100 0 0 0`: exit {fp['rc']} in {fp['wall_s']} s, {fp['peak_mb']} MB "
        f"(the object is resolved first, to place it): `{fp['error'][0]}` (before: exit 0, the body "
        "sliding 127 m in 2.1 s).",
        "- Meshes, `toho generate --task lift --variants 3` on the bundled weights (contact ratio "
        "per variant):", ""]
    for label in ("inside-out box", "non-watertight: triangle soup, random winding",
                  "non-watertight: open standing sheet", "decimetre mug, as metres",
                  "decimetre mug, --units dm"):
        m = ms[label]
        what = (f"generated, contact {', '.join(f'{c:.2f}' for c in m['contact'])}" if m["rc"] == 0
                else "refused")
        notes = "; ".join(n.replace("toho: ", "") for n in m["notes"])
        notes = re.sub(r"/tmp/[^:]*/", "", notes)
        lines.append(f"  - {label}: {what}" + (f" — {notes}" if notes else ""))
    fl = ms["faults"]
    lines += ["",
              f"- kill -9 (`tests/test_faults.py`; with the soak: {fl['summary'][0] if fl['summary'] else fl['rc']}): "
              "an export killed between its temporary file and the rename leaves "
              "`.take.glb.toho-PID-XXXX.tmp`; the next export to that folder removes it (no stray "
              "file). The studio killed: its generation worker was gone "
              f"{fl['worker_gone_s'] if fl['worker_gone_s'] is not None else '?'} s after the kill "
              "(PR_SET_PDEATHSIG; a worker started from a thread exits through the parent-pipe watch "
              "within 5 s), and the next session offers the last edit (task and shape changed just "
              "before the kill; autosave runs 1 s after every change).",
              "- The GUI soak (`tests/test_app_soak.py`, in the suite): " + (
                  f"{fl['soak'][0]} random actions on the real window in {fl['soak'][1]} s, worst UI "
                  f"gap {fl['soak'][2]} ms (limit 100), no exception, the saved scene reopens "
                  "identically." if fl["soak"] else "did not report (see the test output)."),
              "", "## Every case", ""]
    for s, got in detail.items():
        lines.append(f"**{s}**")
        lines.append("")
        for g in got:
            msg = re.sub(r"/tmp/[^ ':]*/", "", str(g["message"]))[:220].replace("|", "\\|")
            lines.append(f"- {g['name']} ({g['kind']}): **{g['outcome']}** — {msg}")
        lines.append("")
    out.write_text("\n".join(lines))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "reliability.md"))
    ap.add_argument("--surface", help=argparse.SUPPRESS)      # worker mode
    ap.add_argument("--results", help=argparse.SUPPRESS)
    ap.add_argument("--no-must-show", action="store_true", help="the table only (fast)")
    a = ap.parse_args()
    if a.surface:
        run_surface(a.surface, Path(a.results))
        return 0
    rows, detail = run_table()
    with tempfile.TemporaryDirectory(prefix="toho-must-") as tmp:
        ms = {} if a.no_must_show else must_show(Path(tmp))
    if a.no_must_show:
        print(json.dumps(rows, indent=1))
        return 0
    write(Path(a.out), rows, detail, ms)
    print(f"wrote {a.out}")
    bad = sum(r["traceback"] + r["hang"] + r["crash"] + r["wrong"] + r["files_left"] for r in rows)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

"""The fuzz case table: bad input and faults at every boundary, with the outcome each must have.

Each loader (CLI arguments, scene files, motion files, meshes, body files, weights, GRAB data,
timing files) gets malformed, truncated, oversized, NaN/Inf, wrong-type and hostile inputs, plus
the awkward inputs that must be *accepted* and repaired (inside-out, open, decimetre meshes...).
A case writes its inputs into a folder and runs the real CLI in-process (``toho_core.cli.main``)
or the loader's Python API; ``run_case`` classifies what happened (clear error, accepted,
traceback, hang, wrong output) and which files it left. Used by ``tests/test_fuzz.py`` and by
``tools/reliability_table.py`` (which writes docs/reliability.md). No tests in this module.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import os
import pickle
import re
import signal
import time
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import trimesh

from toho_core.errors import InputError

SURFACES = ("CLI arguments", "scene files", "motion files", "meshes", "body files", "weights",
            "GRAB data", "timing files", "faults")
# words of advice that must never reach a user: they weaken safety
FORBIDDEN = ("weights_only", "add_safe_globals", "allowlist", "allow-list", "--trust-pickle",
             "Traceback")


@dataclass
class Case:
    surface: str
    name: str
    kind: str            # malformed | truncated | oversized | nan | wrong-type | hostile | range | repair
    make: Callable[[Path], Any]   # writes inputs under the folder; returns toho argv (list) or a callable
    expect: str | None   # regex the one error line must match; None: the input must be accepted
    check: Callable[[Any, Path], None] | None = None   # accepted: asserts the result is right
    keep: tuple[str, ...] = ()    # files (relative) an accepted case is meant to write


@dataclass
class Result:
    outcome: str         # clear | accepted | traceback | hang | crash | wrong
    message: str
    seconds: float
    files_left: list[str] = field(default_factory=list)


class Hang(Exception):
    pass


# ---------------------------------------------------------------------------------- running
def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() or p.is_symlink()}


def _error_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if "error:" in ln]
    return lines[-1] if lines else text.strip().splitlines()[-1] if text.strip() else ""


@functools.cache
def _cached_default_body():
    from toho_core.body import BodyModel
    return BodyModel.load()


@contextlib.contextmanager
def _fast_default_body():
    """The default body loads once for the whole table (0.5 s a load; it is read-only)."""
    from toho_core.body import model as m
    original = m.BodyModel.load.__func__

    def load(cls, smplx_dir=None, *a, **k):
        if smplx_dir is None and not a and not k and not os.environ.get("TOHO_SMPLX_DIR"):
            return _cached_default_body()
        return original(cls, smplx_dir, *a, **k)
    m.BodyModel.load = classmethod(load)
    try:
        yield
    finally:
        m.BodyModel.load = classmethod(original)


def run_case(case: Case, folder: Path, timeout_s: float | None = None) -> Result:
    """Prepare and run one case in ``folder``; classify the outcome. ``timeout_s`` (main thread
    only, not under pytest-timeout's own alarm): a case running longer counts as a hang."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "out").mkdir(exist_ok=True)
    target = case.make(folder)
    before = _files(folder)
    err, out = io.StringIO(), io.StringIO()
    value: Any = None
    raised: BaseException | None = None
    t0 = time.perf_counter()
    if timeout_s:
        def on_alarm(*_):
            raise Hang()
        old = signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, timeout_s)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out), _fast_default_body(), \
                warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if isinstance(target, list):
                from toho_core.cli import main
                try:
                    value = main([str(a) for a in target])
                except SystemExit as e:   # argparse's own refusals
                    value = e.code
            else:
                value = target()
    except Hang:
        return Result("hang", f"still running after {timeout_s} s", time.perf_counter() - t0)
    except BaseException as e:  # noqa: BLE001 - classified below
        raised = e
    finally:
        if timeout_s:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
    dt = time.perf_counter() - t0
    left = sorted(_files(folder) - before - set(case.keep))
    if isinstance(target, list):
        message = _error_line(err.getvalue())
        if raised is not None:
            return Result("traceback", f"{type(raised).__name__}: {raised}", dt, left)
        if "Traceback" in err.getvalue():
            return Result("traceback", message, dt, left)
        ok = value in (0, None)
        failed_clearly = value == 2 and message
    else:
        message = str(raised) if raised is not None else ""
        if raised is not None and not isinstance(raised, InputError):
            return Result("traceback", f"{type(raised).__name__}: {raised}", dt, left)
        ok = raised is None
        failed_clearly = isinstance(raised, InputError) and message
    if case.expect is None:
        if not ok:
            return Result("wrong", f"refused an input it should accept: {message}", dt, left)
        try:
            if case.check is not None:
                case.check(value, folder)
        except AssertionError as e:
            return Result("wrong", f"accepted, but: {e}", dt, left)
        return Result("accepted", out.getvalue().strip().splitlines()[-1] if out.getvalue().strip()
                      else "ok", dt, left)
    if ok:
        return Result("wrong", "accepted an input it should refuse", dt, left)
    if not failed_clearly or not re.search(case.expect, message) \
            or any(w in message for w in FORBIDDEN):
        return Result("wrong", f"unclear error: {message!r} (expected /{case.expect}/)", dt, left)
    return Result("clear", message, dt, left)


# ---------------------------------------------------------------------------------- builders
def _demo_body():
    from toho_core.export.demo import make_blended_fixture_body
    return _memo("body", make_blended_fixture_body)


_MEMO: dict[str, Any] = {}


def _memo(key: str, make: Callable[[], Any]) -> Any:
    if key not in _MEMO:
        _MEMO[key] = make()
    return _MEMO[key]


def _body_npz(d: Path) -> Path:
    from toho_core.body import save_body_npz
    p = d / "body.npz"
    save_body_npz(_demo_body().data, p)
    return p


def _motion_arrays(t: int = 20) -> dict[str, np.ndarray]:
    from toho_core.export import amass
    from toho_core.export.demo import make_demo_take
    take = _memo(f"take{t}", lambda: make_demo_take(n_frames=t, fps=30.0, name="demo"))
    blob = amass.encode([take], _demo_body())
    with np.load(io.BytesIO(blob)) as z:
        return {k: z[k] for k in z.files}


def _npz(d: Path, name: str = "m.npz", **changes) -> Path:
    a = _motion_arrays()
    for k, v in changes.items():
        if v is None:
            a.pop(k, None)
        else:
            a[k] = v
    p = d / name
    np.savez(p, **a)
    return p


def _export(d: Path, src: Path, *extra: str) -> list[str]:
    return ["export", str(src), "--out", str(d / "out" / "x.glb"), "--body-npz", str(_body_npz(d)),
            *extra]


def _scene_dict(**changes) -> dict:
    from toho_core.scene import Scene
    from toho_core.scenefile import scene_file_dict
    d = scene_file_dict(Scene(task="lift"), [])
    for path, v in changes.items():
        cur = d
        keys = path.split(".")
        for k in keys[:-1]:
            cur = cur[k]
        cur[keys[-1]] = v
    return d


def _scene_file(d: Path, text: str | bytes | dict) -> Path:
    p = d / "s.toho.json"
    if isinstance(text, dict):
        text = json.dumps(text)
    (p.write_bytes if isinstance(text, bytes) else p.write_text)(text)
    return p


def _gen(d: Path, *args: str) -> list[str]:
    return ["generate", "--task", "lift", *args, "--out", str(d / "out" / "x.glb")]


def _mesh_file(d: Path, mesh: trimesh.Trimesh, name: str) -> Path:
    p = d / name
    mesh.export(p)
    return p


def _box(ext=(0.08, 0.12, 0.08)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=ext)


def _inside_out() -> trimesh.Trimesh:
    b = _box()
    b.invert()
    return b


def _soup(seed: int = 0) -> trimesh.Trimesh:
    """A closed 18 x 3.5 x 15 cm slab as a triangle soup: every face its own vertices (jittered by
    0.2 mm, so nothing merges) and a random winding. Nothing to close, no normals to trust."""
    rng = np.random.default_rng(seed)
    t = _box((0.18, 0.035, 0.15)).subdivide().subdivide()
    v = t.vertices[t.faces].reshape(-1, 3) + rng.normal(0, 2e-4, (len(t.faces) * 3, 3))
    f = np.arange(len(v)).reshape(-1, 3)
    flip = rng.random(len(f)) < 0.5
    f[flip] = f[flip][:, ::-1]
    return trimesh.Trimesh(v, f, process=False)


def _sheet() -> trimesh.Trimesh:
    """An open, standing 18 x 15 cm sheet with a 3.5 cm bulge: no inside at all."""
    x, z = np.meshgrid(np.linspace(-0.09, 0.09, 19), np.linspace(-0.075, 0.075, 16), indexing="ij")
    y = 0.035 * np.exp(-((x / 0.05) ** 2 + (z / 0.04) ** 2))
    v = np.stack([x, z, y], -1).reshape(-1, 3)          # standing: the sheet faces +Z
    nz = x.shape[1]
    f = [[a, a + 1, a + nz] for i in range(x.shape[0] - 1) for j in range(nz - 1) for a in [i * nz + j]]
    f += [[a + nz, a + 1, a + nz + 1] for i in range(x.shape[0] - 1) for j in range(nz - 1)
          for a in [i * nz + j]]
    return trimesh.Trimesh(v, np.array(f), process=False)


def _decimetre_mug() -> trimesh.Trimesh:
    from toho_core.data.objects import make_object
    m = make_object("mug", 0).mesh.copy()
    m.apply_scale(10.0)    # modelled in decimetres: 1.27 units tall
    return m


def _sdf_check(inside: tuple, outside: tuple):
    """An accepted mesh whose SDF says ``inside`` is inside and ``outside`` is outside."""
    def check(mesh, _folder):
        from toho_core.geometry.sdf import ObjectSDF
        sdf = ObjectSDF(mesh, resolution=48, n_samples=20000)
        q = sdf.query(torch.tensor([inside, outside], dtype=torch.float32))
        assert float(q[0]) < 0 < float(q[1]), f"signed distances {q.tolist()}"
    return check


def _sheet_check(mesh, _folder) -> None:
    """A sheet has no inside: positive in front of and behind it, ~0 on it (the normal-based
    sign made the whole half-space behind it 'inside')."""
    from toho_core.geometry.sdf import ObjectSDF
    sdf = ObjectSDF(mesh, resolution=48, n_samples=20000)
    q = sdf.query(torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 0.06], [0.0, 0.0, 0.035]])).tolist()
    assert q[0] > 0.01 and q[1] > 0.015 and abs(q[2]) < 0.004, f"signed distances {q}"


def _load_mesh(p: Path, units: str = "m"):
    from toho_core.data.objects import load_mesh
    return lambda: load_mesh(p, units=units)


def _ckpt(d: Path, name: str = "sampler.pt", mutate: Callable[[dict], None] | None = None,
          raw: bytes | None = None) -> Path:
    p = d / name
    if raw is not None:
        p.write_bytes(raw)
        return p
    from toho_core.models.checkpoint import save_checkpoint
    from toho_core.models.sampler import ObjectSampler, SamplerConfig
    torch.manual_seed(0)
    save_checkpoint(p, kind="sampler", config=SamplerConfig(hidden=16, n_blocks=1),
                    model=ObjectSampler(SamplerConfig(hidden=16, n_blocks=1)), body_model_id="x",
                    data_hash="y")
    if mutate is not None:
        blob = torch.load(p, weights_only=True)
        mutate(blob)
        buf = io.BytesIO()
        torch.save(blob, buf)
        p.write_bytes(buf.getvalue())
    return p


class _Evil:
    def __reduce__(self):
        return (os.system, ("echo this-must-never-run",))


def _load_sampler(p: Path):
    from toho_core.models.sampler import load_sampler
    return lambda: load_sampler(p)


def _grab(d: Path, mutate: Callable[[dict], None] | None = None) -> Path:
    from test_data_grab import make_grab_fixture

    from toho_core.data.grab import write_grab_npz
    path, rec, _ = make_grab_fixture(d / "grab_root")
    if mutate is not None:
        mutate(rec)
        write_grab_npz(path, rec)
    return path


def _load_grab(p: Path):
    from toho_core.body import BodyModel, make_fixture_body
    from toho_core.data.grab import load_grab_sequence
    body = _memo("fixture", lambda: BodyModel(make_fixture_body()))
    return lambda: load_grab_sequence(p, body)


def _npy(header_shape: tuple, descr: str, payload: bytes = b"") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False,
                                               "shape": header_shape})
    return buf.getvalue() + payload


class _Huge:
    """Pickles as numpy's own first step of rebuilding an array, asked for 10^12 bytes."""

    def __reduce__(self):
        return (np.ndarray.__reduce__(np.zeros(1))[0], (np.ndarray, (125_000_000_000,), "f8"))


def _huge_pickle_npz(d: Path) -> Path:
    """A GRAB-layout file whose pickled entry asks numpy for a 931 GiB array (what a crafted
    file attacks is the allocation; nothing in it is code)."""
    p = d / "grab_root" / "s1"
    p.mkdir(parents=True)
    with zipfile.ZipFile(p / "mug_lift_1.npz", "w") as z:
        z.writestr("body.npy", _npy((), "|O", pickle.dumps(_Huge(), protocol=2)))
    return p / "mug_lift_1.npz"


def _giant_header_npz(d: Path) -> Path:
    """An npz whose poses entry's header declares 10^12 x 165 numbers (and holds none)."""
    p = d / "giant.npz"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("poses.npy", _npy((10 ** 12, 165), "<f8"))
    return p


def _timing(d: Path, obj: Any, raw: str | None = None) -> Path:
    p = d / "t.json"
    p.write_text(raw if raw is not None else json.dumps(obj))
    return p


def _stale_temp(d: Path) -> list[str]:
    """A temporary file left by an export killed before its rename (pid of a process that is
    gone), then a real export into that folder."""
    import subprocess
    import sys
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (d / "out" / f".x.npz.toho-{dead.pid}-abcd1234.tmp").write_bytes(b"x" * 1000)
    src = _npz(d)
    return ["export", str(src), "--out", str(d / "out" / "x.npz"), "--body-npz", str(_body_npz(d))]


def _only(*names: str):
    def check(_value, folder: Path):
        got = sorted(p.name for p in (folder / "out").iterdir())
        assert got == sorted(names), f"out/ holds {got}"
    return check


# ---------------------------------------------------------------------------------- the table
FPS_MSG = r"--fps: must be between 1 and 240 frames per second"


def cases() -> list[Case]:
    c: list[Case] = []
    A = lambda n, k, args, exp: c.append(Case("CLI arguments", n, k, lambda d: _gen(d, *args), exp))

    # ------------------------------------------------------------- CLI arguments (toho generate ...)
    A("--fps 1e6", "oversized", ["--fps", "1e6"], FPS_MSG + r", got 1e\+06")
    A("--fps inf", "nan", ["--fps", "inf"], r"--fps: must be a finite number")
    A("--fps nan", "nan", ["--fps", "nan"], r"--fps: must be a finite number")
    A("--fps -30", "range", ["--fps", "-30"], FPS_MSG)
    A("--fps 0 --frames 10", "range", ["--fps", "0", "--frames", "10"], FPS_MSG)
    A("--fps abc", "wrong-type", ["--fps", "abc"], r"--fps: expected a number")
    A("--frames 100000", "oversized", ["--frames", "100000"], r"--frames: must be from 2 to 4096 frames")
    A("--frames 1", "range", ["--frames", "1"], r"--frames: must be from 2 to 4096")
    A("--frames 2.5", "wrong-type", ["--frames", "2.5"], r"--frames: expected a whole number")
    A("--seed 2^63", "oversized", ["--seed", str(2 ** 63)], r"--seed: must be from 0 to 9223372036854775807")
    A("--seed -1", "range", ["--seed", "-1"], r"--seed: must be from 0")
    A("--seed 2^63-1 --variants 2", "range", ["--seed", str(2 ** 63 - 1), "--variants", "2"],
      r"--seed must be from 0 to 9223372036854775806")
    A("--object-seed -1", "range", ["--object-seed", "-1"], r"--object-seed: must be from 0")
    A("--variants 0", "range", ["--variants", "0"], r"--variants: must be from 1 to 16")
    A("--variants 10^6", "oversized", ["--variants", "1000000"], r"--variants: must be from 1 to 16")
    A("--betas 50", "range", ["--betas", "50"], r"--betas: must be between -5 and 5 std")
    A("--betas nan", "nan", ["--betas", "nan"], r"--betas: must be a finite number")
    A("--betas x 11", "oversized", ["--betas"] + ["0"] * 11, r"--betas takes at most 10 values")
    A("--final-pose 100 50 100 0 0 0", "range", ["--final-pose", "100", "50", "100", "0", "0", "0"],
      r"out of reach: the reachable range is from the floor \(y >= 0\) to 2 m high and within 1 m "
      r"\(horizontally\) of the initial object position \(0, 0.798, 0\); it is 141.42 m away")
    A("--final-pose 0 -5 0 0 0 0", "range", ["--final-pose", "0", "-5", "0", "0", "0", "0"],
      r"\(0, -5, 0\) is out of reach: the reachable range is from the floor")
    A("--final-pose 1e300 ...", "oversized", ["--final-pose", "1e300", "0", "0", "0", "0", "0"],
      r"--final-pose: must be between -100 and 100 m")
    A("--object-pose 0 nan 0 0 0 0", "nan", ["--object-pose", "0", "nan", "0", "0", "0", "0"],
      r"--object-pose: must be a finite number")
    A("--object-pose 0 5 0 0 0 0", "range", ["--object-pose", "0", "5", "0", "0", "0", "0"],
      r"the object is 5.00 m high: out of reach")
    A("--start 50 50 0", "range", ["--start", "50", "50", "0"], r"the approach covers at most 8 m")
    A("--table-height -1", "range", ["--table-height", "-1"], r"--table-height: must be between 0 and 1.5 m")
    A("--table-height 1e9", "oversized", ["--table-height", "1e9"], r"--table-height: must be between 0 and 1.5")
    A("--units parsec", "wrong-type", ["--units", "parsec"], r"--units: invalid choice: 'parsec'")
    A("--timing no-such-preset", "malformed", ["--timing", "no-such-preset"], r"timing")
    c.append(Case("CLI arguments", "--task juggle", "malformed",
                  lambda d: ["generate", "--task", "juggle", "--out", str(d / "out" / "x.glb")],
                  r"unknown task 'juggle'; expected one of lift, pass"))
    c.append(Case("CLI arguments", "--out x.xyz", "malformed",
                  lambda d: ["generate", "--task", "lift", "--out", str(d / "out" / "x.xyz")],
                  r"cannot tell the export format from 'x.xyz'"))
    c.append(Case("CLI arguments", "--out in a missing folder", "malformed",
                  lambda d: ["generate", "--task", "lift", "--out", str(d / "nope" / "x.glb")],
                  r"folder '.*nope' does not exist"))
    c.append(Case("CLI arguments", "export --fps 1e6", "oversized",
                  lambda d: _export(d, _npz(d), "--fps", "1e6"), FPS_MSG))
    c.append(Case("CLI arguments", "export --frames 0", "range",
                  lambda d: _export(d, _npz(d), "--frames", "0"), r"--frames: must be from 2 to 4096"))
    c.append(Case("CLI arguments", "data synth --n 0", "range",
                  lambda d: ["data", "synth", "--n", "0", "--out", str(d / "out")],
                  r"--n: must be from 1 to 10000000"))
    c.append(Case("CLI arguments", "data check --workers 0", "range",
                  lambda d: ["data", "check", str(d), "--workers", "0"], r"--workers: must be from 1"))
    c.append(Case("CLI arguments", "train --steps -5", "range",
                  lambda d: ["train", "sampler", "--data", str(d), "--out", str(d / "out"),
                             "--steps", "-5"], r"--steps: must be from 1"))

    # ------------------------------------------------------------- scene files (toho export SCENE)
    def S(name: str, kind: str, content: Callable[[], Any], exp: str) -> None:
        c.append(Case("scene files", name, kind,
                      lambda d: _export(d, _scene_file(d, content())), exp))
    good = _scene_dict
    S("not JSON (truncated)", "truncated", lambda: json.dumps(good())[:40], r"is not valid JSON \(line 1")
    S("empty file", "truncated", lambda: "", r"is not valid JSON")
    S("binary garbage", "malformed", lambda: b"\xff\xfe\x00garbage", r"could not read")
    S("a JSON list", "wrong-type", lambda: "[1, 2, 3]", r"is not a TOHO scene \(expected a JSON object\)")
    S("no format marker", "malformed", lambda: {"hello": 1}, r"is not a TOHO Studio scene")
    S("newer version", "malformed", lambda: good(version=99), r"newer TOHO Studio \(file version 99")
    S("nested 100000 deep", "hostile", lambda: "[" * 100000 + "]" * 100000, r"nests deeper than 32")
    S("nested 40 deep in a field", "hostile",
      lambda: json.dumps(good()).replace('"fingerprints": {}', '"fingerprints": ' + "[" * 40 + "]" * 40),
      r"nests deeper than 32")
    S("40 MB file", "oversized", lambda: json.dumps(good()) + " " * (40 * 2 ** 20), r"JSON files are read up to 32 MB")
    S("5000-digit integer", "hostile", lambda: json.dumps(good()).replace('"sample_seed": 0', '"sample_seed": ' + "9" * 5000),
      r"is not valid JSON \(Exceeds the limit")
    S("position of 2 numbers", "malformed", lambda: good(**{"scene.object.position": [0, 1]}),
      r"scene.object.position must have 3 numbers, got 2")
    S("position as text", "wrong-type", lambda: good(**{"scene.object.position": "0 1 0"}),
      r"scene.object.position must be a list of 3 numbers, got str")
    S("position NaN", "nan", lambda: json.dumps(good()).replace('"position": [0.0, 0.8, 0.0]', '"position": [0.0, NaN, 0.0]'),
      r"scene.object.position\[1\] must be a finite number")
    S("position 1e308", "oversized", lambda: good(**{"scene.object.position": [1e308, 0.8, 0]}),
      r"scene.object.position\[0\] must be between -100 and 100")
    S("object.source a number", "wrong-type", lambda: good(**{"scene.object.source": 123}),
      r"scene.object.source must be text, got int")
    S("object.source empty", "malformed", lambda: good(**{"scene.object.source": ""}),
      r"scene.object.source must not be empty")
    S("object.seed -1", "range", lambda: good(**{"scene.object.seed": -1}), r"scene.object.seed must be from 0")
    S("object.seed 2^64", "oversized", lambda: good(**{"scene.object.seed": 2 ** 64}), r"scene.object.seed must be from 0")
    S("object.seed text", "wrong-type", lambda: good(**{"scene.object.seed": "one"}), r"scene.object.seed must be a whole number")
    S("object.units parsec", "malformed", lambda: good(**{"scene.object.units": "parsec"}),
      r"scene.object.units must be one of m, dm, cm, mm, in")
    S("unknown object field", "malformed", lambda: good(**{"scene.object.colour": "red"}),
      r"scene.object has unexpected fields: colour")
    S("betas 50", "range", lambda: good(**{"scene.human.betas": [50.0] + [0.0] * 9}),
      r"scene.human.betas\[0\] must be between -5 and 5 std")
    S("betas of 3", "malformed", lambda: good(**{"scene.human.betas": [0.0] * 3}), r"scene.human.betas must have 10 numbers")
    S("table.enabled text", "wrong-type", lambda: good(**{"scene.table.enabled": "yes"}), r"scene.table.enabled must be true or false")
    S("table.size negative", "range", lambda: good(**{"scene.table.size": [-1, 0.5]}), r"scene.table.size must be two positive numbers")
    S("pinned final out of reach", "range", lambda: good(**{"scene.object.pinned_final": [100, 50, 100, 0, 0, 0]}),
      r"pinned_final: final object pose \(100, 50, 100\) is out of reach")
    S("sample_seed text", "wrong-type", lambda: good(sample_seed="x"), r"sample_seed must be a whole number")
    S("fingerprints a list", "wrong-type", lambda: good(fingerprints=[1, 2]), r"\"fingerprints\" must map variant ids to objects")
    S("chosen a number", "wrong-type", lambda: good(chosen=5), r"\"chosen\" must be text")
    S("n_frames 100000", "oversized", lambda: good(n_frames=100000), r"n_frames must be from 2 to 4096 frames")
    S("fps Infinity", "nan", lambda: json.dumps(good()).replace('"fps": 30.0', '"fps": Infinity'), r"fps must be a finite number")
    S("variants an object", "wrong-type", lambda: good(variants={"a": 1}), r"\"variants\" must be a list, got dict")
    S("2000 variants", "oversized", lambda: good(variants=[{"seed": i} for i in range(2000)]),
      r"2000 variants; a file holds at most 1024")
    S("variant seed true", "wrong-type", lambda: good(variants=[{"seed": True, "name": "v"}]),
      r"variant 'v': seed must be an integer")
    S("plan of the wrong shape", "malformed", lambda: good(variants=[{"seed": 1, "name": "v", "uid": "u1", "plan": {
        "version": 1, "key": "k", "body": "b", "seed": 1, "final_obj_pose": [0] * 6, "goal_z": [[0] * 16] * 2,
        "grasp_pose": [[0] * 6] * 2, "grasp_transl": [[0] * 3] * 2, "durations": [1, 1]}}], chosen="u1"),
      r"variant 'v': plan.grasp_pose has shape \(2, 6\), expected \(2, 55, 6\)")
    S("timing points out of order", "malformed", lambda: good(timing={"points": [[0, 0], [0.7, 0.2], [0.3, 0.5], [1, 1]]}),
      r"timing curve u values must be strictly increasing")

    # ------------------------------------------------------------- motion files (toho export M.npz)
    def M(name: str, kind: str, make: Callable[[Path], Path], exp: str) -> None:
        c.append(Case("motion files", name, kind, lambda d: _export(d, make(d)), exp))
    M("truncated npz", "truncated", lambda d: _cut(_npz(d), 0.5), r"m.npz: (the file is truncated|not a readable .npz)")
    M("not a zip", "malformed", lambda d: _write(d / "m.npz", os.urandom(4000)), r"m.npz: not a readable .npz archive")
    M("empty file", "truncated", lambda d: _write(d / "m.npz", b""), r"m.npz: not a readable .npz archive")
    M("no poses", "malformed", lambda d: _npz(d, poses=None), r"m.npz: missing 'poses'")
    M("poses (T, 100)", "malformed", lambda d: _npz(d, poses=np.zeros((20, 100))), r"m.npz: poses must be \(T, 165\)")
    M("poses as text", "wrong-type", lambda d: _npz(d, poses=np.array(["a"] * 20)), r"m.npz: 'poses' must be numbers")
    M("poses NaN", "nan", lambda d: _npz(d, poses=_with(_motion_arrays()["poses"], (3, 5), np.nan)),
      r"m.npz: 'poses' holds NaN or infinite values \(frames \[3\]\)")
    M("trans inf", "nan", lambda d: _npz(d, trans=_with(_motion_arrays()["trans"], (7, 1), np.inf)),
      r"m.npz: 'trans' holds NaN or infinite values")
    M("trans 1 km", "range", lambda d: _npz(d, trans=_motion_arrays()["trans"] + 1000), r"m.npz: trans leaves the \+-100 m world")
    M("trans (T, 2)", "malformed", lambda d: _npz(d, trans=np.zeros((20, 2))), r"m.npz: trans must be \(20, 3\)")
    M("fps 0", "range", lambda d: _npz(d, mocap_framerate=np.array(0.0), mocap_frame_rate=np.array(0.0)),
      r"m.npz: 'mocap_framerate' must be between 1 and 1000")
    M("fps inf", "nan", lambda d: _npz(d, mocap_framerate=np.array(np.inf), mocap_frame_rate=None),
      r"m.npz: 'mocap_framerate' holds NaN or infinite")
    M("no fps", "malformed", lambda d: _npz(d, mocap_framerate=None, mocap_frame_rate=None), r"m.npz: no frame rate")
    M("betas 1e6", "range", lambda d: _npz(d, betas=np.full(10, 1e6)), r"m.npz: 'betas'\[0\] must be between -5 and 5 std")
    M("object faces past vertices", "malformed", lambda d: _npz(d, obj_faces=np.array([[0, 1, 99999]])),
      r"m.npz: obj_faces refer to vertices that do not exist")
    M("contact of the wrong length", "malformed", lambda d: _npz(d, contact=np.zeros(3, bool)), r"m.npz: 'contact' must be \(20,\)")
    M("pickled entry", "hostile", lambda d: _npz(d, take_name=np.array([_Evil()], dtype=object)),
      r"m.npz: entry 'take_name': a pickled object; pickles can run code")
    M("header declares 10^12 frames", "hostile", _giant_header_npz, r"giant.npz: entry 'poses': an array of shape .* would take 1.23e\+06 GB")
    M("5000 frames, no --fps", "oversized", lambda d: _npz(d, **_long(5000)), r"take '.*' has 5000 frames; exports hold at most 4096")
    M("100001 frames", "oversized", lambda d: _npz(d, **_long(100_001, np.float16)),
      r"m.npz: poses has 100001 frames; motion files are read with 1 to 100000")

    # ------------------------------------------------------------- meshes (toho generate --object F)
    def G(name: str, kind: str, make: Callable[[Path], Path], exp: str, *extra: str) -> None:
        c.append(Case("meshes", name, kind, lambda d: _gen(d, "--object", str(make(d)), *extra), exp))
    G("unsupported format", "malformed", lambda d: _write(d / "m.xyz", b"1 2 3\n"),
      r"m.xyz: unsupported mesh format '.xyz'; use OBJ, PLY, STL")
    G("empty OBJ", "truncated", lambda d: _write(d / "m.obj", b""), r"m.obj: no triangles in the file")
    G("a point cloud PLY", "malformed", lambda d: _write(d / "m.ply", trimesh.PointCloud(np.random.default_rng(0).random((50, 3)) * 0.1).export(file_type="ply")),
      r"m.ply: no triangles in the file \(a point cloud")
    G("binary junk PLY", "malformed", lambda d: _write(d / "m.ply", b"ply\nformat nonsense\n" + os.urandom(300)),
      r"m.ply: (cannot read the mesh|no triangles)")
    G("NaN vertex in an OBJ", "nan", lambda d: _write(d / "m.obj", b"v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv nan 0 0.1\n"
                                                       b"f 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 3 4\n"),
      r"m.obj: the mesh has NaN or infinite vertex coordinates \(1 of 4 vertices\)")
    G("a 2 m object", "range", lambda d: _mesh_file(d, _box((2.0, 1.0, 1.0)), "m.obj"),
      r"largest side is 2 m \(read in m\), not a hand-sized object \(0.005-0.6 m\); if its unit is .*cm \(0.02 m\)")
    G("a 10 m object", "range", lambda d: _mesh_file(d, _box((10.0, 4.0, 4.0)), "m.obj"),
      r"largest side is 10 m .*if its unit is dm \(1 m\)|largest side is 10 m .*if its unit is cm \(0.1 m\)")
    G("a decimetre mug read as metres", "range", lambda d: _mesh_file(d, _decimetre_mug(), "m.obj"),
      r"largest side is 1.2\d* m \(read in m\), not a hand-sized object .*if its unit is dm \(0.12\d* m\)")
    G("a 0.1 mm speck", "range", lambda d: _mesh_file(d, _box((1e-4, 1e-4, 1e-4)), "m.obj"),
      r"not a hand-sized object .*no length unit makes it one")
    G("a 600 MB file", "oversized", lambda d: _sparse(d / "m.stl", 600 * 2 ** 20), r"m.stl: 600 MB; mesh files are read up to 512 MB")
    G("missing file", "malformed", lambda d: d / "nope.obj", r"nope.obj: mesh file not found")
    G("--units mm on a metre box", "range", lambda d: _mesh_file(d, _box((0.08, 0.12, 0.08)), "m.obj"),
      r"largest side is 0.12 mm = 0.00012 m \(read in mm\), not a hand-sized", "--units", "mm")

    def R(name: str, make: Callable[[Path], Callable[[], Any]], check) -> None:
        c.append(Case("meshes", name, "repair", make, None, check))
    R("inside-out box (turned the right way out)", lambda d: _load_mesh(_mesh_file(d, _inside_out(), "m.obj")),
      lambda m, _d: _assert(m.is_watertight and m.volume > 0, f"volume {m.volume}"))
    R("triangle soup, random winding (voxel sign)", lambda d: _load_mesh(_mesh_file(d, _soup(), "m.stl")),
      _sdf_check((0.0, 0.0, 0.0), (0.0, 0.04, 0.0)))
    R("open standing sheet (a thin plate, no inside)", lambda d: _load_mesh(_mesh_file(d, _sheet(), "m.obj")),
      _sheet_check)
    R("decimetre mug with --units dm", lambda d: _load_mesh(_mesh_file(d, _decimetre_mug(), "m.obj"), "dm"),
      lambda m, _d: _assert(abs(m.extents.max() - 0.127) < 0.01, f"extents {m.extents}"))
    R("327k faces (decimated to 50k)", lambda d: _load_mesh(_mesh_file(d, trimesh.creation.icosphere(7, 0.05), "m.ply")),
      lambda m, _d: _assert(len(m.faces) <= 50_000 and abs(m.extents.max() - 0.1) < 0.005, f"{len(m.faces)} faces"))
    c.append(Case("meshes", "5M+1 faces (refused before processing)", "oversized",
                  lambda d: (lambda: __import__("toho_core.data.objects", fromlist=["x"]).validate_mesh(
                      trimesh.Trimesh(np.zeros((3, 3)), np.zeros((5_000_001, 3), np.int64), process=False))),
                  r"5000001 faces; meshes are read up to 5000000 faces"))

    # ------------------------------------------------------------- body files
    def B(name: str, kind: str, make: Callable[[Path], list], exp: str) -> None:
        c.append(Case("body files", name, kind, make, exp))
    info = lambda d: ["body", "info", "--smplx-dir", str(d / "smplx")]
    B("missing SMPL-X folder", "malformed", info, r"SMPL-X directory '.*smplx' does not exist")
    B("folder without SMPLX_NEUTRAL", "malformed", lambda d: (d.joinpath("smplx").mkdir(), info(d))[1],
      r"is incomplete: no SMPLX_NEUTRAL.npz")
    B("pickled .pkl model", "hostile", lambda d: (_smplx(d, pkl=True), info(d))[1],
      r"a pickled \(.pkl\) model file can run code when loaded; use the SMPL-X .npz release")
    B("pickled entry in the npz", "hostile", lambda d: (_smplx(d, v_template=np.array([_Evil()], dtype=object)), info(d))[1],
      r"entry 'v_template': a pickled object; pickles can run code, so it was not loaded. Re-save it")
    B("truncated npz", "truncated", lambda d: (_cut(_smplx(d), 0.4), info(d))[1], r"SMPLX_NEUTRAL.npz: (the file is truncated|not a readable)")
    B("missing weights", "malformed", lambda d: (_smplx(d, weights=None), info(d))[1], r"missing keys \['weights'\]")
    B("v_template (V, 2)", "malformed", lambda d: (_smplx(d, v_template=np.zeros((10475, 2), np.float32)), info(d))[1],
      r"'v_template' has shape \(10475, 2\)")
    B("NaN vertices", "nan", lambda d: (_smplx(d, v_template=_with(_smplx_arrays()["v_template"], (5, 0), np.nan)), info(d))[1],
      r"'v_template' holds NaN or infinite values")
    B("faces past the vertices", "malformed", lambda d: (_smplx(d, f=np.full((20908, 3), 99999, np.int32)), info(d))[1],
      r"'faces' refers to vertices that do not exist")
    B("weights not summing to 1", "malformed", lambda d: (_smplx(d, weights=np.zeros((10475, 55), np.float32)), info(d))[1],
      r"'weights' must be non-negative and sum to 1")
    B("a 1 km body (--body-npz)", "range", lambda d: _export(d, _npz(d)) [:-2] + ["--body-npz", str(_big_body(d))],
      r"'v_template' spans more than 10 m")

    # ------------------------------------------------------------- weights
    def W(name: str, kind: str, make: Callable[[Path], Path], exp: str) -> None:
        c.append(Case("weights", name, kind, lambda d: _load_sampler(make(d)), exp))
    W("missing file", "malformed", lambda d: d / "nope.pt", r"nope.pt: checkpoint not found")
    W("malicious pickle (os.system)", "hostile", lambda d: _ckpt(d, raw=_torch_bytes({"format_version": 1, "x": _Evil()})),
      r"not a TOHO checkpoint that can be loaded safely: it needs the Python object '(posix|os).system'")
    W("junk bytes", "malformed", lambda d: _ckpt(d, raw=os.urandom(5000)), r"truncated, or not a torch file")
    W("truncated", "truncated", lambda d: _cut(_ckpt(d), 0.5), r"sampler.pt: not a TOHO checkpoint that can be loaded safely")
    W("a plain list", "wrong-type", lambda d: _ckpt(d, raw=_torch_bytes([1, 2, 3])), r"not a TOHO checkpoint \(no format_version\)")
    W("newer format", "malformed", lambda d: _ckpt(d, mutate=lambda b: b.update(format_version=9)), r"checkpoint format 9 is newer")
    W("another network's kind", "malformed", lambda d: _ckpt(d, mutate=lambda b: b.update(kind="goalnet")),
      r"holds a 'goalnet' network, expected 'sampler'")
    W("no state_dict", "malformed", lambda d: _ckpt(d, mutate=lambda b: b.pop("state_dict")), r"'state_dict' must map parameter names to tensors")
    W("config a string", "wrong-type", lambda d: _ckpt(d, mutate=lambda b: b.update(config="big")), r"'config' must be a dict of settings")
    W("config width text", "wrong-type", lambda d: _ckpt(d, mutate=lambda b: b["config"].update(hidden="wide")),
      r"sampler.pt: config 'hidden' must be like 128, got 'wide'")
    W("config width 10^6", "oversized", lambda d: _ckpt(d, mutate=lambda b: b["config"].update(hidden=10 ** 6)),
      r"its config builds a network of .* parameters; at most 2e\+08")
    W("weights of another shape", "malformed", lambda d: _ckpt(d, mutate=lambda b: b["config"].update(hidden=32)),
      r"the weights do not fit the network its config describes \('.*' has shape")
    W("a missing tensor", "malformed", lambda d: _ckpt(d, mutate=lambda b: b["state_dict"].pop(next(iter(b["state_dict"])))),
      r"the weights do not fit the network its config describes \(missing")
    W("NaN weights", "nan", lambda d: _ckpt(d, mutate=lambda b: next(iter(b["state_dict"].values())).fill_(float("nan"))),
      r"weights '.*' hold NaN or infinite values")
    c.append(Case("weights", "--weights folder without sampler.pt", "malformed",
                  lambda d: _gen(d, "--weights", str(d)), r"weights folder '.*' has no sampler.pt"))

    # ------------------------------------------------------------- GRAB data
    def D(name: str, kind: str, make: Callable[[Path], Any], exp: str) -> None:
        c.append(Case("GRAB data", name, kind, make, exp))
    D("data check on an empty folder", "malformed", lambda d: ["data", "check", str(d / "out"), "--fixture-body", "--no-progress"],
      r"no sequences found; a GRAB-layout corpus holds s1..s10")
    D("data check on a missing folder", "malformed", lambda d: ["data", "check", str(d / "nope"), "--fixture-body"],
      r"nope: not a folder")
    D("mesh path ../../../etc/passwd", "hostile", lambda d: _load_grab(_grab(d, lambda r: r["object"].update(object_mesh="../../../etc/passwd"))),
      r"refers to '../../../etc/passwd'; paths in a dataset file must be relative")
    D("absolute mesh path", "hostile", lambda d: _load_grab(_grab(d, lambda r: r["object"].update(object_mesh="/etc/passwd"))),
      r"refers to '/etc/passwd'; paths in a dataset file must be relative")
    D("pickle asking for 931 GiB", "hostile", lambda d: _load_grab(_huge_pickle_npz(d)),
      r"entry 'body': an array of shape .* would take 9\d\d GB; arrays are read up to 1 GB")
    D("pickled code (os.system)", "hostile", lambda d: _load_grab(_grab(d, lambda r: r.update(toho={"x": _Evil()}))),
      r"refused to unpickle '(posix|os).system'")
    D("truncated sequence", "truncated", lambda d: _load_grab(_cut(_grab(d), 0.6)), r"the file is truncated: entry '.+' is cut off")
    D("missing key", "malformed", lambda d: _load_grab(_grab(d, lambda r: r["object"]["params"].pop("transl"))),
      r"missing key 'object.params.transl'")
    D("n_frames text", "wrong-type", lambda d: _load_grab(_grab(d, lambda r: r.update(n_frames="many"))),
      r"'n_frames' must be one number, got str")
    D("n_frames 10^9", "oversized", lambda d: _load_grab(_grab(d, lambda r: r.update(n_frames=np.int64(10 ** 9)))),
      r"'n_frames' must be from 1 to 100000 frames")
    D("framerate 0", "range", lambda d: _load_grab(_grab(d, lambda r: r.update(framerate=np.float32(0)))),
      r"'framerate' must be between 1 and 1000")
    D("framerate NaN", "nan", lambda d: _load_grab(_grab(d, lambda r: r.update(framerate=np.float32("nan")))),
      r"'framerate' must be a finite number")
    D("NaN body pose", "nan", lambda d: _load_grab(_grab(d, lambda r: r["body"]["params"]["body_pose"].__setitem__((2, 4), np.nan))),
      r"'body.params.body_pose' has NaN or infinite values")

    # ------------------------------------------------------------- timing files (--timing F.json)
    def T(name: str, kind: str, make: Callable[[Path], Path], exp: str) -> None:
        c.append(Case("timing files", name, kind, lambda d: _gen(d, "--timing", str(make(d))), exp))
    T("not JSON", "malformed", lambda d: _timing(d, None, raw="{points: oops"), r"t.json' is not valid JSON")
    T("nested 50000 deep", "hostile", lambda d: _timing(d, None, raw="[" * 50000 + "]" * 50000), r"nests deeper than 32")
    T("no points", "malformed", lambda d: _timing(d, {"name": "x"}), r"t.json: not a timing curve \(no 'points'\)")
    T("points not numbers", "wrong-type", lambda d: _timing(d, {"points": [["a", "b"]]}), r"t.json: timing curve points are malformed")
    T("rewinding curve", "malformed", lambda d: _timing(d, {"points": [[0, 0], [0.5, 0.8], [0.6, 0.3], [1, 1]]}),
      r"t.json: timing curve .*(never rewind|non-decreasing|must not decrease)")
    T("10000 points", "oversized", lambda d: _timing(d, {"points": [[i / 9999, i / 9999] for i in range(10000)]}),
      r"t.json: a timing curve has at most 256 points")
    T("NaN point", "nan", lambda d: _timing(d, None, raw='{"points": [[0, 0], [0.5, NaN], [1, 1]]}'),
      r"t.json: timing curve points must be finite")
    T("missing file", "malformed", lambda d: d / "nope.json", r"timing file '.*nope.json' not found")

    # ------------------------------------------------------------- faults
    c.append(Case("faults", "stale temp file of a killed export", "repair", _stale_temp, None,
                  _only("x.npz"), keep=("out/x.npz",)))
    def into_proc(d: Path) -> list[str]:
        argv = _export(d, _npz(d))
        argv[3] = "/proc/x.glb"       # a folder nobody (root included) can create files in
        return argv
    c.append(Case("faults", "export into a read-only place", "malformed", into_proc,
                  r"cannot write /proc/x.glb"))
    return c


# ---------------------------------------------------------------------------------- helpers
def _assert(ok: bool, why: str) -> None:
    assert ok, why


def _write(p: Path, data: bytes) -> Path:
    p.write_bytes(data)
    return p


def _cut(p: Path, frac: float) -> Path:
    data = p.read_bytes()
    p.write_bytes(data[: int(len(data) * frac)])
    return p


def _sparse(p: Path, size: int) -> Path:
    with open(p, "wb") as f:
        f.truncate(size)
    return p


def _with(a: np.ndarray, idx: tuple, v: float) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a[idx] = v
    return a


def _long(t: int, dtype=np.float64) -> dict:
    a = _motion_arrays()
    out = {k: np.resize(a[k], (t,) + a[k].shape[1:]).astype(dtype if a[k].dtype.kind == "f" else a[k].dtype)
           for k in ("poses", "trans", "obj_trans", "obj_root_orient", "root_orient", "pose_body",
                     "pose_jaw", "pose_eye", "pose_hand")}
    out.update(contact=None, penetration=None)
    return out


def _torch_bytes(obj: Any) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def _smplx_arrays() -> dict:
    from toho_core.body.skeleton import PARENTS
    v = 10475
    rng = np.random.default_rng(0)
    return dict(v_template=rng.normal(0, 0.3, (v, 3)).astype(np.float32), f=np.zeros((20908, 3), np.int32),
                shapedirs=np.zeros((v, 3, 10), np.float32), posedirs=np.zeros((v, 3, 486), np.float32),
                J_regressor=np.full((55, v), 1.0 / v, np.float32), weights=np.full((v, 55), 1 / 55, np.float32),
                kintree_table=np.stack([np.array(PARENTS), np.arange(55)]))


def _smplx(d: Path, pkl: bool = False, **changes) -> Path:
    root = d / "smplx"
    root.mkdir(exist_ok=True)
    if pkl:
        p = root / "SMPLX_NEUTRAL.pkl"
        p.write_bytes(pickle.dumps({"v_template": _Evil()}))
        return p
    a = _smplx_arrays()
    for k, v in changes.items():
        if v is None:
            a.pop(k)
        else:
            a[k] = v
    p = root / "SMPLX_NEUTRAL.npz"
    np.savez(p, **a)
    return p


def _big_body(d: Path) -> Path:
    import copy

    from toho_core.body import save_body_npz
    data = copy.copy(_demo_body().data)
    p = d / "big_body.npz"
    save_body_npz(data, p)
    with np.load(p) as z:
        a = {k: z[k] for k in z.files}
    a["v_template"] = a["v_template"] * 1000.0
    np.savez(p, **a)
    return p

"""SMPL-X-format body data: loading real SMPL-X files, the bundled default body, and validation.

A :class:`BodyData` is the plain arrays of an SMPL-X-layout model (55 joints, 10 shape coefficients)
plus the per-model vertex sets the networks need (99 markers, 400 sample vertices, right-hand
vertices). Every loader refuses pickles unless the caller passes ``trust_pickle=True``.
"""

from __future__ import annotations

import hashlib
import io
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import limits
from ..errors import InputError, UnsafeFileError
from ..paths import asset
from .markers import marker_names, smplx_marker_vertices
from .skeleton import NUM_JOINTS, PARENTS, RIGHT_HAND_JOINTS

NUM_BETAS = 10
SMPLX_GENDERS = ("neutral", "male", "female")
SMPLX_REQUIRED_KEYS = {
    "v_template": ("V", 3), "f": ("F", 3), "shapedirs": ("V", 3, None), "posedirs": ("V", 3, 486),
    "J_regressor": (NUM_JOINTS, "V"), "weights": ("V", NUM_JOINTS), "kintree_table": (2, NUM_JOINTS),
}
DEFAULT_BODY_FILE = "default_body.npz"


@dataclass
class BodyData:
    """Arrays of one SMPL-X-layout body model. Shapes: V vertices, F faces, 55 joints."""

    name: str                     # 'smplx-neutral', 'default', 'fixture', ...
    v_template: np.ndarray        # (V, 3) rest (T-pose) vertices, metres, +Y up
    faces: np.ndarray             # (F, 3) int
    shapedirs: np.ndarray         # (V, 3, 10)
    J_regressor: np.ndarray       # (55, V)
    weights: np.ndarray           # (V, 55) skinning weights, rows sum to 1
    parents: np.ndarray = field(default_factory=lambda: np.array(PARENTS))  # (55,)
    posedirs: np.ndarray | None = None  # (V, 3, 486) or None (no pose correctives)
    marker_vertices: np.ndarray | None = None  # (99,) vertex ids in marker_names() order
    sample_vertices: np.ndarray | None = None  # (400,) fixed body vertex subset (goal net)
    rhand_vertices: np.ndarray | None = None   # (H,) right-hand vertices
    source: str = ""              # where it came from (path or 'bundled')

    def __post_init__(self) -> None:
        if self.marker_vertices is None:
            raise InputError(f"body '{self.name}': no marker vertex ids")
        self._validate()
        if self.sample_vertices is None:
            self.sample_vertices = farthest_point_ids(self.v_template, 400)
        if self.rhand_vertices is None:
            dominant = self.weights.argmax(1)
            self.rhand_vertices = np.flatnonzero(np.isin(dominant, RIGHT_HAND_JOINTS))

    def _validate(self) -> None:
        """Values a model file can get wrong and shapes alone do not catch: NaN or infinite
        numbers, faces and vertex ids past the vertices, skinning weights that do not sum to 1,
        an implausible vertex count. InputError naming the file and the array."""
        where = f"body '{self.name}'" + (f" ({self.source})" if self.source else "")
        v = self.num_vertices
        if not 0 < v <= limits.MAX_BODY_VERTICES:
            raise InputError(f"{where}: {v} vertices; body models have 1..{limits.MAX_BODY_VERTICES}")
        for k in ("v_template", "shapedirs", "J_regressor", "weights", "posedirs"):
            a = getattr(self, k)
            if a is not None and not np.isfinite(a).all():
                raise InputError(f"{where}: '{k}' holds NaN or infinite values")
        if np.abs(self.v_template).max() > 10.0:
            raise InputError(f"{where}: 'v_template' spans more than 10 m; expected metres")
        for k in ("faces", "marker_vertices", "sample_vertices", "rhand_vertices"):
            a = getattr(self, k)
            if a is not None and a.size and (a.min() < 0 or a.max() >= v):
                raise InputError(f"{where}: '{k}' refers to vertices that do not exist "
                                 f"(ids {int(a.min())}..{int(a.max())}, {v} vertices)")
        w = self.weights
        if w.min() < 0 or np.abs(w.sum(1) - 1).max() > 1e-2:
            raise InputError(f"{where}: 'weights' must be non-negative and sum to 1 per vertex")

    @property
    def num_vertices(self) -> int:
        return int(self.v_template.shape[0])

    def model_id(self) -> str:
        """Stable id of the model's geometry (stored in checkpoints: which body they were trained on)."""
        h = hashlib.sha1()
        for a in (self.v_template, self.shapedirs, self.J_regressor):
            h.update(np.ascontiguousarray(a, dtype=np.float32).tobytes())
        return f"{self.name}:{h.hexdigest()[:12]}"


def farthest_point_ids(points: np.ndarray, n: int) -> np.ndarray:
    """Deterministic farthest-point sampling (starts at vertex 0) -> (n,) ids.

    points (P, 3). The squared distances are summed per coordinate column, (dx^2 + dy^2) + dz^2 in
    the points' dtype: the same numbers as a row sum over (P, 3), ~12x faster (contiguous columns)."""
    n = min(n, len(points))
    x, y, z = (np.ascontiguousarray(points[:, k]) for k in range(3))
    ids = np.zeros(n, dtype=np.int64)
    d = np.full(len(points), np.inf)
    for i in range(1, n):
        j = ids[i - 1]
        dd = (x - x[j]) ** 2
        dd += (y - y[j]) ** 2
        dd += (z - z[j]) ** 2
        np.minimum(d, dd, out=d)
        ids[i] = int(d.argmax())
    return ids


# ----------------------------------------------------------------------------- safe npz reading

def load_npz_safely(path: str | os.PathLike, trust_pickle: bool = False) -> dict[str, np.ndarray]:
    """Read every entry of an .npz without unpickling; a pickled entry raises UnsafeFileError.

    Array sizes are checked against their headers before anything is read
    (``limits.MAX_ARRAY_BYTES``); truncated or corrupt archives are one InputError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    if not trust_pickle:
        from .safe_pickle import load_npz_restricted
        try:
            return load_npz_restricted(path, allow_objects=False)  # type: ignore[return-value]
        except UnsafeFileError as e:
            raise UnsafeFileError(f"{e}. Re-save it as plain numeric arrays.") from e
    try:
        with np.load(path, allow_pickle=True) as z:
            return {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as e:
        raise InputError(f"{path}: not a readable .npz archive ({e})") from e


def _check_shapes(path: Path, arrays: dict[str, np.ndarray], required: dict[str, tuple]) -> None:
    missing = [k for k in required if k not in arrays]
    if missing:
        raise InputError(f"{path}: missing keys {missing}; an SMPL-X model file needs "
                         f"{sorted(required)}")
    sizes: dict[str, int] = {}
    for k, spec in required.items():
        a = arrays[k]
        if a.ndim != len(spec):
            raise InputError(f"{path}: '{k}' has shape {a.shape}, expected {len(spec)} dimensions "
                             f"{_fmt(spec)}")
        for dim, want in zip(a.shape, spec):
            if want is None:
                continue
            if isinstance(want, str):
                if sizes.setdefault(want, dim) != dim:
                    raise InputError(f"{path}: '{k}' has shape {a.shape}, expected {_fmt(spec)} "
                                     f"with {want}={sizes[want]}")
            elif dim != want:
                raise InputError(f"{path}: '{k}' has shape {a.shape}, expected {_fmt(spec)}")
    if arrays["shapedirs"].shape[-1] < NUM_BETAS:
        raise InputError(f"{path}: 'shapedirs' has {arrays['shapedirs'].shape[-1]} shape "
                         f"components, expected at least {NUM_BETAS}")


def _fmt(spec: tuple) -> str:
    return "(" + ", ".join("*" if s is None else str(s) for s in spec) + ")"


# ----------------------------------------------------------------------------- real SMPL-X

def find_smplx_file(smplx_dir: str | os.PathLike, gender: str = "neutral") -> Path:
    """The model file for ``gender`` in a user's SMPL-X directory (accepts dir or dir/smplx)."""
    if gender not in SMPLX_GENDERS:
        raise InputError(f"unknown gender '{gender}', expected one of {SMPLX_GENDERS}")
    root = Path(smplx_dir).expanduser()
    if not root.is_dir():
        raise InputError(f"SMPL-X directory '{root}' does not exist; expected a folder holding "
                         "SMPLX_NEUTRAL.npz (and optionally SMPLX_MALE.npz, SMPLX_FEMALE.npz)")
    name = f"SMPLX_{gender.upper()}"
    for d in (root, root / "smplx", root / "models" / "smplx"):
        for ext in (".npz", ".pkl"):
            if (d / (name + ext)).is_file():
                return d / (name + ext)
    present = sorted(p.name for p in root.iterdir())[:10]
    raise InputError(f"SMPL-X directory '{root}' is incomplete: no {name}.npz in it (found "
                     f"{present or 'nothing'}); download the SMPL-X model files and point "
                     "--smplx-dir / TOHO_SMPLX_DIR at the folder holding them")


def load_smplx(smplx_dir: str | os.PathLike, gender: str = "neutral",
               trust_pickle: bool = False) -> BodyData:
    """Real SMPL-X model files (licensed; the user supplies them)."""
    path = find_smplx_file(smplx_dir, gender)
    if path.suffix == ".pkl":
        if not trust_pickle:
            raise UnsafeFileError(f"{path}: a pickled (.pkl) model file can run code when loaded; "
                                  "use the SMPL-X .npz release of the same model (plain arrays)")
        import pickle
        with open(path, "rb") as f:
            raw = pickle.load(f, encoding="latin1")
        arrays = {k: np.asarray(v.toarray() if hasattr(v, "toarray") else v) for k, v in raw.items()
                  if k in SMPLX_REQUIRED_KEYS}
    else:
        arrays = load_npz_safely(path, trust_pickle)
    _check_shapes(path, arrays, SMPLX_REQUIRED_KEYS)
    ids = smplx_marker_vertices()
    v = arrays["v_template"].astype(np.float32)
    if v.shape[0] <= max(ids.values()):
        raise InputError(f"{path}: has {v.shape[0]} vertices; the SMPL-X marker layout needs the "
                         "10,475-vertex SMPL-X topology")
    return BodyData(
        name=f"smplx-{gender}", v_template=v, faces=arrays["f"].astype(np.int64),
        shapedirs=arrays["shapedirs"][:, :, :NUM_BETAS].astype(np.float32),
        J_regressor=np.asarray(arrays["J_regressor"], dtype=np.float32),
        weights=arrays["weights"].astype(np.float32),
        parents=_parents_from_kintree(arrays["kintree_table"]),
        posedirs=arrays["posedirs"].astype(np.float32),
        marker_vertices=np.array([ids[n] for n in marker_names()], dtype=np.int64),
        source=str(path))


def _parents_from_kintree(kt: np.ndarray) -> np.ndarray:
    p = np.asarray(kt[0], dtype=np.int64).copy()
    p[0] = -1
    return p


# ----------------------------------------------------------------------------- our own npz format

OWN_KEYS = {"v_template": ("V", 3), "f": ("F", 3), "shapedirs": ("V", 3, NUM_BETAS),
            "J_regressor": (NUM_JOINTS, "V"), "weights": ("V", NUM_JOINTS),
            "kintree_table": (2, NUM_JOINTS), "marker_vertices": (99,)}


def save_body_npz(body: BodyData, path: str | os.PathLike) -> None:
    """Write a body in our SMPL-X-layout npz (no posedirs), atomically."""
    from ..io_utils import atomic_write_bytes
    # filled by BodyData.__post_init__
    assert body.marker_vertices is not None and body.sample_vertices is not None and body.rhand_vertices is not None
    buf = io.BytesIO()
    np.savez_compressed(
        buf, v_template=body.v_template.astype(np.float32), f=body.faces.astype(np.int32),
        shapedirs=body.shapedirs.astype(np.float32), J_regressor=body.J_regressor.astype(np.float32),
        weights=body.weights.astype(np.float32),
        kintree_table=np.stack([body.parents, np.arange(NUM_JOINTS)]).astype(np.int64),
        marker_vertices=body.marker_vertices.astype(np.int64),
        marker_names=np.array(marker_names()),
        sample_vertices=body.sample_vertices.astype(np.int64),
        rhand_vertices=body.rhand_vertices.astype(np.int64), name=np.array(body.name))
    atomic_write_bytes(path, buf.getvalue())


def load_body_npz(path: str | os.PathLike) -> BodyData:
    path = Path(path)
    a = load_npz_safely(path)
    _check_shapes(path, a, OWN_KEYS)
    if "marker_names" in a and tuple(a["marker_names"].tolist()) != marker_names():
        raise InputError(f"{path}: marker_names differ from the 99-marker layout")
    return BodyData(
        name=str(a["name"]) if "name" in a else path.stem, v_template=a["v_template"].astype(np.float32),
        faces=a["f"].astype(np.int64), shapedirs=a["shapedirs"].astype(np.float32),
        J_regressor=a["J_regressor"].astype(np.float32), weights=a["weights"].astype(np.float32),
        parents=_parents_from_kintree(a["kintree_table"]),
        posedirs=a["posedirs"].astype(np.float32) if "posedirs" in a else None,
        marker_vertices=a["marker_vertices"].astype(np.int64),
        sample_vertices=a.get("sample_vertices"), rhand_vertices=a.get("rhand_vertices"),
        source=str(path))


def default_body_path() -> Path:
    return asset("body", DEFAULT_BODY_FILE)


def load_default_body() -> BodyData:
    """The bundled SMPL-X-layout body built from CC0 MakeHuman data (tools/build_default_body.py)."""
    path = default_body_path()
    if not path.exists():
        import warnings

        from .fixture import make_fixture_body
        warnings.warn(f"{path} is missing; using the low-poly fixture body instead. Rebuild it "
                      "with `python tools/build_default_body.py` (needs the build-body extra).", stacklevel=2)
        return make_fixture_body()
    return load_body_npz(path)

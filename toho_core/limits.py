"""The limits of every input, in one place, and the checks that enforce them (README "Limits").

Every boundary (CLI arguments, scene files, motion files, meshes, body files, weights, GRAB data)
checks what it reads against these numbers *before* any slow work, and says which file or field
is wrong and what was expected (an ``InputError``). Each limit states why it is where it is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Literal, overload

from .errors import InputError

# ---- motion
# A render needs ~70 kB a frame (measured: 2048 frames +170 MB, 8192 +550 MB on the bundled
# weights); 4096 keeps one under ~300 MB and holds the longest motion the pipeline makes
# (an 8 m approach, ~11 s) at the highest frame rate.
MAX_FRAMES = 4096
FPS_RANGE = (1.0, 240.0)          # film (24) to high-speed mocap (240); GRAB records at 120
MAX_VARIANTS = 16                 # per request (the studio's "Sample k" goes to 16)
SEED_RANGE = (0, 2 ** 63 - 1)     # numpy and torch generators take int64 seeds
# Motion files we read (AMASS clips are often minutes at 120 fps): 100k frames of SMPL-X poses
# are 130 MB of float64; exports of them are still capped at MAX_FRAMES (resample with --fps).
MAX_MOTION_FILE_FRAMES = 100_000
MOTION_FILE_FPS_RANGE = (1.0, 1000.0)  # motion files and exports of them: some mocap runs at 250+ fps

# ---- world and body
WORLD_EXTENT_M = 100.0            # |x|, |y|, |z| of any position: float32 keeps < 0.01 mm there
MAX_ANGLE_RAD = 1e4               # axis-angle components (a few turns of the studio's ring fit)
BETA_ABS_MAX = 5.0                # shape coefficients are in standard deviations; the studio's
#                                   sliders go to 3, the networks were trained within +-3
BODY_HEIGHT_RANGE_M = (1.1, 2.3)  # adult heights (the default body spans 1.17-2.23 m at +-5)
MAX_TABLE_HEIGHT_M = 1.5          # the object on it must stay within a standing reach
OBJECT_HEIGHT_RANGE_M = (-0.01, 2.0)  # object origin: the floor (1 cm slack) to an overhead reach
# The final object pose must lie within this distance (horizontal) of the initial one: the
# manipulation is one INR window (2.1 s) with the feet planted, so the hand carries the object
# at most an arm's length plus a step (the corpus' pass task reaches ~0.9 m).
FINAL_REACH_M = 1.0
MAX_APPROACH_M = 8.0              # start to object: the approach covers at most 8 m

# ---- object meshes
# Hand-sized objects (largest side, after the unit is applied): the goal net sees the object
# through a BPS of radius 0.15 m and its grasps were learnt on objects up to 0.33 m (the frying
# pan); beyond 0.6 m the hand holds a part the network never saw. 5 mm: smaller than a fingertip.
OBJECT_EXTENT_RANGE_M = (0.005, 0.6)
UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254}
# Above this many faces a mesh is decimated (vertex clustering): the SDF grid (~3-5 mm cells)
# and the BPS cannot see finer detail, and loading, the SDF build and every export scale with
# the face count. Beyond MAX_MESH_FACES a mesh is refused before it is processed.
DECIMATE_FACES = 50_000
MAX_MESH_FACES = 5_000_000
MAX_MESH_FILE_BYTES = 512 * 2 ** 20   # ~10 M faces of binary PLY/STL; read before parsing

# ---- files
MAX_JSON_BYTES = 32 * 2 ** 20     # a scene with 1000 variants and plans is ~9 MB
MAX_JSON_DEPTH = 32               # a scene file nests 8 deep (variants/plan/grasp_pose/...)
MAX_FILE_VARIANTS = 1024          # variants in one scene file
MAX_TIMING_POINTS = 256           # points of a timing curve
MAX_TEXT = 4096                   # names, paths and other strings in files
MAX_ARRAY_BYTES = 1024 * 2 ** 20  # one array in an npz or pickle (SMPL-X's posedirs: 60 MB)
MAX_CHECKPOINT_BYTES = 2 * 2 ** 30  # the bundled networks are 0.6-15 MB each
MAX_NETWORK_PARAMS = 200_000_000  # ~800 MB of float32; ours have 0.15-4 M
MAX_BODY_VERTICES = 200_000       # SMPL-X has 10,475; the default body ~14k


def _where(where: str | None, name: str) -> str:
    return f"{where}: {name}" if where else name


def _num_text(x: Any) -> str:
    return repr(x) if not isinstance(x, float) else f"{x:g}"


def check_int(value: Any, name: str, lo: int, hi: int, where: str | None = None,
              unit: str = "") -> int:
    """``value`` as an int in [lo, hi]; InputError naming ``name`` otherwise (bools are refused)."""
    u = f" {unit}" if unit else ""
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise InputError(f"{_where(where, name)} must be a whole number from {lo} to {hi}{u}, "
                             f"got {_num_text(value)}")
    if not lo <= value <= hi:
        raise InputError(f"{_where(where, name)} must be from {lo} to {hi}{u}, got {value}")
    return int(value)


def check_number(value: Any, name: str, lo: float = -math.inf, hi: float = math.inf,
                 where: str | None = None, unit: str = "") -> float:
    """``value`` as a finite float in [lo, hi]; InputError naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{_where(where, name)} must be a number, got {type(value).__name__} "
                         f"{_short_repr(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{_where(where, name)} must be a finite number (not NaN or infinite), "
                         f"got {v}")
    if not lo <= v <= hi:
        u = f" {unit}" if unit else ""
        raise InputError(f"{_where(where, name)} must be between {lo:g} and {hi:g}{u}, got {v:g}")
    return v


@overload
def check_vector(value: Any, name: str, n: Literal[2], where: str | None = None,
                 bound: float = WORLD_EXTENT_M) -> tuple[float, float]: ...
@overload
def check_vector(value: Any, name: str, n: Literal[3], where: str | None = None,
                 bound: float = WORLD_EXTENT_M) -> tuple[float, float, float]: ...
@overload
def check_vector(value: Any, name: str, n: int, where: str | None = None,
                 bound: float = WORLD_EXTENT_M) -> tuple[float, ...]: ...
def check_vector(value: Any, name: str, n: int, where: str | None = None,
                 bound: float = WORLD_EXTENT_M) -> tuple[float, ...]:
    """``n`` finite numbers, each within +-``bound``, as a tuple."""
    if isinstance(value, (str, bytes, dict)) or not isinstance(value, Sequence):
        raise InputError(f"{_where(where, name)} must be a list of {n} numbers, got "
                         f"{type(value).__name__} {_short_repr(value)}")
    if len(value) != n:
        raise InputError(f"{_where(where, name)} must have {n} numbers, got {len(value)}")
    return tuple(check_number(v, f"{name}[{i}]", -bound, bound, where) for i, v in enumerate(value))


def check_text(value: Any, name: str, where: str | None = None, empty_ok: bool = True) -> str:
    """A string of at most MAX_TEXT characters without NUL."""
    if not isinstance(value, str):
        raise InputError(f"{_where(where, name)} must be text, got {type(value).__name__} "
                         f"{_short_repr(value)}")
    if len(value) > MAX_TEXT or "\x00" in value:
        raise InputError(f"{_where(where, name)} must be text of at most {MAX_TEXT} characters "
                         "without NUL")
    if not empty_ok and not value.strip():
        raise InputError(f"{_where(where, name)} must not be empty")
    return value


def check_frames(n: Any, name: str = "frames", where: str | None = None) -> int:
    return check_int(n, name, 2, MAX_FRAMES, where, "frames")


def check_fps(f: Any, name: str = "fps", where: str | None = None) -> float:
    return check_number(f, name, FPS_RANGE[0], FPS_RANGE[1], where, "frames per second")


def check_seed(s: Any, name: str = "seed", where: str | None = None) -> int:
    return check_int(s, name, SEED_RANGE[0], SEED_RANGE[1], where)


def check_betas(betas: Any, where: str | None = None, name: str = "betas") -> tuple[float, ...]:
    """Ten shape coefficients, each within +-BETA_ABS_MAX standard deviations."""
    return tuple(check_number(b, f"{name}[{i}]", -BETA_ABS_MAX, BETA_ABS_MAX, where, "std")
                 for i, b in enumerate(check_vector(betas, name, 10, where, math.inf)))


def check_body_height(height_m: float, where: str | None = None) -> None:
    lo, hi = BODY_HEIGHT_RANGE_M
    if not (math.isfinite(height_m) and lo <= height_m <= hi):
        raise InputError(f"{_where(where, 'body height')} is {height_m:.2f} m at these shape "
                         f"coefficients; expected {lo}-{hi} m (an adult): use smaller betas")


def check_reach(initial: Sequence[float], final: Sequence[float], where: str | None = None) -> None:
    """A final object pose the hand can carry the object to from its initial position."""
    lo, hi = OBJECT_HEIGHT_RANGE_M
    x, y, z = (float(v) for v in final[:3])
    d = math.hypot(x - float(initial[0]), z - float(initial[2]))
    if not lo <= y <= hi or d > FINAL_REACH_M:
        raise InputError(
            f"{_where(where, 'final object pose')} ({x:g}, {y:g}, {z:g}) is out of reach: the "
            f"reachable range is from the floor (y >= 0) to {hi:g} m high and within "
            f"{FINAL_REACH_M:g} m (horizontally) of the initial object position "
            f"({float(initial[0]):.3g}, {float(initial[1]):.3g}, {float(initial[2]):.3g}); "
            f"it is {d:.2f} m away at height {y:g} m")


def _short_repr(x: Any, n: int = 40) -> str:
    r = repr(x)
    return r if len(r) <= n else r[:n] + "..."


# walking pace: a multiple of the gait-bank walker's own speed (people walk 0.8-1.8 m/s; the corpus
# walkers 0.8-1.15 m/s, so 0.6-1.5 keeps the chained windows' steps within what the INR has seen
# scaled by at most +-50 %)
PACE_RANGE = (0.6, 1.5)

# the goal net's latent temperature (z ~ N(0, T^2)): 0 is the mean grasp (every variant grasps
# alike), 1 the training prior (GOAL samples z ~ N(0, I)); past 2 the decoder sees latents it never
# saw in training. GRASP_TEMPERATURE is the default: on 11 scenes of the quality grid (4 variants
# each) it gives a median grasp APD of 6 cm between variants (0.1 cm at T = 0); without redraws 6 of
# those 44 takes lost the object, and the redraw step (pipeline.plan_variants) replaces the ~1 in 15
# grasps the refinement cannot bring into contact (docs/benchmarks.md, "Grasp variety"). Since the
# scene frame faces the table edge (docs/reach.md) the sampler's final poses of a scene are closer
# together, and the default is 0.75: on the whole grid (198 takes, 3 variants a scene) whole-motion
# APD median 0.071 -> 0.078 m, scenes >= 0.1 m 24 -> 35 %, grasp APD 3.2 -> 4.0 cm, with the same
# task checks, table contact and pops (docs/reach.md, "Variety").
TEMPERATURE_RANGE = (0.0, 2.0)
GRASP_TEMPERATURE = 0.75

"""Walking key poses mined from the training corpus, for chaining INR windows along a path.

The INR inbetweens one training window (64 frames, 2.1 s). An approach longer than that used to be
one window stretched over up to 8 s: the network's steps slowed and grew, and foot planting had to
replace the walk. Chained windows keep every window at its trained length; what the chain needs at
each join is a pose a walking person has there. Those come from the corpus the networks learned
from, as motion matching takes poses from a motion database (Clavet, "Motion Matching and the Road
to Next-Gen Animation", GDC 2016): per sequence,

- ``start``: its first frame, standing (the start pose a chain begins from: the INR learned to set
  off from these, not from a hand-made one);
- ``first``: the pose one window after the start (the end of the corpus's own first window: the
  gait initiation is inside it), with the distance the pelvis walked and its gait phase;
- ``cruise``: poses of steady walking with their gait phase;
- ``last``: the pose one window before the grasp (the start of the corpus's own approach window:
  the last steps, the stop and the reach follow), with the distance still to walk.

Poses are stored with the root's yaw taken relative to the walking direction, so a pose can be
placed on any path heading. Gait phase (data/gait_phase.py): 0 at the frame the left ankle is
furthest ahead of the right along the walk (left heel strike), 0.5 at the opposite extreme.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..body.skeleton import JOINT_INDEX as J
from ..data.gait_phase import phase_track
from ..errors import InputError
from ..geometry.rotations import matrix_to_rot6d, rot6d_to_matrix, rotation_about_y

Array = np.ndarray
FORMAT = "toho-gait-bank-1"
WINDOW = 64                   # frames of one INR training window (data.grab.WINDOW)
CRUISE_FRACTION = 0.85        # steady walking: pelvis speed >= this x the sequence's top speed
MAX_CRUISE = 32               # cruise poses kept per sequence (every other frame: about one stride)


@dataclass
class GaitBank:
    """Key poses of S corpus sequences. Per sequence s: height (S,) m, speed (S,) m/s of steady
    walking, stride (S,) strides per second; start_pose (S, 55, 6) its standing first frame (root
    yaw relative to its facing), start_pelvis_y (S,) m; first_pose (S, 55, 6), first_dist (S,) m, first_phase
    (S,), first_pelvis_y (S,) m; last_* the same one window before the grasp (dist: still to walk);
    cruise_pose (S, C, 55, 6), cruise_phase (S, C), cruise_pelvis_y (S, C), cruise_n (S,) valid;
    turn (S,) rad the turn on the spot before the walk (+ = left: facing as the pelvis starts to move
    minus facing at the start; ~0 for walkers that step straight off; zeros in banks mined before it)."""

    height: Array
    speed: Array
    stride: Array
    start_pose: Array
    start_pelvis_y: Array
    first_pose: Array
    first_dist: Array
    first_phase: Array
    first_pelvis_y: Array
    last_pose: Array
    last_dist: Array
    last_phase: Array
    last_pelvis_y: Array
    cruise_pose: Array
    cruise_phase: Array
    cruise_pelvis_y: Array
    cruise_n: Array
    turn: Array | None = None

    def __post_init__(self) -> None:
        if self.turn is None:
            self.turn = np.zeros(len(self.height), np.float32)

    def __len__(self) -> int:
        return int(self.height.shape[0])

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike) -> None:
        import io

        from ..io_utils import atomic_write_bytes
        buf = io.BytesIO()
        np.savez_compressed(buf, format=np.array(FORMAT), **{k: getattr(self, k) for k in self.__dataclass_fields__})
        atomic_write_bytes(Path(path), buf.getvalue())

    @classmethod
    def load(cls, path: str | os.PathLike) -> GaitBank:
        path = Path(path)
        if not path.is_file():
            raise InputError(f"gait bank '{path}' does not exist; build it with "
                             "`toho data gait-bank CORPUS --out FILE`")
        with np.load(path, allow_pickle=False) as z:
            fmt = str(z["format"]) if "format" in z.files else "?"
            if fmt != FORMAT:
                raise InputError(f"gait bank '{path}' has format '{fmt}', expected '{FORMAT}'")
            optional = ("turn",)
            missing = [k for k in cls.__dataclass_fields__ if k not in z.files and k not in optional]
            if missing:
                raise InputError(f"gait bank '{path}' lacks {', '.join(missing)}")
            return cls(**{k: np.asarray(z[k]) for k in cls.__dataclass_fields__ if k in z.files})


# ---------------------------------------------------------------------- mining the corpus
def _walk_frame(rot: Array, vel: Array) -> Array:
    """Yaw (T,) of the walking direction (pelvis velocity, floor) where it moves, else its facing."""
    face = np.arctan2(rot[:, 0, 2], rot[:, 2, 2])
    mv = np.linalg.norm(vel, axis=-1) > 0.3
    yaw = np.where(mv, np.arctan2(vel[:, 0], vel[:, 1]), face)
    return yaw


def turn_root(pose6: Array | torch.Tensor, yaw: float) -> torch.Tensor:
    """(55, 6) pose with its root turned by ``yaw`` about +Y (computed in float64, float32 out):
    the bank stores poses turned by minus their walking direction, the chain turns them back
    onto its path."""
    out = torch.as_tensor(pose6, dtype=torch.float32).clone()
    r = rotation_about_y(torch.tensor(float(yaw), dtype=torch.float64))
    out[0] = matrix_to_rot6d(r @ rot6d_to_matrix(out[0].double())).float()
    return out


def _canonical(pose6: Array, yaw: float) -> Array:
    """(55, 6) float32 pose with the root's yaw taken relative to ``yaw`` (the walking direction)."""
    return turn_root(pose6, -yaw).numpy()


def mine_sequence(seq, body) -> dict | None:
    """One corpus Sequence -> its bank entries (None when its walk is too short to have them)."""
    T, g = seq.n_frames, int(seq.grasp_frame)
    if g - WINDOW + 1 < WINDOW - 1 or T < WINDOW:
        return None
    b = torch.as_tensor(seq.betas, dtype=torch.float32)[None]
    pose = torch.as_tensor(seq.pose, dtype=torch.float32)
    with torch.no_grad():
        j = body.joints(b.expand(T, -1), pose, torch.as_tensor(seq.transl, dtype=torch.float32)).double().numpy()
        height = float(body.height(b)[0])
    rot = rot6d_to_matrix(torch.as_tensor(seq.pose[:, 0], dtype=torch.float64)).numpy()
    pel = j[:, J["pelvis"], [0, 2]]
    from scipy.ndimage import gaussian_filter1d
    vel = gaussian_filter1d(np.gradient(pel, axis=0) * seq.fps, 2.0, axis=0)
    speed = np.linalg.norm(vel, axis=-1)
    yaw = _walk_frame(rot, vel)
    fwd = np.stack([np.sin(yaw), np.cos(yaw)], -1)
    sep = ((j[:, J["left_ankle"], [0, 2]] - j[:, J["right_ankle"], [0, 2]]) * fwd).sum(-1)
    ph = phase_track(sep[:g])
    walk = np.arange(g)
    top = float(speed[:g].max())
    cruise = walk[(speed[:g] >= CRUISE_FRACTION * top) & np.isfinite(ph)]
    i_first, i_last = WINDOW - 1, g - (WINDOW - 1)
    if len(cruise) < 8 or not (np.isfinite(ph[i_first]) and np.isfinite(ph[i_last])):
        return None
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pel, axis=0), axis=1))])
    # stride frequency: half a stride between consecutive phase-0 / phase-0.5 frames of the cruise
    jumps = np.flatnonzero(np.abs(np.diff(ph[cruise])) > 0.25)       # the phase wraps at strikes
    ev = np.flatnonzero(np.isin(np.round(ph[:g] * 2, 6), (0.0, 1.0)))
    ev = ev[np.isin(ev, cruise)] if len(jumps) else ev
    stride = 0.5 * seq.fps / float(np.median(np.diff(ev))) if len(ev) > 2 else 0.9
    keep = cruise[::2][:MAX_CRUISE]
    pel_y = j[:, J["pelvis"], 1]             # pelvis height above the floor (y = 0)
    face0 = float(np.arctan2(rot[0, 0, 2], rot[0, 2, 2]))
    moving = np.flatnonzero(speed[:g] > 0.3)
    m0 = int(moving[0]) if len(moving) else 0
    turn = float((np.arctan2(rot[m0, 0, 2], rot[m0, 2, 2]) - face0 + np.pi) % (2 * np.pi) - np.pi)
    return {"height": height, "speed": float(np.median(speed[cruise])), "stride": abs(stride),
            "start_pose": _canonical(seq.pose[0], face0), "start_pelvis_y": float(pel_y[0]),
            "first_pose": _canonical(seq.pose[i_first], yaw[i_first]), "first_dist": float(arc[i_first]),
            "first_phase": float(ph[i_first]), "first_pelvis_y": float(pel_y[i_first]),
            "last_pose": _canonical(seq.pose[i_last], yaw[i_last]), "last_dist": float(arc[g] - arc[i_last]),
            "last_phase": float(ph[i_last]), "last_pelvis_y": float(pel_y[i_last]),
            "cruise_pose": np.stack([_canonical(seq.pose[i], yaw[i]) for i in keep]),
            "cruise_phase": ph[keep].astype(np.float32), "cruise_pelvis_y": pel_y[keep].astype(np.float32),
            "turn": turn}


def build_gait_bank(folder: str | os.PathLike, body, limit: int | None = None,
                    progress: bool = False) -> GaitBank:
    """Mine the corpus (GRAB layout) under ``folder`` -> a GaitBank (sequences in file order)."""
    from ..data.grab import grab_files, load_grab_sequence
    files = grab_files(folder)
    if not files:
        raise InputError(f"'{folder}' holds no corpus sequences (GRAB-layout .npz files)")
    rows: list[dict] = []
    for n, f in enumerate(files):
        if limit is not None and len(rows) >= limit:
            break
        row = mine_sequence(load_grab_sequence(f, body, with_mesh=False), body)
        if row is not None:
            rows.append(row)
        if progress and n % 20 == 0:
            print(f"[{n + 1}/{len(files)}] {len(rows)} sequences mined", flush=True)
    if not rows:
        raise InputError(f"no sequence under '{folder}' walks long enough for the gait bank")
    c = max(len(r["cruise_phase"]) for r in rows)
    cruise_pose = np.zeros((len(rows), c, 55, 6), np.float32)
    cruise_phase = np.zeros((len(rows), c), np.float32)
    cruise_y = np.zeros((len(rows), c), np.float32)
    for i, r in enumerate(rows):
        n = len(r["cruise_phase"])
        cruise_pose[i, :n], cruise_phase[i, :n], cruise_y[i, :n] = r["cruise_pose"], r["cruise_phase"], \
            r["cruise_pelvis_y"]
    col = lambda k, dt=np.float32: np.array([r[k] for r in rows], dt)
    return GaitBank(col("height"), col("speed"), col("stride"), col("start_pose"), col("start_pelvis_y"),
                    col("first_pose"), col("first_dist"),
                    col("first_phase"), col("first_pelvis_y"), col("last_pose"), col("last_dist"),
                    col("last_phase"), col("last_pelvis_y"), cruise_pose, cruise_phase, cruise_y,
                    np.array([len(r["cruise_phase"]) for r in rows], np.int32), col("turn"))

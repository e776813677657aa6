"""The approach as a chain of INR windows along the walking path (issue #14).

Every window keeps the length the INR was trained on (``WINDOW_S``), so the network's own steps
keep their trained cadence and length instead of being stretched over a long walk. The joins are
walking poses from the gait bank (gait_bank.py), placed on the path (floor_path.py):

    start pose --W--> first key (gait initiated) --...cruise keys...--> last key --W--> grasp keyframe

- the first key is where a corpus person is one window after starting (distance and gait phase);
- cruise keys follow at the walking speed and stride frequency of that same person (one style per
  variant), their gait phase advancing with time, so each window starts and ends in step;
- the last key is a corpus pose one window before its grasp; among the bank's, the one whose gait
  phase the walk reaches (within +-12 % of the speed) is chosen, so the stop is in step too.

Short approaches (the walk shorter than the first and last windows need) stay one window. Every
choice is drawn from the variant's seed: two variants walk with different people's gaits.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import torch

from ..geometry.rotations import matrix_to_rot6d, rot6d_to_matrix
from .floor_path import FloorPath
from .gait_bank import GaitBank, turn_root

Tensor = torch.Tensor
SHORT_FIRST = 0.35          # a walk of less than this x the first key's distance before the last key: one window
MERGE_BELOW = 0.7           # a middle shorter than this many windows joins the first window
SPEED_SLACK = 0.12          # the middle of the walk may go this much faster or slower to stay in step
SHORT_WALK_SPEED = 1.1      # m/s: sizes a one-window approach for a walker at the bank's median speed
SHORT_EXTRA_S = 1.0         # s added to a one-window approach for the reach
# the settle (a chosen start pose into the walker's stand, in place): its length grows with the
# largest joint turn between the two poses, SETTLE_S[0] + SETTLE_S_PER_RAD x angle, within SETTLE_S
SETTLE_S = (0.8, 2.0)
SETTLE_S_PER_RAD = 0.6
TURN_MATCH_RAD = 0.5        # a walker's turn on the spot within this of the path's is a match
# a start facing more than this off the path settles onto the path's heading in place before the
# walk (a turn on the spot: the INR's own turn-and-go pops and hurries, plan_chain)
PIVOT_SETTLE_RAD = np.deg2rad(45.0)


@dataclass
class ApproachChain:
    """Joins (K+1) of K windows: poses (K+1, 55, 6), root translations (K+1, 3), window durations
    (K,) s. Join 0 is the start, join K the grasp keyframe."""

    poses: Tensor
    transl: Tensor
    durations: list[float]
    info: dict = field(default_factory=dict)
    phase: Tensor | None = None     # (K, 2) each window's gait clock [phi0, cycles] (gait_phase.py)

    @property
    def duration_s(self) -> float:
        return float(sum(self.durations))

    def bounds(self) -> Tensor:
        """(K+1,) the windows' boundaries in the approach's own tau (0 .. 1)."""
        c = np.concatenate([[0.0], np.cumsum(self.durations)])
        return torch.tensor(c / c[-1], dtype=torch.float64)


def _circ(a: np.ndarray | float) -> np.ndarray:
    """Circular distance of phases (in cycles) to 0."""
    a = np.asarray(a) % 1.0
    return np.minimum(a, 1.0 - a)


def plan_chain(bank: GaitBank | None, path: FloorPath, start_pose: Tensor | None, start_transl: Tensor,
               grasp_pose: Tensor, grasp_transl: Tensor, j0: Tensor, height: float,
               window_s: float, rng: np.random.Generator, pace: float = 1.0,
               settle: tuple[Tensor, Tensor] | None = None) -> ApproachChain:
    """:func:`_plan_chain`; with ``settle`` (a chosen start pose (55, 6) and root translation (3,),
    issue #18) and a gait bank, the chain is planned from the walker's own standing pose and a
    settle is put before it: window 0 goes in place from the chosen pose into that stand, each
    joint turning along its shortest arc on an ease-in-out (:func:`settle_query`, not the INR).
    The INR learned to set off only from the corpus's standing poses: from any other pose its first
    steps jerk (a 0.8-1.2 m/s pelvis start in one frame), and an INR window in place between two
    standing poses lunges and swings its arms; the settle is what a person does, then walks.
    A start facing more than PIVOT_SETTLE_RAD off the path gets the same settle: in place onto the
    path's heading, then the walk (from the walker's stand when no pose was chosen). That holds
    even where the bank has a walker who turned as much before stepping off: on the quality grid
    the INR's own turn-and-go (the retrained corpus's turners) gave more pops, faster swing feet
    and wrists than the settle (pop-free takes 77 % -> 84 %, swing foot <= 6 m/s 92 % -> 100 %
    with the settle); smaller turns are left to a walker who turned about as much (:func:`_walker`)."""
    if bank is None or len(bank) == 0:
        return _plan_chain(bank, path, start_pose, start_transl, grasp_pose, grasp_transl, j0, height,
                           window_s, rng, pace)
    pivot = float(path.pivot)
    turn_first = abs(pivot) > PIVOT_SETTLE_RAD         # no INR window is asked to turn this far
    if settle is None and not turn_first:
        return _plan_chain(bank, path, start_pose, start_transl, grasp_pose, grasp_transl, j0, height,
                           window_s, rng, pace)
    if turn_first:
        # a turn of more than 45 deg: the walk starts facing the path, and a settle in place turns
        # the body onto it first (from the chosen pose, or from the walker's stand facing away); the
        # INR's first window twists and hurries through such a turn
        path = replace(path, pivot=0.0)
    c = _plan_chain(bank, path, None, start_transl, grasp_pose, grasp_transl, j0, height, window_s,
                    rng, pace)
    if settle is None:
        settle = (turn_root(c.poses[0], -pivot), c.transl[0].clone())
    phase = None if c.phase is None else torch.cat([torch.zeros(1, 2), c.phase])   # cycles 0: no clock
    settle_s = settle_duration(settle[0], c.poses[0])
    info = {**c.info, "settle_s": round(settle_s, 3), "windows": len(c.durations) + 1,
            "settle_windows": [0]}
    return ApproachChain(torch.cat([settle[0][None].float(), c.poses]),
                         torch.cat([settle[1][None].float(), c.transl]),
                         [settle_s, *c.durations], info, phase)


def settle_duration(a: Tensor, b: Tensor) -> float:
    """Seconds of a settle between poses ``a`` and ``b`` (55, 6): SETTLE_S[0] + SETTLE_S_PER_RAD x
    the largest joint turn between them, within SETTLE_S."""
    r = rot6d_to_matrix(a.double()).transpose(-1, -2) @ rot6d_to_matrix(b.double())
    turn = float(torch.arccos(((r.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1)).max())
    return float(np.clip(SETTLE_S[0] + SETTLE_S_PER_RAD * turn, *SETTLE_S))


def append_settle(chain: ApproachChain, pose: Tensor, transl: Tensor) -> ApproachChain:
    """``chain`` with a settle window after its last join, in place into ``pose`` (55, 6) at
    ``transl`` (3,) (a walk that arrives in the walker's way, then takes up a chosen pose)."""
    k = len(chain.durations)
    settle_s = settle_duration(chain.poses[-1], pose)
    info = {**chain.info, "windows": k + 1, "arrive_settle_s": round(settle_s, 3),
            "settle_windows": [*chain.info.get("settle_windows", []), k]}
    phase = None if chain.phase is None else torch.cat([chain.phase, torch.zeros(1, 2)])
    return ApproachChain(torch.cat([chain.poses, pose[None].float()]),
                         torch.cat([chain.transl, transl[None].float()]),
                         [*chain.durations, settle_s], info, phase)


def _walker(bank: GaitBank, pivot: float, rng: np.random.Generator) -> int:
    """A corpus walker whose start turns on the spot about as much as this path's does (within
    TURN_MATCH_RAD, else the nearest): its first window turns and steps off as this one must."""
    off = np.abs((np.asarray(bank.turn, float) - pivot + np.pi) % (2 * np.pi) - np.pi)   # (S,) rad
    near = np.flatnonzero(off <= max(TURN_MATCH_RAD, float(off.min()) + 1e-6))
    return int(near[rng.integers(len(near))])


def _plan_chain(bank: GaitBank | None, path: FloorPath, start_pose: Tensor | None, start_transl: Tensor,
                grasp_pose: Tensor, grasp_transl: Tensor, j0: Tensor, height: float,
                window_s: float, rng: np.random.Generator, pace: float = 1.0) -> ApproachChain:
    """The approach's windows from the start (pose (55, 6), transl (3,)) to the grasp keyframe
    along ``path``. j0: (3,) the body's rest pelvis; height: its standing height (m). start_pose
    None: the walker's own standing pose from the bank (at start_transl's floor position).
    pace: walking speed x the walker's own. People walk faster with longer *and* quicker steps,
    each about with the square root of the speed (Grieve & Gear 1966; Winter: speed = step length
    x cadence), so the distances between keys scale with ``pace`` and the gait phase advances
    ``sqrt(pace)`` faster, while every window keeps its trained length."""
    W = float(window_s)
    length = path.length
    if bank is None or len(bank) == 0:
        if start_pose is None:
            raise ValueError("plan_chain: a start pose is needed without a gait bank")
        return ApproachChain(torch.stack([start_pose, grasp_pose]), torch.stack([start_transl, grasp_transl]),
                             [max(W, length / SHORT_WALK_SPEED + SHORT_EXTRA_S)],
                             {"windows": 1, "reason": "no gait bank"})
    # the walker: one corpus person (style, speed, cadence), scaled to this body's height; the
    # chain starts from that person's standing pose (facing the start heading, at the start)
    i = _walker(bank, float(path.pivot), rng)
    r_i = height / float(bank.height[i])
    if start_pose is None:
        heading = float(path.yaw[0] - path.pivot)
        start_pose = turn_root(bank.start_pose[i], heading)
        start_transl = start_transl.clone()
        start_transl[1] = float(bank.start_pelvis_y[i]) * r_i - float(j0[1])
    # a short walk is one window, as long as this walker takes for it (walkers differ in speed, so
    # variants of a scene do too; people walk a short way slower than they cruise)
    walker_speed = float(bank.speed[i]) * r_i * pace * SHORT_WALK_SPEED / float(np.median(bank.speed))
    one_s = max(W, length / walker_speed + SHORT_EXTRA_S)
    one = ApproachChain(torch.stack([start_pose, grasp_pose]), torch.stack([start_transl, grasp_transl]),
                        [one_s], {"windows": 1, "reason": "short", "walker": i},
                        torch.tensor([[0.0, float(bank.stride[i]) * max(one_s - 1.2, 0.0)]]))
    d_first = float(bank.first_dist[i]) * r_i * pace
    speed = float(bank.speed[i]) * r_i * pace
    stride = float(bank.stride[i]) * float(np.sqrt(pace))
    r_all = height / bank.height.astype(float)
    d_last = bank.last_dist.astype(float) * r_all * pace                    # (S,)
    if length < SHORT_FIRST * d_first + float(np.median(d_last)):
        return one
    middle = length - d_first - d_last                                      # (S,) metres between keys
    keys: list[tuple[float, np.ndarray, float]] = []    # (distance along the path, pose, pelvis y)
    y_scale = r_i
    if np.median(middle) < 0.5 * speed * W:
        # two windows: start -> last key -> grasp; the first stretched a little to reach the key,
        # whose gait phase is (near) where this walker's own steps are by then: a key out of step
        # makes the INR catch up half a step (a lunge)
        ok = np.flatnonzero(length - d_last > SHORT_FIRST * d_first)
        if len(ok):
            span = np.clip(W * (length - d_last[ok]) / d_first, 0.75 * W, 1.4 * W)
            phase_own = float(bank.first_phase[i]) + stride * (span - W)
            # out of step (cycles, <= 0.5) and stretched (a window of its trained length is best)
            cost = _circ(bank.last_phase[ok].astype(float) - phase_own) + 0.5 * np.abs(span / W - 1)
            in_step = ok[np.argsort(cost, kind="stable")[: min(5, len(ok))]]
            j = int(in_step[rng.integers(len(in_step))])
        else:
            j = int(np.argmin(d_last))
        first_s = float(np.clip(W * (length - d_last[j]) / d_first, 0.75 * W, 1.4 * W))
        keys.append((length - d_last[j], bank.last_pose[j], float(bank.last_pelvis_y[j]) * r_all[j]))
        durations = [first_s, W]
        phases = [float(bank.last_phase[j])]
        info: dict = {"windows": 2, "walker": i, "last": j, "speed_ms": round(speed, 3)}
    else:
        # first key, cruise keys in step, last key whose phase the walk reaches
        phi0 = float(bank.first_phase[i])
        best = []
        for j in range(len(bank)):
            if middle[j] <= 0.25 * speed * W:
                continue
            t_nom = middle[j] / speed
            lo, hi = t_nom / (1 + SPEED_SLACK), t_nom / (1 - SPEED_SLACK)
            # times at which the phase reaches last_phase[j]: (last - phi0 + m) / stride
            m = np.arange(np.floor(lo * stride) - 1, np.ceil(hi * stride) + 2)
            t = (float(bank.last_phase[j]) - phi0 + m) / stride
            t = t[(t >= lo) & (t <= hi)]
            if len(t):
                tj = float(t[np.argmin(np.abs(t - t_nom))])
                best.append((abs(tj - t_nom) / t_nom, j, tj))
        if not best:
            return one
        best.sort()
        pick = best[: min(5, len(best))]
        _, j, t_mid = pick[int(rng.integers(len(pick)))]
        if t_mid < MERGE_BELOW * W:
            # too little between the keys for a window of its own: the first window walks on to
            # the last key (1.0-1.7 W; the corpus's first windows cover their d_first in W)
            keys.append((length - d_last[j], bank.last_pose[j], float(bank.last_pelvis_y[j]) * r_all[j]))
            info = {"windows": 2, "walker": i, "last": j, "speed_ms": round(speed, 3)}
            return _chain(path, start_pose, start_transl, grasp_pose, grasp_transl, j0, keys,
                          [W + t_mid, W], info, [float(bank.last_phase[j])], stride)
        n_mid = max(1, int(round(t_mid / W)))
        keys.append((d_first, bank.first_pose[i], float(bank.first_pelvis_y[i]) * y_scale))
        phases = [phi0]
        n_c = int(bank.cruise_n[i])
        for k in range(1, n_mid):
            phase = (phi0 + k * t_mid / n_mid * stride) % 1.0
            c = int(np.argmin(_circ(bank.cruise_phase[i, :n_c] - phase)))
            keys.append((d_first + k * middle[j] / n_mid, bank.cruise_pose[i, c],
                         float(bank.cruise_pelvis_y[i, c]) * y_scale))
            phases.append(phase)
        keys.append((length - d_last[j], bank.last_pose[j], float(bank.last_pelvis_y[j]) * r_all[j]))
        phases.append(float(bank.last_phase[j]))
        durations = [W] + [t_mid / n_mid] * n_mid + [W]
        info = {"windows": len(durations), "walker": i, "last": j, "speed_ms": round(speed, 3),
                "middle_speed_ms": round(float(middle[j]) / t_mid, 3)}
    return _chain(path, start_pose, start_transl, grasp_pose, grasp_transl, j0, keys, durations, info,
                  phases, stride)


def _chain(path: FloorPath, start_pose: Tensor, start_transl: Tensor, grasp_pose: Tensor,
           grasp_transl: Tensor, j0: Tensor, keys: list, durations: list[float], info: dict,
           phases: list[float], stride: float) -> ApproachChain:
    """The chain through ``keys`` (distance along the path, canonical pose, pelvis height), each
    with its gait phase; window w's clock starts at its first key's phase and runs at ``stride``
    cycles per second (the first window's is the same line, traced back from the first key)."""
    poses, transl = [start_pose], [start_transl]
    for s, pose, pel_y in keys:
        p, yaw = path.at(s)
        poses.append(turn_root(pose, float(yaw)))
        transl.append(torch.tensor([p[0], pel_y, p[1]], dtype=torch.float32) - j0.float())
    poses.append(grasp_pose)
    transl.append(grasp_transl)
    info["path_m"] = round(path.length, 3)
    cyc = [stride * float(d) for d in durations]
    phi0 = [(phases[0] - cyc[0]) % 1.0, *phases]
    clock = torch.tensor([[p, c] for p, c in zip(phi0, cyc)], dtype=torch.float32)
    return ApproachChain(torch.stack(poses), torch.stack(transl), [float(d) for d in durations], info, clock)


SETTLE_KEY = "settle_windows"    # InrWeights.meta: windows that are settles (no INR; settle_query)


def mark_settle(weights, chain: ApproachChain):
    """``weights`` (the chain's K windows) with its settle windows marked, if the chain has any."""
    if chain.info.get("settle_windows"):
        weights.meta[SETTLE_KEY] = tuple(chain.info["settle_windows"])
    return weights


def settle_query(theta_1: Tensor, theta_T: Tensor, t_1: Tensor, dt: Tensor, tau: Tensor
                 ) -> tuple[Tensor, Tensor]:
    """A settle window at its taus (N,): every joint along its shortest arc (quaternion slerp) and
    the root on a line, both on smoothstep (at rest at both ends) -> (N, 55, 6), (N, 3)."""
    from ..geometry.rotations import matrix_to_quaternion, quaternion_to_matrix, slerp_quaternion
    s = (tau * tau * (3 - 2 * tau)).to(torch.float64)                           # (N,)
    q0 = matrix_to_quaternion(rot6d_to_matrix(theta_1.double()))                # (55, 4)
    q1 = matrix_to_quaternion(rot6d_to_matrix(theta_T.double()))
    q = slerp_quaternion(q0[None].expand(len(s), -1, -1), q1[None].expand(len(s), -1, -1),
                         s[:, None].expand(-1, q0.shape[0]))
    pose = matrix_to_rot6d(quaternion_to_matrix(q))
    transl = t_1.double()[None] + s[:, None] * dt.double()[None]
    return pose.to(tau.dtype), transl.to(tau.dtype)


JOIN_BLEND = 0.15      # each side of a join between windows, this share of the shorter window is eased
JOIN_EPS = 5e-3        # local tau step of the one-sided velocities at a join


def query_chain(inbetweener, weights, bounds: Tensor | None, tau: Tensor) -> tuple[Tensor, Tensor]:
    """A chained segment at its own taus (N,) -> pose (N, 55, 6), transl (N, 3): each tau goes to
    its window (weights batch K, bounds (K+1,)), at the window's own tau. Without bounds, one window.
    A window marked as a settle (``weights.meta``, :func:`mark_settle`) is :func:`settle_query`.

    Two windows meet at their key in position but not in velocity (each INR window only knows its
    own two keys): the step at a join jerks the body (a pop). Each join is eased: both sides get
    ``-dv/2 * g(s)`` with ``s`` the distance to the join, ``g(s) = s (1 - s/h)^2`` (``g(0) = 0``,
    ``g'(0) = 1``, nothing left at ``h``), so the key is kept and the velocity at the join is the
    mean of the two windows' (the idea of inertialization in game animation, Bollo 2016)."""
    if bounds is None:
        out = inbetweener.query(weights, tau)
        return out.pose[0], out.transl[0]
    settles = getattr(weights, "meta", {}).get(SETTLE_KEY, ())
    k = len(bounds) - 1
    b = bounds.to(tau.dtype)

    def window(w: int, local: Tensor) -> tuple[Tensor, Tensor]:
        if w in settles:
            return settle_query(weights.theta_1[w], weights.theta_T[w], weights.t_1[w], weights.dt[w], local)
        out = inbetweener.query(weights.select([w]), local)
        return out.pose[0].to(tau.dtype), out.transl[0].to(tau.dtype)

    idx = torch.bucketize(tau, b[1:-1].contiguous(), right=True).clamp(0, k - 1)   # (N,) window of each tau
    pose = torch.empty(tau.shape[0], 55, 6, dtype=tau.dtype)
    transl = torch.empty(tau.shape[0], 3, dtype=tau.dtype)
    for w in range(k):
        m = idx == w
        if bool(m.any()):
            pose[m], transl[m] = window(w, ((tau[m] - b[w]) / (b[w + 1] - b[w])).clamp(0, 1))
    ends = torch.tensor([1.0 - JOIN_EPS, 1.0], dtype=tau.dtype)
    starts = torch.tensor([0.0, JOIN_EPS], dtype=tau.dtype)
    for w in range(k - 1):                    # the join between window w and w + 1, at b[w + 1]
        len_l, len_r = float(b[w + 1] - b[w]), float(b[w + 2] - b[w + 1])
        h = JOIN_BLEND * min(len_l, len_r)
        near = (tau - b[w + 1]).abs() < h
        if h <= 0 or not bool(near.any()):
            continue
        (pl, tl), (pr, tr) = window(w, ends), window(w + 1, starts)
        dv_pose = (pr[1] - pr[0]) / (JOIN_EPS * len_r) - (pl[1] - pl[0]) / (JOIN_EPS * len_l)   # per global tau
        dv_tr = (tr[1] - tr[0]) / (JOIN_EPS * len_r) - (tl[1] - tl[0]) / (JOIN_EPS * len_l)
        s_ = (tau[near] - b[w + 1]).abs()
        g = s_ * (1 - s_ / h) ** 2                                                 # (M,)
        pose[near] = pose[near] - 0.5 * g[:, None, None] * dv_pose[None]
        transl[near] = transl[near] - 0.5 * g[:, None] * dv_tr[None]
    return pose, transl

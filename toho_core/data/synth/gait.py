"""Procedural walking with planted feet: a root path, footsteps on it, and swing arcs between them.

The feet are the source of truth: each footstep is a fixed ankle target (x, ankle height, z) and
yaw held exactly during stance, so a stance foot cannot slide; the leg IK (in motion.py) reaches
it because the pelvis height is capped to what the legs can reach. A swing lifts the foot first and
moves it horizontally only once it is clear of the floor (no low, fast heel: the skating metric).

Gait facts used here (healthy adults):
- speed, step length and cadence: a self-selected 1.2-1.4 m/s with steps of 0.41-0.45 x height
  every 0.5-0.6 s (Perry & Burnfield, "Gait Analysis"); faster walking takes longer *and* quicker
  steps, each about with the square root of the speed (Grieve & Gear 1966), and speed scales with
  the square root of leg length (dynamic similarity, Alexander 1989); see :func:`walking_steps`;
- initiation: an anticipatory weight shift onto the stance leg of 0.3-0.5 s, a first step of about
  60-75 % of a steady one, steady speed after 2-3 steps (Breniere & Do 1986; Jian et al. 1993);
- termination: the last full step shorter, then the trailing foot closes up (Jaeger & Vanitchatchavan 1992);
- step-to-step variability: step length and time vary by a coefficient of variation of 2-4 %
  (Hausdorff 2005);
- quiet standing is not still: the pelvis sways a few millimetres at 0.1-0.4 Hz (Winter 1995).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from ...geometry.rotations import np_rotation_about_y, rot_x
from .kinematics import smoothstep

Array = np.ndarray


def heading_dir(yaw: Array | float) -> Array:
    """Forward (+Z at yaw 0) horizontal unit vector(s) for yaw (rad) about +Y."""
    yaw = np.asarray(yaw, float)
    return np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], -1)


def left_dir(yaw: Array | float) -> Array:
    """The body's left (+X at yaw 0) for yaw (rad)."""
    yaw = np.asarray(yaw, float)
    return np.stack([np.cos(yaw), np.zeros_like(yaw), -np.sin(yaw)], -1)


class Path:
    """A cubic Hermite curve on the floor from start to end with given end headings (arc length)."""

    def __init__(self, start: Array, start_yaw: float, end: Array, end_yaw: float,
                 tangent_scale: float = 0.8, n: int = 400):
        d = float(np.linalg.norm((end - start)[[0, 2]]))
        m0 = heading_dir(start_yaw) * d * tangent_scale
        m1 = heading_dir(end_yaw) * d * tangent_scale
        u = np.linspace(0, 1, n)[:, None]
        h00, h10 = 2 * u ** 3 - 3 * u ** 2 + 1, u ** 3 - 2 * u ** 2 + u
        h01, h11 = -2 * u ** 3 + 3 * u ** 2, u ** 3 - u ** 2
        pts = h00 * start + h10 * m0 + h01 * end + h11 * m1
        pts[:, 1] = 0.0
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        self.s = np.concatenate([[0.0], np.cumsum(seg)])
        self.pts = pts
        tang = np.gradient(pts, axis=0)
        self.yaw = np.unwrap(np.arctan2(tang[:, 0], tang[:, 2]))
        self.length = float(self.s[-1])

    def at(self, s: Array | float) -> tuple[Array, Array]:
        """Point(s) (..., 3) and heading(s) (...,) at arc length s."""
        s = np.clip(np.asarray(s, float), 0, self.length)
        p = np.stack([np.interp(s, self.s, self.pts[:, k]) for k in range(3)], -1)
        return p, np.interp(s, self.s, self.yaw)

    def max_turn(self) -> float:
        """Largest heading change over the path (rad)."""
        return float(np.abs(self.yaw - self.yaw[0]).max())


def _wrap(a: Array | float) -> Array:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@dataclass
class Step:
    foot: int          # 0 = left, 1 = right
    t_lift: float
    t_land: float
    start: Array       # (3,) ankle target before
    end: Array         # (3,) ankle target after
    yaw0: float
    yaw1: float
    height: float      # swing apex height of the ankle above its standing height (m)
    turn: bool = False  # a step of the turn on the spot before the walk


@dataclass
class Gait:
    """Per-frame outputs of the walk planner (world frame)."""

    ankle: Array        # (T, 2, 3) ankle targets, [left, right]
    foot_yaw: Array     # (T, 2)
    foot_pitch: Array   # (T, 2) heel-off pitch (rad, + = heel up, toes down) about the ball
    pelvis_xz: Array    # (T, 3) y = 0
    pelvis_yaw: Array   # (T,)
    bob: Array          # (T,) pelvis rise (m) from single-support phases
    sway: Array         # (T,) lateral pelvis shift (m, + = left)
    pelvic_twist: Array  # (T,) rad
    swinging: Array     # (T, 2) bool
    steps: list[Step]
    t_end: float        # time the last (closing) step lands
    t_last_lift: float  # time the closing step lifts

    def crop(self, n: int) -> None:
        """Keep the first n frames of every per-frame track."""
        for k in ("ankle", "foot_yaw", "foot_pitch", "pelvis_xz", "pelvis_yaw", "bob", "sway", "pelvic_twist",
                  "swinging"):
            setattr(self, k, getattr(self, k)[:n])


TURN_STEP_RAD = np.deg2rad(45.0)   # most a step of a turn on the spot turns the body
TURN_STEP_S = 0.5                  # one such step (s): 90 deg in about a stride


def walking_steps(scale: float, pace: float) -> tuple[float, float]:
    """(step length m, step time s) of a body ``scale`` x 1.7 m tall walking at ``pace`` x its
    self-selected speed: 1.3 m/s x sqrt(scale) with steps of 0.41 x height, both step length and
    cadence growing with the square root of the speed (module docstring)."""
    speed = 1.3 * np.sqrt(scale) * pace
    step_len = 0.41 * 1.7 * scale * np.sqrt(pace)
    return float(step_len), float(step_len / speed)


def _step_profile(length: float, step_len: float, step_time: float,
                  rng: np.random.Generator) -> tuple[Array, Array]:
    """Arc lengths (n,) at which the n steps of a walk land and their durations (n,) s: a shorter,
    slower first step and a shorter second one (initiation), a shorter last one (termination), and
    2-4 % variation between steps (module docstring)."""
    def shape(n: int) -> Array:
        w = np.ones(n)
        w[0] = 0.68
        if n > 2:
            w[1] = 0.9
        if n > 1:
            w[-1] = 0.85
        return w
    n = max(1, round(length / step_len))
    while n > 1 and length / shape(n).sum() < 0.8 * step_len:
        n -= 1
    while length / shape(n).sum() > 1.15 * step_len:
        n += 1
    w = shape(n) * (1 + 0.03 * rng.standard_normal(n)).clip(0.92, 1.08)
    w[0] *= rng.uniform(0.9, 1.1)
    s_k = np.cumsum(w) / w.sum() * length
    dt = step_time * (1 + 0.025 * rng.standard_normal(n)).clip(0.94, 1.06)
    dt[0] *= 1.08                       # the first swing starts from rest
    if n > 1:
        dt[-1] *= 1.05                  # slowing down
    return s_k, dt


def _rot_yaw_pitch(yaw: Array, pitch: Array) -> Array:
    """(T,3,3) foot rotations Ry(yaw) Rx(pitch)."""
    return np_rotation_about_y(yaw) @ rot_x(pitch)


def plan_walk(path: Path, end_yaw: float, times: Array, t0: float, half_width: float,
              ankle_h: float, step_len: float, step_time: float, rng: np.random.Generator,
              first_foot: int = 1, ball: Array | None = None, turn: float = 0.0) -> Gait:
    """Footsteps along ``path`` starting at time ``t0`` and the per-frame tracks they imply.

    ball: (2, 3) rest offsets ankle -> ball of the foot (foot joint), [left, right]; the heel rises about it
    before each lift (heel-off), so the toes stay planted while the ankle goes up and forward.
    turn: the start faces ``turn`` rad (+ = left of) off the path's first heading; the walker turns on
    the spot first, in small steps of at most TURN_STEP_RAD each, the foot on the turn's side first
    (a step turn: Hase & Stein 1999, two or three steps for 90 deg), then walks off; ``first_foot``
    is then the foot that opens the turn.
    """
    ball = np.array([[0.0, -0.05, 0.12]] * 2) if ball is None else np.asarray(ball, float)  # (2, 3)
    s_k, dt_k = _step_profile(path.length, step_len, step_time, rng)
    n = len(s_k)
    sign = np.array([1.0, -1.0])  # left foot at +half_width along the body's left
    p0, y0 = path.at(0.0)
    y_start = y0 + turn
    pos = [p0 + sign[f] * half_width * left_dir(y_start) for f in (0, 1)]
    yaws = [y_start + 0.06 * sign[f] for f in (0, 1)]
    for f in (0, 1):
        pos[f] = pos[f].copy()
        pos[f][1] = ankle_h
    steps: list[Step] = []
    tsw = 0.8 * step_time          # swing: 40 % of the stride (Perry & Burnfield)
    t = t0
    foot = first_foot
    n_turn = 0 if abs(turn) < 0.3 else max(2, int(np.ceil(abs(turn) / TURN_STEP_RAD)))
    if n_turn:
        foot = 0 if turn < 0 else 1            # turning left (yaw grows): the left foot opens
        turn_t = []
        for k in range(1, n_turn + 1):
            yw = y0 + turn * (1 - k / n_turn)
            # the body's centre shifts a little towards the path as it turns
            c = p0 - heading_dir(y0) * 0.05 * (1 - k / n_turn)
            tgt = c + sign[foot] * half_width * left_dir(yw)
            tgt[1] = ankle_h
            dt = TURN_STEP_S * rng.uniform(0.95, 1.05)
            steps.append(Step(foot, t, t + 0.7 * dt, pos[foot].copy(), tgt, yaws[foot], yw + 0.06 * sign[foot],
                              rng.uniform(0.03, 0.05), turn=True))
            pos[foot], yaws[foot] = tgt, yw + 0.06 * sign[foot]
            turn_t.append(t + 0.7 * dt)
            t += dt
            foot = 1 - foot
    t_walk = t
    for k in range(n):
        p, yw = path.at(s_k[k])
        tgt = p + sign[foot] * half_width * left_dir(yw)
        tgt[1] = ankle_h
        steps.append(Step(foot, t, t + tsw * dt_k[k] / step_time, pos[foot].copy(), tgt, yaws[foot],
                          yw + 0.06 * sign[foot], rng.uniform(0.06, 0.09)))
        pos[foot], yaws[foot] = tgt, yw + 0.06 * sign[foot]
        t += dt_k[k]
        foot = 1 - foot
    # closing step: the trailing foot comes beside the leading one, facing end_yaw
    pe, _ = path.at(path.length)
    tgt = pe + sign[foot] * half_width * left_dir(end_yaw)
    tgt[1] = ankle_h
    t_last_lift = t
    steps.append(Step(foot, t, t + 0.8 * tsw, pos[foot].copy(), tgt, yaws[foot],
                      end_yaw + 0.06 * sign[foot], rng.uniform(0.05, 0.07)))
    # the leading foot also turns to end_yaw if the path did not end exactly on it (it already does)
    t_end = t + 0.8 * tsw

    T = len(times)
    ankle = np.zeros((T, 2, 3))
    fyaw = np.zeros((T, 2))
    swinging = np.zeros((T, 2), bool)
    bob = np.zeros(T)
    sway = np.zeros(T)
    twist = np.zeros(T)
    start_pos = [p0 + sign[f] * half_width * left_dir(y_start) for f in (0, 1)]
    for f in (0, 1):
        start_pos[f][1] = ankle_h
        ankle[:, f] = start_pos[f]
        fyaw[:, f] = y_start + 0.06 * sign[f]
    pitch = np.zeros((T, 2))
    for si, stp in enumerate(steps):
        f = stp.foot
        dur = stp.t_land - stp.t_lift
        closing = si == len(steps) - 1
        # heel-off: the heel rises about the planted ball of the foot before the lift
        th_off = 0.0 if closing or stp.turn else rng.uniform(0.4, 0.55)
        t_ho = 0.3 * step_time
        hs = smoothstep((times - (stp.t_lift - t_ho)) / t_ho)
        heel = (times > stp.t_lift - t_ho) & (times <= stp.t_lift)
        ry0 = _rot_yaw_pitch(np.full(heel.sum(), stp.yaw0), np.zeros(heel.sum()))
        bf = ball[f]
        ball_w = stp.start[None] + np.einsum("tij,j->ti", ry0, bf)
        r = _rot_yaw_pitch(np.full(heel.sum(), stp.yaw0), th_off * hs[heel])
        ankle[heel, f] = ball_w - np.einsum("tij,j->ti", r, bf)
        pitch[heel, f] = th_off * hs[heel]
        r_off = _rot_yaw_pitch(np.array([stp.yaw0]), np.array([th_off]))[0]
        lift_pos = stp.start + _rot_yaw_pitch(np.array([stp.yaw0]), np.zeros(1))[0] @ bf - r_off @ bf
        phi = (times - stp.t_lift) / dur
        during = (phi > 0) & (phi < 1)
        after = phi >= 1
        ph = phi[during]
        sig = smoothstep((ph - 0.12) / 0.8)     # forward once off the floor, over most of the swing
        p = lift_pos[None] + (stp.end - lift_pos)[None] * sig[:, None]
        p[:, 1] = lift_pos[1] + (stp.end[1] - lift_pos[1]) * smoothstep(ph / 0.6) \
            + stp.height * np.sin(np.pi * ph) ** 0.6
        ankle[during, f] = p
        pitch[during, f] = th_off * (1 - smoothstep(ph / 0.55))
        fyaw[during, f] = stp.yaw0 + _wrap(stp.yaw1 - stp.yaw0) * sig
        ankle[after, f] = stp.end
        pitch[after, f] = 0.0
        fyaw[after, f] = stp.yaw0 + _wrap(stp.yaw1 - stp.yaw0)
        swinging[during, f] = True
        lift = np.sin(np.pi * ph)
        bob[during] += 0.012 * lift
        sway[during] += 0.02 * lift * (1.0 if f == 1 else -1.0)  # towards the stance foot
        twist[during] += np.deg2rad(4.0) * lift * (1.0 if f == 1 else -1.0)

    # pelvis progress along the path: half-way between the feet at each landing
    keys_t, keys_s = [t_walk - 0.05, t_walk + 0.1], [0.0, 0.0]
    s_prev = 0.0
    for k, stp in enumerate(steps[n_turn:-1]):
        keys_t.append(stp.t_land)
        keys_s.append(0.5 * (s_prev + s_k[k]) if k > 0 else 0.5 * s_k[k])
        s_prev = s_k[k]
    keys_t += [t_end + 0.15, t_end + 0.5]
    keys_s += [path.length, path.length]
    kt, ks = np.array(keys_t), np.maximum.accumulate(np.array(keys_s))
    order = np.argsort(kt)
    sp = PchipInterpolator(kt[order], ks[order], extrapolate=False)(times)
    sp = np.where(times < kt[0], 0.0, np.where(times > kt[-1], path.length, sp))
    sp = np.nan_to_num(sp, nan=path.length)
    pxz, pyaw = path.at(sp)
    if n_turn:
        # the pelvis turns with the feet: the turn left to make, keyed at the turn steps' landings
        # (half-way between the two feet's yaws, so neither hip turns by a whole step's angle)
        kt = np.array([t0 - 0.1, *turn_t])
        left = np.array([1.0, *[1 - (k - 0.5) / n_turn for k in range(1, n_turn)], 0.0])
        rest = PchipInterpolator(kt, left, extrapolate=False)(times)
        rest = np.where(times < kt[0], 1.0, np.where(times > kt[-1], 0.0, np.nan_to_num(rest)))
        pyaw = pyaw + turn * rest
        pxz = pxz - heading_dir(y0) * 0.05 * rest[:, None]
    # after the walk the pelvis yaw blends to the final heading
    pyaw = pyaw + _wrap(end_yaw - pyaw) * smoothstep((times - t_last_lift) / max(t_end - t_last_lift + 0.3, 1e-3))
    # initiation: the weight goes onto the stance leg before the first lift (0.3-0.5 s), then the
    # steps' own sway takes over; quiet standing sways a few mm (two slow sines, random phases)
    apa = rng.uniform(0.3, 0.5)
    shift = smoothstep((times - (t0 - apa)) / apa) * (1 - smoothstep((times - t0) / max(tsw, 1e-3)))
    sway += 0.015 * shift * (1.0 if first_foot == 1 else -1.0)     # towards the stance foot
    f1, f2 = rng.uniform(0.1, 0.2), rng.uniform(0.25, 0.4)
    ph1, ph2 = rng.uniform(0, 2 * np.pi, 2)
    sway += 0.003 * np.sin(2 * np.pi * f1 * times + ph1) + 0.0015 * np.sin(2 * np.pi * f2 * times + ph2)
    return Gait(ankle, fyaw, pitch, pxz, pyaw, bob, sway, twist, swinging, steps, t_end, t_last_lift)

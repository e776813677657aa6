"""Gait over the approach (frames before the grasp), against published adult norms.

Norms (healthy adults at a self-selected 1.2-1.4 m/s; Perry & Burnfield, "Gait Analysis: Normal and
Pathological Function"; Winter, "Biomechanics and Motor Control of Human Movement"):
step 0.5-0.6 s, step length 0.41-0.45 x height, step width 0.08-0.12 m, swing ~40 % of a 1.0-1.2 s
stride (0.40-0.48 s), swing-foot peak ~3x walking speed, arms swing +-15-20 deg close to the body;
gait initiation: a 0.3-0.5 s postural adjustment, then a shorter first step, steady speed within 2-3
steps. Knees stay straight for targets at table height (the trunk leans first).

Every check allows a factor :data:`NORM_FACTOR` around a norm: individual adults spread around these
means by some 20-30 % (cadence, step length and swing time all scale with speed and stature), so
1.5x keeps a normal person inside and the 2-3x defects of issue #13 (8-11 m/s swing feet, 2-5 frame
steps, a 0.72 m stance) outside.

Events come from the LEMO/SAGA foot-contact labels (``toho_core.metrics.foot_contact_labels``: speed
< 0.22 m/s and height < lowest + 0.10 m) of each foot's heel and toe markers: the foot is down when
either is; *heel strike* = the frame a foot comes down (with which part first), *toe-off* = the frame
it lifts. Walking frames: pelvis horizontal speed >= :data:`WALKING_MS`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.skeleton import JOINT_INDEX as J
from ..metrics import foot_contact_labels
from .anatomy import LEG, cardan, humerus_angles
from .kinematics import TakeKinematics

Array = np.ndarray
NORM_FACTOR = 1.5
# below a third of the 1.2-1.4 m/s self-selected speed a person is starting, stopping or stepping in
# place: facing and arm checks need a walking direction
WALKING_MS = 0.4
# a foot that lifts and lands within 5 cm of where it was has shuffled (or its contact label
# flickered), it has not stepped: steps are 10x longer (0.41-0.45 x height)
MIN_STEP_M = 0.05
# reach-to-grasp movements of adults take about 1 s (Jeannerod 1984, "The timing of natural
# prehension movements"); the arm checks of the walk stop that long before the grasp, as a person may
# start reaching during the last step
REACH_S = 1.0


@dataclass(frozen=True)
class GaitNorms:
    """Adult walking norms (module docstring) and the limits derived from them."""

    speed_ms: tuple[float, float] = (1.2, 1.4)
    step_s: tuple[float, float] = (0.5, 0.6)
    step_length_per_height: tuple[float, float] = (0.41, 0.45)
    step_width_m: tuple[float, float] = (0.08, 0.12)
    swing_s: tuple[float, float] = (0.40, 0.48)      # 40 % of a 1.0-1.2 s stride
    swing_foot_per_speed: float = 3.0
    arm_swing_deg: float = 20.0
    pelvic_rotation_deg: float = 5.0
    initiation_s: float = 0.5                       # the postural adjustment (0.3-0.5 s)
    steady_after_s: float = 1.0                     # 2 steps of 0.5 s: no sooner at steady speed
    stride_hz: float = 1.0 / 1.1                    # arm swing: one cycle per stride
    loading_knee_deg: float = 20.0                  # knee flexion in loading response (15-20)
    factor: float = NORM_FACTOR

    @property
    def swing_foot_max_ms(self) -> float:
        return self.factor * self.swing_foot_per_speed * self.speed_ms[1]

    @property
    def initiation_speed_max_ms(self) -> float:
        """Over the first 0.5 s the pelvis cannot pass the steady speed it reaches 2-3 steps later."""
        return self.speed_ms[1]

    @property
    def initiation_acc_max_ms2(self) -> float:
        """Mean acceleration over the first 0.5 s: steady speed no sooner than after 2 steps."""
        return self.factor * self.speed_ms[1] / self.steady_after_s

    def wrist_speed_max_ms(self, arm_m: float) -> float:
        """Walking speed plus the arm's pendulum swing (+-arm_swing at the stride frequency)."""
        swing = 2 * np.pi * self.stride_hz * np.deg2rad(self.arm_swing_deg) * arm_m
        return self.factor * (self.speed_ms[1] + swing)


def _runs(mask: Array) -> list[tuple[int, int]]:
    """[start, end) of the True runs of a (T,) bool array."""
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _speed(p: Array, fps: float) -> Array:
    """(T, ..., 3) -> (T, ...) central-difference speed (m/s)."""
    v = np.gradient(p, axis=0) * fps
    return np.linalg.norm(v, axis=-1)


def gait(k: TakeKinematics, norms: GaitNorms = GaitNorms()) -> dict:
    """Step events, timings and lengths, initiation, facing, arms and grasp posture."""
    g = max(int(k.grasp_frame), 0)
    fps = k.fps
    out: dict = {"approach_frames": g}
    if g < 4:
        return _finish(out, [])
    pel = k.joints[:g, J["pelvis"]]
    v_pel = np.gradient(pel[:, [0, 2]], axis=0) * fps                          # (g, 2)
    speed = np.linalg.norm(v_pel, axis=-1)
    walking = speed >= WALKING_MS
    out["walking_speed_ms"] = round(float(speed[walking].mean()), 3) if walking.any() else 0.0
    flags: list[str] = []

    # ---- feet: contact labels on the heel and toe markers of each foot
    idx = k.index
    feet = {"left": [idx.heels[0], idx.toes[0]], "right": [idx.heels[1], idx.toes[1]]}
    m = k.markers[:g]
    lab = foot_contact_labels(m, [*feet["left"], *feet["right"]], fps=fps).numpy()    # (g, 4)
    down = {"left": lab[:, 0] | lab[:, 1], "right": lab[:, 2] | lab[:, 3]}
    heel_first = {"left": lab[:, 0], "right": lab[:, 2]}
    strikes, lifts, swings, first_heel, peak_swing, peak_frame = [], [], [], [], 0.0, 0
    for side in ("left", "right"):
        runs = _runs(~down[side])                     # foot in the air: [lift, land)
        for a, b in runs:
            if a == 0 or b >= g:                      # not a whole swing inside the approach
                continue
            moved = np.linalg.norm((m[b, feet[side]] - m[a - 1, feet[side]])[:, [0, 2]], axis=-1).mean()
            if moved < MIN_STEP_M:
                continue
            swings.append((b - a) / fps)
            strikes.append((b, side))
            lifts.append(int(a))
            first_heel.append(bool(heel_first[side][b]))
            sp = _speed(m[a:b + 1, feet[side]], fps).mean(-1)
            if sp.max() > peak_swing:
                peak_swing, peak_frame = float(sp.max()), int(a + sp.argmax())
    strikes.sort()
    out["heel_strikes"] = [{"frame": int(f), "foot": s} for f, s in strikes]
    out["toe_offs"] = sorted(lifts)
    out["swing_s"] = [round(s, 3) for s in swings]
    out["heel_first_ratio"] = round(float(np.mean(first_heel)), 2) if first_heel else None
    out["swing_foot_peak_ms"] = round(peak_swing, 2)
    out["swing_foot_peak_frame"] = peak_frame

    # steps: consecutive strikes of alternating feet
    heel = {"left": m[:, idx.heels[0]], "right": m[:, idx.heels[1]]}
    times, lengths, widths, steady = [], [], [], []
    for (f0, s0), (f1, s1) in zip(strikes, strikes[1:]):
        if s0 == s1:
            continue
        steady.append(bool(speed[min(f1, g - 1)] >= WALKING_MS))
        d = v_pel[min(f1, g - 1)]
        d = d / max(np.linalg.norm(d), 1e-9)
        sep = (heel[s1][f1] - heel[s0][f1])[[0, 2]]
        times.append((f1 - f0) / fps)
        lengths.append(abs(float(sep @ d)))
        widths.append(abs(float(sep @ np.array([-d[1], d[0]]))))
    h = k.height
    out["steps"] = len(times)
    out["step_time_s"] = [round(t, 3) for t in times]
    out["step_length_m"] = [round(x, 3) for x in lengths]
    out["step_width_m"] = [round(x, 3) for x in widths]
    # gait labs measure steps in steady walking, initiation and termination left out (GAITRite,
    # Perry & Burnfield): a step is "walking" when the pelvis still moves at >= WALKING_MS as it
    # lands; the closing step that brings the feet together (length ~0) is not
    out["step_walking"] = steady
    for key, vals in (("step_time_cv", times), ("step_length_cv", lengths)):
        ok = len(vals) > 1 and np.mean(vals) > 0
        out[key] = round(float(np.std(vals) / np.mean(vals)), 3) if ok else None
    d = v_pel / np.maximum(speed[:, None], 1e-9)                              # (g, 2) walking dir
    sep = (heel["left"] - heel["right"])[:, [0, 2]]
    lateral = np.abs(sep[:, 0] * d[:, 1] - sep[:, 1] * d[:, 0])               # across the walk
    out["stance_width_max_m"] = round(float(lateral[walking].max()), 3) if walking.any() else 0.0
    out["stance_width_frame"] = int(np.argmax(np.where(walking, lateral, -1.0)))
    lim = {"swing_min_s": norms.swing_s[0] / norms.factor,
           "swing_foot_max_ms": norms.swing_foot_max_ms,
           "step_width_max_m": norms.factor * norms.step_width_m[1],
           "stance_width_max_m": 3 * norms.step_width_m[1],
           "step_length_max_m": norms.factor * norms.step_length_per_height[1] * h}
    if swings and min(swings) < lim["swing_min_s"]:
        flags.append("snap steps")
    if peak_swing > lim["swing_foot_max_ms"]:
        flags.append("fast swing foot")
    if widths and float(np.median(widths)) > lim["step_width_max_m"]:
        flags.append("wide steps")
    if out["stance_width_max_m"] > lim["stance_width_max_m"]:
        flags.append("wide stance")
    if lengths and max(lengths) > lim["step_length_max_m"]:
        flags.append("long steps")

    # ---- gait initiation: the first 0.5 s
    n0 = min(g, int(round(norms.initiation_s * fps)) + 1)
    init_speed = float(speed[:n0].max())
    init_acc = float((speed[n0 - 1] - speed[0]) / max((n0 - 1) / fps, 1e-9))
    acc_inst = np.linalg.norm(np.diff(v_pel[:n0], axis=0), axis=-1) * fps
    out["initiation"] = {"pelvis_speed_max_ms": round(init_speed, 2), "frame": int(speed[:n0].argmax()),
                         "pelvis_mean_acc_ms2": round(init_acc, 2),
                         "pelvis_peak_acc_ms2": round(float(acc_inst.max()) if len(acc_inst) else 0.0, 2),
                         "head_speed_max_ms": round(float(_speed(k.joints[:n0, J["head"]], fps).max()), 2),
                         "wrist_speed_max_ms": round(float(_speed(k.joints[:n0, [J["left_wrist"],
                                                                                  J["right_wrist"]]],
                                                                  fps).max()), 2)}
    lim["initiation_speed_max_ms"] = norms.initiation_speed_max_ms
    lim["initiation_acc_max_ms2"] = norms.initiation_acc_max_ms2
    if init_speed > lim["initiation_speed_max_ms"] or init_acc > lim["initiation_acc_max_ms2"]:
        flags.append("lunge at the start")

    # ---- facing vs walking direction, arms while walking
    fwd = k.global_rot[:g, J["pelvis"]][:, [0, 2], 2]                          # pelvis +Z, horizontal
    fwd = fwd / np.maximum(np.linalg.norm(fwd, axis=-1, keepdims=True), 1e-9)
    cosang = np.clip((fwd * d).sum(-1), -1, 1)
    facing = np.where(walking, np.rad2deg(np.arccos(cosang)), 0.0)
    lim["facing_max_deg"] = 3 * norms.pelvic_rotation_deg
    off = facing > lim["facing_max_deg"]
    longest = max([(b - a) for a, b in _runs(off)], default=0) / fps
    out["facing"] = {"max_deg": round(float(facing.max()), 1), "frame": int(facing.argmax()),
                     "longest_off_s": round(longest, 2)}
    # a turn of the pelvis away from the path for a quarter second (half a step) is not a wobble
    if longest >= 0.25:
        flags.append("facing away from the walk")
    arms = {s: humerus_angles(k, s)["elevation"][:g] for s in ("left", "right")}
    swinging = walking & (np.arange(g) < g - REACH_S * fps)                    # walking, not reaching
    out["arms_frames"] = int(swinging.sum())
    elev = max(float(a[swinging].max()) if swinging.any() else 0.0 for a in arms.values())
    arm_m = float(np.linalg.norm(k.joints[0, J["right_wrist"]] - k.joints[0, J["right_shoulder"]]))
    wrist = _speed(k.joints[:g, [J["left_wrist"], J["right_wrist"]]], fps).max(-1)
    w_max = float(wrist[swinging].max()) if swinging.any() else 0.0
    lim["arm_elevation_max_deg"] = norms.factor * norms.arm_swing_deg
    lim["wrist_speed_max_ms"] = norms.wrist_speed_max_ms(arm_m)
    both = np.maximum(arms["left"], arms["right"])
    out["arms"] = {"elevation_max_deg": round(elev, 1), "wrist_speed_max_ms": round(w_max, 2),
                   "frame": int(np.argmax(np.where(swinging, both, -1.0))),
                   **{f"{s}_elevation_max_deg": round(float(arms[s][swinging].max()), 1) if swinging.any()
                      else 0.0 for s in ("left", "right")}}
    if elev > lim["arm_elevation_max_deg"]:
        flags.append("arm out while walking")
    if w_max > lim["wrist_speed_max_ms"]:
        flags.append("fast wrist while walking")

    # ---- posture at the grasp: knees vs trunk for a target at table height
    knee = max(float(cardan(k.local_rot[g, J[f"{s}_knee"]], LEG)[0]) for s in ("left", "right"))
    trunk = cardan(k.local_rot[g, J["spine1"]] @ k.local_rot[g, J["spine2"]] @ k.local_rot[g, J["spine3"]],
                   LEG)[0]
    obj_y = float(k.obj_transl[g, 1])
    out["grasp_posture"] = {"knee_flexion_deg": round(knee, 1), "trunk_flexion_deg": round(float(trunk), 1),
                            "object_height_m": round(obj_y, 3)}
    lim["grasp_knee_max_deg"] = norms.factor * norms.loading_knee_deg
    # at table height (>= 0.6 m, the low end of the tables people work at) the trunk leans first
    if obj_y >= 0.6 and knee > lim["grasp_knee_max_deg"]:
        flags.append("crouch at the grasp")
    out["limits"] = {a: round(float(b), 3) for a, b in lim.items()}
    return _finish(out, flags)


def _finish(out: dict, flags: list[str]) -> dict:
    out["flags"] = flags
    out["pass"] = not flags
    return out

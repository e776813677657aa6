"""Smoothness: joint accelerations and jerk (finite differences of world joint positions), and pops.

Acceleration of frame t = |p[t+1] - 2 p[t] + p[t-1]| * fps^2 (m/s^2); jerk = the third difference
* fps^3 (m/s^3). A *pop* is a joint whose acceleration passes its group's threshold in :data:`POP_ACC`
in some frame: a snap no person makes. A one-frame jump of d metres alone gives d * fps^2 twice
(3 cm at 30 fps: 27 m/s^2).

The thresholds come from the ground truth, the synthesized corpus (``toho data synth --n 300 --seed
0``, 30 fps; ``tools/quality_thresholds.py`` prints the figures, docs/quality.md keeps them): per
joint group, 1.5x the 99.9th percentile of the corpus's accelerations, rounded up to 5 m/s^2. The
percentile, not the maximum, because the corpus has snaps of its own (an elbow at 399 m/s^2, knees
at ~100 m/s^2 where its leg IK straightens); the factor 1.5 keeps the corpus's ordinary peaks (heel
strikes, the end of a reach) clear.
"""

from __future__ import annotations

import numpy as np

from ..body.skeleton import JOINT_INDEX as J
from ..body.skeleton import JOINT_NAMES, NUM_BODY_JOINTS
from .kinematics import TakeKinematics

Array = np.ndarray
SKIPPED = (J["jaw"], J["left_eye_smplhf"], J["right_eye_smplhf"])   # they ride on the head
BODY_JOINTS = tuple(range(NUM_BODY_JOINTS))
_LR = ("left_", "right_")
GROUPS = {"trunk": (J["pelvis"], J["left_hip"], J["right_hip"], J["spine1"], J["spine2"], J["spine3"],
                    J["neck"], J["left_collar"], J["right_collar"], J["head"], J["left_shoulder"],
                    J["right_shoulder"]),   # hips/shoulders ride on the trunk
          "legs": tuple(J[s + n] for n in ("knee", "ankle", "foot") for s in _LR),
          "arms": tuple(J[s + n] for n in ("elbow", "wrist") for s in _LR),
          "hands": tuple(range(J["left_index1"], len(JOINT_NAMES)))}
# m/s^2, from the corpus (module docstring). Corpus of 300 (60,764 frames), p99.9 / max per group:
# trunk 25.7 / 38.6, legs 64.0 / 100.8, arms 38.2 / 268.3 (elbows snapping at tool grasps),
# hands 28.6 / 72.4
POP_ACC = {"trunk": 40.0, "legs": 100.0, "arms": 60.0, "hands": 45.0}


def accelerations(joints: Array, fps: float) -> tuple[Array, Array]:
    """(T, J, 3) -> acceleration (T-2, J) m/s^2 and jerk (T-3, J) m/s^3 magnitudes."""
    a = np.linalg.norm(joints[2:] - 2 * joints[1:-1] + joints[:-2], axis=-1) * fps ** 2
    d3 = joints[3:] - 3 * joints[2:-1] + 3 * joints[1:-2] - joints[:-3]
    return a, np.linalg.norm(d3, axis=-1) * fps ** 3


def thresholds(pop_acc: dict[str, float]) -> Array:
    """(55,) per-joint pop threshold (inf for the skipped joints)."""
    th = np.full(55, np.inf)
    for group, joints in GROUPS.items():
        th[list(joints)] = pop_acc[group]
    return th


def smoothness(k: TakeKinematics, pop_acc: dict[str, float] | None = None) -> dict:
    """Per-joint p99/max acceleration and jerk; pops with their frames and joints."""
    pop_acc = dict(POP_ACC if pop_acc is None else pop_acc)
    if k.n_frames < 4:
        return {"pops": 0, "pop_frames": [], "pass": True, "pop_threshold_ms2": pop_acc}
    acc, jerk = accelerations(k.joints, k.fps)
    keep = [j for j in range(acc.shape[1]) if j not in SKIPPED]
    # joint -> [acc p99, acc max (m/s^2), jerk p99, jerk max (m/s^3)]
    per_joint = {JOINT_NAMES[j]: [round(float(np.percentile(acc[:, j], 99)), 1),
                                  round(float(acc[:, j].max()), 1),
                                  round(float(np.percentile(jerk[:, j], 99))), round(float(jerk[:, j].max()))]
                 for j in BODY_JOINTS}
    hands = [j for j in keep if j not in BODY_JOINTS]
    a = acc[:, keep]
    pop = a > thresholds(pop_acc)[keep]                                     # (T-2, J')
    frames = (np.flatnonzero(pop.any(1)) + 1).tolist()                      # centre frame
    pops = [{"frame": int(t + 1), "joint": JOINT_NAMES[keep[j]], "acc_ms2": round(float(a[t, j]), 1)}
            for t, j in zip(*np.nonzero(pop))]
    worst = np.unravel_index(int(a.argmax()), a.shape)
    return {"pop_threshold_ms2": pop_acc,
            "acc_max_ms2": round(float(a.max()), 2), "acc_max_frame": int(worst[0] + 1),
            "acc_max_joint": JOINT_NAMES[keep[worst[1]]],
            "acc_p99_ms2": round(float(np.percentile(acc[:, list(BODY_JOINTS)], 99)), 2),
            "jerk_max_ms3": round(float(jerk[:, keep].max()), 1),
            "jerk_p99_ms3": round(float(np.percentile(jerk[:, list(BODY_JOINTS)], 99)), 1),
            "hands_acc_max_ms2": round(float(acc[:, hands].max()), 2) if hands else 0.0,
            "pops": len(frames), "pop_frames": frames, "pop_list": pops[:10],
            "per_joint": per_joint, "pass": not frames}

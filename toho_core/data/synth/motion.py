"""Compose one interaction: walk to the table, reach, grasp, then the task, as SMPL-X local rotations.

Order of work per sequence (all vectorised over frames):
1. grasp (object frame) -> wrist target in the world; standing spot so the object is at the right
   hand; spine lean solved so the wrist target is within reach;
2. walk (gait.py): footsteps and pelvis track from a start 1.5-3 m away;
3. per frame: pelvis (capped so the legs reach their planted feet) -> spine -> arms by two-bone IK
   to wrist targets (hanging swing, reach, approach, hold, task) -> legs by two-bone IK -> head look;
4. the object: static until the grasp frame, then ``world wrist (FK) @ inverse(wrist in object)``
   every frame, so the hold is rigid by construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from ...body.skeleton import JOINT_INDEX as J
from ...geometry.rotations import rot_axis, rot_x, rot_y
from ...geometry.sdf import ObjectSDF
from ...metrics import HAND_CONTACT_M
from .gait import Path, heading_dir, left_dir, plan_walk, walking_steps
from .grasp import OPEN_FLEX, RELAXED_FLEX, Grasp, GraspSolver, HandModel, flex_vector
from .handover import (
    HandoverFailed,
    finger_release,
    finger_take,
    hand_penetration,
    handover_time,
    left_grasp,
    left_reach,
    right_release,
)
from .kinematics import Skeleton, chain_rotations, frame_from, min_jerk, smoothstep, two_bone_ik
from .scene import Scene
from .tasks import BodyFrame, ObjectTrack, task_keys

Array = np.ndarray
UP = np.array([0.0, 1.0, 0.0])
TURN_SHARE = 1 / 3     # corpus walkers that start facing away from the way to go


def object_sdf(mesh, seed: int) -> ObjectSDF:
    """The signed-distance grid the synthesizer uses for one object (same settings everywhere)."""
    return ObjectSDF(mesh, resolution=40, n_samples=15000, seed=int(seed) % 1000)


class SynthesisFailed(RuntimeError):
    """This scene cannot be done well (unreachable, no clean grasp); the caller draws another."""


class Rig:
    """A body shape ready for synthesis: skeleton, limb lengths, hands."""

    def __init__(self, body, betas: Array):
        self.body = body
        self.betas = np.asarray(betas, np.float32)
        b = torch.as_tensor(self.betas)[None]
        with torch.no_grad():
            rest = body.rest_joints(b)[0].double().numpy()
            self.floor = float(body.floor_offset(b)[0])
            self.height = float(body.height(b)[0])
        self.skel = Skeleton(rest, body.parents.numpy())
        self.rest = rest
        self.j0 = rest[0]
        self.rhand = HandModel(body, self.betas, "right")
        self.lhand = HandModel(body, self.betas, "left")
        L = self.skel.bone_length
        self.thigh = (L(J["left_knee"]) + L(J["right_knee"])) / 2
        self.shin = (L(J["left_ankle"]) + L(J["right_ankle"])) / 2
        self.upper = (L(J["left_elbow"]) + L(J["right_elbow"])) / 2
        self.fore = (L(J["left_wrist"]) + L(J["right_wrist"])) / 2
        self.pelvis_h = rest[0, 1] - self.floor
        self.ankle_h = (rest[J["left_ankle"], 1] + rest[J["right_ankle"], 1]) / 2 - self.floor
        # feet apart as people stand and walk (some rest poses stand with legs spread)
        self.half_width = min(abs(rest[J["left_ankle"], 0] - rest[J["right_ankle"], 0]) / 2,
                              0.1 * self.height / 1.7)
        self.ball = np.stack([rest[J["left_foot"]] - rest[J["left_ankle"]],
                              rest[J["right_foot"]] - rest[J["right_ankle"]]])  # (2, 3)
        self.scale = self.height / 1.7


def _hand_rot(hand: HandModel, palm: Array, fingers: Array) -> Array:
    """World rotation(s) (T,3,3) putting the hand's palm normal on ``palm`` and fingers on ``fingers``."""
    t = np.cross(fingers, palm)
    return frame_from(palm, t) @ frame_from(hand.p_rest, hand.t_rest).T


def _nlerp_rot(r0: Array, r1: Array, w: Array) -> Array:
    """Per-frame blend of rotations (T,3,3) by weights w (T,) (normalised quaternion lerp)."""
    q0 = Rotation.from_matrix(r0).as_quat()
    q1 = Rotation.from_matrix(r1).as_quat()
    q1 = np.where(((q0 * q1).sum(1) < 0)[:, None], -q1, q1)
    q = (1 - w)[:, None] * q0 + w[:, None] * q1
    return Rotation.from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)).as_matrix()


def _unit(v: Array) -> Array:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


@dataclass
class Motion:
    fps: float
    rot: Array          # (T, 55, 3, 3) local joint rotations
    transl: Array       # (T, 3) SMPL-X root translation
    obj_rot: Array      # (T, 3, 3)
    obj_transl: Array   # (T, 3)
    grasp_frame: int
    grasp: Grasp
    stand_yaw: float
    info: dict = field(default_factory=dict)
    release_frame: int = -1   # offhand: the frame the left hand holds the object from (-1: never let go)

    @property
    def n_frames(self) -> int:
        return self.rot.shape[0]


def body_frame(rig: Rig, origin: Array, yaw: float) -> BodyFrame:
    """Where the standing person's shoulder, chest, mouth and eyes are (upright, rest proportions)."""
    r = rot_y(yaw)
    pel = origin + np.array([0.0, rig.pelvis_h - 0.012 * rig.scale, 0.0])
    at = lambda j: pel + r @ (rig.rest[j] - rig.j0)
    head, jaw = at(J["head"]), at(J["jaw"])
    fwd = heading_dir(yaw)
    mouth = 0.5 * (head + jaw) + fwd * 0.085 * rig.scale
    eyes = 0.5 * (at(J["left_eye_smplhf"]) + at(J["right_eye_smplhf"]))
    return BodyFrame(origin, yaw, fwd, left_dir(yaw), pel, at(J["right_shoulder"]), at(J["spine3"]),
                     mouth, eyes, rig.upper + rig.fore, rig.height)


def _grasp_candidates(scene: Scene, stand_yaw: float, rng: np.random.Generator) -> list:
    """Grasp regions x symmetry angles, ordered by closeness to a natural right-hand frame.

    Natural: palm turned 40-75 deg from straight ahead towards the left (a relaxed reach), fingers
    then point forward-right. Earlier regions in the object's list are preferred.
    """
    phi = np.deg2rad(rng.uniform(40, 75))
    n_d = rot_y(stand_yaw) @ np.array([np.sin(phi), 0.0, np.cos(phi)])
    f_d = np.cross(n_d, UP)
    ro = scene.obj_rot
    out = []
    for ri, region in enumerate(scene.obj.grasps):
        lo, hi = region.sym_range
        n = 24 if hi - lo > 1.0 else 8
        for a in np.linspace(lo, hi, n, endpoint=(hi - lo) < 2 * np.pi - 1e-6) + rng.uniform(-0.05, 0.05):
            c, ax, nm = region.at(float(a))
            nw, fw = ro @ nm, ro @ np.cross(nm, ax)
            cost = np.arccos(np.clip(nw @ n_d, -1, 1)) + np.arccos(np.clip(fw @ f_d, -1, 1)) + 0.4 * ri
            out.append((cost + rng.uniform(0, 0.05), (region, c, ax, nm)))
    out.sort(key=lambda x: x[0])
    return [c for _, c in out]


def _torso_rotations(rig: Rig, T: int, pelvis_yaw: Array, theta: Array, twist: Array) -> Array:
    """Root + spine local rotations (T, 55, 3, 3) for a total forward lean theta (hip 35%, spine 65%)."""
    rot = np.tile(np.eye(3), (T, 55, 1, 1))
    rot[:, 0] = rot_y(pelvis_yaw) @ rot_x(0.35 * theta)
    for j, share in ((J["spine1"], 0.35), (J["spine2"], 0.35), (J["spine3"], 0.3)):
        rot[:, j] = rot_x(0.65 * share * theta) @ rot_y(-0.7 * share * twist)
    return rot


def solve_lean(rig: Rig, origin: Array, yaw: float, pelvis_y: float, target: Array,
               reach: float = 0.88) -> float | None:
    """Smallest forward lean (rad, <= 65 deg) that brings the right shoulder within reach of target."""
    thetas = np.deg2rad(np.arange(0.0, 66.0, 2.0))
    n = len(thetas)
    rot = _torso_rotations(rig, n, np.full(n, yaw), thetas, np.zeros(n))
    back = _back_shift(rig, thetas)
    p = origin[None] + np.array([0.0, pelvis_y, 0.0]) - heading_dir(yaw)[None] * back[:, None]
    _, pos = rig.skel.fk(rot, p - rig.j0, upto=J["right_shoulder"] + 1)
    d = np.linalg.norm(pos[:, J["right_shoulder"]] - target, axis=1)
    ok = np.flatnonzero(d <= reach * (rig.upper + rig.fore))
    return float(thetas[ok[0]]) if len(ok) else None


def _back_shift(rig: Rig, theta: Array) -> Array:
    """Hips move back as the torso hinges forward (balance over the planted feet)."""
    return 0.22 * rig.scale * np.sin(0.5 * theta) ** 1.0 * 0.6


SQUAT_COST_DEG_PER_M = 450.0   # degrees of trunk lean one metre of squat is worth (the reach)


class TableCollision(SynthesisFailed):
    """The body would pass through the table top from this standing spot."""


def synthesize(scene: Scene, rig: Rig, fps: float = 30.0, sdf: ObjectSDF | None = None) -> Motion:
    """The whole motion of one scene. Raises SynthesisFailed when the scene does not work out.

    If the body would touch the table top, the standing spot moves back (up to 12 cm) and the
    motion is made again (with the same random draws).
    """
    sdf = sdf or object_sdf(scene.obj.mesh, scene.seed)
    for back in (0.0, 0.06, 0.12):
        try:
            return _synthesize(scene, rig, fps, sdf, back)
        except TableCollision as e:
            last = e
    raise last


def _synthesize(scene: Scene, rig: Rig, fps: float, sdf: ObjectSDF, back: float) -> Motion:
    rng = np.random.default_rng([scene.seed, 1])
    mesh = scene.obj.mesh
    stand_yaw = float(np.arctan2(-scene.edge_normal[0], -scene.edge_normal[2]))
    left = left_dir(stand_yaw)

    # 1. grasp in the object frame, then the wrist target in the world
    solver = GraspSolver(rig.rhand, sdf, floor_y=float(mesh.bounds[0, 1]),
                         edge_point=scene.obj_rot.T @ (scene.edge_point - scene.obj_pos),
                         edge_normal=scene.obj_rot.T @ scene.edge_normal)
    grasp = solver.solve(_grasp_candidates(scene, stand_yaw, rng))
    if grasp is None or grasp.penetration > 0.004 or grasp.tips_in_contact < 2 or grasp.min_distance > HAND_CONTACT_M:
        raise SynthesisFailed(f"no clean grasp on {scene.obj.name}: "
                              f"{None if grasp is None else (grasp.penetration, grasp.tips_in_contact)}")
    r_o, t_o = scene.obj_rot, scene.obj_pos
    w_rot = r_o @ grasp.rot
    w_pos = r_o @ grasp.pos + t_o
    n_w = r_o @ grasp.normal
    c_w = r_o @ grasp.info["centre"] + t_o

    # 2. standing spot: facing the table, object at the right hand
    edge_d = float((c_w - scene.edge_point) @ scene.edge_normal)
    proj = c_w - scene.edge_normal * edge_d
    proj[1] = 0.0
    origin = proj + scene.edge_normal * (rng.uniform(0.2, 0.27) * rig.scale + back) \
        + left * rng.uniform(0.1, 0.2) * rig.scale
    bf = body_frame(rig, origin, stand_yaw)
    stand_y = rig.pelvis_h - 0.012 * rig.scale
    best = None
    # people reaching to a table lean from the hips and keep their knees nearly straight; they
    # bend the knees only where a lean alone would have to be deep: a 4 cm squat costs as much as
    # SQUAT_COST_DEG_PER_M * 0.04 = 18 deg of lean (it was 9 deg: half the takes crouched, knees
    # at 57 deg, over tables 0.76-0.88 m high)
    for squat in np.array([0.0, 0.02, 0.04, 0.08, 0.12]) * rig.scale:
        th = solve_lean(rig, origin, stand_yaw, stand_y - squat, w_pos)
        cost = None if th is None else np.rad2deg(th) + SQUAT_COST_DEG_PER_M * squat
        if cost is not None and (best is None or cost < best[0]):
            best = (cost, th, squat)
    if best is None:
        raise SynthesisFailed("object out of reach from the standing spot")
    _, theta_g, squat_g = best
    theta_g += np.deg2rad(rng.uniform(0, 4))

    # 3. start and path
    dist = rng.uniform(1.5, 3.0)
    ang = np.arctan2(scene.edge_normal[0], scene.edge_normal[2]) + rng.uniform(-1.2, 1.2)
    start = origin + heading_dir(ang) * dist
    to_e = origin - start
    start_yaw = float(np.arctan2(to_e[0], to_e[2]) + rng.uniform(-0.6, 0.6))
    path = Path(start, start_yaw, origin, stand_yaw, tangent_scale=rng.uniform(0.5, 0.9))
    _check_path_clear(scene, path)

    times = np.arange(0, 40.0, 1.0 / fps)
    t0 = rng.uniform(0.2, 0.5)
    pace = rng.uniform(0.75, 1.05)                     # 0.98-1.37 m/s for a 1.7 m body
    step_len, step_time = walking_steps(rig.scale, pace)
    # a third of the walkers start facing elsewhere (up to 180 deg off the way to go) and turn on
    # the spot first: the generated scenes start at any heading
    turn = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.7, np.pi)) if rng.random() < TURN_SHARE else 0.0
    gait = plan_walk(path, stand_yaw, times, t0, 0.9 * rig.half_width, rig.ankle_h, step_len,
                     step_time, rng, first_foot=int(rng.integers(2)), ball=rig.ball, turn=turn)

    # 4. timeline of the hand
    t_r0 = gait.t_last_lift - rng.uniform(0.0, 0.25)
    # reach-to-grasp in about a second (Jeannerod 1984: transport, approach, closing the hand);
    # started during the last step, longer reaches lift the hand while the arm is still behind
    t_pre = t_r0 + rng.uniform(0.45, 0.6)
    t_arr = t_pre + rng.uniform(0.2, 0.28)
    t_g = t_arr + rng.uniform(0.18, 0.25)
    t_g = np.ceil(t_g * fps - 1e-9) / fps        # on a frame: the grasp keyframe holds the object at rest
    keys = task_keys(scene.task, rng, bf, mesh.vertices, r_o, t_o, scene.table_height, t_g)
    handing = scene.task == "offhand"
    if handing:   # the left hand takes it once it is still, then the right lets go (handover.py)
        t_h = handover_time(keys.times[-1], fps, rng)
        t_stop = t_h + rng.uniform(1.0, 1.3)
    else:
        t_stop = keys.times[-1] + rng.uniform(0.4, 0.8)
    T = int(np.floor(t_stop * fps)) + 1
    times = times[:T]
    g_frame = int(np.ceil(t_g * fps - 1e-9))
    track = ObjectTrack(keys)

    # 5. pelvis and spine
    walk_w = 1.0 - smoothstep((times - gait.t_end + 0.1) / 0.5)
    lean_walk = np.deg2rad(rng.uniform(3, 6))
    theta_task = np.deg2rad(rng.uniform(2, 8))
    reach_w = min_jerk((times - t_r0) / (t_arr - t_r0))
    back_w = min_jerk((times - t_g - 0.15) / (keys.times[2] - t_g if len(keys.times) > 2 else 1.0))
    theta = lean_walk * walk_w + (1 - walk_w) * 0.0
    theta = np.maximum(theta, reach_w * theta_g)
    theta = np.where(times > t_g, theta_g + (theta_task - theta_g) * back_w, theta)
    gait.crop(T)
    twist = gait.pelvic_twist
    pyaw = gait.pelvis_yaw + twist
    y_walk = rig.pelvis_h - 0.025 * rig.scale + gait.bob
    squat = squat_g * np.where(times > t_g, 1.0 - back_w, reach_w)
    pel_y = walk_w * y_walk + (1 - walk_w) * stand_y - squat
    pel = gait.pelvis_xz + gait.sway[:, None] * left_dir(gait.pelvis_yaw)
    pel = pel - heading_dir(pyaw) * _back_shift(rig, theta)[:, None] * (1 - walk_w[:, None])
    rot = _torso_rotations(rig, T, pyaw, theta, twist)
    pel_y = _cap_pelvis(rig, rot[:, 0], pel, pel_y, gait.ankle)
    P = pel.copy()
    P[:, 1] = pel_y
    transl = P - rig.j0
    g, p = rig.skel.fk(rot, transl, upto=J["right_shoulder"] + 1)

    # 6. arms
    yaw_r = rot_y(pyaw - twist)  # gravity-aligned body frame for hanging arms
    d_feet = np.einsum("ti,ti->t", gait.ankle[:T, 0] - gait.ankle[:T, 1], heading_dir(pyaw))
    # arms swing in opposition to the legs, +-12-16 deg at the self-selected speed and more when
    # faster (Murray et al. 1967: shoulder flexion-extension of ~30 deg in all at 1.3 m/s), the
    # hands held a little in front of the thigh (the bent elbow puts the upper arm behind it)
    arm_amp = np.deg2rad(rng.uniform(12.0, 16.0)) * np.sqrt(pace)
    swing = arm_amp / max(step_len, 0.3) * d_feet * walk_w
    fore = np.deg2rad(5.0) * walk_w
    arm_len = 0.97 * (rig.upper + rig.fore)

    def hang(side: int) -> tuple[Array, Array, Array]:
        out = 1.0 if side == 0 else -1.0  # left arm is +X
        a = (swing if side == 1 else -swing) + fore
        sh = p[:, J["left_shoulder"] if side == 0 else J["right_shoulder"]]
        local = np.stack([out * 0.07 * rig.scale * np.ones(T), -arm_len * np.cos(a),
                          arm_len * np.sin(a) - 0.01], 1)
        wrist = sh + np.einsum("tij,tj->ti", yaw_r, local)
        fingers = np.einsum("tij,tj->ti", yaw_r, np.stack([np.zeros(T), -np.cos(a), np.sin(a)], 1))
        palm = np.einsum("tij,j->ti", yaw_r, np.array([-out, 0.0, 0.0]))
        hand = rig.lhand if side == 0 else rig.rhand
        pole = np.einsum("tij,j->ti", yaw_r, np.array([out * 0.25, -0.1, -1.0]))
        return wrist, _hand_rot(hand, palm, fingers), pole

    lw, lr, lpole = hang(0)
    rw, rr, rpole = hang(1)
    pre = w_pos - n_w * rng.uniform(0.07, 0.1) + UP * 0.03
    w1 = min_jerk((times - t_r0) / (t_pre - t_r0))
    w2 = min_jerk((times - t_pre) / (t_arr - t_pre))
    # reach on a curve that rises over the table edge (quadratic Bezier through a raised middle)
    i0 = int(np.clip(np.floor(t_r0 * fps), 0, T - 1))
    ctrl = 0.5 * (rw[i0] + pre)
    ctrl[1] = max(rw[i0, 1], pre[1], scene.table_height + 0.1) + rng.uniform(0.05, 0.1)
    start_pos = rw + (rw[i0] - rw) * (times >= t_r0)[:, None]  # hang until the reach starts
    wq = w1[:, None]
    pos_r = (1 - wq) ** 2 * start_pos + 2 * wq * (1 - wq) * ctrl + wq ** 2 * pre
    pos_r = np.where((times < t_r0)[:, None], rw, pos_r)
    pos_r = (1 - w2)[:, None] * pos_r + w2[:, None] * w_pos
    rot_r = _nlerp_rot(rr, np.repeat(w_rot[None], T, 0), smoothstep(w1 / 0.7))
    after = times >= t_g
    o_pos, o_rot = track(times[after])
    pos_r[after] = np.einsum("tij,j->ti", o_rot, grasp.pos) + o_pos
    rot_r[after] = o_rot @ grasp.rot
    # elbow: from the hanging pole to one that lines the forearm up with the grasping hand
    # (measured with the grasp orientation even while the hand is still turning towards it)
    rot_for_pole = np.where(after[:, None, None], rot_r, w_rot[None])
    pole_r = _unit((1 - w1)[:, None] * rpole + w1[:, None] * _unit(
        _forearm_pole(rig, rig.rhand, pos_r, rot_for_pole, p[:, J["right_shoulder"]])))
    lgrasp: Grasp | None = None
    if handing:   # the left hand takes the object at its final pose; the right lets go
        h_frame = int(round(t_h * fps))
        t_f, r_f = (a[0] for a in track(np.array([keys.times[-1]])))
        right_pts = rig.rhand.vertices(grasp.angles[None])[0] @ grasp.rot.T + grasp.pos     # object frame
        sh_l = r_f.T @ (p[min(h_frame, T - 1), J["left_shoulder"]] - t_f)
        try:
            lgrasp = left_grasp(rig.lhand, sdf, scene.obj.grasps, r_f, stand_yaw, right_pts, grasp.normal, sh_l,
                                0.97 * (rig.upper + rig.fore), rng)
        except HandoverFailed as e:
            raise SynthesisFailed(str(e)) from e
        n_l = r_f @ lgrasp.normal
        lw, lr, w_l = left_reach(times, keys.times[-1] - 0.6 * (keys.times[-1] - keys.times[1]), t_h, lw, lr,
                                 r_f @ lgrasp.pos + t_f, r_f @ lgrasp.rot, n_l, _nlerp_rot)
        lpole = _unit((1 - w_l)[:, None] * lpole + w_l[:, None] * _unit(
            _forearm_pole(rig, rig.lhand, lw, lr, p[:, J["left_shoulder"]])))
        pos_r, rot_r, w_d = right_release(times, t_h, t_stop, pos_r, rot_r,
                                          rot_r[min(h_frame, T - 1)] @ rig.rhand.p_rest, rw, rr, _nlerp_rot)
        pole_r = _unit((1 - w_d)[:, None] * pole_r + w_d[:, None] * rpole)
    err_l = _arm_ik(rig, rot, g, p, 0, lw, lr, lpole)
    err_r = _arm_ik(rig, rot, g, p, 1, pos_r, rot_r, pole_r)

    # 7. fingers
    relaxed, opened = flex_vector(RELAXED_FLEX), flex_vector(OPEN_FLEX)
    closing = smoothstep((times - t_arr) / (t_g - t_arr))
    ang_r = (1 - w1)[:, None] * relaxed + w1[:, None] * opened
    ang_r = (1 - closing)[:, None] * ang_r + closing[:, None] * grasp.angles
    if lgrasp is not None:
        ang_r = finger_release(times, t_h, ang_r, relaxed)
        ang_l = finger_take(times, t_h, w_l, relaxed, opened, lgrasp.angles)
    else:
        ang_l = np.repeat(relaxed[None], T, 0)
    rot[:, rig.rhand.joints] = rig.rhand.rotations(ang_r)
    rot[:, rig.lhand.joints] = rig.lhand.rotations(ang_l)

    # 8. legs and head
    leg_err = _leg_ik(rig, rot, g, p, gait.ankle, gait.foot_yaw, gait.foot_pitch, gait.swinging)
    look = _look_targets(scene, times, gait, bf, c_w, track, t_g, P)
    _head_look(rig, rot, transl, look)

    # 9. object follows the wrist from the grasp frame on
    gw, pw = rig.skel.fk(rot, transl)
    inv_r = grasp.rot.T
    obj_rot = np.repeat(r_o[None], T, 0)
    obj_pos = np.repeat(t_o[None], T, 0)
    release = h_frame if handing else T
    hold = (np.arange(T) >= g_frame) & (np.arange(T) < release)
    obj_rot[hold] = gw[hold, J["right_wrist"]] @ inv_r
    obj_pos[hold] = pw[hold, J["right_wrist"]] - np.einsum("tij,j->ti", obj_rot[hold], grasp.pos)
    if lgrasp is not None:   # from the handover on the left wrist holds it
        held = np.arange(T) >= h_frame
        obj_rot[held] = gw[held, J["left_wrist"]] @ lgrasp.rot.T
        obj_pos[held] = pw[held, J["left_wrist"]] - np.einsum("tij,j->ti", obj_rot[held], lgrasp.pos)
        right = pw[h_frame, J["right_wrist"]] - gw[h_frame, J["right_wrist"]] @ inv_r @ grasp.pos
        if float(np.linalg.norm(obj_pos[h_frame] - right)) > 0.003 or float(err_l[h_frame:].max()) > 0.003:
            raise SynthesisFailed("the left hand does not take the object where the right holds it "
                                  f"({np.linalg.norm(obj_pos[h_frame] - right) * 1000:.1f} mm)")
        frames = np.arange(max(g_frame, h_frame - int(fps)), T, 2)
        for ids, name in ((rig.lhand.ids, "left"), (rig.body.rhand_ids, "right")):
            sel = frames[frames < h_frame] if name == "left" else frames[frames > h_frame]
            pen = hand_penetration(rig.body, rig.betas, ids, rot, transl, obj_rot, obj_pos, sdf, sel)
            if pen > 0.004:
                raise SynthesisFailed(f"the {name} hand passes {pen * 1000:.1f} mm into the object "
                                      "in the handover")
    hit = table_penetration(rig, scene, rot, transl, int(gait.t_end * fps) - int(fps))
    if hit > 0.005:
        raise TableCollision(f"the body passes {hit * 1000:.0f} mm into the table")
    pen = reach_penetration(rig, rot, transl, obj_rot, obj_pos, sdf, g_frame)
    if pen > 0.004:
        raise SynthesisFailed(f"the hand passes {pen * 1000:.1f} mm into the object before the grasp")
    jump = float(np.linalg.norm(obj_pos[g_frame] - t_o)) if g_frame < T else 0.0
    if jump > 0.003:
        raise SynthesisFailed(f"wrist misses the grasp by {jump * 1000:.1f} mm")
    if leg_err > 0.002:
        raise SynthesisFailed(f"feet not reached ({leg_err * 1000:.1f} mm)")
    info = {"t_grasp": t_g, "t_walk_end": gait.t_end, "steps": len(gait.steps), "path_len": path.length,
            "lean_deg": float(np.rad2deg(theta_g)), "squat_m": float(squat_g),
            "arm_err_max_m": float(err_r[after].max()),
            "grasp_region": grasp.region, "grasp_penetration_m": grasp.penetration,
            "grasp_tips": grasp.tips_in_contact, "ankle_targets": gait.ankle.copy(),
            "foot_pitch": gait.foot_pitch.copy()}
    if lgrasp is not None:
        info.update(handover_frame=h_frame, left_grasp_region=lgrasp.region,
                    left_grasp_tips=lgrasp.tips_in_contact)
    return Motion(fps, rot, transl, obj_rot, obj_pos, g_frame, grasp, stand_yaw, info,
                  release_frame=h_frame if handing else -1)


def _forearm_pole(rig: Rig, hand: HandModel, wrist: Array, wrist_rot: Array, shoulder: Array) -> Array:
    """Elbow pole that lines the forearm up with the hand (a neutral wrist).

    The ideal elbow sits one forearm length behind the wrist along the hand's finger axis; the
    IK swivels the elbow as close to it as the shoulder allows. Blended with straight down, so
    the elbow stays low (people do not raise the elbow to keep the wrist straight).
    """
    f = np.einsum("tij,j->ti", wrist_rot, hand.f_rest)
    ideal = wrist - f * rig.fore
    pole = _unit(ideal - shoulder)
    return _unit(0.55 * pole - 0.45 * UP)


def table_penetration(rig: Rig, scene: Scene, rot: Array, transl: Array, start: int) -> float:
    """Deepest body vertex inside the table top slab (m) from frame ``start`` (every 4th frame)."""
    from .scene import TABLE_TOP_THICKNESS
    frames = np.arange(max(start, 0), rot.shape[0], 4)
    b = torch.as_tensor(rig.betas)[None].expand(len(frames), -1)
    ids = torch.arange(0, rig.body.num_vertices, 3)  # every third vertex is dense enough (~1 cm)
    with torch.no_grad():
        v = rig.body.vertices_at(ids, b, torch.as_tensor(rot[frames], dtype=torch.float32),
                                 torch.as_tensor(transl[frames], dtype=torch.float32)).double().numpy()
    local = (v - scene.table_centre) @ rot_y(scene.table_yaw)             # table frame (R^T p)
    w, d = scene.table_size
    h = scene.table_height
    depth = np.minimum.reduce([w / 2 - np.abs(local[..., 0]), d / 2 - np.abs(local[..., 2]),
                               h - local[..., 1], local[..., 1] - (h - TABLE_TOP_THICKNESS)])
    return float(max(0.0, depth.max()))


def reach_penetration(rig: Rig, rot: Array, transl: Array, obj_rot: Array, obj_pos: Array,
                      sdf: ObjectSDF, upto: int) -> float:
    """Deepest right-hand vertex inside the (static) object over the frames before the grasp."""
    frames = np.arange(max(0, upto - int(2.5 * 30)), upto)
    if len(frames) == 0:
        return 0.0
    b = torch.as_tensor(rig.betas)[None].expand(len(frames), -1)
    with torch.no_grad():
        v = rig.body.vertices_at(rig.body.rhand_ids, b, torch.as_tensor(rot[frames], dtype=torch.float32),
                                 torch.as_tensor(transl[frames], dtype=torch.float32)).double().numpy()
    local = (v - obj_pos[0]) @ obj_rot[0]
    d = sdf.query(torch.as_tensor(local, dtype=torch.float32)).numpy()
    return float(max(0.0, -d.min()))


def _check_path_clear(scene: Scene, path: Path) -> None:
    """Refuse paths that cut through the table (plus 15 cm)."""
    r = rot_y(scene.table_yaw)
    local = (path.pts - scene.table_centre) @ r
    w, d = scene.table_size
    inside = (np.abs(local[:, 0]) < w / 2 + 0.15) & (np.abs(local[:, 2]) < d / 2 + 0.12)
    if inside[: int(0.97 * len(inside))].any():
        raise SynthesisFailed("walking path crosses the table")


def _cap_pelvis(rig: Rig, root_rot: Array, pel: Array, pel_y: Array, ankle: Array) -> Array:
    """Lower the pelvis where a leg could not reach its planted foot; smooth, never above the cap."""
    lmax = 0.995 * (rig.thigh + rig.shin)
    cap = np.full(len(pel_y), np.inf)
    for side, hip in ((0, J["left_hip"]), (1, J["right_hip"])):
        off = np.einsum("tij,j->ti", root_rot, rig.rest[hip] - rig.j0)  # hip relative to the pelvis
        dxz = np.linalg.norm((pel + off - ankle[:, side])[:, [0, 2]], axis=1)
        room = np.sqrt(np.maximum(lmax ** 2 - dxz ** 2, 0.0))
        cap = np.minimum(cap, ankle[:, side, 1] + room - off[:, 1])
    y = np.minimum(pel_y, cap)
    y = gaussian_filter1d(y, 1.5, mode="nearest")
    return np.minimum(y, cap - 1e-4)


def _arm_ik(rig: Rig, rot: Array, g: Array, p: Array, side: int, wrist: Array, wrist_rot: Array,
            pole: Array) -> Array:
    """Two-bone IK shoulder->elbow->wrist, wrist orientation, half the forearm twist to the elbow."""
    name = "left" if side == 0 else "right"
    sh, el, wr, co = (J[f"{name}_shoulder"], J[f"{name}_elbow"], J[f"{name}_wrist"], J[f"{name}_collar"])
    elbow, end, _ = two_bone_ik(p[:, sh], wrist, pole, rig.skel.bone_length(el), rig.skel.bone_length(wr),
                                max_bend_deg=150.0)
    rest_pole = np.array([0.0, 0.0, -1.0])
    g_sh, g_el = chain_rotations(rig.rest[sh], rig.rest[el], rig.rest[wr], rest_pole,
                                 p[:, sh], elbow, end, pole)
    r_sh = np.swapaxes(g[:, co], -1, -2) @ g_sh
    r_el = np.swapaxes(g_sh, -1, -2) @ g_el
    r_wr = np.swapaxes(g_el, -1, -2) @ wrist_rot
    axis = rig.skel.offsets[wr] / np.linalg.norm(rig.skel.offsets[wr])
    q = Rotation.from_matrix(r_wr).as_quat()                    # (T, 4) xyzw
    ang = np.unwrap(2 * np.arctan2(q[:, :3] @ axis, q[:, 3]))  # signed twist, continuous in time
    th = rot_axis(axis, 0.5 * ang)                             # half of it goes to the elbow
    r_el = r_el @ th
    r_wr = np.swapaxes(th, -1, -2) @ r_wr
    rot[:, sh], rot[:, el], rot[:, wr] = r_sh, r_el, r_wr
    return np.linalg.norm(end - wrist, axis=1)


# in swing the foot hangs from the shank near neutral (the ankle dorsiflexes ~0-10 deg through the
# gait cycle, Perry & Burnfield 2010); a swing foot held level while the knee flexes reached 31-38
# deg (the quality suite's 20 deg range and its tolerance): its toes tip down to stay within this
SWING_DORSIFLEXION_DEG = 12.0


def _swing_weight(swinging: Array) -> Array:
    """(T, 2) bool swing -> (T, 2) weight 0..1: 1 in mid-swing, easing to 0 at lift and landing."""
    w = np.zeros(swinging.shape)
    for f in range(swinging.shape[1]):
        edges = np.flatnonzero(np.diff(np.r_[0, swinging[:, f].astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2]):
            w[a:b, f] = np.sin(np.pi * (np.arange(a, b) - a + 0.5) / (b - a)) ** 2   # eased: no toe flick
    return w


def _leg_ik(rig: Rig, rot: Array, g: Array, p: Array, ankle: Array, foot_yaw: Array,
            foot_pitch: Array, swinging: Array | None = None) -> float:
    """Two-bone IK hip->knee->ankle onto the planted/swinging ankle targets; flat feet at their yaw
    (a swinging foot pitched toes-down where it would dorsiflex past SWING_DORSIFLEXION_DEG)."""
    worst = 0.0
    sw = None if swinging is None else _swing_weight(swinging)
    for side, name in ((0, "left"), (1, "right")):
        hip, kn, an = J[f"{name}_hip"], J[f"{name}_knee"], J[f"{name}_ankle"]
        out = 1.0 if side == 0 else -1.0
        pole = heading_dir(foot_yaw[:, side]) + 0.08 * out * left_dir(foot_yaw[:, side])
        knee, end, _ = two_bone_ik(p[:, hip], ankle[:, side], pole, rig.skel.bone_length(kn),
                                   rig.skel.bone_length(an))
        g_hip, g_kn = chain_rotations(rig.rest[hip], rig.rest[kn], rig.rest[an], np.array([0.0, 0, 1.0]),
                                      p[:, hip], knee, end, pole)
        rot[:, hip] = np.swapaxes(g[:, 0], -1, -2) @ g_hip
        rot[:, kn] = np.swapaxes(g_hip, -1, -2) @ g_kn
        rot[:, an] = np.swapaxes(g_kn, -1, -2) @ rot_y(foot_yaw[:, side]) @ rot_x(foot_pitch[:, side])
        if sw is not None:   # + about x = plantarflexion (toes down), as the quality suite reads it
            pitch = np.arctan2(rot[:, an, 2, 1], rot[:, an, 1, 1])
            excess = np.clip(-np.deg2rad(SWING_DORSIFLEXION_DEG) - pitch, 0.0, None)
            rot[:, an] = rot[:, an] @ rot_x(sw[:, side] * excess)
        worst = max(worst, float(np.linalg.norm(end - ankle[:, side], axis=1).max()))
    return worst


def _look_targets(scene: Scene, times: Array, gait, bf: BodyFrame, c_w: Array, track: ObjectTrack,
                  t_g: float, P: Array) -> Array:
    """Where the head looks: ahead while walking, then the object; forward while drinking."""
    T = len(times)
    ahead = P + heading_dir(gait.pelvis_yaw) * 3.0
    ahead[:, 1] = 1.1
    obj = np.repeat(c_w[None], T, 0)
    after = times >= t_g
    obj[after] = track(times[after])[0]
    w = smoothstep((times - (gait.t_end - 1.4)) / 1.0)
    look = (1 - w)[:, None] * ahead + w[:, None] * obj
    if scene.task == "drink":
        fwd_pt = bf.mouth + bf.fwd * 1.0 + UP * 0.25
        wd = smoothstep((times - track.t[-2]) / max(track.t[-1] - track.t[-2], 1e-3))
        look = (1 - wd)[:, None] * look + wd[:, None] * fwd_pt
    return look


def _head_look(rig: Rig, rot: Array, transl: Array, target: Array) -> None:
    """Neck (40%) and head (60%) yaw/pitch towards the target, clamped to a comfortable range."""
    g, p = rig.skel.fk(rot, transl, upto=J["head"] + 1)
    d = target - p[:, J["head"]]
    local = np.einsum("tji,tj->ti", g[:, J["spine3"]], d)
    yaw = np.clip(np.arctan2(local[:, 0], local[:, 2]), -1.2, 1.2)
    pitch = np.clip(np.arctan2(-local[:, 1], np.hypot(local[:, 0], local[:, 2])), -0.6, 0.9)
    yaw = gaussian_filter1d(yaw, 2.0, mode="nearest")
    pitch = gaussian_filter1d(pitch, 2.0, mode="nearest")
    rot[:, J["neck"]] = rot_y(0.4 * yaw) @ rot_x(0.4 * pitch)
    rot[:, J["head"]] = rot_y(0.6 * yaw) @ rot_x(0.6 * pitch)

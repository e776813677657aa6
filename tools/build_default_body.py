"""Build the bundled default body (``assets/body/default_body.npz``) from anny's CC0 MakeHuman data.

The result is an SMPL-X-layout body: 55 joints in SMPL-X order and kinematic tree, a T-pose rest pose
(+Y up, facing +Z, left = +X, metres, soles on y = 0), 10 shape coefficients (PCA of sampled adult
phenotypes, betas = 0 is their mean), a J_regressor, skinning weights and the 99 named markers.
anny is needed only here (``pip install .[build-body]``); the product loads the npz without it.

Steps (each sample of the phenotype space goes through the same 1-4):
  1. anny rest mesh + bones of a phenotype vector (A-pose, Z-up) -> our axes.
  2. Re-pose to SMPL-X's T-pose with anny's own skinning: arms along +-X with the elbow's flexion
     axis vertical, forearm twisted so the palm faces down (thumb forward), fingers straightened in
     the palm plane, thumb straightened along its metacarpal.
  3. Merge the 104 anny bones into the 55 SMPL-X joints (joint = head of the group's first bone).
  4. Put the pelvis at x = z = 0 and the soles on y = 0.
  5. PCA of the T-posed meshes -> v_template (mean) and shapedirs (scaled so betas ~ N(0, 1)).
  6. J_regressor: per joint, non-negative weights over nearby vertices that sum to 1, fitted so
     J_regressor @ v_shaped gives the joints of every sample.
  7. Markers: for each name, the surface vertex where a ray from its anchor joint along the
     anatomical direction (``MARKER_ANCHORS``) leaves the body part.

Run: ``python tools/build_default_body.py [--out assets/body/default_body.npz] [--samples 400]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SEED = 20250611
N_SAMPLES = 400
N_BETAS = 10

# anny (Blender, Z-up, facing -Y) -> ours (+Y up, facing +Z, left = +X): (x, y, z) -> (x, z, -y)
AXES = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

_FINGER = {1: "thumb", 2: "index", 3: "middle", 4: "ring", 5: "pinky"}


def bone_to_joint(bone: str) -> str:
    """SMPL-X joint name a (104-bone) anny bone is merged into."""
    side = {"L": "left_", "R": "right_"}.get(bone[-1], "") if bone[-2:] in (".L", ".R") else ""
    b = bone[:-2] if side else bone
    if b in ("root", "pelvis", "spine05"):  # spine05 is the lumbar piece just above the root
        return "pelvis"
    if b in ("spine04", "spine03"):
        return "spine1"
    if b == "spine02":
        return "spine2"
    if b == "spine01":
        return "spine3"
    if b.startswith("neck"):
        return "neck"
    if b == "head":
        return "head"
    if b == "eye":
        return side + "eye_smplhf"
    table = {"upperleg01": "hip", "upperleg02": "hip", "lowerleg01": "knee", "lowerleg02": "knee",
             "foot": "ankle", "clavicle": "collar", "shoulder01": "collar",
             "upperarm01": "shoulder", "upperarm02": "shoulder", "lowerarm01": "elbow",
             "lowerarm02": "elbow", "wrist": "wrist"}
    if b in table:
        return side + table[b]
    if b.startswith("toe"):
        return side + "foot"
    if b.startswith("metacarpal"):
        return side + "wrist"
    if b.startswith("finger"):
        f, i = b[len("finger"):].split("-")
        return f"{side}{_FINGER[int(f)]}{i}"
    raise KeyError(f"no SMPL-X joint for anny bone '{bone}'")


# ----------------------------------------------------------------------------- anny side

def load_anny():
    """anny's full-body model with dense LBS weights (so we can skin in batch ourselves)."""
    cache = Path(tempfile.gettempdir()) / "toho-anny-cache"
    os.environ.setdefault("ANNY_CACHE_DIR", str(cache / "anny"))
    os.environ.setdefault("XDG_CACHE_HOME", str(cache / "xdg"))
    try:
        import anny
    except ImportError:
        sys.exit("anny is not installed: pip install '.[build-body]'")
    return anny, anny.Anny(skinning_method="lbs", phenotypes="all")


def sample_phenotypes(model, n: int, seed: int):
    """(n, P) adult phenotype vectors in the model's label order.

    Age: 20-60 years (anny's calibrated morphological-age mapping); gender uniform; height from
    anny's WHO-calibrated conditional distribution; muscle and weight Beta(4, 4) around the middle
    (sd 0.17); proportions, cup size and firmness Beta(2, 2) (sd 0.22); race weights uniform on the
    simplex. The minor phenotypes are spread wider so the later components stay visible.
    """
    import torch
    from anny.shape_distribution import SimpleShapeDistribution
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    dist = SimpleShapeDistribution(model)
    years = 20.0 + 40.0 * torch.rand(n, generator=g, dtype=torch.float64)
    age = dist.morphological_age_mapping.morphological_to_anny_age(years)
    gender = torch.rand(n, generator=g, dtype=torch.float64)
    boys = dist.boys_conditional_height_distribution.get_torch_distribution(age).sample()
    girls = dist.girls_conditional_height_distribution.get_torch_distribution(age).sample()
    height = torch.where(gender <= 0.5, boys, girls)
    def beta(a: float) -> torch.Tensor:
        a = torch.tensor(a, dtype=torch.float64)
        return torch.distributions.Beta(a, a).sample((n,))
    race = torch.distributions.Dirichlet(torch.ones(3, dtype=torch.float64)).sample((n,))
    values = dict(age=age, gender=gender, height=height, african=race[:, 0], asian=race[:, 1],
                  caucasian=race[:, 2], muscle=beta(4.0), weight=beta(4.0))
    for k in ("proportions", "cupsize", "firmness"):
        values[k] = beta(2.0)
    return torch.stack([values[k] for k in model.phenotype_labels], 1), years


def anny_rest(model, phen) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest (A-pose) vertices (N,V,3), bone heads (N,104,3), bone rotations (N,104,3,3), our axes."""
    import torch
    with torch.no_grad():
        coeffs = model._get_phenotype_blendshape_coefficients(
            phen, phen.new_zeros(phen.shape[0], 0), phen.new_zeros(phen.shape[0], 0))
        rest = model.get_rest_model(coeffs)
    v = rest["rest_vertices"].numpy() @ AXES.T
    h = rest["rest_bone_heads"].numpy() @ AXES.T
    r = AXES @ rest["rest_bone_poses"][..., :3, :3].numpy()
    return v, h, r


# ----------------------------------------------------------------------------- re-posing

def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def shortest_arc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,3),(N,3) -> (N,3,3) smallest rotation taking direction a to direction b."""
    a, b = _unit(a), _unit(b)
    v = np.cross(a, b)
    c = (a * b).sum(-1)
    k = np.zeros(a.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k = k - np.swapaxes(k, -1, -2)
    return np.eye(3) + k + k @ k / (1.0 + c)[..., None, None]


def frame(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,3,3) orthonormal frame with columns a, b (orthogonalised), a x b."""
    e1 = _unit(a)
    e2 = _unit(b - (b * e1).sum(-1, keepdims=True) * e1)
    return np.stack([e1, e2, np.cross(e1, e2)], -1)


def axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(N,3),(N,) -> (N,3,3) rotation matrices (the core's one rotation module)."""
    from toho_core.geometry.rotations import np_axis_angle_to_matrix
    return np_axis_angle_to_matrix(_unit(axis) * np.asarray(angle)[..., None])


def twist_angle(rot: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(N,3,3),(N,3) -> (N,) angle of the twist part of rot about axis (swing-twist split)."""
    w = 0.5 * np.sqrt(np.clip(1.0 + np.trace(rot, axis1=-2, axis2=-1), 1e-12, None))
    v = np.stack([rot[..., 2, 1] - rot[..., 1, 2], rot[..., 0, 2] - rot[..., 2, 0],
                  rot[..., 1, 0] - rot[..., 0, 1]], -1) / (4.0 * w[..., None])
    return 2.0 * np.arctan2((v * _unit(axis)).sum(-1), w)


class TPoser:
    """Re-poses anny's A-pose rest to SMPL-X's T-pose (batched over phenotype samples).

    ``local[k]`` is bone k's rotation about its rest head, expressed in the rest frame; a bone's
    world transform is x -> R_k x + t_k with R_k = R_parent @ local[k]. Each rule below picks
    ``local[k]`` from where its parent already moved the bone, so the procedure is the same for
    every body shape.
    """

    def __init__(self, labels: list[str], parents: list[int]):
        self.labels, self.parents = labels, parents
        self.idx = {n: i for i, n in enumerate(labels)}

    def __call__(self, heads: np.ndarray, rots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """heads (N,B,3), rots (N,B,3,3) -> world rotations (N,B,3,3), translations (N,B,3)."""
        n, nb = heads.shape[:2]
        rw = np.tile(np.eye(3), (n, nb, 1, 1))
        tw = np.zeros((n, nb, 3))
        ix = self.idx
        self._finger_dir: dict[str, np.ndarray] = {}
        self.forearm_twist_deg: dict[str, np.ndarray] = {}  # per side, (N,)

        def head(name: str) -> np.ndarray:
            return heads[:, ix[name]]

        for k, name in enumerate(self.labels):
            p = self.parents[k]
            if p < 0:
                continue
            local = self._rule(name, k, p, rots, rw, head)
            rw[:, k] = rw[:, p] @ local
            h = heads[:, k]
            moved_origin = h - np.einsum("nij,nj->ni", local, h)  # rotation about the head h
            tw[:, k] = np.einsum("nij,nj->ni", rw[:, p], moved_origin) + tw[:, p]
        return rw, tw

    def _rule(self, name: str, k: int, p: int, rots: np.ndarray, rw: np.ndarray,
              head: Callable[[str], np.ndarray]) -> np.ndarray:
        """(N,3,3) local rotation of bone k (parent p) in its parent-moved rest frame."""
        n = rw.shape[0]
        eye = np.tile(np.eye(3), (n, 1, 1))
        if name[-2:] not in (".L", ".R"):
            return eye
        s = name[-1]
        sign = 1.0 if s == "L" else -1.0
        out = np.array([sign, 0.0, 0.0])
        fwd = np.array([0.0, 0.0, 1.0])
        rp_t = np.swapaxes(rw[:, p], -1, -2)  # world -> parent-moved rest frame
        base = name[:-2]

        def to_local(d: np.ndarray) -> np.ndarray:
            return np.einsum("nij,nj->ni", rp_t, np.broadcast_to(d, (n, 3)))

        if base == "upperarm01":
            # upper arm along +-X, forearm (as bent in the A-pose) pointing forward: the elbow's
            # flexion axis becomes vertical, as in SMPL-X's T-pose with the palms down
            upper = head(f"lowerarm01.{s}") - head(name)
            fore = head(f"wrist.{s}") - head(f"lowerarm01.{s}")
            a = frame(upper, fore)
            b = frame(to_local(out), to_local(fwd))
            return b @ np.swapaxes(a, -1, -2)
        if base == "lowerarm01":  # straighten the elbow
            return shortest_arc(head(f"wrist.{s}") - head(name), to_local(out))
        if base == "lowerarm02":
            # forearm twist (pronation) so the hand can reach palm-down with a small wrist swing
            cur = frame(np.einsum("nij,nj->ni", rw[:, p], self._hand_dir(head, s)),
                        np.einsum("nij,nj->ni", rw[:, p], self._hand_across(head, s)))
            tgt = frame(np.broadcast_to(out, (n, 3)), np.broadcast_to(-fwd, (n, 3)))
            theta = twist_angle(tgt @ np.swapaxes(cur, -1, -2), np.broadcast_to(out, (n, 3)))
            twist_world = axis_angle(np.broadcast_to(out, (n, 3)), theta)
            self.forearm_twist_deg[s] = np.degrees(theta)
            return rp_t @ twist_world @ rw[:, p]
        if base == "wrist":
            # hand along the arm, index->pinky knuckles pointing backwards (thumb forward, palm down)
            a = frame(self._hand_dir(head, s), self._hand_across(head, s))
            b = frame(to_local(out), to_local(-fwd))
            return b @ np.swapaxes(a, -1, -2)
        if base.startswith("finger"):
            f, i = (int(c) for c in base[len("finger"):].split("-"))
            if i == 3:
                u = rots[:, k, :, 1]  # leaf bone: its own axis (Blender bones point along local y)
            else:
                u = head(f"finger{f}-{i + 1}.{s}") - head(name)
            d_world = np.einsum("nij,nj->ni", rw[:, p], u)
            key = f"{f}{s}"
            if f == 1:
                if i == 1:  # thumb: forward-out as in SMPL-X, only a little below the palm plane
                    self._finger_dir[key] = _unit(d_world * np.array([1.0, 0.3, 1.0]))
            elif i == 1:  # de-flex into the palm plane (normal = Y), halve the relaxed spread
                flat = _unit(d_world * np.array([1.0, 0.0, 1.0]))
                self._finger_dir[key] = _unit(flat + out)
            return shortest_arc(u, to_local(self._finger_dir[key]))
        return eye

    @staticmethod
    def _hand_dir(head: Callable[[str], np.ndarray], s: str) -> np.ndarray:
        return head(f"finger3-1.{s}") - head(f"wrist.{s}")

    @staticmethod
    def _hand_across(head: Callable[[str], np.ndarray], s: str) -> np.ndarray:
        return head(f"finger5-1.{s}") - head(f"finger2-1.{s}")


def skin(verts: np.ndarray, weights: np.ndarray, rw: np.ndarray, tw: np.ndarray) -> np.ndarray:
    """LBS: verts (N,V,3), weights (V,B), rw (N,B,3,3), tw (N,B,3) -> (N,V,3)."""
    out = np.empty_like(verts)
    for i in range(verts.shape[0]):
        r = np.einsum("vb,bij->vij", weights, rw[i])
        t = weights @ tw[i]
        out[i] = np.einsum("vij,vj->vi", r, verts[i]) + t
    return out


def moved_heads(heads: np.ndarray, rw: np.ndarray, tw: np.ndarray, parents: list[int]) -> np.ndarray:
    """Bone heads after re-posing: each head moves with its parent bone (N,B,3)."""
    out = heads.copy()
    for k, p in enumerate(parents):
        if p >= 0:
            out[:, k] = np.einsum("nij,nj->ni", rw[:, p], heads[:, k]) + tw[:, p]
    return out


# ----------------------------------------------------------------------------- SMPL-X joints

def smplx_joints(heads: np.ndarray, verts: np.ndarray, labels: list[str], mouth_ids: np.ndarray
                 ) -> np.ndarray:
    """(N,B,3) re-posed anny heads -> (N,55,3) SMPL-X joints (group pivots, toe base, jaw)."""
    from toho_core.body.skeleton import JOINT_INDEX, JOINT_NAMES
    ix = {n: i for i, n in enumerate(labels)}
    j = np.zeros((heads.shape[0], len(JOINT_NAMES), 3))
    for name in JOINT_NAMES:
        if name in ("jaw", "left_foot", "right_foot"):
            continue
        first = next(b for b in labels if bone_to_joint(b) == name)  # parents precede children
        j[:, JOINT_INDEX[name]] = heads[:, ix[first]]
    for s, side in (("L", "left"), ("R", "right")):  # SMPL-X foot joint: base of the toes
        j[:, JOINT_INDEX[f"{side}_foot"]] = np.mean(
            [heads[:, ix[f"toe{t}-1.{s}"]] for t in range(1, 6)], 0)
    # jaw: a pivot behind the lips at their height (the temporomandibular region); anny has no jaw
    # bone, so it only anchors the mouth markers and carries no skinning weight
    lips = verts[:, mouth_ids]  # (N, M, 3) front of the mouth opening
    j[:, JOINT_INDEX["jaw"]] = np.stack(
        [np.zeros(len(lips)), lips[..., 1].mean(1), lips[..., 2].mean(1) - 0.06], 1)
    return j


def mouth_front_ids(model, verts0: np.ndarray) -> np.ndarray:
    """Vertex ids of the front rim of the mouth cavity (the lip line)."""
    ids = region_vertex_ids(model, ["mouth_cavity"])
    z = verts0[ids, 2]
    return ids[z >= np.quantile(z, 0.97)]


def region_vertex_ids(model, labels: list[str]) -> np.ndarray:
    from anny.face_segmentation import get_face_segmentation_mask
    mask = get_face_segmentation_mask(model, labels).numpy()
    faces = model.faces.numpy()[mask]
    return np.unique(faces)


# ----------------------------------------------------------------------------- fitting

def pca_shape_space(samples: np.ndarray, k: int
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """samples (N,V,3) -> mean (V,3), shapedirs (V,3,k) scaled to 1 sd, betas (N,k), explained."""
    n, v, _ = samples.shape
    x = samples.reshape(n, -1)
    mean = x.mean(0)
    u, s, vt = np.linalg.svd(x - mean, full_matrices=False)
    sd = s / np.sqrt(n - 1)
    dirs = vt[:k] * sd[:k, None]  # (k, 3V)
    betas = u[:, :k] * np.sqrt(n - 1)
    explained = (s ** 2) / (s ** 2).sum()
    return mean.reshape(v, 3), dirs.T.reshape(v, 3, k), betas, explained


def fix_signs(mean: np.ndarray, dirs: np.ndarray, betas: np.ndarray) -> None:
    """Deterministic signs: +beta makes the body taller if that component changes the height, else
    moves its largest-moving vertex in + direction (in place)."""
    for c in range(dirs.shape[-1]):
        tall = np.ptp(mean[:, 1] + dirs[:, 1, c]) - np.ptp(mean[:, 1] - dirs[:, 1, c])
        ref = tall if abs(tall) > 1e-3 else dirs[..., c].reshape(-1)[np.abs(dirs[..., c]).argmax()]
        if ref < 0:
            dirs[..., c] *= -1
            betas[:, c] *= -1


def fit_regressor(samples: np.ndarray, joints: np.ndarray, mean: np.ndarray, dirs: np.ndarray,
                  betas: np.ndarray, weights: np.ndarray, exclude: np.ndarray, mu: float = 1e-5
                  ) -> tuple[np.ndarray, np.ndarray]:
    """J_regressor (55,V), rows summing to 1, over each joint's nearby vertices.

    samples (N,V,3), joints (N,55,3), mean (V,3), dirs (V,3,10), betas (N,10). Candidates for joint
    j: the 400 vertices nearest to it (mean shape) among those dominated by j, its parent or its
    children (eyes: their eyeball; jaw: head and neck). First a non-negative fit across all samples
    (local and anatomically safe, but anny's rig joints move a little against the skin, up to ~1 cm
    at the knees, which no convex vertex mix follows); then the smallest correction (ridge mu) that
    makes J_reg @ (mean + dirs . betas) reproduce the joints' least-squares linear dependence on the
    betas, the only way the body model ever uses it. Returns the regressor and the per-joint RMS
    error over the samples (m).
    """
    from scipy.optimize import nnls

    from toho_core.body.skeleton import JOINT_INDEX, NUM_JOINTS, PARENTS
    n, v, _ = samples.shape
    dominant = weights.argmax(1)
    mean_j = joints.mean(0)
    lin = np.linalg.lstsq(np.c_[np.ones(n), betas], joints.reshape(n, -1), rcond=None)[0]
    lin = lin.reshape(-1, NUM_JOINTS, 3)  # (11, 55, 3): joints at betas 0, then per beta
    reg = np.zeros((NUM_JOINTS, v))
    err = np.zeros(NUM_JOINTS)
    allowed = np.ones(v, bool)
    allowed[exclude] = False
    for j in range(NUM_JOINTS):
        if j in (JOINT_INDEX["left_eye_smplhf"], JOINT_INDEX["right_eye_smplhf"]):
            group, ok = [j], np.ones(v, bool)
        elif j == JOINT_INDEX["jaw"]:
            group, ok = [JOINT_INDEX["head"], JOINT_INDEX["neck"]], allowed
        else:
            group = [j] + ([PARENTS[j]] if PARENTS[j] >= 0 else []) + \
                [c for c in range(NUM_JOINTS) if PARENTS[c] == j]
            ok = allowed
        cand = np.flatnonzero(np.isin(dominant, group) & ok)
        cand = cand[np.argsort(np.linalg.norm(mean[cand] - mean_j[j], axis=1))[:400]]
        k = len(cand)
        a = samples[:, cand, :].transpose(0, 2, 1).reshape(3 * n, k)  # (3N, K)
        lam = 10.0 * np.sqrt(n)  # sum-to-one as a heavily weighted row
        w0, _ = nnls(np.vstack([a, lam * np.ones((1, k))]),
                     np.concatenate([joints[:, j].reshape(-1), [lam]]), maxiter=50 * k)
        m = np.concatenate([mean[cand][None], np.moveaxis(dirs[cand], -1, 0)], 0)  # (11, K, 3)
        m = np.vstack([m.transpose(0, 2, 1).reshape(-1, k), np.ones((1, k))])
        b = np.concatenate([lin[:, j].reshape(-1), [1.0]])
        w = w0 + np.linalg.solve(m.T @ m + mu * np.eye(k), m.T @ (b - m @ w0))
        w /= w.sum()
        reg[j, cand] = w
        err[j] = np.sqrt(((np.einsum("nkc,k->nc", samples[:, cand], w) - joints[:, j]) ** 2)
                         .sum(-1).mean())
    return reg, err


# ----------------------------------------------------------------------------- markers

def ray_hit(origin: np.ndarray, d: np.ndarray, tri: np.ndarray) -> float | None:
    """Smallest t > 0 where origin + t d crosses a triangle of tri (F,3,3) (Moeller-Trumbore)."""
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(d, e2)
    det = (e1 * p).sum(1)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - tri[:, 0]
    u = (s * p).sum(1) * inv
    q = np.cross(s, e1)
    w = (q @ d) * inv
    t = (e2 * q).sum(1) * inv
    hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0)
    return float(t[hit].min()) if hit.any() else None


def place_markers(v: np.ndarray, faces: np.ndarray, joints: np.ndarray, weights: np.ndarray,
                  exclude: np.ndarray) -> tuple[np.ndarray, dict[str, float]]:
    """(99,) vertex ids: where a ray from the anchor joint along its direction meets the skin.

    The body part is the surface dominated by the anchor joint, its parent and its children (face
    markers: head and neck, without the mouth and eye cavities); the marker is the part's vertex
    facing along the ray that is nearest to the ray's first crossing of the part (a ray through the
    eye opening crosses nothing: then the one nearest to the ray). Some origins differ from the
    bare joint: the palm markers cast from mid-palm (not the wrist) and the front/back head markers
    from mid-skull. The mouth markers cast from the jaw joint, 6 cm behind the lip line.
    """
    import trimesh

    from toho_core.body.markers import MARKER_ANCHORS, marker_names
    from toho_core.body.skeleton import JOINT_INDEX, NUM_JOINTS, PARENTS
    normals = np.asarray(trimesh.Trimesh(v, faces, process=False).vertex_normals)
    dominant = weights.argmax(1)
    allowed = np.ones(len(v), bool)
    allowed[exclude] = False
    ids = np.zeros(len(marker_names()), np.int64)
    cos_normal: dict[str, float] = {}
    for m, name in enumerate(marker_names()):
        jname, direction = MARKER_ANCHORS[name]
        j = JOINT_INDEX[jname]
        d = _unit(np.asarray(direction, float))
        origin = joints[j].copy()
        if jname in ("jaw", "left_eye_smplhf", "right_eye_smplhf"):
            group = [JOINT_INDEX["head"], JOINT_INDEX["neck"]]
        else:
            group = [j] + ([PARENTS[j]] if PARENTS[j] >= 0 else []) + \
                [c for c in range(NUM_JOINTS) if PARENTS[c] == j]
        if name[1:] in ("FHD", "BHD"):  # from mid-skull: SMPL-X's head joint sits at the atlas
            origin = joints[j] + np.array([0.0, 0.5 * (v[:, 1].max() - joints[j][1]), 0.0])
        if name[1:] in ("IHAND", "OHAND"):
            side = "left" if name[0] == "L" else "right"
            origin = 0.5 * (joints[j] + joints[JOINT_INDEX[f"{side}_middle1"]])
            group = [j]
        part = np.isin(dominant, group) & allowed
        if name[1:] in ("IDX3", "MID3", "RNG3", "PNK3", "THM4"):
            # fingertips: the tip of the pad, i.e. the distal phalanx's farthest point along itself
            # (fingers are spread a little, so the anchor's +-X would graze the side of the tip)
            tip = np.flatnonzero((dominant == j) & allowed)
            axis = _unit(joints[j] - joints[PARENTS[j]])
            ids[m] = tip[np.argmax((v[tip] - joints[j]) @ axis)]
            cos_normal[name] = float(normals[ids[m]] @ axis)
            continue
        tri = faces[part[faces].all(1)]
        t = ray_hit(origin, d, v[tri])
        cand = np.flatnonzero(part & (normals @ d > 0))  # skin that faces the way the ray goes
        if t is None:
            rel = v[cand] - origin
            along = rel @ d
            off = np.linalg.norm(rel - along[:, None] * d, axis=1)
            pick = cand[np.argmin(np.where(along > 0, off + 0.1 * along, np.inf))]
        else:
            pick = cand[np.argmin(np.linalg.norm(v[cand] - (origin + t * d), axis=1))]
        ids[m] = pick
        cos_normal[name] = float(normals[pick] @ d)
    return ids, cos_normal


# ----------------------------------------------------------------------------- main

def build(n_samples: int, seed: int, out: Path) -> None:
    t0 = time.time()
    import torch
    torch.set_num_threads(min(2, os.cpu_count() or 1))
    anny, model = load_anny()
    from toho_core.body.data import BodyData, load_body_npz, save_body_npz
    from toho_core.body.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS
    labels, parents = list(model.bone_labels), list(model.bone_parents)
    print(f"anny {anny.__version__}: {model.template_vertices.shape[0]} vertices, "
          f"{len(model.faces)} faces, {len(labels)} bones, phenotypes {model.phenotype_labels}")

    phen, years = sample_phenotypes(model, n_samples, seed)
    verts, heads, rots = anny_rest(model, phen)
    stature = np.ptp(verts[..., 1], 1)
    print(f"sampled {n_samples} adults (seed {seed}): age {years.min():.0f}-{years.max():.0f} y, "
          f"A-pose stature {stature.min():.2f}-{stature.max():.2f} m")

    # 2. T-pose
    bone_w = model.dense_vertex_bone_weights.numpy().astype(np.float64)  # (V, 104)
    poser = TPoser(labels, parents)
    rw, tw = poser(heads, rots)
    verts_t = skin(verts, bone_w, rw, tw)
    heads_t = moved_heads(heads, rw, tw, parents)
    print("re-posed to the T-pose; forearm twist to palm-down (mean) "
          + ", ".join(f"{s} {t.mean():.1f} deg" for s, t in poser.forearm_twist_deg.items()))

    # 3./4. joints, placement
    internal = region_vertex_ids(model, ["mouth_cavity", "tongue", "eye_back.L", "eye_back.R",
                                         "eye_cavity.L", "eye_cavity.R"])
    mouth = mouth_front_ids(model, verts_t[0])
    joints = smplx_joints(heads_t, verts_t, labels, mouth)
    shift = np.stack([joints[:, 0, 0], verts_t[..., 1].min(1), joints[:, 0, 2]], 1)  # (N, 3)
    verts_t -= shift[:, None]
    joints -= shift[:, None]

    # weights: anny bones summed per SMPL-X joint
    merge = np.zeros((len(labels), NUM_JOINTS))
    for b, name in enumerate(labels):
        merge[b, JOINT_INDEX[bone_to_joint(name)]] = 1.0
    weights = bone_w @ merge
    weights /= weights.sum(1, keepdims=True)

    if os.environ.get("TOHO_BODY_DUMP"):  # intermediate arrays, for working on the builder
        np.savez(os.environ["TOHO_BODY_DUMP"], verts=verts_t, joints=joints, weights=weights,
                 internal=internal, mouth=mouth, faces=model.faces.numpy())

    # 5. shape space
    mean, dirs, betas, explained = pca_shape_space(verts_t, N_BETAS)
    fix_signs(mean, dirs, betas)
    print("PCA: variance explained by the 10 components "
          + " ".join(f"{100 * e:.1f}%" for e in explained[:N_BETAS])
          + f" (total {100 * explained[:N_BETAS].sum():.2f}%)")
    recon_err = np.linalg.norm(mean + np.einsum("nk,vck->nvc", betas, dirs) - verts_t, axis=-1)
    print(f"PCA reconstruction error over the samples: mean {1000 * recon_err.mean():.1f} mm, "
          f"max {1000 * recon_err.max():.1f} mm")

    # 6. regressor
    reg, err = fit_regressor(verts_t, joints, mean, dirs, betas, weights, internal)
    worst = np.argsort(err)[::-1][:4]
    print(f"J_regressor fit over {n_samples} shapes: mean {1000 * err.mean():.1f} mm, worst "
          + ", ".join(f"{JOINT_NAMES[i]} {1000 * err[i]:.1f}" for i in worst) + " mm; "
          f"sum |w| per row max {np.abs(reg).sum(1).max():.1f}")
    j_model = reg @ mean
    print("joints at betas 0 vs the samples' mean joints: max "
          f"{1000 * np.abs(j_model - joints.mean(0)).max():.1f} mm")

    # 7. markers on the mean shape
    faces = model.faces.numpy().astype(np.int64)
    markers, cos_n = place_markers(mean, faces, j_model, weights, internal)
    bad = [k for k, c in cos_n.items() if c < 0]
    print(f"markers: {len(markers)} placed; normal . anchor direction min {min(cos_n.values()):.2f}"
          + (f" (below 0: {bad})" if bad else ""))

    body = BodyData(name="default", v_template=mean.astype(np.float32), faces=faces,
                    shapedirs=dirs.astype(np.float32), J_regressor=reg.astype(np.float32),
                    weights=weights.astype(np.float32), parents=np.array(PARENTS),
                    marker_vertices=markers, source="bundled")
    out.parent.mkdir(parents=True, exist_ok=True)
    save_body_npz(body, out)
    report(load_body_npz(out), out)
    print(f"done in {time.time() - t0:.0f} s")


def report(data, path: Path) -> None:
    """Print the acceptance figures of a built body (through BodyModel, as the product uses it)."""
    import torch

    from toho_core.body.markers import marker_names
    from toho_core.body.model import BodyModel
    from toho_core.body.skeleton import JOINT_INDEX
    body = BodyModel(data)
    z = torch.zeros(1, 10)
    v = body.shaped_vertices(z)[0].numpy()
    j = body.rest_joints(z)[0].numpy()
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB): {data.num_vertices} vertices, "
          f"{len(data.faces)} faces")
    print(f"height at betas 0: {float(body.height()[0]):.3f} m; lowest vertex y = "
          f"{1000 * v[:, 1].min():.1f} mm; ankle joints y = "
          f"{j[JOINT_INDEX['left_ankle'], 1]:.3f} m")
    for side in ("left", "right"):
        d = j[JOINT_INDEX[f"{side}_wrist"]] - j[JOINT_INDEX[f"{side}_shoulder"]]
        ang = np.degrees(np.arcsin(abs(d[1]) / np.linalg.norm(d)))
        print(f"{side} arm shoulder->wrist: {ang:.1f} deg from horizontal, direction "
              f"{np.round(d / np.linalg.norm(d), 3)}")
    heights = []
    for c in range(10):
        b = torch.zeros(3, 10)
        b[0, c], b[2, c] = -2.0, 2.0
        heights.append(body.height(b).numpy())
    print("height at beta_k = -2 / 0 / +2: " + "; ".join(
        f"{k}: {h[0]:.2f}/{h[1]:.2f}/{h[2]:.2f}" for k, h in enumerate(heights)))
    moved = [1000 * float(np.linalg.norm(2 * data.shapedirs[..., k], axis=1).max()) for k in range(10)]
    print("largest vertex move at beta_k = 2 (mm): " + " ".join(f"{m:.0f}" for m in moved))
    import trimesh
    mesh = trimesh.Trimesh(v, data.faces, process=False)
    mk = v[data.marker_vertices]
    _, dist, _ = trimesh.proximity.closest_point(mesh, mk)
    names = marker_names()
    print(f"markers: distance to the surface max {1000 * dist.max():.2f} mm; right-side x max "
          f"{max(mk[i, 0] for i, n in enumerate(names) if n[0] == 'R'):.3f} m")
    wr = j[JOINT_INDEX["right_wrist"]]
    tips = {n: np.linalg.norm(mk[names.index(n)] - wr) for n in ("RIDX1", "RIDX3", "RTHM4")}
    print("right hand markers from the wrist (m): " + ", ".join(f"{n} {d:.3f}" for n, d in tips.items())
          + f"; palm RIHAND {np.round(mk[names.index('RIHAND')] - wr, 3)}; heel RHEL "
          f"{np.round(mk[names.index('RHEL')], 3)}, toe RTOE {np.round(mk[names.index('RTOE')], 3)}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "assets" / "body" / "default_body.npz")
    ap.add_argument("--samples", type=int, default=N_SAMPLES)
    ap.add_argument("--seed", type=int, default=SEED)
    a = ap.parse_args(argv)
    build(a.samples, a.seed, a.out)


if __name__ == "__main__":
    main()

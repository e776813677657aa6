"""Write synthesized motions in the GRAB layout, and generate whole corpora (multiprocessing).

Corpus folder::

    DIR/corpus.json                                   generator, seed, counts, body model id
    DIR/grab/s<k>/<object>_<task>_<i>.npz             one sequence (GRAB keys + 'toho')
    DIR/tools/object_meshes/contact_meshes/<object>_<i>.ply   the object instance (object frame)
    DIR/tools/table_meshes/table_<i>.ply              the table (its own frame)
    DIR/tools/subject_meshes/neutral/s<k>.ply, s<k>_betas.npy, s<k>_{l,r}hand.ply

Frame rate: written at 30 fps (``framerate`` = 30): the reader resamples any rate, and 120 fps would
only quadruple the files with interpolated frames. Sequence i is drawn from seeds (seed, i, attempt):
the corpus is the same for the same seed whatever the number of workers.
"""

from __future__ import annotations

import io
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from ...body.skeleton import JOINT_INDEX as J
from ...errors import InputError
from ...geometry.rotations import np_matrix_to_axis_angle, np_rotation_about_y
from ...geometry.sdf import ObjectSDF
from ...io_utils import atomic_write_bytes
from ...metrics import HAND_CONTACT_M
from ...tasks import TASKS
from ..grab import ZUP_TO_YUP, write_grab_npz, yup_to_zup_body
from .motion import Motion, Rig, SynthesisFailed, object_sdf, synthesize
from .scene import Scene, sample_betas, sample_scene, table_mesh

# 3: lean before squat at the reach, swing feet within the ankle range; 4: offhand hands over to the left hand
GENERATOR_VERSION = "toho-synth-4"
FPS = 30.0
MAX_ATTEMPTS = 12


def n_subjects_for(n: int) -> int:
    """Subjects in a corpus of n sequences: at least 10 (s1..s10), about 5 sequences each."""
    return max(10, int(np.ceil(n / 5)))


def subject_betas(seed: int, k: int) -> np.ndarray:
    return sample_betas(np.random.default_rng([seed, 7, k]))


def sequence_seed(seed: int, i: int, attempt: int) -> int:
    return int(np.random.SeedSequence([seed, i, attempt]).generate_state(1)[0])


def contact_labels(body, rig: Rig, motion: Motion, mesh, sdf: ObjectSDF
                   ) -> tuple[np.ndarray, np.ndarray]:
    """GRAB-style contact: body (T, V) and object (T, N) int8, 0 = none, else SMPL-X joint id + 1.

    Only the hands are tested (the only parts that touch the object here: the left one takes it in
    offhand): a hand vertex is in contact within 5 mm of the surface; an object vertex takes the
    label of the touching hand vertex within 1 cm of it.
    """
    T = motion.n_frames
    ids = torch.cat([body.rhand_ids.long(), torch.as_tensor(_left_ids(body), dtype=torch.long)])
    with torch.no_grad():
        v = body.vertices_at(ids, torch.as_tensor(rig.betas)[None].expand(T, -1),
                             torch.as_tensor(motion.rot, dtype=torch.float32),
                             torch.as_tensor(motion.transl, dtype=torch.float32)).double().numpy()
    local = np.einsum("tnj,tjk->tnk", v - motion.obj_transl[:, None], motion.obj_rot)  # R^T (v - t)
    d = sdf.query(torch.as_tensor(local, dtype=torch.float32)).numpy()  # (T, H)
    part = (body.data.weights[ids.numpy()].argmax(1) + 1).astype(np.int8)
    c_body = np.zeros((T, body.num_vertices), np.int8)
    c_obj = np.zeros((T, len(mesh.vertices)), np.int8)
    tree = cKDTree(mesh.vertices)
    for t in np.flatnonzero((d < HAND_CONTACT_M).any(1)):
        hit = d[t] < HAND_CONTACT_M
        c_body[t, ids.numpy()[hit]] = part[hit]
        for k, nb in zip(np.flatnonzero(hit), tree.query_ball_point(local[t, hit], 0.01)):
            c_obj[t, nb] = part[k]
    return c_body, c_obj


def grab_record(scene: Scene, motion: Motion, rig: Rig, subject: str, index: int, paths: dict,
                contacts: tuple[np.ndarray, np.ndarray], body_id: str, attempt: int) -> dict:
    """The GRAB-layout dict of one synthesized sequence (Z-up, axis-angle)."""
    T = motion.n_frames
    aa = np_matrix_to_axis_angle(motion.rot)               # (T, 55, 3), root in Y-up
    root, transl = yup_to_zup_body(aa[:, 0], motion.transl, rig.j0)
    aa[:, 0] = root
    g, p = rig.skel.fk(motion.rot, motion.transl)         # Y-up world, for the hand entries
    a = ZUP_TO_YUP

    def hand(j: int, sl: slice) -> dict:
        return {"global_orient": np_matrix_to_axis_angle(a.T @ g[:, j]), "transl": p[:, j] @ a,
                "hand_pose": aa[:, sl].reshape(T, 45),
                "fullpose": np.concatenate([np_matrix_to_axis_angle(a.T @ g[:, j]), aa[:, sl].reshape(T, 45)], 1)}

    o_aa = np_matrix_to_axis_angle(a.T @ motion.obj_rot)
    yaw = scene.table_yaw
    t_r = np_rotation_about_y(yaw)
    table_aa = np.repeat(np_matrix_to_axis_angle(a.T @ t_r)[None], T, 0)
    table_t = np.repeat((scene.table_centre @ a)[None], T, 0)
    return {
        "gender": "neutral", "sbj_id": subject, "obj_name": scene.obj.name,
        "motion_intent": scene.task, "framerate": np.float32(motion.fps), "n_frames": np.int64(T),
        "body": {"params": {
            "transl": transl.astype(np.float32), "global_orient": aa[:, 0].astype(np.float32),
            "body_pose": aa[:, 1:22].reshape(T, 63).astype(np.float32),
            "jaw_pose": aa[:, J["jaw"]].astype(np.float32),
            "leye_pose": aa[:, J["left_eye_smplhf"]].astype(np.float32),
            "reye_pose": aa[:, J["right_eye_smplhf"]].astype(np.float32),
            "left_hand_pose": aa[:, 25:40].reshape(T, 45).astype(np.float32),
            "right_hand_pose": aa[:, 40:55].reshape(T, 45).astype(np.float32),
            "fullpose": aa.reshape(T, 165).astype(np.float32),
            "expression": np.zeros((T, 10), np.float32)},
            "vtemp": paths["vtemp"]},
        "lhand": {"params": hand(20, slice(25, 40)), "vtemp": paths["lhand"]},
        "rhand": {"params": hand(21, slice(40, 55)), "vtemp": paths["rhand"]},
        "object": {"params": {"transl": (motion.obj_transl @ a).astype(np.float32),
                              "global_orient": o_aa.astype(np.float32)},
                   "object_mesh": paths["object"]},
        "table": {"params": {"transl": table_t.astype(np.float32),
                             "global_orient": table_aa.astype(np.float32)},
                  "table_mesh": paths["table"]},
        "contact": {"body": contacts[0], "object": contacts[1]},
        "toho": {"grasp_frame": np.int64(motion.grasp_frame), "release_frame": np.int64(motion.release_frame),
                 "table": scene.table_dict(), "generator": GENERATOR_VERSION,
                 "scene_seed": np.int64(scene.seed), "attempt": np.int64(attempt),
                 "index": np.int64(index), "body_model": body_id,
                 "grasp_region": motion.grasp.region,
                 "obj_params": json.dumps({k: (float(v) if np.isscalar(v) else list(map(float, v)))  # type: ignore[arg-type]  # a numpy scalar
                                           for k, v in scene.obj.params.items()})},
    }


def _table_local(scene: Scene):
    m = table_mesh(scene)
    t = np.eye(4)
    yaw = scene.table_yaw
    t[:3, :3] = np_rotation_about_y(yaw)
    t[:3, 3] = scene.table_centre
    m.apply_transform(np.linalg.inv(t))  # the table's own frame; global_orient places it
    return m


@dataclass
class Job:
    out: str
    index: int
    seed: int
    n_subjects: int
    task: str | None


_WORKER: dict = {}


def _init_worker(body_spec: str | None) -> None:
    torch.set_num_threads(1)
    _WORKER["body"] = load_body_spec(body_spec)


def load_body_spec(spec: str | None):
    """'fixture' -> the test body; a folder -> real SMPL-X there; None -> the default body."""
    from ...body import BodyModel, make_fixture_body
    if spec == "fixture":
        return BodyModel(make_fixture_body())
    return BodyModel.load(spec)


def ensure_subject(out: Path, body, k: int, seed: int) -> dict:
    """Write subject k's betas and meshes once; returns the dataset-relative paths."""
    import trimesh
    rel = f"tools/subject_meshes/neutral/s{k}"
    d = out / "tools" / "subject_meshes" / "neutral"
    d.mkdir(parents=True, exist_ok=True)
    betas = subject_betas(seed, k)
    if not (out / f"{rel}_betas.npy").exists():
        with torch.no_grad():
            v = body.shaped_vertices(torch.as_tensor(betas)[None])[0].double().numpy()
        zv = v @ ZUP_TO_YUP  # Z-up, like GRAB's subject meshes
        buf = io.BytesIO()
        np.save(buf, betas[None])
        atomic_write_bytes(out / f"{rel}_betas.npy", buf.getvalue())
        for name, ids in (("", None), ("_rhand", body.rhand_ids.numpy()),
                          ("_lhand", _left_ids(body))):
            if ids is None:
                m = trimesh.Trimesh(zv, body.faces, process=False)
            else:
                m = trimesh.PointCloud(zv[ids])  # type: ignore[assignment]  # a point cloud also exports to PLY
            atomic_write_bytes(out / f"{rel}{name}.ply", m.export(file_type="ply"))  # type: ignore[arg-type]  # ply export: bytes
    return {"vtemp": f"{rel}.ply", "rhand": f"{rel}_rhand.ply", "lhand": f"{rel}_lhand.ply",
            "betas": betas}


def _left_ids(body) -> np.ndarray:
    from ...body.skeleton import LEFT_HAND_JOINTS
    return np.flatnonzero(np.isin(body.data.weights.argmax(1), LEFT_HAND_JOINTS))


def make_one(job: Job, body=None) -> dict:
    """Synthesize and write sequence ``job.index``; returns a small report dict."""
    body = body if body is not None else _WORKER["body"]
    out = Path(job.out)
    k = job.index % job.n_subjects + 1
    subject = f"s{k}"
    sub = ensure_subject(out, body, k, job.seed)
    rig = Rig(body, sub["betas"])
    task = job.task or TASKS[job.index % len(TASKS)]
    last = None
    t0 = time.time()
    for attempt in range(MAX_ATTEMPTS):
        sc_seed = sequence_seed(job.seed, job.index, attempt)
        scene = sample_scene(sc_seed, task=task, betas=sub["betas"])
        sdf = object_sdf(scene.obj.mesh, sc_seed)
        try:
            motion = synthesize(scene, rig, FPS, sdf=sdf)
        except SynthesisFailed as e:
            last = str(e)
            continue
        name = f"{scene.obj.name}_{task}_{job.index}"
        paths = dict(sub)
        paths["object"] = f"tools/object_meshes/contact_meshes/{scene.obj.name}_{job.index}.ply"
        paths["table"] = f"tools/table_meshes/table_{job.index}.ply"
        for key in ("object", "table"):
            (out / paths[key]).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(out / paths["object"], scene.obj.mesh.export(file_type="ply"))  # type: ignore[arg-type]  # ply export: bytes
        atomic_write_bytes(out / paths["table"], _table_local(scene).export(file_type="ply"))
        contacts = contact_labels(body, rig, motion, scene.obj.mesh, sdf)
        rec = grab_record(scene, motion, rig, subject, job.index, paths, contacts, body.model_id(),
                          attempt)
        seq_dir = out / "grab" / subject
        seq_dir.mkdir(parents=True, exist_ok=True)
        write_grab_npz(seq_dir / f"{name}.npz", rec)
        return {"index": job.index, "ok": True, "task": task, "object": scene.obj.name,
                "attempts": attempt + 1, "frames": motion.n_frames, "seconds": time.time() - t0}
    return {"index": job.index, "ok": False, "task": task, "reason": last, "attempts": MAX_ATTEMPTS,
            "seconds": time.time() - t0}


def _run_parallel(jobs: list[Job], workers: int, body_spec: str | None, bar) -> list[dict]:
    """Run jobs in spawned worker processes; jobs lost to a crashed worker are run again.

    (multiprocessing.Pool silently replaces a dead worker and waits forever for its task; the
    executor reports it instead.) Every job is deterministic, so a rerun gives the same sequence.
    """
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool
    results: list[dict] = []
    pending = list(jobs)
    for _ in range(3):
        if not pending:
            break
        lost = []
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                                 initargs=(body_spec,)) as ex:
            futures = {ex.submit(make_one, j): j for j in pending}
            for f in as_completed(futures):
                try:
                    results.append(f.result())
                    bar.update(1)
                except BrokenProcessPool:
                    lost.append(futures[f])
        pending = lost
    for j in pending:
        results.append({"index": j.index, "ok": False, "task": j.task or TASKS[j.index % len(TASKS)],
                        "reason": "worker process crashed three times", "attempts": 0, "seconds": 0.0})
        bar.update(1)
    return results


def generate_corpus(out: str | os.PathLike, n: int, seed: int = 0, workers: int = 1,
                    body_spec: str | None = None, progress: bool = True) -> dict:
    """Synthesize n sequences into ``out`` (GRAB layout). Returns the corpus summary (also saved)."""
    from tqdm import tqdm
    out = Path(out)
    if n < 1:
        raise InputError(f"--n must be >= 1, got {n}")
    out.mkdir(parents=True, exist_ok=True)
    k = n_subjects_for(n)
    jobs = [Job(str(out), i, seed, k, None) for i in range(n)]
    t0 = time.time()
    results = []
    bar = tqdm(total=n, desc="synth", unit="seq", disable=not progress)
    if workers <= 1:
        _init_worker(body_spec)
        for j in jobs:
            results.append(make_one(j))
            bar.update(1)
    else:
        results += _run_parallel(jobs, workers, body_spec, bar)
    bar.close()
    wall = time.time() - t0
    results.sort(key=lambda r: r["index"])
    body = _WORKER.get("body") or load_body_spec(body_spec)
    summary = {
        "generator": GENERATOR_VERSION, "seed": seed, "requested": n,
        "written": sum(r["ok"] for r in results), "failed": [r for r in results if not r["ok"]],
        "subjects": k, "fps": FPS, "body_model": body.model_id(), "workers": workers,
        "wall_seconds": round(wall, 2), "sequences_per_minute": round(60 * n / max(wall, 1e-9), 2),
        "per_task": {t: sum(1 for r in results if r["ok"] and r["task"] == t) for t in TASKS},
        "created": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    from ...io_utils import atomic_write_json
    atomic_write_json(out / "corpus.json", summary)
    return summary

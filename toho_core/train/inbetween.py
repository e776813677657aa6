"""Training of stage 3: the INR inbetweener and its CNN infilling baseline, on 64-frame windows.

``toho train inbetween --data DIR --out DIR`` -> ``run(args)``; the integrator's ``train all`` calls
``train_inbetween(data_dir, out_dir, cfg, body)``. Both networks go through the shared loop
(``toho_core.train.loop.train``: Adam, CSV log, resume, DDP) and are written as ``inbetween.pt``
and ``cnn_infill.pt`` (config + format version + body id + data hash).

Also here: ``SyntheticWindows``, a tiny procedural walking corpus made directly as windows, for
unit tests and smoke runs where no corpus folder exists (``--data synthetic:N``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from ..body.skeleton import JOINT_INDEX as J
from ..data.grab import TARGET_FPS, WINDOW
from ..errors import InputError
from ..models.baselines import CnnInfill, CnnInfillConfig
from ..models.inbetween import InbetweenConfig, InbetweenINR, inbetween_losses, window_endpoints
from .loop import TrainConfig, train


# ---------------------------------------------------------------------------------- config
@dataclass
class InbetweenTrainConfig:
    """Everything ``train_inbetween`` needs; JSON-overridable (``--config``), stored in checkpoints."""

    # the defaults are what the bundled weights were trained with (docs/inbetween.md)
    inr: InbetweenConfig = field(default_factory=lambda: InbetweenConfig(
        train_frames=16, frame_pairs=True, w_vel=0.05, w_foot=0.2, phase_harmonics=2))
    cnn: CnnInfillConfig = field(default_factory=lambda: CnnInfillConfig(train_frames=16))
    train_inr: TrainConfig = field(default_factory=lambda: TrainConfig(
        steps=2000, batch_size=32, lr=1e-3, lr_decay_at=0.75, ckpt_every=500, log_every=25))
    train_cnn: TrainConfig = field(default_factory=lambda: TrainConfig(
        steps=1500, batch_size=32, lr=1e-3, lr_decay_at=0.75, ckpt_every=500, log_every=25))
    networks: tuple[str, ...] = ("inr", "cnn")
    split: str = "object"
    seed: int = 0
    normalizer_windows: int = 2048       # windows used to fit the input standardisers

    @classmethod
    def tiny(cls) -> InbetweenTrainConfig:
        return cls(inr=InbetweenConfig.tiny(), cnn=CnnInfillConfig.tiny(),
                   train_inr=TrainConfig(steps=30, batch_size=8, log_every=5, ckpt_every=1000),
                   train_cnn=TrainConfig(steps=30, batch_size=8, log_every=5, ckpt_every=1000),
                   normalizer_windows=64)

    def override(self, d: dict) -> InbetweenTrainConfig:
        """Apply a nested dict of overrides ({"inr": {...}, "train_cnn": {"steps": 10}, ...})."""
        for k, v in d.items():
            if not hasattr(self, k):
                raise InputError(f"unknown inbetween training config field '{k}'")
            cur = getattr(self, k)
            if dataclasses.is_dataclass(cur):
                names = {f.name for f in dataclasses.fields(cur)}
                bad = set(v) - names
                if bad:
                    raise InputError(f"unknown field(s) {sorted(bad)} in config section '{k}'")
                setattr(self, k, dataclasses.replace(cur, **v))
            else:
                setattr(self, k, tuple(v) if isinstance(cur, tuple) else v)
        return self


# ---------------------------------------------------------------------------------- synthetic data
class SyntheticWindows(Dataset):
    """Procedural walking/reaching windows (64 frames, 30 fps, window frame) with the dataset's keys.

    Hips/knees/arms swing at a random cadence, the root advances at a speed matched to the stride
    and turns a little; the spine leans and the right arm reaches. Deterministic for a seed. Labels
    come from the same definitions as the metrics (``foot_contact_labels``).
    """

    def __init__(self, body, n: int = 64, seed: int = 0, window: int = WINDOW):
        from ..geometry.rotations import axis_angle_to_rot6d
        from ..metrics import foot_contact_labels
        g = np.random.default_rng(seed)
        t = np.arange(window) / TARGET_FPS
        aa = np.zeros((n, window, 55, 3))
        transl = np.zeros((n, window, 3))
        for i in range(n):
            speed = g.uniform(0.0, 1.2)
            cadence = g.uniform(0.8, 1.1)                    # strides per second
            ph = g.uniform(0, 2 * np.pi)
            amp = 0.5 * speed / 1.2 + 0.05
            s = np.sin(2 * np.pi * cadence * t + ph)
            c = np.cos(2 * np.pi * cadence * t + ph)
            aa[i, :, J["left_hip"], 0] = -amp * s            # hips flex (about x)
            aa[i, :, J["right_hip"], 0] = amp * s
            aa[i, :, J["left_knee"], 0] = amp * np.clip(c, 0, None) * 1.5  # knees flex in swing
            aa[i, :, J["right_knee"], 0] = amp * np.clip(-c, 0, None) * 1.5
            aa[i, :, J["left_shoulder"], 2] = -1.2 + 0.3 * amp * s   # arms down from the T-pose, swinging
            aa[i, :, J["right_shoulder"], 2] = 1.2 + 0.3 * amp * s
            reach = g.uniform(0, 1) * np.clip((t - g.uniform(0.5, 1.5)) / 0.6, 0, 1)
            aa[i, :, J["right_shoulder"], 1] = -1.0 * reach  # right arm reaches forward
            aa[i, :, J["right_elbow"], 1] = -0.8 * reach
            aa[i, :, J["spine1"], 0] = 0.3 * reach           # lean
            yaw = g.uniform(-0.5, 0.5) * t / t[-1]
            aa[i, :, 0, 1] = yaw
            heading = np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], -1)
            step = speed / TARGET_FPS * heading
            transl[i] = np.cumsum(step, 0) - step[0]
            transl[i, :, 1] = 0.02 * np.abs(s)
        pose = axis_angle_to_rot6d(torch.as_tensor(aa, dtype=torch.float32))
        tr = torch.as_tensor(transl, dtype=torch.float32)
        betas = torch.zeros(n, 10)
        with torch.no_grad():
            mk = body.markers(betas.repeat_interleave(window, 0), pose.reshape(-1, 55, 6),
                              tr.reshape(-1, 3)).reshape(n, window, -1, 3)
            floor = mk[..., 1].amin((1, 2))                  # stand on y = 0
            tr[..., 1] -= floor[:, None]
            mk[..., 1] -= floor[:, None, None]
        self.items = {"pose": pose, "transl": tr, "betas": betas, "markers": mk,
                      "foot_contact": foot_contact_labels(mk, body.foot_marker_idx, TARGET_FPS).float()}
        self.n = n
        self.seed = seed

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict:
        d = {k: v[i] for k, v in self.items.items()}
        d["task"] = "lift"
        return d

    def data_hash(self) -> str:
        return f"synthetic-{self.n}-{self.seed}"


# ---------------------------------------------------------------------------------- datasets
def open_windows(data: str | os.PathLike, body, split: str = "object", part: str = "train",
                 seed: int = 0) -> Dataset:
    """The window dataset of a corpus folder (or ``synthetic:N``), ``part`` in train/test.

    ``split``: "object" (held-out objects), "subject" or "none" (everything in train).
    """
    s = str(data)
    if s.startswith("synthetic"):
        n = int(s.split(":")[1]) if ":" in s else 256
        n_test = max(1, n // 4)
        return SyntheticWindows(body, n if part == "train" else n_test,
                                seed=seed + (0 if part == "train" else 10_000))
    if not Path(s).is_dir():
        raise InputError(f"{s}: corpus folder not found")
    if part not in ("train", "test"):
        raise InputError(f"part must be 'train' or 'test', got '{part}'")
    from ..data.datasets import Corpus, WindowDataset
    corpus = Corpus.load(s, body)                 # cached beside the corpus after the first read
    if split == "none":
        return WindowDataset(corpus, body, split=None)
    return WindowDataset(corpus, body, split=part, split_mode=split)


def dataset_hash(ds: Dataset, data: str | os.PathLike) -> str:
    """The dataset's own hash if it has one, else a hash of the folder's file names and sizes."""
    corpus = getattr(ds, "corpus", None)
    if corpus is not None and isinstance(getattr(corpus, "data", None), dict) and "hash" in corpus.data:
        return str(corpus.data["hash"])
    for name in ("data_hash", "hash"):
        h = getattr(ds, name, None)
        if callable(h):
            return str(h())
        if isinstance(h, str):
            return h
    p = Path(str(data))
    hasher = hashlib.sha256()
    if p.is_dir():
        for f in sorted(p.rglob("*")):
            if f.is_file():
                hasher.update(f"{f.relative_to(p)}:{f.stat().st_size};".encode())
    else:
        hasher.update(str(data).encode())
    return hasher.hexdigest()[:16]


def _collect_endpoints(ds: Dataset, n: int, seed: int) -> tuple[torch.Tensor, ...]:
    """Endpoints of up to n windows (for the input standardisers)."""
    g = np.random.default_rng(seed)
    idx = g.choice(len(ds), size=min(n, len(ds)), replace=False)
    items = [ds[int(i)] for i in idx]
    pose = torch.stack([torch.as_tensor(it["pose"]) for it in items]).float()
    transl = torch.stack([torch.as_tensor(it["transl"]) for it in items]).float()
    return window_endpoints({"pose": pose, "transl": transl})[:3]


# ---------------------------------------------------------------------------------- losses
def _inr_loss(body, cfg: InbetweenConfig, seed: int):
    g = torch.Generator().manual_seed(seed)

    def loss_fn(net, batch):
        th1, thT, dt, _ = window_endpoints(batch)
        t = batch["pose"].shape[1]
        frames = None
        if cfg.frame_pairs:  # train_frames // 2 pairs (i, i+1), for the velocity losses
            i = torch.randperm(t - 1, generator=g)[:max(cfg.train_frames // 2, 1) if cfg.train_frames else t - 1]
            frames = torch.stack([i, i + 1], 1).reshape(-1)
        elif cfg.train_frames and cfg.train_frames < t:
            frames = torch.randperm(t, generator=g)[:cfg.train_frames].sort().values
        idx = torch.arange(t) if frames is None else frames
        tau = idx.to(th1) / (t - 1)
        out = net(th1, thT, dt, tau, phase=batch.get("phase") if cfg.phase_harmonics else None)
        return inbetween_losses(out, batch, frames, body, cfg)
    return loss_fn


def _cnn_loss(body, cfg: CnnInfillConfig, seed: int):
    """The same losses as the INR's; the CNN predicts the whole window, supervised (like the INR)
    on ``train_frames`` random frames of it per step (the marker loss dominates the step time)."""
    from ..models.inbetween import InbetweenOutput
    g = torch.Generator().manual_seed(seed)

    def loss_fn(net, batch):
        th1, thT, dt, _ = window_endpoints(batch)
        out = net(th1, thT, dt)
        t = batch["pose"].shape[1]
        frames = None
        if cfg.train_frames and cfg.train_frames < t:
            frames = torch.randperm(t, generator=g)[:cfg.train_frames].sort().values
            out = InbetweenOutput(out.pose[:, frames], out.transl[:, frames],
                                  out.contact_logits[:, frames])
        return inbetween_losses(out, batch, frames, body, cfg)
    return loss_fn


def _collate(items: list[dict]) -> dict:
    """Stack the tensor keys the losses use (float32); keep the rest as lists."""
    keys = ("pose", "transl", "betas", "markers", "foot_contact")
    out = {k: torch.stack([torch.as_tensor(np.asarray(it[k]) if not torch.is_tensor(it[k]) else it[k])
                           for it in items]).float() for k in keys}
    out["task"] = [it.get("task") for it in items]
    return out


def _finished(path: Path, kind: str, mcfg, tcfg: TrainConfig, data_hash: str) -> dict | None:
    """The logged losses of a finished checkpoint at ``path`` for this exact config and data."""
    if not path.exists():
        return None
    from ..models.checkpoint import load_checkpoint
    try:
        blob = load_checkpoint(path, kind)
    except InputError:
        return None
    same = (blob.get("config") == dataclasses.asdict(mcfg) and blob.get("data_hash") == data_hash
            and int(blob.get("step", -1)) == tcfg.steps
            and blob.get("extra", {}).get("train") == vars(tcfg))
    return dict(blob.get("metrics", {})) if same else None


# ---------------------------------------------------------------------------------- entry points
def train_inbetween(data_dir: str | os.PathLike, out_dir: str | os.PathLike,
                    cfg: InbetweenTrainConfig | None = None, body=None, *, resume: bool = True,
                    progress: bool = True, train_set: Dataset | None = None) -> dict:
    """Train the INR and/or the CNN baseline; returns {"inr": path, "cnn": path, "losses": {...}}."""
    from ..body import BodyModel
    cfg = cfg or InbetweenTrainConfig()
    body = body or BodyModel.load()
    torch.manual_seed(cfg.seed)
    ds = train_set if train_set is not None else open_windows(data_dir, body, cfg.split, "train", cfg.seed)
    if len(ds) == 0:
        raise InputError(f"{data_dir}: no training windows")
    dh = dataset_hash(ds, data_dir)
    out = Path(out_dir)
    th1, thT, dt = _collect_endpoints(ds, cfg.normalizer_windows, cfg.seed)
    result: dict = {"losses": {}}
    for net_name in cfg.networks:
        if net_name == "inr":
            torch.manual_seed(cfg.seed)
            model, kind, mcfg = InbetweenINR(cfg.inr), "inbetween", cfg.inr
            loss = _inr_loss(body, cfg.inr, cfg.seed)
            tcfg = cfg.train_inr
        elif net_name == "cnn":
            torch.manual_seed(cfg.seed + 1)
            model, kind, mcfg = CnnInfill(cfg.cnn), "cnn_infill", cfg.cnn
            loss = _cnn_loss(body, cfg.cnn, cfg.seed + 1)
            tcfg = cfg.train_cnn
        else:
            raise InputError(f"unknown stage-3 network '{net_name}' (inr, cnn)")
        tcfg = dataclasses.replace(tcfg, seed=cfg.seed)
        final = out / f"{kind}.pt"
        done = _finished(final, kind, mcfg, tcfg, dh) if resume else None
        if done is not None:           # resuming a finished run (e.g. ``train all`` restarted)
            result[net_name], result["losses"][net_name] = str(final), done
            continue
        model.fit_normalizer(th1, thT, dt)
        # each network logs and keeps its resume checkpoint in its own folder (the loop writes
        # ``loss.csv`` there); the final weights are then placed next to the other's
        work = out / kind
        logs = train(model, loss, ds, tcfg, work, kind=kind, model_config=mcfg,
                     body_model_id=body.model_id(), data_hash=dh, resume=resume, progress=progress,
                     collate_fn=_collate)
        if int(os.environ.get("RANK", "0")) == 0:
            os.replace(work / f"{kind}.pt", final)
        result[net_name] = str(final)
        result["losses"][net_name] = logs
    return result


def config_from_args(args) -> InbetweenTrainConfig:
    cfg = InbetweenTrainConfig.tiny() if getattr(args, "tiny", False) else InbetweenTrainConfig()
    if getattr(args, "config", None):
        try:
            cfg.override(json.loads(Path(args.config).read_text()))
        except (OSError, json.JSONDecodeError) as e:
            raise InputError(f"{args.config}: cannot read the config ({e})") from e
    if getattr(args, "steps", None):
        cfg.train_inr = dataclasses.replace(cfg.train_inr, steps=args.steps)
        cfg.train_cnn = dataclasses.replace(cfg.train_cnn, steps=args.steps)
    if getattr(args, "batch_size", None):
        cfg.train_inr = dataclasses.replace(cfg.train_inr, batch_size=args.batch_size)
        cfg.train_cnn = dataclasses.replace(cfg.train_cnn, batch_size=args.batch_size)
    cfg.seed = int(getattr(args, "seed", 0) or 0)
    cfg.split = getattr(args, "split", "object") or "object"
    return cfg


def run(args) -> int:
    """``toho train inbetween``."""
    from ..body import BodyModel
    torch.set_num_threads(min(torch.get_num_threads(), int(os.environ.get("TOHO_THREADS", "64"))))
    cfg = config_from_args(args)
    body = BodyModel.load(getattr(args, "smplx_dir", None))
    res = train_inbetween(args.data, args.out, cfg, body, resume=not getattr(args, "no_resume", False),
                          progress=not getattr(args, "quiet", False))
    for k in cfg.networks:
        print(f"{k}: {res[k]}  last losses {json.dumps({a: round(b, 5) for a, b in res['losses'][k].items()})}")
    return 0


__all__ = [
    "InbetweenTrainConfig",
    "SyntheticWindows",
    "dataset_hash",
    "open_windows",
    "run",
    "train_inbetween",
]

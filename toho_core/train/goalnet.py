"""``toho train goalnet``: train the GOAL-style grasp cVAE.

``train_goalnet(data_dir, out_dir, ...)`` is the Python entry point (``toho train all`` calls it);
``fit_goalnet(dataset, body, ...)`` trains on any dataset of GraspDataset-style rows (tests use it).
Writes ``<out>/goalnet.pt`` through the shared loop (weights + config + format version + body id +
data hash; resumable). The 99 right-hand vertex ids and the 400 sample ids are stored in the
weights, so inference never has to guess which vertices the offsets belong to.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch.utils.data import Dataset

from ..models.goalnet import KIND, GoalNet, GoalNetConfig, goalnet_loss_fn
from .loop import TrainConfig, train
from .sampler import dataset_hash, open_dataset, run_cli, stack_rows

DEFAULT_TRAIN = TrainConfig(steps=3000, batch_size=64, lr=1e-3, log_every=50, ckpt_every=500)
TINY_MODEL = GoalNetConfig(enc_hidden=32, enc_blocks=1, dec_hidden=32, dec_blocks=1)
TINY_TRAIN = TrainConfig(steps=20, batch_size=16, lr=3e-3, log_every=5, ckpt_every=1000)
GRASP_KEYS = ("pose", "transl", "betas", "obj_t", "obj_r", "bps", "verts400", "offsets400",
              "rhand_offsets", "head_dir", "task")


def rhand_ids_of(dataset, body) -> torch.Tensor:
    """The 99 right-hand vertex ids the dataset's ``rhand_offsets`` refer to (the dataset's own
    ``rhand_ids`` if it has them, else ``toho_core.optim.grasp.default_rhand99(body)``)."""
    for name in ("rhand_ids", "rhand99_ids", "rhand_vertex_ids"):
        ids = getattr(dataset, name, None)
        if ids is not None:
            return torch.as_tensor(ids, dtype=torch.long)
    from ..optim.grasp import default_rhand99
    return default_rhand99(body)


def fit_goalnet(dataset: Dataset, body, out_dir, cfg: GoalNetConfig | None = None,
                train_cfg: TrainConfig | None = None, *, data_hash: str,
                rhand_ids: torch.Tensor | None = None, resume: bool = True,
                progress: bool = True) -> GoalNet:
    """Fit the standardisers on ``dataset`` and train with ``body`` skinning the vertex loss."""
    cfg = cfg or GoalNetConfig()
    train_cfg = train_cfg or DEFAULT_TRAIN
    torch.manual_seed(train_cfg.seed)
    rh = rhand_ids if rhand_ids is not None else rhand_ids_of(dataset, body)
    model = GoalNet(cfg, rhand_ids=rh, sample_ids=body.sample_ids)
    rows = stack_rows(dataset, GRASP_KEYS)
    cond = model.condition(rows["betas"], rows["bps"], rows["obj_t"], rows["obj_r"], rows["task"])
    model.fit_stats(model.encoder_input(rows), cond, model.target_vector(rows))
    train(model, goalnet_loss_fn(body), dataset, train_cfg, out_dir, kind=KIND, model_config=cfg,
          body_model_id=body.model_id(), data_hash=data_hash, resume=resume, progress=progress)
    return model.eval()


def train_goalnet(data_dir, out_dir, cfg: GoalNetConfig | None = None,
                  train_cfg: TrainConfig | None = None, *, split: str = "object",
                  resume: bool = True, progress: bool = True,
                  smplx_dir: str | None = None) -> dict[str, Path]:
    """Train the goal net on a corpus folder -> {'goalnet': path}: logs and the resume checkpoint
    in ``<out>/goalnet``, the final weights in ``<out>/goalnet.pt``."""
    import os

    from ..body import BodyModel
    body = BodyModel.load(smplx_dir)
    ds = open_dataset("GraspDataset", data_dir, body, split, "train")
    out, work = Path(out_dir), Path(out_dir) / KIND
    fit_goalnet(ds, body, work, cfg, train_cfg, data_hash=dataset_hash(ds), resume=resume,
                progress=progress)
    if int(os.environ.get("RANK", "0")) == 0:
        os.replace(work / f"{KIND}.pt", out / f"{KIND}.pt")
    return {"goalnet": out / f"{KIND}.pt"}


def run(args) -> int:
    """CLI entry (``toho train goalnet``)."""
    return run_cli(args, train_goalnet, GoalNetConfig(), DEFAULT_TRAIN, TINY_MODEL, TINY_TRAIN)

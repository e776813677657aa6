"""``toho train sampler``: train the object-parameters cVAE (and its no-betas ablation).

``train_sampler(data_dir, out_dir, ...)`` is the Python entry point (``toho train all`` calls it);
``fit_sampler(dataset, ...)`` trains on any dataset of SamplerDataset-style rows (tests use it).
Both write ``<out>/sampler.pt`` through the shared loop (weights + config + format version + body
id + data hash; resumable from ``<out>/sampler.last.pt``).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import torch
from torch.utils.data import DataLoader, Dataset

from ..models.sampler import KIND, ObjectSampler, SamplerConfig, sampler_loss
from .loop import TrainConfig, train

DEFAULT_TRAIN = TrainConfig(steps=2000, batch_size=128, lr=1e-3, log_every=50, ckpt_every=500)
TINY_MODEL = SamplerConfig(hidden=32, n_blocks=1)
TINY_TRAIN = TrainConfig(steps=30, batch_size=16, lr=3e-3, log_every=5, ckpt_every=1000)


def configs_from_args(args: Any, model_default, train_default: TrainConfig, tiny_model, tiny_train):
    """(model cfg, train cfg) from CLI args: --tiny picks the tiny pair; --config JSON overrides
    fields (flat keys go to whichever config has them; or {"model": {...}, "train": {...}});
    --steps/--batch-size/--seed override the training config last."""
    m = dataclasses.replace(tiny_model if getattr(args, "tiny", False) else model_default)
    t = dataclasses.replace(tiny_train if getattr(args, "tiny", False) else train_default)
    path = getattr(args, "config", None)
    if path:
        with open(path, encoding="utf-8") as f:
            over = json.load(f)
        nested = {**over.pop("model", {}), **over.pop("train", {})} if isinstance(over, dict) else {}
        over = {**over, **nested}
        mf = {f.name for f in dataclasses.fields(m)}
        tf = {f.name for f in dataclasses.fields(t)}
        unknown = set(over) - mf - tf
        if unknown:
            from ..errors import InputError
            raise InputError(f"{path}: unknown config fields {sorted(unknown)}; model fields: "
                             f"{sorted(mf)}; training fields: {sorted(tf)}")
        m = dataclasses.replace(m, **{k: v for k, v in over.items() if k in mf})
        t = dataclasses.replace(t, **{k: v for k, v in over.items() if k in tf and k not in mf})
    if getattr(args, "steps", None):
        t.steps = int(args.steps)
    if getattr(args, "batch_size", None):
        t.batch_size = int(args.batch_size)
    if getattr(args, "seed", None) is not None:
        t.seed = int(args.seed)
    return m, t


def stack_rows(dataset: Dataset, keys: tuple[str, ...], batch: int = 4096) -> dict[str, torch.Tensor]:
    """All rows of ``dataset`` for ``keys`` as (N, ...) tensors (standardiser fitting)."""
    out: dict[str, list] = {k: [] for k in keys}
    for b in DataLoader(dataset, batch_size=batch, shuffle=False):
        for k in keys:
            out[k].append(b[k])
    return {k: torch.cat(v) for k, v in out.items()}


def fit_sampler(dataset: Dataset, out_dir, cfg: SamplerConfig | None = None,
                train_cfg: TrainConfig | None = None, *, data_hash: str, body_model_id: str,
                resume: bool = True, progress: bool = True) -> ObjectSampler:
    """Fit the standardisers on ``dataset`` and train; returns the trained model (eval mode)."""
    cfg = cfg or SamplerConfig()
    train_cfg = train_cfg or DEFAULT_TRAIN
    torch.manual_seed(train_cfg.seed)
    model = ObjectSampler(cfg)
    rows = stack_rows(dataset, ("task_onehot", "betas", "obj_t0", "obj_r0", "off_t", "off_r"))
    cond = model.condition(rows["task_onehot"], rows["betas"], rows["obj_t0"], rows["obj_r0"])
    model.fit_stats(cond, torch.cat([rows["off_t"], rows["off_r"]], -1).float())
    train(model, sampler_loss, dataset, train_cfg, out_dir, kind=KIND, model_config=cfg,
          body_model_id=body_model_id, data_hash=data_hash, resume=resume, progress=progress)
    return model.eval()


def open_dataset(cls_name: str, data_dir, body, split: str = "object", part: str = "train"):
    """``toho_core.data.datasets.<cls_name>`` over a corpus folder (or a loaded ``Corpus``).

    split: the held-out mode ('object', 'subject') or 'none' (every sequence); part: 'train'/'test'.
    """
    from ..data import datasets as D
    mode = None if split in (None, "none") else split
    return getattr(D, cls_name)(data_dir, body=body, split=None if mode is None else part,
                                split_mode=mode or "object")


def dataset_hash(ds) -> str:
    """The corpus hash the dataset was built from (goes into the checkpoint)."""
    corpus = getattr(ds, "corpus", None)
    if corpus is not None and "hash" in corpus.data:
        return str(corpus.data["hash"])
    h = getattr(ds, "data_hash", None)
    return str(h() if callable(h) else h) if h is not None else "unknown"


def train_sampler(data_dir, out_dir, cfg: SamplerConfig | None = None,
                  train_cfg: TrainConfig | None = None, *, split: str = "object",
                  ablation: bool = True, resume: bool = True, progress: bool = True,
                  smplx_dir: str | None = None) -> dict[str, Path]:
    """Train the sampler on a corpus folder -> {'sampler': path, 'sampler_nobetas': path}.

    Each network logs (``loss.csv``) and keeps its resume checkpoint in its own work folder
    (``<out>/sampler``, ``<out>/sampler_nobetas``), so several networks can share ``<out>``; the
    final weights land in ``<out>/sampler.pt`` and, with ``ablation`` (the same config with
    ``use_betas=False``), ``<out>/sampler_nobetas.pt``.
    """
    import os

    from ..body import BodyModel
    out = Path(out_dir)
    cfg = cfg or SamplerConfig()
    body = BodyModel.load(smplx_dir)
    ds = open_dataset("SamplerDataset", data_dir, body, split, "train")
    kw = dict(data_hash=dataset_hash(ds), body_model_id=body.model_id(), resume=resume,
              progress=progress)
    runs = [("sampler", cfg)] + ([("sampler_nobetas", dataclasses.replace(cfg, use_betas=False))]
                                 if ablation else [])
    paths = {}
    for name, c in runs:
        work = out / name
        fit_sampler(ds, work, c, train_cfg, **kw)
        if int(os.environ.get("RANK", "0")) == 0:
            os.replace(work / f"{KIND}.pt", out / f"{name}.pt")
        paths[name] = out / f"{name}.pt"
    return paths


def run_cli(args: Any, train_fn, model_default, train_default: TrainConfig, tiny_model, tiny_train) -> int:
    """``toho train <network>`` for a ``train_fn(data, out, cfg, tcfg, split=, resume=, progress=,
    smplx_dir=) -> {name: path}``: configs from the arguments, train, print what was written."""
    cfg, tcfg = configs_from_args(args, model_default, train_default, tiny_model, tiny_train)
    paths = train_fn(args.data, args.out, cfg, tcfg, split=getattr(args, "split", "object"),
                     resume=not getattr(args, "no_resume", False),
                     progress=not getattr(args, "quiet", False),
                     smplx_dir=getattr(args, "smplx_dir", None))
    for name, p in paths.items():
        print(f"{name}: {p}")
    return 0


def run(args) -> int:
    """CLI entry (``toho train sampler``)."""
    return run_cli(args, train_sampler, SamplerConfig(), DEFAULT_TRAIN, TINY_MODEL, TINY_TRAIN)

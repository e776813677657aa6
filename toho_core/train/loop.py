"""One training loop for every network: Adam, CSV loss log, periodic checkpoints, resume, DDP.

Multi-process: launch with ``torchrun --nproc_per_node N -m toho_core.cli train ...``; the loop
reads WORLD_SIZE/RANK, initialises the process group (gloo on CPU, NCCL on GPU), wraps the model in
DistributedDataParallel and shards batches with a DistributedSampler. Rank 0 writes logs/checkpoints.
"""

from __future__ import annotations

import csv
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, Dataset

from ..models.checkpoint import load_checkpoint, save_checkpoint


@dataclass
class TrainConfig:
    steps: int = 2000
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 0.0
    lr_decay_at: float = 0.7    # fraction of steps after which the lr is divided by 10
    grad_clip: float = 1.0
    log_every: int = 20
    ckpt_every: int = 500
    seed: int = 0
    num_workers: int = 0


def _dist_env() -> tuple[int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    return world, rank


def init_distributed() -> tuple[int, int, torch.device]:
    """Set up torch.distributed from torchrun's variables (no-op for one process)."""
    world, rank = _dist_env()
    dev = torch.device("cpu")
    if world > 1 and not dist.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        if backend == "nccl":
            local = int(os.environ.get("LOCAL_RANK", "0"))
            torch.cuda.set_device(local)
            dev = torch.device("cuda", local)
        dist.init_process_group(backend)
    elif torch.cuda.is_available() and os.environ.get("TOHO_DEVICE", "") == "cuda":
        dev = torch.device("cuda")
    return world, rank, dev


def _infinite(loader: DataLoader, sampler):
    epoch = 0
    while True:
        if sampler is not None:
            sampler.set_epoch(epoch)
        yield from loader
        epoch += 1


def train(model: torch.nn.Module, loss_fn: Callable[[torch.nn.Module, dict], tuple[torch.Tensor, dict]],
          dataset: Dataset, cfg: TrainConfig, out: str | os.PathLike, *, kind: str, model_config,
          body_model_id: str, data_hash: str, resume: bool = True, progress: bool = True,
          collate_fn=None) -> dict:
    """Train ``model`` for ``cfg.steps`` optimizer steps; returns the last logged losses.

    loss_fn(model, batch) -> (total_loss, {name: float}). Writes ``out/loss.csv`` and
    ``out/<kind>.pt`` (final) plus ``out/<kind>.last.pt`` (for resume).
    """
    world, rank, dev = init_distributed()
    out = Path(out)
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed + rank)
    model.to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    start = 0
    last_path = out / f"{kind}.last.pt"
    if resume and last_path.exists():
        blob = load_checkpoint(last_path, kind)
        model.load_state_dict(blob["state_dict"])
        if "optimizer" in blob:
            opt.load_state_dict(blob["optimizer"])
        start = int(blob["step"])
    net = model
    if world > 1:
        net = torch.nn.parallel.DistributedDataParallel(model)
    sampler: torch.utils.data.distributed.DistributedSampler | None = None
    if world > 1:
        sampler = torch.utils.data.distributed.DistributedSampler(dataset, world, rank, seed=cfg.seed)
    g = torch.Generator().manual_seed(cfg.seed)
    loader = DataLoader(dataset, batch_size=cfg.batch_size, shuffle=sampler is None, sampler=sampler,
                        drop_last=len(dataset) > cfg.batch_size, generator=g,  # type: ignore[arg-type]  # sized
                        num_workers=cfg.num_workers, collate_fn=collate_fn)
    batches = _infinite(loader, sampler)
    log_f = None
    writer = None
    if rank == 0:
        new = not (out / "loss.csv").exists() or start == 0
        log_f = open(out / "loss.csv", "w" if new else "a", newline="")  # noqa: SIM115 - closed in the finally below
        writer = csv.writer(log_f)
    bar = None
    if progress and rank == 0:
        from tqdm import tqdm
        bar = tqdm(total=cfg.steps, initial=start, desc=f"train {kind}", unit="step")
    header_done = start > 0
    logs: dict = {}
    t0 = time.time()
    try:
        for step in range(start, cfg.steps):
            lr = cfg.lr * (0.1 if step >= cfg.lr_decay_at * cfg.steps else 1.0)
            for group in opt.param_groups:
                group["lr"] = lr
            batch = next(batches)
            batch = {k: v.to(dev) if torch.is_tensor(v) else v for k, v in batch.items()}
            net.train()
            loss, logs = loss_fn(net, batch)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip:
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            opt.step()
            if bar is not None:
                bar.update(1)
            if writer is not None and log_f is not None and (step % cfg.log_every == 0 or step == cfg.steps - 1):
                row = {"step": step, "loss": loss.item(), "lr": lr, "time_s": round(time.time() - t0, 2),
                       **{k: float(v) for k, v in logs.items()}}
                if not header_done:
                    writer.writerow(list(row))
                    header_done = True
                writer.writerow(list(row.values()))
                log_f.flush()
                if bar is not None:
                    bar.set_postfix(loss=f"{loss.item():.4f}")
            if rank == 0 and (step + 1) % cfg.ckpt_every == 0 and step + 1 < cfg.steps:
                save_checkpoint(last_path, kind=kind, config=model_config, model=model,
                                body_model_id=body_model_id, data_hash=data_hash, step=step + 1,
                                optimizer=opt, extra={"train": vars(cfg)})
    finally:
        if bar is not None:
            bar.close()
        if log_f is not None:
            log_f.close()
    if rank == 0:
        save_checkpoint(out / f"{kind}.pt", kind=kind, config=model_config, model=model,
                        body_model_id=body_model_id, data_hash=data_hash, step=cfg.steps,
                        metrics={k: float(v) for k, v in logs.items()}, extra={"train": vars(cfg)})
        if last_path.exists():
            last_path.unlink()
    if world > 1:
        dist.barrier()
    return {k: float(v) for k, v in logs.items()}

"""Multi-process training (DDP, gloo on CPU) takes the same step as one process on the whole batch."""

import os
import socket

import pytest
import torch
import torch.multiprocessing as mp
from torch.utils.data import Dataset

from toho_core.train import TrainConfig, load_checkpoint, train


class Rows(Dataset):
    def __init__(self, n: int = 16):
        g = torch.Generator().manual_seed(0)
        self.x = torch.randn(n, 5, generator=g)
        self.y = self.x @ torch.randn(5, 2, generator=g) + 0.1 * torch.randn(n, 2, generator=g)

    def __len__(self):
        return len(self.x)

    def __getitem__(self, i):
        return {"x": self.x[i], "y": self.y[i]}


def loss_fn(model, batch):
    loss = (model(batch["x"]) - batch["y"]).pow(2).mean()
    return loss, {"mse": loss.item()}


def _model():
    torch.manual_seed(1)
    return torch.nn.Sequential(torch.nn.Linear(5, 8), torch.nn.Tanh(), torch.nn.Linear(8, 2))


def _run(rank: int, world: int, port: int, out: str, batch: int):
    os.environ.update(WORLD_SIZE=str(world), RANK=str(rank), LOCAL_RANK=str(rank),
                      MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    torch.set_num_threads(1)
    cfg = TrainConfig(steps=1, batch_size=batch, lr=0.05, grad_clip=0.0, log_every=1)
    train(_model(), loss_fn, Rows(), cfg, out, kind="toy", model_config=cfg, body_model_id="none",
          data_hash="rows16", progress=False)
    if world > 1:
        torch.distributed.destroy_process_group()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.timeout(120)
def test_two_process_step_equals_single_process(tmp_path):
    single, multi = tmp_path / "single", tmp_path / "ddp"
    _run(0, 1, 0, str(single), batch=16)
    mp.spawn(_run, args=(2, _free_port(), str(multi), 8), nprocs=2, join=True)
    a = load_checkpoint(single / "toy.pt", "toy")["state_dict"]
    b = load_checkpoint(multi / "toy.pt", "toy")["state_dict"]
    start = _model().state_dict()
    for k in a:
        assert not torch.allclose(a[k], start[k])           # the step did something
        torch.testing.assert_close(a[k], b[k], atol=1e-6, rtol=1e-5)

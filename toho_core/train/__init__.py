"""Training infrastructure shared by the three networks: checkpoints, logs, the loop, DDP."""

from ..models.checkpoint import FORMAT_VERSION, load_checkpoint, save_checkpoint
from .loop import TrainConfig, train

__all__ = ["FORMAT_VERSION", "TrainConfig", "load_checkpoint", "save_checkpoint", "train"]

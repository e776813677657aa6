"""Measuring corpus sequences with the same suite: a canonical Sequence as a Take, and its table."""

from __future__ import annotations

import numpy as np
import torch

from ..geometry.rotations import rot6d_to_matrix
from ..motion.take import Take
from .scene_contact import Table


def sequence_take(seq) -> Take:
    """A :class:`~toho_core.data.sequence.Sequence` as a Take (manipulation = grasp to release)."""
    t = seq.n_frames
    manip = torch.zeros(t, dtype=torch.bool)
    manip[int(seq.grasp_frame): t if seq.release_frame is None else int(seq.release_frame)] = True
    return Take(name=seq.name, fps=float(seq.fps), betas=torch.as_tensor(np.asarray(seq.betas, np.float32)),
                pose=torch.as_tensor(seq.pose, dtype=torch.float32),
                transl=torch.as_tensor(seq.transl, dtype=torch.float32),
                obj_transl=torch.as_tensor(seq.obj_transl, dtype=torch.float32),
                obj_rot=rot6d_to_matrix(torch.as_tensor(seq.obj_rot6d, dtype=torch.float32)),
                obj_mesh=seq.obj_mesh, obj_name=seq.object_name,
                meta={"task": seq.task, "grasp_frame": int(seq.grasp_frame), "manipulation": manip})


def sequence_table(seq) -> Table | None:
    return Table.from_dict(seq.table)

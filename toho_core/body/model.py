"""BodyModel: SMPL-X-layout linear blend skinning with 6D poses, and a markers-only fast path.

The buffers come from the ``smplx`` package's ``SMPLX`` class (real files are loaded by it; our own
bodies are handed to it as a ``data_struct``); the forward pass is smplx's ``lbs`` split in two so a
training loss can skin only the vertices it needs (99 markers instead of 10k vertices).
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass

import numpy as np
import smplx
import torch
from torch import nn

from ..errors import InputError
from ..geometry.rotations import rot6d_to_matrix
from ..threads import single_threaded
from .data import NUM_BETAS, BodyData
from .markers import FOOT_CONTACT, RIGHT_FINGERTIPS, RIGHT_PALM, marker_names
from .skeleton import NUM_JOINTS

Tensor = torch.Tensor


@dataclass
class BodyOutput:
    vertices: Tensor   # (B, V, 3)
    joints: Tensor     # (B, 55, 3) posed joint positions
    markers: Tensor    # (B, 99, 3)
    transforms: Tensor  # (B, 55, 4, 4) world transform of each joint (rest joint -> posed)


def _smplx_module(data: BodyData) -> smplx.SMPLX:
    """Build the smplx ``SMPLX`` module over our (already validated, pickle-free) arrays.

    smplx 0.1.28's SMPLX always reads a file (with ``allow_pickle=True``) and ignores
    ``data_struct``; so we hand it a sanitized copy we wrote ourselves: plain numeric arrays only,
    never the user's original file.
    """
    import os
    import tempfile
    v = data.num_vertices
    posedirs = data.posedirs if data.posedirs is not None else np.zeros((v, 3, 486), np.float32)
    shapedirs = np.concatenate([data.shapedirs, np.zeros((v, 3, 10), np.float32)], 2)  # + 10 expr
    arrays = dict(
        v_template=data.v_template, f=data.faces, shapedirs=shapedirs, posedirs=posedirs,
        J_regressor=data.J_regressor, weights=data.weights,
        kintree_table=np.stack([data.parents, np.arange(NUM_JOINTS)]),
        hands_componentsl=np.eye(45, dtype=np.float32), hands_componentsr=np.eye(45, dtype=np.float32),
        hands_meanl=np.zeros(45, np.float32), hands_meanr=np.zeros(45, np.float32),
        lmk_faces_idx=np.zeros(0, np.int64), lmk_bary_coords=np.zeros((0, 3), np.float32))
    with tempfile.TemporaryDirectory(prefix="toho-body-") as tmp:
        path = os.path.join(tmp, "SMPLX_NEUTRAL.npz")
        np.savez(path, **arrays)  # type: ignore[arg-type]  # numpy's stub reads **arrays as allow_pickle
        with contextlib.redirect_stdout(io.StringIO()):  # smplx prints a note about 10 expr dims
            m = smplx.SMPLX(path, ext="npz", num_betas=NUM_BETAS, num_expression_coeffs=10,
                            use_pca=False, flat_hand_mean=True, use_face_contour=False)
    sel = m.vertex_joint_selector  # smplx's extra joints (nose, toes, ...) are SMPL-X vertex ids
    if int(sel.extra_joints_idxs.max()) >= v:  # another topology: point them at vertex 0
        sel.extra_joints_idxs = torch.zeros_like(sel.extra_joints_idxs)
    return m


def _tree_levels(parents: list[int]) -> list[tuple[Tensor, Tensor]]:
    """Joints grouped by depth: [(joint ids at depth d, position of each one's parent in the
    depth d-1 group)], so each level's transforms are one batched matmul."""
    depth = [0] * len(parents)
    for i, p in enumerate(parents):
        depth[i] = 0 if p < 0 else depth[p] + 1
    levels: list[tuple[Tensor, Tensor]] = []
    prev: list[int] = []
    for d in range(max(depth) + 1):
        ids = [i for i in range(len(parents)) if depth[i] == d]
        pos = [prev.index(parents[i]) for i in ids] if d else [0] * len(ids)
        levels.append((torch.tensor(ids), torch.tensor(pos)))
        prev = ids
    return levels


class BodyModel(nn.Module):
    """An SMPL-X-layout body. Poses are 6D per joint in SMPL-X order.

    forward(betas (B,10), pose (B,55,6) or (B,55,3,3), transl (B,3)) -> BodyOutput.
    """

    # buffers (registered in __init__)
    j_template: Tensor   # (55, 3)
    j_dirs: Tensor       # (55, 3, 10)
    marker_ids: Tensor   # (99,)
    sample_ids: Tensor   # (400,)
    rhand_ids: Tensor    # (H,)
    _sd_flat: Tensor     # (10, 3V)
    _level0_ids: Tensor
    _level_inverse: Tensor

    def __init__(self, data: BodyData):
        super().__init__()
        self.data = data
        self.name = data.name
        self._model_id: str | None = None
        self.smplx = _smplx_module(data)
        s = self.smplx
        self.has_posedirs = data.posedirs is not None and bool(np.any(data.posedirs))
        # joints as a linear function of betas: J = J_template + J_dirs . betas
        jr = s.J_regressor
        self.register_buffer("j_template", jr @ s.v_template)                    # (55, 3)
        self.register_buffer("j_dirs", torch.einsum("jv,vkl->jkl", jr, s.shapedirs))  # (55, 3, 10)
        self.register_buffer("marker_ids", torch.as_tensor(data.marker_vertices, dtype=torch.long))
        self.register_buffer("sample_ids", torch.as_tensor(data.sample_vertices, dtype=torch.long))
        self.register_buffer("rhand_ids", torch.as_tensor(data.rhand_vertices, dtype=torch.long))
        # speed: shapedirs as one (10, 3V) matrix, and the kinematic tree by depth level so the
        # chain of transforms takes ~11 batched matmuls instead of 55 sequential ones
        v = data.num_vertices
        self.register_buffer("_sd_flat", s.shapedirs.reshape(v * 3, -1).t().contiguous(),
                             persistent=False)  # (10, 3V)
        levels = _tree_levels(s.parents.tolist())
        self._n_levels = len(levels)
        for d, (ids, parent_pos) in enumerate(levels):
            self.register_buffer(f"_level{d}_ids", ids, persistent=False)
            self.register_buffer(f"_level{d}_parent", parent_pos, persistent=False)
        self.register_buffer("_level_inverse", torch.argsort(torch.cat([i for i, _ in levels])),
                             persistent=False)
        names = marker_names()
        self.marker_index = {n: i for i, n in enumerate(names)}
        self.foot_marker_idx = [self.marker_index[n] for n in FOOT_CONTACT]
        self.fingertip_marker_idx = [self.marker_index[n] for n in RIGHT_FINGERTIPS]
        self.palm_marker_idx = self.marker_index[RIGHT_PALM]

    # ------------------------------------------------------------------ factory
    @classmethod
    @single_threaded  # its cached tensors must not depend on the core count (threads.py)
    def load(cls, smplx_dir: str | None = None, gender: str = "neutral",
             trust_pickle: bool = False) -> BodyModel:
        """Real SMPL-X if a directory is given (or in TOHO_SMPLX_DIR), else the bundled default body."""
        import os

        from .data import load_default_body, load_smplx
        smplx_dir = smplx_dir or os.environ.get("TOHO_SMPLX_DIR") or None
        if smplx_dir:
            return cls(load_smplx(smplx_dir, gender, trust_pickle))
        return cls(load_default_body())

    # ------------------------------------------------------------------ properties
    @property
    def faces(self) -> np.ndarray:
        return self.data.faces

    @property
    def parents(self) -> Tensor:
        return self.smplx.parents

    @property
    def num_vertices(self) -> int:
        return self.data.num_vertices

    def model_id(self) -> str:
        """``BodyData.model_id`` (a hash of the geometry, ~20 ms), computed once per model."""
        if self._model_id is None:
            self._model_id = self.data.model_id()
        return self._model_id

    # ------------------------------------------------------------------ pieces
    @staticmethod
    def _check(betas: Tensor, pose: Tensor, transl: Tensor) -> Tensor:
        if betas.dim() != 2 or betas.shape[-1] != NUM_BETAS:
            raise InputError(f"betas must be (B, {NUM_BETAS}), got {tuple(betas.shape)}")
        if pose.shape[-1] == 6 and pose.dim() == 3 and pose.shape[1] == NUM_JOINTS:
            rot = rot6d_to_matrix(pose)
        elif pose.dim() == 4 and pose.shape[1:] == (NUM_JOINTS, 3, 3):
            rot = pose
        else:
            raise InputError(f"pose must be (B, 55, 6) 6D or (B, 55, 3, 3), got {tuple(pose.shape)}")
        if transl.dim() != 2 or transl.shape[-1] != 3 or transl.shape[0] != betas.shape[0] \
                or pose.shape[0] != betas.shape[0]:
            raise InputError(f"batch sizes differ: betas {tuple(betas.shape)}, pose "
                             f"{tuple(pose.shape)}, transl {tuple(transl.shape)}")
        return rot

    def rest_joints(self, betas: Tensor) -> Tensor:
        """(B, 10) -> (B, 55, 3) joint positions in the shaped rest pose."""
        return self.j_template + torch.einsum("bl,jkl->bjk", betas, self.j_dirs)

    def shaped_vertices(self, betas: Tensor, ids: Tensor | None = None) -> Tensor:
        """(B, 10) -> (B, V or len(ids), 3) rest vertices with shape applied."""
        vt = self.smplx.v_template
        if ids is not None:
            return vt[ids] + torch.einsum("bl,vkl->bvk", betas, self.smplx.shapedirs[ids])
        return vt + (betas @ self._sd_flat).view(betas.shape[0], -1, 3)  # one (B,10)x(10,3V) GEMM

    def skeleton(self, betas: Tensor, rot: Tensor, transl: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Posed joints (B,55,3), relative transforms A (B,55,4,4) for LBS, and rest joints."""
        j_rest = self.rest_joints(betas)
        joints, rel = self._rigid_transforms(rot, j_rest)
        return joints + transl[:, None], rel, j_rest

    def _rigid_transforms(self, rot: Tensor, joints: Tensor) -> tuple[Tensor, Tensor]:
        """smplx.lbs.batch_rigid_transform, one batched matmul per tree level (same products).

        rot (B,55,3,3), joints (B,55,3) -> posed joints (B,55,3), rel transforms (B,55,4,4)."""
        b, n = joints.shape[:2]
        parents = self.smplx.parents
        rel_j = torch.cat([joints[:, :1], joints[:, 1:] - joints[:, parents[1:]]], 1)
        local = torch.zeros(b, n, 4, 4, dtype=rot.dtype, device=rot.device)
        local[..., :3, :3] = rot
        local[..., :3, 3] = rel_j
        local[..., 3, 3] = 1.0
        chain = [local[:, self._level0_ids]]
        for d in range(1, self._n_levels):
            idx, parent_pos = getattr(self, f"_level{d}_ids"), getattr(self, f"_level{d}_parent")
            chain.append(torch.matmul(chain[-1][:, parent_pos], local[:, idx]))
        world = torch.cat(chain, 1)[:, self._level_inverse]  # (B, 55, 4, 4) in joint order
        posed = world[..., :3, 3]
        r = world[..., :3, :3]
        t_rel = posed - (r * joints[:, :, None, :]).sum(-1)  # translation of world @ T(-j_rest)
        rel = torch.cat([torch.cat([r, t_rel[..., None]], -1), world[..., 3:, :]], -2)
        return posed, rel

    def _skin(self, rot: Tensor, rel: Tensor, v_shaped: Tensor, transl: Tensor,
              ids: Tensor | None) -> Tensor:
        w = self.smplx.lbs_weights if ids is None else self.smplx.lbs_weights[ids]  # (N, 55)
        if self.has_posedirs:
            b = rot.shape[0]
            eye = torch.eye(3, dtype=rot.dtype, device=rot.device)
            feat = (rot[:, 1:] - eye).reshape(b, -1)  # (B, 486)
            pd = self.smplx.posedirs  # (486, V*3)
            if ids is not None:
                cols = (ids[:, None] * 3 + torch.arange(3, device=ids.device)).reshape(-1)
                pd = pd[:, cols]
            v_shaped = v_shaped + (feat @ pd).reshape(b, -1, 3)
        b, n = rel.shape[0], w.shape[0]
        # per-vertex blended transforms as ONE GEMM: (N,55) x (55, B*12) -> (N, B, 3, 4)
        a = rel[:, :, :3, :].permute(1, 0, 2, 3).reshape(rel.shape[1], b * 12)
        t = (w @ a).view(n, b, 3, 4)
        vs = v_shaped.transpose(0, 1)  # (N, B, 3)
        v = t[..., 3] + t[..., 0] * vs[..., 0:1] + t[..., 1] * vs[..., 1:2] + t[..., 2] * vs[..., 2:3]
        return (v.transpose(0, 1) + transl[:, None]).contiguous()  # (B, N, 3)

    # ------------------------------------------------------------------ forward passes
    def forward(self, betas: Tensor, pose: Tensor, transl: Tensor) -> BodyOutput:
        rot = self._check(betas, pose, transl)
        joints, rel, j_rest = self.skeleton(betas, rot, transl)
        verts = self._skin(rot, rel, self.shaped_vertices(betas), transl, None)
        markers = verts[:, self.marker_ids]
        world = rel.clone()
        world[:, :, :3, 3] = joints  # rotation part is the same; translation = posed joint
        return BodyOutput(vertices=verts, joints=joints, markers=markers, transforms=world)

    def vertices_at(self, ids: Tensor, betas: Tensor, pose: Tensor, transl: Tensor) -> Tensor:
        """Skin only ``ids`` (N,) -> (B, N, 3). The fast path for losses."""
        rot = self._check(betas, pose, transl)
        _, rel, _ = self.skeleton(betas, rot, transl)
        return self._skin(rot, rel, self.shaped_vertices(betas, ids), transl, ids)

    def markers(self, betas: Tensor, pose: Tensor, transl: Tensor) -> Tensor:
        """(B, 99, 3) markers without skinning the whole mesh."""
        return self.vertices_at(self.marker_ids, betas, pose, transl)

    def joints(self, betas: Tensor, pose: Tensor, transl: Tensor) -> Tensor:
        rot = self._check(betas, pose, transl)
        return self.skeleton(betas, rot, transl)[0]

    def height(self, betas: Tensor | None = None) -> Tensor:
        """Standing height (m) in the rest pose: top of the head minus the soles."""
        if betas is None:
            betas = torch.zeros(1, NUM_BETAS, dtype=self.j_template.dtype)
        v = self.shaped_vertices(betas)
        return v[..., 1].amax(-1) - v[..., 1].amin(-1)

    def floor_offset(self, betas: Tensor) -> Tensor:
        """(B,) height of the lowest rest vertex: subtract it from transl[:,1] to stand on y=0."""
        return self.shaped_vertices(betas)[..., 1].amin(-1)

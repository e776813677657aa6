"""Fast partial skinning at fixed betas for optimisation loops.

``BodyModel.vertices_at`` recomputes shape and runs smplx's joint-by-joint kinematic chain (54 small
matmuls) on every call; inside a 100-step Adam loop that dominates the time. Here betas are fixed,
so the shaped vertices and rest joints are computed once, the chain runs level by level (one batched
4x4 matmul per tree depth) and only over the joints the requested vertices depend on. Results equal
``vertices_at`` (tested).

Row invariance: a row's result never depends on the other rows of its batch (the grasp refinement
amplifies last-bit differences into another grasp). Rows that share their betas get the shape of
one row, expanded; the skinning product is a batched matmul per row (``bmm``, never one matrix
product folded over the batch, whose rounding depends on the row count); pose correctives multiply
row by row.
"""

from __future__ import annotations

import torch

from ..geometry.rotations import rot6d_to_matrix

Tensor = torch.Tensor


def _levels(parents: list[int], needed: set[int]) -> list[tuple[Tensor, Tensor]]:
    depth = [0] * len(parents)
    for i, p in enumerate(parents):
        depth[i] = 0 if p < 0 else depth[p] + 1
    out = []
    for d in range(1, max(depth) + 1):
        idx = [i for i in range(len(parents)) if depth[i] == d and i in needed]
        if idx:
            out.append((torch.tensor(idx), torch.tensor([parents[i] for i in idx])))
    return out


class PartialSkinner:
    """Skin vertex ``ids`` (N,) of ``body`` for a fixed batch of ``betas`` (B, 10).

    ``__call__(rot (B,55,3,3), transl (B,3)) -> (verts (B,N,3), joints (B,55,3), grot (B,55,3,3))``;
    ``joints``/``grot`` (world position/rotation) are exact for the joints the vertices depend on
    and for ``extra_joints``; other entries are left at the rest pose.
    """

    def __init__(self, body, ids: Tensor, betas: Tensor, extra_joints: tuple[int, ...] = ()):
        ids = ids.long()
        b = betas.shape[0]
        shared = bool((betas == betas[:1]).all())                       # one shape for every row
        src = betas[:1] if shared else betas
        with torch.no_grad():
            self.v_shaped = body.shaped_vertices(src, ids).expand(b, -1, -1)   # (B, N, 3)
            self.j_rest = body.rest_joints(src).expand(b, -1, -1)             # (B, 55, 3)
        parents = [int(p) for p in body.parents.tolist()]
        w = body.smplx.lbs_weights[ids].detach()                        # (N, 55)
        needed = set(torch.nonzero(w.abs().sum(0) > 0).flatten().tolist()) | set(extra_joints) | {0}
        for j in list(needed):
            while j >= 0:
                needed.add(j)
                j = parents[j]
        self.levels = _levels(parents, needed)
        self.used = torch.tensor(sorted(needed))                        # joints the chain reads
        par = torch.tensor([max(p, 0) for p in parents])
        rel = self.j_rest.clone()
        rel[:, 1:] = self.j_rest[:, 1:] - self.j_rest[:, par[1:]]
        self.rel = rel                                                  # (B, 55, 3)
        self.weights = w
        self.posedirs = None
        if getattr(body, "has_posedirs", False):
            cols = (ids[:, None] * 3 + torch.arange(3)).reshape(-1)
            self.posedirs = body.smplx.posedirs[:, cols].detach()      # (486, N*3)

        # the same chain over only the joints it reads (re-indexed), for the 6D fast path
        used = self.used.tolist()
        at = {j: i for i, j in enumerate(used)}
        self._c_levels = [(torch.tensor([at[i] for i in idx.tolist()]), torch.tensor([at[q] for q in p.tolist()]))
                          for idx, p in self.levels]
        self._c = (self.rel[:, used], self.j_rest[:, used], w[:, used])

    def vertices_6d(self, pose: Tensor, transl: Tensor) -> Tensor:
        """(B, 55, 6) 6D poses, (B, 3) -> (B, N, 3) vertices, converting and chaining only the joints
        the vertices depend on (all of them when pose correctives are on: those read every joint)."""
        if self.posedirs is not None:
            return self(rot6d_to_matrix(pose), transl)[0]
        rel, j_rest, w = self._c
        return self._run(rot6d_to_matrix(pose[:, self.used]), transl, self._c_levels, rel, j_rest, w)[0]

    def __call__(self, rot: Tensor, transl: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        return self._run(rot, transl, self.levels, self.rel, self.j_rest, self.weights)

    def _run(self, rot: Tensor, transl: Tensor, levels, rel: Tensor, j_rest: Tensor, weights: Tensor
             ) -> tuple[Tensor, Tensor, Tensor]:
        b, nj = rot.shape[:2]
        rel = rel.to(rot).expand(b, -1, -1)
        bottom = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=rot.dtype, device=rot.device).expand(b, nj, 1, 4)
        local = torch.cat([torch.cat([rot, rel[..., None]], -1), bottom], -2)  # (B, J, 4, 4)
        world = local  # filled level by level, out of place (autograd safe)
        for idx, par in levels:
            world = world.index_copy(1, idx, world.index_select(1, par) @ local.index_select(1, idx))
        g = world[..., :3, :3]                                           # (B, J, 3, 3)
        jpos = world[..., :3, 3]                                         # (B, J, 3)
        # LBS transform A = [G, jpos - G j_rest]
        t = jpos - (g @ j_rest[..., None].to(rot)).squeeze(-1)           # (B, J, 3)
        a = torch.cat([g.reshape(b, -1, 9), t], -1)                      # (B, J, 12)
        blend = torch.bmm(weights.to(rot).expand(b, -1, -1), a)          # (B, N, 12)
        v = self.v_shaped.to(rot)
        if self.posedirs is not None:
            eye = torch.eye(3, dtype=rot.dtype, device=rot.device)
            feat = (rot[:, 1:] - eye).reshape(b, -1)                     # (B, 486)
            pd = self.posedirs.to(rot)
            v = v + torch.cat([feat[i:i + 1] @ pd for i in range(b)]).reshape(b, -1, 3)
        r = blend[..., :9].reshape(b, -1, 3, 3)
        verts = (r @ v[..., None]).squeeze(-1) + blend[..., 9:] + transl[:, None]
        return verts, jpos + transl[:, None], g

"""Stage 2 goal net: shapes, valid rotations, seeded generation, training on toy grasps, checkpoints."""

import csv
import math

import pytest
import torch
import torch.nn.functional as F
from tiny import one_torch_thread
from torch.utils.data import Dataset

from toho_core.geometry.rotations import identity_rot6d, rot6d_to_matrix
from toho_core.models.goalnet import GoalNet, GoalNetConfig, goalnet_loss_fn, load_goalnet
from toho_core.optim.grasp import default_rhand99
from toho_core.train import TrainConfig, load_checkpoint
from toho_core.train.goalnet import fit_goalnet

TINY = GoalNetConfig(enc_hidden=32, enc_blocks=1, dec_hidden=48, dec_blocks=1)


one_thread = pytest.fixture(autouse=True)(one_torch_thread)


class ToyGrasps(Dataset):
    """Fixture-body grasps: poses near rest, the object held 5 cm below the right palm."""

    def __init__(self, body, n: int = 96, seed: int = 0):
        g = torch.Generator().manual_seed(seed)
        self.rh = default_rhand99(body)
        pose = identity_rot6d(n, 55) + 0.01 * torch.randn(n, 55, 6, generator=g)
        transl = torch.tensor([0.1, 0.01, 0.1]) * torch.randn(n, 3, generator=g)  # standing: y ~ 0
        betas = 0.5 * torch.randn(n, 10, generator=g)
        with torch.no_grad():
            palm = body.markers(betas, pose, transl)[:, body.palm_marker_idx]
            v400 = body.vertices_at(body.sample_ids, betas, pose, transl)
            hand = body.vertices_at(self.rh, betas, pose, transl)
            mk = body.markers(betas, pose, transl)
        obj_t = palm - torch.tensor([0.0, 0.05, 0.0])
        head = mk[:, body.marker_index["LFHD"]]
        bps = (torch.linspace(0.05, 0.2, 1024)[None] + 0.01 * obj_t[:, 1:2]).expand(n, -1)
        self.rows = dict(pose=pose, transl=transl, betas=betas, obj_t=obj_t,
                         obj_r=identity_rot6d(n), bps=bps, verts400=v400,
                         offsets400=obj_t[:, None] - v400, rhand_offsets=obj_t[:, None] - hand,
                         head_dir=F.normalize(obj_t - head, dim=-1),
                         task=torch.randint(0, 6, (n,), generator=g))

    def __len__(self):
        return len(self.rows["pose"])

    def __getitem__(self, i):
        return {k: v[i] for k, v in self.rows.items()}


def test_generate_shapes_valid_and_seeded(fixture_body):
    ds = ToyGrasps(fixture_body, 4)
    m = GoalNet(TINY, rhand_ids=ds.rh, sample_ids=fixture_body.sample_ids).eval()
    r = ds.rows
    args = (r["betas"], r["bps"], r["obj_t"], r["obj_r"], r["task"])
    g1, z1 = m.generate(*args, seed=3, temperature=1.0)
    g2, z2 = m.generate(*args, seed=3, temperature=1.0)
    _, z3 = m.generate(*args, seed=4, temperature=1.0)
    assert g1.pose.shape == (4, 55, 6) and g1.transl.shape == (4, 3)
    assert g1.rhand_offsets.shape == (4, 99, 3) and g1.head_dir.shape == (4, 3)
    rot = rot6d_to_matrix(g1.pose)
    assert torch.allclose(rot.transpose(-1, -2) @ rot, torch.eye(3).expand_as(rot), atol=1e-5)
    assert torch.allclose(g1.head_dir.norm(dim=-1), torch.ones(4), atol=1e-5)
    assert torch.equal(g1.pose, g2.pose) and torch.equal(z1, z2)
    assert not torch.equal(z1, z3)  # (an untrained decoder's output barely depends on z)
    assert torch.allclose(m.decode(m.condition(*args), z1).transl, g1.transl)
    assert torch.allclose(g1.pose, identity_rot6d(4, 55), atol=1e-6)  # untrained: the rest pose


def test_tiny_training_loss_falls_and_round_trip(fixture_body, tmp_path):
    ds = ToyGrasps(fixture_body, 96)
    tcfg = TrainConfig(steps=80, batch_size=16, lr=3e-3, log_every=4, ckpt_every=1000, seed=0)
    model = fit_goalnet(ds, fixture_body, tmp_path, TINY, tcfg, data_hash="toy96", progress=False)
    with open(tmp_path / "loss.csv") as f:
        rows = list(csv.DictReader(f))
    first = sum(float(r["loss"]) for r in rows[:3]) / 3
    last = sum(float(r["loss"]) for r in rows[-3:]) / 3
    assert last < 0.8 * first, (first, last)
    # deterministic check: the mean grasp (z = 0) now follows the object; the untrained net (zero
    # output layer) predicts the training-mean root offset from its anchor (object x, z; floor y)
    r = ds.rows
    anchor = r["obj_t"] * torch.tensor([1.0, 0.0, 1.0])
    mean_rel = (r["transl"] - anchor).mean(0)
    err_mean = (anchor + mean_rel - r["transl"]).norm(dim=-1).mean()
    g, _ = model.generate(r["betas"], r["bps"], r["obj_t"], r["obj_r"], r["task"], seed=0, temperature=0)
    err = (g.transl - r["transl"]).norm(dim=-1).mean()
    assert err < 0.8 * err_mean, (float(err), float(err_mean))
    blob = load_checkpoint(tmp_path / "goalnet.pt", "goalnet")
    assert blob["body_model_id"] == fixture_body.model_id() and blob["data_hash"] == "toy96"
    loaded = load_goalnet(tmp_path / "goalnet.pt")
    assert not loaded.training and loaded.cfg == TINY
    assert torch.equal(loaded.rhand_ids, ds.rh) and torch.equal(loaded.sample_ids, fixture_body.sample_ids)
    r = ds.rows
    args = (r["betas"][:3], r["bps"][:3], r["obj_t"][:3], r["obj_r"][:3], r["task"][:3])
    a, _ = loaded.generate(*args, seed=1)
    b, _ = model.generate(*args, seed=1)
    assert torch.equal(a.pose, b.pose) and torch.equal(a.rhand_offsets, b.rhand_offsets)


def test_loss_is_finite_and_has_all_terms(fixture_body):
    ds = ToyGrasps(fixture_body, 8)
    m = GoalNet(TINY, rhand_ids=ds.rh, sample_ids=fixture_body.sample_ids)
    loss, logs = goalnet_loss_fn(fixture_body)(m, ds.rows)
    assert torch.isfinite(loss)
    assert set(logs) == {"pose", "transl_m", "verts_m", "offsets_m", "head", "norm", "kl"}
    c = m.cfg   # the loss is the configured weighting of exactly these terms, none left out
    weights = {"pose": c.w_pose, "transl_m": c.w_transl, "verts_m": c.w_verts, "offsets_m": c.w_offsets,
               "head": c.w_head, "norm": c.w_norm, "kl": c.kl_weight}
    assert float(loss.detach()) == pytest.approx(sum(weights[k] * logs[k] for k in logs), rel=1e-5)
    assert all(logs[k] > 0 for k in ("pose", "transl_m", "verts_m", "offsets_m", "head", "norm"))
    loss.backward()
    assert m.dec_out.weight.grad.abs().sum() > 0


def test_object_bps_matches_the_datasets_convention():
    from toho_core.geometry.bps import encode
    from toho_core.geometry.rotations import rotation_about_y
    from toho_core.models.goalnet import object_bps
    g = torch.Generator().manual_seed(0)
    samples = 0.05 * torch.randn(300, 3, generator=g)
    rot = torch.cat([torch.eye(3)[None].expand(3, 3, 3), rotation_about_y(torch.tensor([0.4, 2.0]))])
    out = object_bps(samples, rot)                         # duplicated rotations encoded once
    ref = encode(samples[None] @ rot.transpose(1, 2))      # samples rotated into scene axes
    assert out.shape == (5, 1024) and torch.allclose(out, ref)
    assert not torch.allclose(out[0], out[3])


def test_learned_prior_starts_at_the_standard_normal_and_round_trips(fixture_body, tmp_path):
    """GoalNetConfig.learned_prior: p(z | condition) replaces N(0, I) (docs/goalnet_height.md). An
    untrained prior is N(0, I) (the KL is the plain one); a generated latent is mu + sigma z under
    it; the prior's weights travel in the checkpoint; a config without the field (the bundled
    checkpoints) builds no prior net."""
    from toho_core.models.blocks import kl_between, kl_normal
    cfg = GoalNetConfig(enc_hidden=32, enc_blocks=1, dec_hidden=48, dec_blocks=1, learned_prior=True)
    ds = ToyGrasps(fixture_body, 16)
    r = ds.rows
    m = GoalNet(cfg, rhand_ids=ds.rh, sample_ids=fixture_body.sample_ids)
    cond = m.condition(r["betas"], r["bps"], r["obj_t"], r["obj_r"], r["task"])
    mu, logvar = m.prior_of(cond)
    assert torch.equal(mu, torch.zeros_like(mu)) and torch.equal(logvar, torch.zeros_like(logvar))
    q_mu, q_lv = torch.randn(16, cfg.latent), 0.3 * torch.randn(16, cfg.latent)
    assert torch.allclose(kl_between(q_mu, q_lv, mu, logvar), kl_normal(q_mu, q_lv))
    with torch.no_grad():
        m.prior_out.bias.copy_(torch.cat([torch.full((cfg.latent,), 0.5), torch.full((cfg.latent,), math.log(4.0))]))
    z = torch.randn(16, cfg.latent)
    assert torch.allclose(m.latent(cond, z), 0.5 + 2.0 * z, atol=1e-5)
    assert not hasattr(GoalNet(TINY, rhand_ids=ds.rh, sample_ids=fixture_body.sample_ids), "prior")
    tcfg = TrainConfig(steps=4, batch_size=8, lr=3e-3, log_every=2, ckpt_every=1000, seed=0)
    model = fit_goalnet(ds, fixture_body, tmp_path, cfg, tcfg, data_hash="toy16", progress=False)
    loaded = load_goalnet(tmp_path / "goalnet.pt")
    assert loaded.cfg.learned_prior and torch.equal(loaded.prior_out.weight, model.prior_out.weight)
    args = (r["betas"][:3], r["bps"][:3], r["obj_t"][:3], r["obj_r"][:3], r["task"][:3])
    assert torch.equal(loaded.generate(*args, seed=2, temperature=0.75)[0].pose,
                       model.generate(*args, seed=2, temperature=0.75)[0].pose)

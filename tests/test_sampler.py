"""Stage 1 sampler: shapes, valid rotations, seeded sampling, betas ablation flag, training, checkpoints."""

import csv

import pytest
import torch
from tiny import one_torch_thread
from torch.utils.data import Dataset

from toho_core.geometry.rotations import matrix_to_rot6d, rot6d_to_matrix, rotation_about_y
from toho_core.models.sampler import ObjectSampler, SamplerConfig, load_sampler, offsets_to_final, sampler_loss
from toho_core.train import TrainConfig, load_checkpoint
from toho_core.train.sampler import fit_sampler

one_thread = pytest.fixture(autouse=True)(one_torch_thread)


class ToyRows(Dataset):
    """Offsets that depend on task, body height (betas[0]) and initial height, plus noise."""

    def __init__(self, n: int = 256, seed: int = 0):
        g = torch.Generator().manual_seed(seed)
        self.task = torch.randint(0, 6, (n,), generator=g)
        self.betas = torch.randn(n, 10, generator=g)
        h = 0.7 + 0.2 * torch.rand(n, generator=g)
        self.t0 = torch.stack([torch.zeros(n), h, torch.zeros(n)], -1)
        ang = torch.rand(n, generator=g) * 6.28
        self.r0 = matrix_to_rot6d(rotation_about_y(ang))
        lift = 0.2 + 0.05 * self.task + 0.05 * self.betas[:, 0]
        self.off_t = torch.stack([0.1 * torch.randn(n, generator=g), lift, -0.2 + 0.02 * self.task], -1)
        self.off_r = matrix_to_rot6d(rotation_about_y(0.3 * self.task.float()))

    def __len__(self):
        return len(self.task)

    def __getitem__(self, i):
        return {"task": self.task[i], "task_onehot": torch.nn.functional.one_hot(self.task[i], 6).float(),
                "betas": self.betas[i], "obj_t0": self.t0[i], "obj_r0": self.r0[i],
                "off_t": self.off_t[i], "off_r": self.off_r[i]}


def _cond(model, ds, i=0):
    r = ds[i]
    return model.condition(r["task_onehot"][None], r["betas"][None], r["obj_t0"][None], r["obj_r0"][None])


def test_shapes_and_valid_rotations():
    m = ObjectSampler(SamplerConfig(hidden=32, n_blocks=1)).eval()
    ds = ToyRows(8)
    off, z = m.sample(_cond(m, ds), k=7, seed=3)
    assert off.shape == (7, 9) and z.shape == (7, 16)
    r = rot6d_to_matrix(off[:, 3:])
    assert torch.allclose(r.transpose(1, 2) @ r, torch.eye(3).expand(7, 3, 3), atol=1e-5)
    t, rf = offsets_to_final(ds.t0[:1].expand(7, 3), ds.r0[:1].expand(7, 6), off)
    # the offset is applied in the scene frame: translation added, rotation composed on the left
    assert torch.allclose(t, ds.t0[:1] + off[:, :3], atol=1e-6)
    assert torch.allclose(rot6d_to_matrix(rf), r @ rot6d_to_matrix(ds.r0[:1]), atol=1e-5)
    assert len({tuple(x) for x in off.round(decimals=4).tolist()}) == 7   # seven distinct samples


def test_seeded_sampling_reproducible_and_decode_matches():
    m = ObjectSampler(SamplerConfig(hidden=32, n_blocks=1)).eval()
    c = _cond(m, ToyRows(4))
    a, za = m.sample(c, 5, seed=11)
    b, zb = m.sample(c, 5, seed=11)
    d, _ = m.sample(c, 5, seed=12)
    assert torch.equal(a, b) and torch.equal(za, zb)
    assert (a - d).abs().max() > 1e-4
    with torch.no_grad():
        again = m.decode(c.expand(5, -1), za)  # the app keeps z and decodes it later
    assert torch.allclose(again, a, atol=1e-6)


def test_no_betas_ablation_ignores_betas():
    m = ObjectSampler(SamplerConfig(hidden=32, n_blocks=1, use_betas=False)).eval()
    assert m.cond_dim == 6 + 9
    ds = ToyRows(4)
    r = ds[0]
    c1 = m.condition(r["task_onehot"][None], r["betas"][None], r["obj_t0"][None], r["obj_r0"][None])
    c2 = m.condition(r["task_onehot"][None], 5 + r["betas"][None], r["obj_t0"][None], r["obj_r0"][None])
    assert torch.equal(m.sample(c1, 3, 0)[0], m.sample(c2, 3, 0)[0])


def test_tiny_training_loss_falls_and_checkpoint_round_trip(tmp_path):
    ds = ToyRows(256)
    cfg = SamplerConfig(hidden=48, n_blocks=1, kl_weight=0.01)
    tcfg = TrainConfig(steps=60, batch_size=32, lr=3e-3, log_every=5, ckpt_every=1000, seed=0)
    model = fit_sampler(ds, tmp_path, cfg, tcfg, data_hash="toy256", body_model_id="none", progress=False)
    with open(tmp_path / "loss.csv") as f:
        rows = list(csv.DictReader(f))
    first = sum(float(r["recon"]) for r in rows[:3]) / 3
    last = sum(float(r["recon"]) for r in rows[-3:]) / 3
    assert last < 0.5 * first, (first, last)
    blob = load_checkpoint(tmp_path / "sampler.pt", "sampler")  # weights_only=True inside
    assert blob["config"]["hidden"] == 48 and blob["data_hash"] == "toy256" and blob["format_version"] >= 1
    loaded = load_sampler(tmp_path / "sampler.pt")
    assert not loaded.training and loaded.cfg == cfg
    c = _cond(loaded, ds)
    assert torch.equal(loaded.sample(c, 4, 5)[0], model.sample(c, 4, 5)[0])
    # the trained model beats its own untrained start on held-in rows (zero latent = the mean)
    batch = {k: torch.stack([ds[i][k] for i in range(64)]) for k in ds[0]}
    loaded.train()
    torch.manual_seed(0)
    trained_loss = sampler_loss(loaded, batch)[0]
    torch.manual_seed(0)
    fresh = ObjectSampler(cfg)
    fresh.load_state_dict({k: v for k, v in loaded.state_dict().items() if "norm" in k}, strict=False)
    assert trained_loss < sampler_loss(fresh, batch)[0]


def test_resume_continues_from_last_checkpoint(tmp_path):
    import shutil
    ds = ToyRows(64)
    cfg = SamplerConfig(hidden=16, n_blocks=1)
    kw = dict(data_hash="x", body_model_id="none", progress=False)
    fit_sampler(ds, tmp_path, cfg, TrainConfig(steps=6, batch_size=16, log_every=1), **kw)
    shutil.copyfile(tmp_path / "sampler.pt", tmp_path / "sampler.last.pt")  # as if interrupted at 6
    fit_sampler(ds, tmp_path, cfg, TrainConfig(steps=10, batch_size=16, log_every=1), **kw)
    with open(tmp_path / "loss.csv") as f:
        steps = [int(r["step"]) for r in csv.DictReader(f)]
    assert steps == list(range(10))  # 0-5 from the first run, 6-9 resumed (not restarted)
    assert load_checkpoint(tmp_path / "sampler.pt", "sampler")["step"] == 10
    assert not (tmp_path / "sampler.last.pt").exists()


def test_wrong_kind_is_refused(tmp_path):
    from toho_core.errors import InputError
    from toho_core.train import save_checkpoint
    save_checkpoint(tmp_path / "x.pt", kind="goalnet", config=SamplerConfig(), model=ObjectSampler(),
                    body_model_id="b", data_hash="d")
    with pytest.raises(InputError):
        load_sampler(tmp_path / "x.pt")

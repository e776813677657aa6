"""Stage-3 training and evaluation end to end on a tiny synthetic corpus (fixture body)."""

from __future__ import annotations

import json
import types

import pytest
import torch

from toho_core.evaluation.inbetween import evaluate_inbetween, format_table
from toho_core.models.baselines import load_cnn_infill
from toho_core.models.checkpoint import FORMAT_VERSION, load_checkpoint
from toho_core.models.inbetween import load_inbetween
from toho_core.train.inbetween import InbetweenTrainConfig, SyntheticWindows, train_inbetween


@pytest.fixture(scope="module")
def trained(tmp_path_factory, fixture_body):
    out = tmp_path_factory.mktemp("ib")
    cfg = InbetweenTrainConfig.tiny()
    cfg.override({"train_inr": {"steps": 6, "batch_size": 4}, "train_cnn": {"steps": 6, "batch_size": 4},
                  "inr": {"train_frames": 8}, "cnn": {"train_frames": 8}})
    ds = SyntheticWindows(fixture_body, 8, seed=0)
    res = train_inbetween("synthetic", out, cfg, fixture_body, progress=False, train_set=ds)
    return out, res, cfg


def test_checkpoints_carry_config_version_and_body(trained, fixture_body):
    out, res, cfg = trained
    for name, kind in (("inbetween.pt", "inbetween"), ("cnn_infill.pt", "cnn_infill")):
        blob = load_checkpoint(out / name, kind)
        assert blob["format_version"] == FORMAT_VERSION and blob["step"] == 6
        assert blob["body_model_id"] == fixture_body.model_id() and blob["data_hash"] == "synthetic-8-0"
        assert blob["config"]["version"] == 1
    inr = load_inbetween(out / "inbetween.pt")
    assert inr.cfg == cfg.inr and not inr.training
    cnn = load_cnn_infill(out / "cnn_infill.pt")
    assert cnn.cfg == cfg.cnn
    # the standardiser was fitted from the data (not the identity any more)
    assert not torch.allclose(inr.cond_norm.std, torch.ones_like(inr.cond_norm.std))
    assert set(res["losses"]) == {"inr", "cnn"}
    assert (out / "inbetween" / "loss.csv").exists() and (out / "cnn_infill" / "loss.csv").exists()


def test_evaluation_table_and_json_layout(trained, fixture_body):
    out, _, _ = trained
    inr = load_inbetween(out / "inbetween.pt")
    cnn = load_cnn_infill(out / "cnn_infill.pt")
    test = SyntheticWindows(fixture_body, 5, seed=99)
    res = evaluate_inbetween(test, fixture_body, inr, cnn, batch_size=2)
    for rate in ("1x", "4x"):
        assert set(res[rate]) == {"slerp", "cnn", "inr"}
        for m in res[rate].values():
            assert set(m) == {"ade", "skate", "pskl_p_gt", "pskl_gt_p", "skate_mojo", "pskl_acc_p_gt", "pskl_acc_gt_p"}
            assert all(v >= 0 and v == v for v in m.values())
    assert res["meta"]["n_windows"] == 5
    json.dumps(res)
    table = format_table(res)
    assert "TOHO-INR" in table and "PSKL-J (P,GT)" in table and "4x" in table
    # ends are given: ADE is far below the motion's extent, and SLERP's 1x == its own definition
    assert res["1x"]["slerp"]["ade"] < 0.5
    limited = evaluate_inbetween(test, fixture_body, inr, cnn, limit=2)
    assert limited["meta"]["n_windows"] == 2


def test_short_training_reduces_the_loss(fixture_body, tmp_path):
    cfg = InbetweenTrainConfig.tiny()
    cfg.networks = ("inr",)
    cfg.override({"train_inr": {"steps": 40, "batch_size": 4, "lr": 3e-3, "log_every": 1},
                  "inr": {"train_frames": 8}})
    ds = SyntheticWindows(fixture_body, 4, seed=3)
    train_inbetween("synthetic", tmp_path, cfg, fixture_body, progress=False, train_set=ds)
    import csv
    with open(tmp_path / "inbetween" / "loss.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    first = sum(float(r["loss"]) for r in rows[:5]) / 5
    last = sum(float(r["loss"]) for r in rows[-5:]) / 5
    assert last < 0.8 * first


def test_cli_entry_runs_on_a_synthetic_corpus(tmp_path, monkeypatch, fixture_body):
    from toho_core.train import inbetween as T
    monkeypatch.setattr("toho_core.body.BodyModel.load", classmethod(lambda cls, *a, **k: fixture_body))
    args = types.SimpleNamespace(data="synthetic:8", out=str(tmp_path), steps=2, batch_size=4, seed=0,
                                 config=None, tiny=True, no_resume=True, smplx_dir=None,
                                 split="object", quiet=True)
    assert T.run(args) == 0
    assert (tmp_path / "inbetween.pt").exists() and (tmp_path / "cnn_infill.pt").exists()
    from toho_core.evaluation import inbetween as E
    args = types.SimpleNamespace(data="synthetic:8", weights=str(tmp_path), json=str(tmp_path / "r.json"),
                                 split="object", smplx_dir=None, seed=0, limit=2)
    assert E.run(args) == 0
    res = json.loads((tmp_path / "r.json").read_text())
    assert set(res["1x"]) == {"slerp", "cnn", "inr"} and res["meta"]["n_windows"] == 2


def test_rerun_skips_finished_networks_unless_asked(trained, fixture_body):
    out, res, cfg = trained
    before = {n: (out / n).stat().st_mtime_ns for n in ("inbetween.pt", "cnn_infill.pt")}
    ds = SyntheticWindows(fixture_body, 8, seed=0)
    again = train_inbetween("synthetic", out, cfg, fixture_body, progress=False, train_set=ds)
    assert again["inr"] == res["inr"] and again["losses"]["inr"] == pytest.approx(res["losses"]["inr"])
    assert {n: (out / n).stat().st_mtime_ns for n in before} == before
    cfg2 = InbetweenTrainConfig.tiny()
    cfg2.override({"train_inr": {"steps": 2, "batch_size": 4}, "inr": {"train_frames": 8}})
    cfg2.networks = ("inr",)
    train_inbetween("synthetic", out, cfg2, fixture_body, progress=False, train_set=ds)  # new config
    assert (out / "inbetween.pt").stat().st_mtime_ns != before["inbetween.pt"]
    assert load_checkpoint(out / "inbetween.pt", "inbetween")["step"] == 2

"""The evaluation commands on the bundled weights: they run, report what they claim, and are honest
about the parts (the INR's own legs) the planted feet replace."""

import json

import pytest

from toho_core.evaluation.eval_all import evaluate_all, format_tables
from toho_core.evaluation.generate import check_generate, format_table


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    from toho_core.data.synth.writer import generate_corpus
    out = tmp_path_factory.mktemp("corpus")
    generate_corpus(out, 3, seed=5, workers=1, progress=False)
    return out


def test_eval_all_tables(corpus):
    res = evaluate_all(corpus, split="none", limit=2, with_inbetween=False)
    t3 = res["table3"]
    assert set(t3) == {"ground_truth", "ours", "ours_inr_legs", "ours_no_contact_hold", "pose_predictor"}
    c = t3["ours"]["contact_ratio"]                           # per sequence, then over sequences
    assert t3["ours"]["n"] == 2 and c["n"] == 2 and 0.0 <= c["min"] <= c["avg"] <= c["max"] <= 1.0
    rows = t3["ours"]["penetration_mean_m"]
    assert rows["min"] <= rows["avg"] <= rows["max"] <= t3["ours"]["penetration_max_m"]["max"]
    assert t3["ground_truth"]["contact_ratio"]["min"] > 0.9   # the synthesized data holds its objects
    assert t3["pose_predictor"]["skating_mojo"]["n"] == 0     # keyframes have no skating to report
    assert 0.0 <= t3["ours"]["skating_mojo"]["avg"] <= 1.0 and "skating_ratio" in t3["ours"]["earlier"]
    assert set(res["quality_headline_pass"]) >= {"table_penetration", "pops", "slip", "task", "anatomy", "all"}
    assert set(res["table5"]) == {"with_R", "without_R"}
    text = format_tables(res)
    assert "Table 3" in text and "no planted feet" in text and "no contact hold" in text
    json.dumps(res, allow_nan=False)                          # the report is valid JSON


def test_generate_check_on_an_unseen_class():
    res = check_generate(objects=("mug",), tasks=("drink",), k=2, seed=3)
    row = res["rows"]["mug/drink"]
    assert res["same_seed_identical"]
    assert row["contact_ratio"] >= 0.85 and row["penetration_mean_m"] <= 0.01
    assert row["skating_ratio"] <= 0.1 < row["skating_ratio_unplanted"]
    assert row["apd_final_m"] > 0.0
    assert "mug / drink" in format_table(res)


@pytest.mark.parametrize("stage", ["sampler", "goalnet", "inbetween"])
def test_stage_commands_write_their_reports(corpus, tmp_path, stage):
    """``toho eval <stage>`` on the bundled weights: the shared argument handling and the report."""
    import importlib
    import types
    mod = importlib.import_module(f"toho_core.evaluation.{stage}")
    out = tmp_path / "sub" / "r.json"                 # the report's folder is made if needed
    args = types.SimpleNamespace(data=str(corpus), weights=None, json=str(out), split="none",
                                 smplx_dir=None, seed=0, limit=2)
    assert mod.run(args) == 0
    res = json.loads(out.read_text())
    key = {"sampler": "results", "goalnet": "refined", "inbetween": "1x"}[stage]
    assert key in res and res["meta"]["split"] == "none"
    from toho_core.errors import InputError
    with pytest.raises(InputError, match=f"toho eval {stage} needs --data"):
        mod.run(types.SimpleNamespace(data=None, json=None))

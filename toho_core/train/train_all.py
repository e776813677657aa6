"""``toho train all``: corpus -> three networks -> evaluation -> model card, in one rerunnable command.

Steps (each skipped when its output is already there and ``--no-resume`` is not given):
1. synthesize the procedural corpus into ``OUT/corpus`` (or use ``--data``: ours or GRAB);
2. ``toho data check`` it (quality figures go into the card);
3. train the sampler (+ the no-betas ablation), the goal net, the INR and the CNN baseline, and
   mine the gait bank (walking key poses of the corpus, ``OUT/gait_bank.npz``);
4. evaluate each on the held-out split (JSON beside the weights) and the whole pipeline;
5. write ``OUT/model_card.json`` and ``OUT/MODEL_CARD.md``: data hash, configs, metrics, times.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import shutil
import time
from pathlib import Path

import torch

from ..io_utils import atomic_write_json, atomic_write_text
from .loop import TrainConfig

DEFAULT_N = 500          # sequences in the synthesized corpus (as the bundled stage-1-2 weights)
WEIGHT_FILES = ("sampler.pt", "sampler_nobetas.pt", "goalnet.pt", "inbetween.pt", "cnn_infill.pt")
GAIT_BANK_FILE = "gait_bank.npz"   # the pipeline reads it beside the weights (pipeline.GAIT_BANK_FILE)


@dataclasses.dataclass
class AllConfig:
    """Steps of each network (the rest of each config is its own module's default)."""

    n: int = DEFAULT_N
    seed: int = 0
    sampler_steps: int = 2000
    goalnet_steps: int = 3000
    inr_steps: int = 3000
    cnn_steps: int = 1500
    batch_size: int | None = None
    tiny_models: bool = False   # small networks (tests and smoke runs)
    check_limit: int | None = 48  # sequences the data check reads (None: all)

    @classmethod
    def tiny(cls) -> AllConfig:
        return cls(n=12, sampler_steps=20, goalnet_steps=20, inr_steps=20, cnn_steps=20, batch_size=8,
                   tiny_models=True)


def _log(msg: str) -> None:
    print(f"[train all] {msg}", flush=True)


def _ns(**kw) -> argparse.Namespace:
    return argparse.Namespace(**kw)


def run(args) -> int:
    cfg = AllConfig.tiny() if getattr(args, "tiny", False) else AllConfig()
    if args.n is not None:
        cfg.n = args.n
    if args.steps is not None:
        cfg.sampler_steps = cfg.goalnet_steps = cfg.inr_steps = cfg.cnn_steps = args.steps
    if args.batch_size:
        cfg.batch_size = args.batch_size
    cfg.seed = args.seed
    return train_all(args.out, cfg, data=args.data, workers=args.workers, resume=not args.no_resume,
                     progress=not args.quiet, smplx_dir=args.smplx_dir, split=args.split)


def train_all(out: str | Path, cfg: AllConfig, *, data: str | None = None, workers: int = 2,
              resume: bool = True, progress: bool = True, smplx_dir: str | None = None,
              split: str = "object") -> int:
    from ..body import BodyModel
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    times: dict[str, float] = {}
    t_all = time.perf_counter()
    body = BodyModel.load(smplx_dir)

    # 1. corpus
    t = time.perf_counter()
    if data is None:
        from ..data.synth.writer import generate_corpus
        corpus = out / "corpus"
        summary_file = corpus / "corpus.json"
        done = json.loads(summary_file.read_text()) if summary_file.exists() else {}
        if resume and done.get("requested") == cfg.n and done.get("seed") == cfg.seed:
            _log(f"corpus already at {corpus}")
        else:
            if corpus.exists() and not resume:
                shutil.rmtree(corpus)
            _log(f"synthesizing {cfg.n} sequences into {corpus} ({workers} workers)")
            generate_corpus(corpus, cfg.n, cfg.seed, workers=workers, progress=progress)
    else:
        corpus = Path(data)
    times["corpus_s"] = time.perf_counter() - t

    # 2. quality of the corpus
    t = time.perf_counter()
    from ..quality.corpus_check import check_corpus
    # the full check reads every sequence again (seconds each); the card reports a fixed sample,
    # `toho data check CORPUS` gives the whole corpus
    quality = check_corpus(corpus, workers=workers, limit=cfg.check_limit, progress=progress)
    atomic_write_json(out / "data_check.json", quality)
    times["check_s"] = time.perf_counter() - t
    _log(f"data check: {quality.get('sequences')} sequences, skating {quality.get('skating_ratio')}, "
         f"contact {quality.get('contact_ratio')}")

    # 3. the networks
    def tc(default: TrainConfig, steps: int) -> TrainConfig:
        kw = {"steps": steps, "seed": cfg.seed, "ckpt_every": max(100, steps // 5)}
        if cfg.batch_size:
            kw["batch_size"] = cfg.batch_size
        return dataclasses.replace(default, **kw)

    from ..models.goalnet import GoalNetConfig
    from ..models.sampler import SamplerConfig
    from .goalnet import DEFAULT_TRAIN as GOAL_TRAIN
    from .goalnet import train_goalnet
    from .inbetween import InbetweenTrainConfig, train_inbetween
    from .sampler import DEFAULT_TRAIN as SAMPLER_TRAIN
    from .sampler import train_sampler
    small = cfg.tiny_models
    t = time.perf_counter()
    _log("training the sampler (and the no-betas ablation)")
    train_sampler(corpus, out, SamplerConfig(hidden=32, n_blocks=1) if small else None,
                  train_cfg=tc(SAMPLER_TRAIN, cfg.sampler_steps), split=split,
                  resume=resume, progress=progress, smplx_dir=smplx_dir)
    times["sampler_s"] = time.perf_counter() - t
    t = time.perf_counter()
    _log("training the goal net")
    gcfg = GoalNetConfig(enc_hidden=32, dec_hidden=32, enc_blocks=1, dec_blocks=1) if small else None
    train_goalnet(corpus, out, gcfg, train_cfg=tc(GOAL_TRAIN, cfg.goalnet_steps), split=split,
                  resume=resume, progress=progress, smplx_dir=smplx_dir)
    times["goalnet_s"] = time.perf_counter() - t
    t = time.perf_counter()
    _log("training the INR inbetweener and the CNN baseline")
    icfg = InbetweenTrainConfig.tiny() if small else InbetweenTrainConfig()
    icfg = dataclasses.replace(icfg, seed=cfg.seed, split=split,
                               train_inr=tc(icfg.train_inr, cfg.inr_steps),
                               train_cnn=tc(icfg.train_cnn, cfg.cnn_steps))
    train_inbetween(corpus, out, icfg, body, resume=resume, progress=progress)
    times["inbetween_s"] = time.perf_counter() - t
    t = time.perf_counter()
    _log("mining the gait bank (walking key poses for the chained approach)")
    from ..motion.gait_bank import build_gait_bank
    build_gait_bank(corpus, body, limit=16 if small else 64).save(out / GAIT_BANK_FILE)
    times["gait_bank_s"] = time.perf_counter() - t

    # 4. evaluation on the held-out split
    t = time.perf_counter()
    metrics: dict = {}
    for what in ("sampler", "goalnet", "inbetween"):
        import importlib
        mod = importlib.import_module(f"toho_core.evaluation.{what}")
        path = out / f"eval_{what}.json"
        _log(f"evaluating {what}")
        mod.run(_ns(data=str(corpus), weights=str(out), json=str(path), split=split,
                    smplx_dir=smplx_dir, seed=cfg.seed, limit=None))
        metrics[what] = json.loads(path.read_text())
    times["eval_s"] = time.perf_counter() - t
    times["total_s"] = time.perf_counter() - t_all

    # 5. model card
    ckpts = {}
    from ..models.checkpoint import load_checkpoint
    for f in WEIGHT_FILES:
        p = out / f
        if p.exists():
            blob = load_checkpoint(p)
            ckpts[f] = {"kind": blob["kind"], "config": blob["config"], "step": blob["step"],
                        "data_hash": blob["data_hash"], "body_model_id": blob["body_model_id"],
                        "size_mb": round(p.stat().st_size / 2 ** 20, 2),
                        "train": blob.get("extra", {}).get("train")}
    card = {"format": "toho-model-card-1", "date": time.strftime("%Y-%m-%d %H:%M"),
            "machine": f"{platform.machine()}, {torch.get_num_threads()} torch threads",
            "data": {"folder": str(corpus), "synthesized": data is None, "n": _n_sequences(corpus),
                     "checked": quality.get("sequences"),
                     "seed": cfg.seed, "split": split, "quality": quality},
            "body": {"name": body.name, "model_id": body.model_id()},
            "config": dataclasses.asdict(cfg), "checkpoints": ckpts, "metrics": metrics,
            "times_s": {k: round(v, 1) for k, v in times.items()},
            "note": ("Trained on the procedural corpus made by `toho data synth`, not on GRAB."
                     if data is None else f"Trained on {corpus}.")}
    atomic_write_json(out / "model_card.json", card)
    atomic_write_text(out / "MODEL_CARD.md", _card_markdown(card))
    _log(f"done in {times['total_s'] / 60:.1f} min; weights and model card in {out}")
    return 0


def _n_sequences(corpus: Path) -> int:
    from ..data.grab import grab_files
    return len(grab_files(corpus))


def _card_markdown(card: dict) -> str:
    lines = ["# TOHO Studio model card", "", card["note"], "",
             "Made by one run of `toho train all --out DIR` (corpus synthesis, data check, the three "
             "networks and the CNN baseline, held-out evaluation); rerun it to reproduce these files. "
             "The held-out object classes (mug, wineglass, fryingpan) are never seen in training.", "",
             f"- date: {card['date']}; machine: {card['machine']}",
             f"- body: {card['body']['name']} ({card['body']['model_id']})",
             f"- data: {card['data']['folder']} ({card['data']['n']} sequences, seed "
             f"{card['data']['seed']}, held-out split: {card['data']['split']}; quality figures "
             f"from {card['data'].get('checked')} of them)", "",
             "## Checkpoints", "", "| file | kind | steps | data hash | size (MB) |", "|---|---|---|---|---|"]
    for f, c in card["checkpoints"].items():
        lines.append(f"| {f} | {c['kind']} | {c['step']} | {c['data_hash']} | {c['size_mb']} |")
    lines += ["", "## Times (s)", "", "```", json.dumps(card["times_s"], indent=2), "```", "",
              "## Metrics (held-out split)", "", "```", json.dumps(card["metrics"], indent=2), "```", ""]
    return "\n".join(lines)

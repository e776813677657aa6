"""``toho data synth`` (procedural GRAB-layout corpus), ``toho data check`` (load + quality) and
``toho data gait-bank`` (walking key poses for the chained approach)."""

from __future__ import annotations

import argparse
import sys


def add_parser(sub) -> None:
    from . import SEED, WORKERS, count_arg
    p = sub.add_parser("data", help="interaction data: synthesize a corpus, check a corpus")
    s = p.add_subparsers(dest="data_command", metavar="SUBCOMMAND")

    syn = s.add_parser("synth", help="generate N interaction sequences in the GRAB layout")
    syn.add_argument("--n", type=count_arg(1, 10 ** 7), required=True, help="number of sequences")
    syn.add_argument("--seed", type=SEED, default=0, help="corpus seed (same seed, same corpus)")
    syn.add_argument("--out", required=True, help="output folder")
    syn.add_argument("--workers", type=WORKERS, default=1, help="worker processes")
    syn.add_argument("--smplx-dir", help="SMPL-X folder (else TOHO_SMPLX_DIR, else the default body)")
    syn.add_argument("--fixture-body", action="store_true", help=argparse.SUPPRESS)  # tests only
    syn.add_argument("--no-progress", action="store_true", help="no progress bar")
    syn.set_defaults(func=run_synth)

    chk = s.add_parser("check", help="load every sequence through the GRAB loader and measure it")
    chk.add_argument("dir", help="corpus folder (ours or a GRAB root)")
    chk.add_argument("--json", help="write the report as JSON to this file")
    chk.add_argument("--smplx-dir", help="SMPL-X folder (needed for GRAB's PCA hand poses)")
    chk.add_argument("--fixture-body", action="store_true", help=argparse.SUPPRESS)  # tests only
    chk.add_argument("--workers", type=WORKERS, default=1, help="worker processes")
    chk.add_argument("--limit", type=count_arg(1, 10 ** 9), help="check only the first N sequences")
    chk.add_argument("--no-progress", action="store_true", help="no progress bar")
    chk.set_defaults(func=run_check)

    bank = s.add_parser("gait-bank", help="mine walking key poses from a corpus for the chained approach")
    bank.add_argument("dir", help="corpus folder (GRAB layout: the one the weights were trained on)")
    bank.add_argument("--out", required=True, help="output file, e.g. WEIGHTS/gait_bank.npz")
    bank.add_argument("--limit", type=count_arg(1, 10 ** 6), default=64,
                      help="sequences kept (the first N that walk long enough; default 64)")
    bank.add_argument("--smplx-dir", help="SMPL-X folder (the body the corpus was made with)")
    bank.add_argument("--fixture-body", action="store_true", help=argparse.SUPPRESS)  # tests only
    bank.set_defaults(func=run_gait_bank)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _body_spec(args) -> str | None:
    return "fixture" if getattr(args, "fixture_body", False) else (args.smplx_dir or None)


def run_synth(args) -> int:
    from ..data.synth.writer import generate_corpus
    summary = generate_corpus(args.out, args.n, args.seed, max(1, args.workers), _body_spec(args),
                              progress=not args.no_progress)
    print(f"wrote {summary['written']}/{summary['requested']} sequences to {args.out} in "
          f"{summary['wall_seconds']:.1f} s ({summary['sequences_per_minute']:.1f} per minute)")
    if summary["failed"]:
        print(f"{len(summary['failed'])} could not be made: "
              f"{[f['index'] for f in summary['failed']][:20]}", file=sys.stderr)
    return 0 if summary["written"] else 1


def run_gait_bank(args) -> int:
    from ..data.synth.writer import load_body_spec
    from ..motion.gait_bank import build_gait_bank
    bank = build_gait_bank(args.dir, load_body_spec(_body_spec(args)), limit=args.limit)
    bank.save(args.out)
    print(f"gait bank of {len(bank)} sequences written to {args.out}")
    return 0


def run_check(args) -> int:
    from ..quality.corpus_check import check_corpus
    report = check_corpus(args.dir, _body_spec(args), workers=max(1, args.workers), limit=args.limit,
                          progress=not args.no_progress)
    print(f"sequences read: {report['sequences']}  unreadable: {len(report['unreadable'])}")
    print("per task:   " + ", ".join(f"{k} {v}" for k, v in report["per_task"].items()))
    print("per object: " + ", ".join(f"{k} {v}" for k, v in report["per_object"].items()))
    fmt = lambda v, s="": "n/a" if v is None else f"{v:.4f}{s}"
    print(f"foot skating ratio      {fmt(report['skating_ratio'])}")
    print(f"contact ratio (manip.)  {fmt(report['contact_ratio'])}")
    print(f"penetration mean / max  {fmt(report['penetration_mean_m'], ' m')} / "
          f"{fmt(report['penetration_max_m'], ' m')}")
    print(f"floating object frames  {report['float_frames']}")
    for u in report["unreadable"][:20]:
        print(f"  unreadable: {u['path']}: {u['reason']}", file=sys.stderr)
    if args.json:
        from ..io_utils import atomic_write_json
        atomic_write_json(args.json, report)
        print(f"report written to {args.json}")
    return 0 if report["sequences"] else 1


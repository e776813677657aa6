"""``toho batch SPEC --out DIR [--workers N] [--ray [ADDRESS]] [--resume]``: many takes at once."""

from __future__ import annotations

import json
import sys

_EPILOG = """SPEC: a .jsonl file, one take a line: {"scene": {...}} (the scene part of a .toho.json) or
the shorthand of `toho generate` ({"task": "drink", "object": "mug", "table_height": 0.75,
"start": [0, -2, 0], "betas": [...]}), plus "variants", "seed", "frames", "fps", "formats"
(glb gltf fbx bvh npz), "root_motion" (true: glb/gltf/fbx get a floor root bone, as `toho export
--root-motion`) and an optional "id". Or a .json/.yaml grid: {"tasks": [...], "objects":
[...], "placements": [{"object_pose": [...], "start": [...], "table_height": ...}], "betas":
[[...]], "seeds": [...], "variants": 1, "frames": 90, "formats": ["glb"]}, expanded as tasks x
objects x placements x betas x seeds.

DIR/<id>/ per take: take.<fmt> (bvh/npz: one file per variant), scene.toho.json (the variants with
their plans: opens in the studio and exports with `toho export`), report.json (figures per
variant), thumb.png. DIR/summary.json, summary.csv (one row per take, failures with their error),
contact_sheet.png (the first --sheet takes). A take folder appears only when complete; --resume
skips those and finishes the rest. Same seed -> same bytes, whatever --workers or --ray."""


def add_parser(sub) -> None:
    p = sub.add_parser("batch", help="generate many takes from a scene list or a grid (all cores, or Ray)",
                       description="Generate many takes: one folder per take with its motion files, "
                       "plan and report, and a summary.", epilog=_EPILOG,
                       formatter_class=__import__("argparse").RawDescriptionHelpFormatter)
    p.add_argument("spec", help=".jsonl scene list or .json/.yaml grid")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (each loads the "
                   "pipeline once); with --ray, the number of actors")
    p.add_argument("--ray", nargs="?", const="auto", metavar="ADDRESS",
                   help="run as Ray actors: 'auto' (a running cluster), an address, or 'local' "
                   "(start Ray here with --workers CPUs); needs toho-studio[cluster]")
    p.add_argument("--resume", action="store_true", help="skip takes already complete in --out")
    p.add_argument("--weights", help="weights folder (default: the bundled assets/weights)")
    p.add_argument("--smplx-dir", help="use real SMPL-X files from this folder")
    p.add_argument("--sheet", type=int, default=16, help="takes on the contact sheet (0: none)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary (without rows) as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..batch import read_spec, run_batch
    specs = read_spec(args.spec)
    summary = run_batch(specs, args.out, workers=args.workers, ray=args.ray, resume=args.resume,
                        weights=args.weights, smplx_dir=args.smplx_dir, sheet=args.sheet,
                        progress=not args.no_progress)
    for r in summary["rows"]:
        if r["status"] != "ok":
            print(f"toho batch: take {r['id']} failed: {r['error']}", file=sys.stderr)
    head = {k: v for k, v in summary.items() if k != "rows"}
    if args.json:
        print(json.dumps(head, indent=2))
    else:
        print(f"{summary['ok']} of {summary['takes']} takes ok ({summary['failed']} failed, "
              f"{summary['resumed']} resumed) in {summary['wall_s']:.1f} s -> {args.out}")
    return 0 if summary["failed"] == 0 else 1

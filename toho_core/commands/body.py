"""``toho body info``: which body model is in use and its vital figures."""

from __future__ import annotations

import json


def add_parser(sub) -> None:
    p = sub.add_parser("body", help="body model information")
    s = p.add_subparsers(dest="body_command", metavar="SUBCOMMAND")
    info = s.add_parser("info", help="body source, vertex/joint/marker counts, height at betas 0")
    info.add_argument("--smplx-dir", help="folder with SMPLX_NEUTRAL.npz (else TOHO_SMPLX_DIR, "
                      "else the bundled default body)")
    info.add_argument("--gender", default="neutral", choices=("neutral", "male", "female"))
    info.add_argument("--trust-pickle", action="store_true",
                      help="allow loading pickled model files (only for files you trust)")
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(func=run_info)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def run_info(args) -> int:
    import torch

    from ..body import BodyModel
    body = BodyModel.load(args.smplx_dir, args.gender, args.trust_pickle)
    with torch.no_grad():
        h = float(body.height()[0])
    info = {"source": body.data.source, "name": body.name, "vertices": body.num_vertices,
            "joints": int(body.parents.shape[0]), "height_m": round(h, 4),
            "markers": int(body.marker_ids.shape[0]), "model_id": body.model_id()}
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        for k, v in info.items():
            print(f"{k:>10}: {v}")
    return 0

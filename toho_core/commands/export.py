"""``toho export MOTION.npz --format glb|gltf|fbx|bvh|npz --out FILE [--frames N] [--fps F]``.

Input types are dispatched by :func:`toho_core.export.load_takes` (today AMASS-style .npz; scene
files and ``--variant`` arrive with the pipeline). Output is written atomically.
"""

from __future__ import annotations

import json


def add_parser(sub) -> None:
    p = sub.add_parser("export", help="export a motion to glTF/GLB, FBX, BVH or AMASS-style npz",
                       description="Export a take (a motion .npz written by our tools or AMASS) "
                       "with the body as a skinned mesh and the object as its own animated node.")
    p.add_argument("input", help="motion .npz (AMASS-style; scene .toho.json files come later)")
    p.add_argument("--out", required=True, help="output file (its extension picks the format)")
    p.add_argument("--format", choices=("glb", "gltf", "fbx", "bvh", "npz"),
                   help="output format (default: from --out's extension)")
    p.add_argument("--frames", type=int, help="resample to N frames (slerp)")
    p.add_argument("--fps", type=float, help="resample to F frames per second (slerp)")
    p.add_argument("--variant", help="scene files only: which variant (NAME or 'all')")
    p.add_argument("--multiple", choices=("auto", "one", "files"), default="auto",
                   help="several takes: one file with several animations, or one file each")
    p.add_argument("--no-bake-shape", action="store_true",
                   help="export the template body (betas 0) instead of the take's shaped body")
    p.add_argument("--bvh-unit", choices=("m", "cm"), default="m", help="BVH length unit")
    p.add_argument("--gender", choices=("neutral", "male", "female"), default="neutral",
                   help="npz: gender written into the file")
    p.add_argument("--smplx-dir", help="folder with SMPLX_NEUTRAL.npz (else TOHO_SMPLX_DIR, else "
                   "the bundled default body)")
    p.add_argument("--body-npz", help="a body file saved by toho (save_body_npz) instead")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run_export)


def _body(args):
    from ..body import BodyModel, load_body_npz
    if args.body_npz:
        return BodyModel(load_body_npz(args.body_npz))
    return BodyModel.load(args.smplx_dir)


def run_export(args) -> int:
    from ..export import export_take, format_from_path, load_takes
    fmt = args.format or format_from_path(args.out)
    body = _body(args)
    takes = load_takes(args.input, body=body, variant=args.variant, n_frames=args.frames,
                       fps=args.fps)
    opts: dict = {}
    if fmt in ("glb", "gltf", "fbx", "bvh"):
        opts["bake_shape"] = not args.no_bake_shape
    if fmt == "bvh":
        opts["unit"] = args.bvh_unit
    if fmt == "npz":
        opts["gender"] = args.gender
    paths = export_take(takes, args.out, format=fmt, body=body, multiple=args.multiple, **opts)
    info = {"format": fmt, "files": [str(p) for p in paths],
            "takes": [{"name": t.name, "frames": t.n_frames, "fps": t.fps} for t in takes],
            "body": body.name}
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        for p in paths:
            print(f"wrote {p}")
    return 0

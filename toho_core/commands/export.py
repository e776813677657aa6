"""``toho export SCENE_OR_MOTION --format glb|gltf|fbx|bvh|npz --out FILE [--frames N] [--fps F]
[--variant NAME|all] [--weights DIR] [--root-motion] [--rig FILE.fbx|.glb [--rig-map MAP.json]]``.

Input types are dispatched by :func:`toho_core.export.load_takes`: a motion .npz (resampled) or a
studio scene .toho.json (its variants rebuilt from their plans and rendered). Output is written atomically.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings

_EPILOG = """scene files (.toho.json): each variant is rebuilt from its saved plan (the refined grasp
keyframes; the INR of --weights inbetweens them) on the body given (--smplx-dir/--body-npz, else
the default body) and rendered at the scene's timing curve, frame count and fps, as the studio
shows them. --variant picks which: none = the chosen variant (else the first one not discarded),
NAME = that variant (by name or id, discarded or not), all = every variant not discarded. A plan
made with another body is refused; a variant without a plan (a version-1 file) is regenerated from
its seed with a warning; if a variant does not reproduce the motion saved in the file (other
weights), a warning says so and the export goes on.

several takes (--variant all): glb/gltf/fbx write one file with one animation per variant
(--multiple files: one file each); bvh/npz always write one file per variant, named
OUT-STEM_<variant name>.EXT (names reduced to letters, digits, '_', '-', '.').

--frames/--fps: a motion .npz is resampled (slerp); a scene is rendered exactly. Both given:
N frames played at F fps. Only one: the duration is kept (--fps F: as many frames as the
duration needs at F; --frames N: N frames over the same duration)."""


def add_parser(sub) -> None:
    from . import FPS, FRAMES
    p = sub.add_parser("export", help="export a scene or a motion to glTF/GLB, FBX, BVH or AMASS-style npz",
                       description="Export takes (the variants of a studio scene .toho.json, or a "
                       "motion .npz written by our tools or AMASS) with the body as a skinned mesh "
                       "and the object as its own animated node.",
                       epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input", help="studio scene .toho.json or motion .npz (AMASS-style)")
    p.add_argument("--out", required=True, help="output file (its extension picks the format)")
    p.add_argument("--format", choices=("glb", "gltf", "fbx", "bvh", "npz"),
                   help="output format (default: from --out's extension)")
    p.add_argument("--frames", type=FRAMES, help="N frames (see below)")
    p.add_argument("--fps", type=FPS, help="F frames per second (see below)")
    p.add_argument("--variant", help="scene files only: a variant's NAME (or id), or 'all' "
                   "(default: the chosen variant)")
    p.add_argument("--weights", help="scene files only: weights folder (default: the bundled "
                   "assets/weights)")
    p.add_argument("--multiple", choices=("auto", "one", "files"), default="auto",
                   help="several takes: auto (glb/gltf/fbx one file, bvh/npz one file each), "
                   "one file with several animations, or one file each")
    p.add_argument("--no-bake-shape", action="store_true",
                   help="export the template body (betas 0) instead of the take's shaped body")
    p.add_argument("--root-motion", action="store_true",
                   help="glb/gltf/fbx: add a 'root' bone on the floor under the pelvis carrying its "
                   "horizontal travel and heading, as game engines want (default: in place, the "
                   "pelvis at the top); with --rig: key the rig's own bone above its hips")
    p.add_argument("--rig", help="glb/gltf/fbx: retarget onto the skeleton of this .fbx/.glb/.gltf/.bvh "
                   "(Mixamo, Unreal mannequin and CMU-style names are detected; the mapping is saved "
                   "beside the rig as RIG.toho-map.json for you to edit)")
    p.add_argument("--rig-map", help="with --rig: a mapping file (JSON) of our joints onto the rig's "
                   "bones, instead of the saved or detected one")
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
    from ..errors import InputError
    from ..export import export_take, format_from_path, load_takes
    from ..export.common import check_output_path
    fmt = args.format or format_from_path(args.out)
    if args.root_motion and fmt not in ("glb", "gltf", "fbx"):
        raise InputError(f"--root-motion adds a root bone to a skinned glb, gltf or fbx file; a .{fmt} "
                         "keeps the SMPL-X root (the pelvis)")
    if (args.rig or args.rig_map) and fmt not in ("glb", "gltf", "fbx"):
        raise InputError(f"--rig retargets a skeleton in a glb, gltf or fbx file; a .{fmt} keeps "
                         "our 55-joint skeleton")
    if args.rig_map and not args.rig:
        raise InputError("--rig-map needs --rig FILE (the rig the mapping is for)")
    check_output_path(args.out)  # before a scene's (slow) regeneration
    rig = None
    if args.rig:   # read and check the rig first: a bad rig or mapping fails before any work
        from ..export.retarget import load_rig
        rig = load_rig(args.rig, args.rig_map, save=True)
    body = _body(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)  # each one, as a line below
        takes = load_takes(args.input, body=body, variant=args.variant, n_frames=args.frames,
                           fps=args.fps, weights=args.weights)
    for w in caught:
        print(f"toho: warning: {w.message}", file=sys.stderr)
    opts: dict = {}
    if fmt in ("glb", "gltf", "fbx", "bvh"):
        opts["bake_shape"] = not args.no_bake_shape
    if args.root_motion:
        opts["root_motion"] = True
    if rig is not None:
        opts["rig"] = rig
    if fmt == "bvh":
        opts["unit"] = args.bvh_unit
    if fmt == "npz":
        opts["gender"] = args.gender
    paths = export_take(takes, args.out, format=fmt, body=body, multiple=args.multiple, **opts)
    info = {"format": fmt, "files": [str(p) for p in paths],
            "takes": [{"name": t.name, "frames": t.n_frames, "fps": t.fps} for t in takes],
            "body": body.name, "warnings": [str(w.message) for w in caught]}
    if rig is not None:
        info["rig"] = rig.describe()
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        for p in paths:
            print(f"wrote {p}")
        if rig is not None:
            d = info["rig"]
            print(f"rig: {d['bones']} bones, {d['preset_title']} ({d['mapping_source']}), "
                  f"{d['mapped_joints']} joints mapped; mapping: {d['mapping']}")
    return 0

"""``toho chain SPEC.json --out FILE``: takes chained end to start, exported as one animation (#18).

The spec format is chain.py's (a scene and an ordered list of takes: task, put_down, walk). The
joined take is written with the ordinary exporters (glb/gltf/fbx/bvh/npz from the extension);
``--report`` writes the join figures (position steps at each join, the pop measure).
"""

from __future__ import annotations

import sys


def add_parser(sub) -> None:
    p = sub.add_parser("chain", help="chain takes (each starts where the previous ended) into one "
                       "continuous animation",
                       description="Generate the takes of a chain spec in order, each from the last "
                       "frame of the previous one, and write them as one animation. Take kinds: task "
                       "(a TOHO interaction), put_down (carry the held object to a spot), walk (to a "
                       "floor target, ending in a library pose). See README 'Start poses and chained "
                       "takes'.")
    p.add_argument("spec", help="chain spec .json ({\"toho_chain\": 1, \"scene\": {...}, \"takes\": [...]})")
    p.add_argument("--out", required=True, help="output file: .glb, .gltf, .fbx, .bvh or .npz")
    p.add_argument("--weights", help="weights folder (default: the bundled assets/weights)")
    p.add_argument("--smplx-dir", help="use real SMPL-X files from this folder")
    p.add_argument("--report", help="write a JSON report: each take's frames, the joins, the pop measure")
    p.add_argument("--no-plant-feet", dest="plant_feet", action="store_false", default=None,
                   help="the network's own legs in every take (overrides the spec's plant_feet)")
    from . import module_runner
    p.set_defaults(func=module_runner("toho_core.commands.chain"))


def run(args) -> int:
    from ..chain import ChainSpec, join_report, run_chain
    from ..export import export_take, format_from_path
    from ..export.common import check_output_path
    from ..io_utils import read_json
    from ..pipeline import Pipeline
    format_from_path(args.out)
    check_output_path(args.out)
    spec = ChainSpec.from_dict(read_json(args.spec), args.spec)
    if args.plant_feet is not None:
        spec.plant_feet = bool(args.plant_feet)
    pipe = Pipeline.load(args.weights, args.smplx_dir)
    res = run_chain(pipe, spec, lambda f, s: print(f"toho: chain: {s}", file=sys.stderr, flush=True)
                    if f < 1 else None)
    written = export_take(res.joined, args.out, body=pipe.body)
    rep = join_report(res, pipe.body)
    for t in res.takes:
        print(f"{t.name}: {t.n_frames} frames ({t.duration:.2f} s)")
    for j in rep["joins"]:
        print(f"join at frame {j['frame']}: largest joint step {100 * j['max_joint_step_m']:.1f} cm, "
              f"object step {100 * j['object_step_m']:.1f} cm, pops near it: {len(j['pops_near'])}")
    print(f"pops over the whole chain: {rep['pops']}{'' if rep['pass'] else ' (see --report)'}")
    print("wrote " + ", ".join(str(p) for p in written))
    if args.report:
        from ..io_utils import atomic_write_json
        atomic_write_json(args.report, {**rep, "takes": [{"name": t.name, "frames": t.n_frames}
                                                        for t in res.takes], "info": res.info,
                                        "files": [str(p) for p in written]})
    return 0

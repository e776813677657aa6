"""``toho generate``: scene in, motion file + JSON report out (the same pipeline the studio runs)."""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

from ..errors import InputError

DEFAULT_START = (0.0, -2.0, 0.0)


def add_parser(sub) -> None:
    from .. import limits
    from . import BETA, COORD, FPS, FRAMES, SEED, count_arg, number_arg
    p = sub.add_parser("generate", help="generate a human-object interaction and write it to a file")
    p.add_argument("--task", required=True, help="lift, pass, offhand, drink, pour or inspect")
    p.add_argument("--object", default="mug", help="library object name (toho objects) or a mesh "
                   "file (OBJ, PLY, STL, OFF, GLB, glTF)")
    p.add_argument("--units", choices=tuple(limits.UNITS), default="m",
                   help="length unit of a mesh file (default m: a mesh is never rescaled unless "
                   "you say so; a size no unit makes hand-sized is refused with the unit that fits)")
    p.add_argument("--object-seed", type=SEED, default=0, help="size variation of a library object")
    p.add_argument("--object-pose", type=COORD, nargs=6, metavar=("X", "Y", "Z", "RX", "RY", "RZ"),
                   help="initial object pose: world position (m) and axis-angle (rad); default: "
                   "standing on the table centre")
    p.add_argument("--final-pose", type=COORD, nargs=6, metavar=("X", "Y", "Z", "RX", "RY", "RZ"),
                   help="pin the final object pose instead of sampling it (within "
                   f"{limits.FINAL_REACH_M:g} m of the initial position, "
                   f"{limits.OBJECT_HEIGHT_RANGE_M[0]:g}-{limits.OBJECT_HEIGHT_RANGE_M[1]:g} m high)")
    p.add_argument("--table-height", type=number_arg(0.0, limits.MAX_TABLE_HEIGHT_M, "m"),
                   default=0.75, help="table top height (m); 0: no table, the object is on the floor")
    p.add_argument("--start", type=COORD, nargs=3, metavar=("X", "Z", "HEADING"),
                   default=None, help="start position on the floor and heading (rad); default 0 -2 0, "
                   "or where a --start-pose file's frame stands")
    p.add_argument("--start-pose", metavar="NAME|FILE[:FRAME]",
                   help="the pose the approach starts from: a library pose (stand, relaxed, "
                   "weight-left, weight-right, hands-on-hips, arms-crossed) placed at --start, or a "
                   "frame of a take .npz, an AMASS-style .npz or a .bvh (default: the last frame; "
                   "negative counts from the end), standing where that frame stands unless --start "
                   "is given")
    p.add_argument("--pace", type=number_arg(*limits.PACE_RANGE), default=1.0,
                   help=f"walking speed x the walker's own ({limits.PACE_RANGE[0]:g}-{limits.PACE_RANGE[1]:g}): "
                        "a faster pace takes longer and quicker steps; a timing curve only plays the same "
                        "steps faster or slower")
    p.add_argument("--betas", type=BETA, nargs="+", help="up to 10 shape coefficients "
                   f"(each within +-{limits.BETA_ABS_MAX:g})")
    p.add_argument("--variants", type=count_arg(1, limits.MAX_VARIANTS), default=1)
    p.add_argument("--grasp-temperature", type=number_arg(*limits.TEMPERATURE_RANGE), default=None,
                   metavar="T", help="the goal net's latent scale: how much the variants' grasps differ "
                   f"(default {limits.GRASP_TEMPERATURE:g}; 0: every variant takes the mean grasp; 1: the "
                   "training prior); samples the refinement cannot bring into contact are redrawn")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--frames", type=FRAMES, help="frames per variant (default: duration x fps; "
                   f"at most {limits.MAX_FRAMES})")
    p.add_argument("--fps", type=FPS, default=30.0,
                   help=f"frames per second ({limits.FPS_RANGE[0]:g}-{limits.FPS_RANGE[1]:g})")
    p.add_argument("--timing", default="uniform", help="timing preset (uniform, 2x, ease-in-out, "
                   "fast-to-slow, slow-to-fast) or a timing-curve JSON file")
    p.add_argument("--smplx-dir", help="use real SMPL-X files from this folder")
    p.add_argument("--weights", help="weights folder (default: the bundled assets/weights)")
    p.add_argument("--out", required=True, help="output file: .glb, .gltf, .fbx (one file, an "
                   "animation per variant), .bvh or .npz (one file per variant: STEM_variant_N.EXT)")
    p.add_argument("--report", help="write a JSON report with per-variant figures")
    p.add_argument("--no-plant-feet", dest="plant_feet", action="store_false",
                   help="the network's own legs: no foot planting (feet may slide; the report's skating "
                        "and quality figures then measure the network alone)")
    p.add_argument("--no-clear-table", dest="clear_table", action="store_false",
                   help="the network's own arms: hands not lifted over the table top where they would go "
                        "into it (motion/clearance.py)")
    p.add_argument("--no-hold-grip", dest="hold_grip", action="store_false",
                   help="the network's own fingers while the object is held: they bend between the "
                        "keyframes and the object slides in the hand (motion/grip.py)")
    p.set_defaults(func=run)


def load_timing(spec: str):
    from ..io_utils import read_json
    from ..motion.timing import TimingCurve
    path = Path(spec)
    if path.suffix == ".json" or path.exists():
        if not path.is_file():
            raise InputError(f"timing file '{spec}' not found")
        d = read_json(path)
        try:
            return TimingCurve.from_dict(d)
        except InputError as e:
            raise InputError(f"{spec}: {e}") from e
        except (ValueError, KeyError, TypeError) as e:
            raise InputError(f"{spec}: not a timing curve ({e})") from e
    return TimingCurve.preset(spec)


def _mesh_progress():
    """Progress of a slow mesh load (reading, decimating a big mesh) as stderr lines, each once."""
    seen: set[str] = set()

    def report(_fraction: float, stage: str) -> None:
        if stage not in seen:
            seen.add(stage)
            print(f"toho: mesh: {stage}", file=sys.stderr, flush=True)
    return report


def scene_from_args(args):
    from ..shorthand import scene_from_shorthand
    scene = scene_from_shorthand(args.task, args.object, args.object_seed, args.object_pose, args.final_pose,
                                 args.table_height, args.start or DEFAULT_START, args.betas,
                                 getattr(args, "units", "m"), progress=_mesh_progress())
    scene.human.pace = float(getattr(args, "pace", 1.0))
    if getattr(args, "start_pose", None):
        from ..start_pose import parse_start_arg
        scene.human.start_pose = parse_start_arg(args.start_pose)
    return scene


def place_at_start_pose(scene, body, start_given: bool) -> None:
    """A file's frame stands where it stands: ``human.position``/``heading`` from its root,
    unless the user gave ``--start`` (library poses are placed at the start position)."""
    sp = scene.human.start_pose
    if sp is None or "library" in sp or start_given:
        return
    import torch

    from ..start_pose import pose_root, source_pose
    betas = torch.tensor(scene.human.betas, dtype=torch.float32)
    scene.human.position, scene.human.heading = pose_root(source_pose(sp, body, betas), body, betas)


def headline_text(h: dict) -> str:
    """One line of the quality suite's headline; a failing measure is marked FAIL."""
    def mark(key: str, text: str) -> str:
        return f"{text}{'' if h[key]['pass'] else ' FAIL'}"
    tp, sl, an = h["table_penetration"], h["slip"], h["anatomy"]
    return ", ".join([
        mark("table_penetration", f"body {100 * tp['past_edge_m']:.0f} cm into the table"),
        mark("pops", f"pops {h['pops']['count']}"),
        mark("slip", f"slip {sl['mm']:.1f} mm / {sl['deg']:.1f} deg"),
        mark("task", f"task {h['task']['task']} {'done' if h['task']['pass'] else 'not done'}"),
        mark("anatomy", f"anatomy {an['violations']} violations")]) + (
        "" if h["pass"] else "  <- this take has visible defects")


def run(args) -> int:
    from .. import limits
    from ..export import export_take, format_from_path
    from ..export.common import check_output_path
    from ..pipeline import Pipeline
    format_from_path(args.out)  # a bad --out fails now, not after the generation
    check_output_path(args.out)
    # arguments are range-checked by their argparse types; these hold for API callers too
    limits.check_int(args.variants, "--variants", 1, limits.MAX_VARIANTS)
    limits.check_int(args.seed, "--seed", 0, limits.SEED_RANGE[1] - (args.variants - 1))
    if args.frames is not None:
        limits.check_frames(args.frames, "--frames")
    limits.check_fps(args.fps, "--fps")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)  # mesh notes (winding fixed, decimated, ...)
        scene = scene_from_args(args)
        timing = load_timing(args.timing)
        t = time.perf_counter()
        pipe = Pipeline.load(args.weights, args.smplx_dir)
        load_s = time.perf_counter() - t
        place_at_start_pose(scene, pipe.body, args.start is not None)
        inters = pipe.generate(scene, args.variants, args.seed, temperature=args.grasp_temperature)
    for msg in dict.fromkeys(str(w.message) for w in caught):  # each note once
        print(f"toho: note: {msg}", file=sys.stderr)
    takes, report = [], {"task": scene.task, "object": args.object, "seed": args.seed,
                         "plant_feet": args.plant_feet, "clear_table": args.clear_table,
                         "hold_grip": args.hold_grip,
                         "load_s": round(load_s, 3), "variants": []}
    for inter in inters:
        t = time.perf_counter()
        take = inter.render(args.frames, timing, args.fps, plant_feet=args.plant_feet,
                            clear_table=args.clear_table, hold_grip=args.hold_grip)
        render_s = time.perf_counter() - t
        m = inter.metrics(take)
        takes.append(take)
        report["variants"].append({
            "name": inter.name, "seed": inter.seed, **{k: round(v, 5) if isinstance(v, float) else v
                                                       for k, v in m.items()},
            "final_object_pose": [round(x, 5) for x in inter.final_obj_pose],
            "final_object_offset": inter.final_object_offset(),
            "stage_s": {**{k: round(v, 4) for k, v in inter.stage_s.items()},
                        "render_s": round(render_s, 4)}})
    written = export_take(takes, args.out, body=pipe.body)
    report["files"] = [str(p) for p in written]
    from ..quality import QualityConfig, evaluate_scene
    qs = evaluate_scene(takes, pipe.body, scene, inters[0].obj_sdf, QualityConfig(per_frame=False))
    report["diversity"] = qs["diversity"]
    for v, q in zip(report["variants"], qs["takes"]):
        v["quality"] = {k: x for k, x in q.items() if k != "seconds"}
        v["stage_s"]["quality_s"] = q["seconds"]
        print(f"{v['name']}: contact {v['contact_ratio']:.2f}, penetration mean "
              f"{1000 * v['penetration_mean_m']:.1f} mm / max {1000 * v['penetration_max_m']:.1f} mm, "
              f"skating {v['skating_ratio']:.3f}")
        print("  quality: " + headline_text(q["headline"]))
    print("wrote " + ", ".join(report["files"]))
    if args.report:
        from ..io_utils import atomic_write_json
        atomic_write_json(args.report, report)
    return 0

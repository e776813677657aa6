"""``toho eval sampler|goalnet|inbetween|all|generate|quality``: paper-style tables and the quality grid."""

from __future__ import annotations

from . import module_runner

EVALS = {
    "sampler": "best-of-k distance, APD, plausibility, with/without betas ablation",
    "goalnet": "contact ratio, penetration, foot height of grasps before/after refinement",
    "inbetween": "Table 2: SLERP vs CNN vs TOHO-INR (ADE, skate, PSKL-J) at 1x and 4x",
    "all": "every table (inbetweening, whole interaction, object-motion ablation)",
    "generate": "the pipeline on unseen object classes x the six tasks (contact, penetration, "
                "skating, APD), as `toho generate` runs it",
    "quality": "the quality suite (table, anatomy, pops, gait, hand, task, diversity) on a grid of "
               "scenes x the six tasks; --data CORPUS adds PSKL-J against a corpus",
}


def add_parser(sub) -> None:
    from . import SEED, count_arg
    p = sub.add_parser("eval", help="evaluate trained networks")
    s = p.add_subparsers(dest="what", metavar="WHAT")
    for name, help_ in EVALS.items():
        q = s.add_parser(name, help=help_)
        q.add_argument("--data", help="corpus folder (default for 'all': synthesize a held-out one)")
        q.add_argument("--weights", default=None, help="weights folder (default: assets/weights)")
        q.add_argument("--json", help="write the figures to this JSON file")
        q.add_argument("--split", default="object", choices=("object", "subject", "none"))
        q.add_argument("--smplx-dir")
        q.add_argument("--seed", type=SEED, default=0)
        q.add_argument("--limit", type=count_arg(1, 10 ** 9), help="evaluate at most this many items")
        if name == "quality":
            q.add_argument("--no-plant-feet", dest="plant_feet", action="store_false",
                           help="measure the network's own legs (no foot planting)")
            q.add_argument("--no-clear-table", dest="clear_table", action="store_false",
                           help="measure the network's own arms (hands not lifted over the table top)")
            q.add_argument("--no-hold-grip", dest="hold_grip", action="store_false",
                           help="measure the network's own fingers while the object is held (motion/grip.py)")
            q.add_argument("--paper-grasps", dest="carry_grasp", action="store_false",
                           help="the paper's two independent grasp keyframes (the final one does not "
                                "carry the first: Pipeline._carried_final)")
            q.add_argument("--no-task-targets", dest="task_targets", action="store_false",
                           help="leave the held object where the sampler put it (not brought to the "
                                "mouth, the eyes, out in front: optim/task_target.py)")
            q.add_argument("--place-hand", dest="place_hand", action="store_true",
                           help="experimental: the arm first puts the hand where the goal net's offsets "
                                "put it on the object (docs/goalnet_height.md; not the default)")
            q.add_argument("--no-way-in", dest="way_in", action="store_false",
                           help="let the hand pass through the object on its way into the grasp "
                                "(motion/way_in.py keeps it out)")
        q.set_defaults(func=module_runner(f"toho_core.evaluation.{name if name != 'all' else 'eval_all'}"))
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])

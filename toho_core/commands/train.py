"""``toho train sampler|goalnet|inbetween|all``: train the networks on a corpus folder.

Each subcommand runs ``toho_core.train.<name>.run(args)``; multi-process training works the same
command under ``torchrun --nproc_per_node N -m toho_core.cli train ...``.
"""

from __future__ import annotations

from . import module_runner

NETWORKS = {
    "sampler": "the object-parameters sampler (cVAE, stage 1)",
    "goalnet": "the GOAL-style grasp keyframe net (stage 2)",
    "inbetween": "the INR motion inbetweener and its CNN baseline (stage 3)",
    "all": "synthesize the corpus, train all three networks, evaluate, write a model card",
}


def add_parser(sub) -> None:
    from . import SEED, WORKERS, count_arg
    p = sub.add_parser("train", help="train the networks")
    s = p.add_subparsers(dest="network", metavar="NETWORK")
    for name, help_ in NETWORKS.items():
        q = s.add_parser(name, help=help_)
        if name != "all":
            q.add_argument("--data", required=True, help="corpus folder (GRAB layout: ours or GRAB)")
        else:
            q.add_argument("--data", help="use this corpus instead of synthesizing one")
        q.add_argument("--out", required=True, help="output folder for weights and logs")
        q.add_argument("--steps", type=count_arg(1, 10 ** 9), help="optimizer steps (default: the config's)")
        q.add_argument("--batch-size", type=count_arg(1, 2 ** 16))
        q.add_argument("--seed", type=SEED, default=0)
        q.add_argument("--config", help="JSON file overriding model/training config fields")
        q.add_argument("--tiny", action="store_true", help="tiny config (for tests and smoke runs)")
        q.add_argument("--no-resume", action="store_true", help="start over even if a checkpoint exists")
        q.add_argument("--smplx-dir", help="train with real SMPL-X (default: the bundled body)")
        q.add_argument("--split", default="object", choices=("object", "subject", "none"),
                       help="held-out split to keep out of training")
        q.add_argument("--quiet", action="store_true", help="no progress bar")
        if name == "all":
            q.add_argument("--n", type=count_arg(1, 10 ** 7), default=None, help="corpus size to synthesize")
            q.add_argument("--workers", type=WORKERS, default=2)
        q.set_defaults(func=module_runner(f"toho_core.train.{name if name != 'all' else 'train_all'}"))
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])

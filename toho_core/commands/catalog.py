"""``toho tasks`` and ``toho objects``: what can be generated, with what."""

from __future__ import annotations

import json


def add_parser(sub) -> None:
    t = sub.add_parser("tasks", help="list the tasks the networks know")
    t.add_argument("--json", action="store_true")
    t.set_defaults(func=run_tasks)
    o = sub.add_parser("objects", help="list the bundled procedural object library")
    o.add_argument("--json", action="store_true")
    o.set_defaults(func=run_objects)


def run_tasks(args) -> int:
    from ..tasks import TASK_DESCRIPTIONS, TASKS
    if args.json:
        print(json.dumps({t: TASK_DESCRIPTIONS[t] for t in TASKS}, indent=2))
    else:
        for t in TASKS:
            print(f"{t:>8}  {TASK_DESCRIPTIONS[t]}")
    return 0


def run_objects(args) -> int:
    from ..data.library import describe_objects
    rows = describe_objects()
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        for r in rows:
            print(f"{r['name']:>12}  {r.get('description', '')}")
        print("\nAny mesh file trimesh reads (OBJ, PLY, STL, GLB) can be given by path instead.")
    return 0

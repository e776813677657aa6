"""``toho eval quality``: the quality suite (toho_core.quality) on a fixed grid of scenes.

The grid (deterministic): the six tasks x the objects that can do them - mug and wineglass (held out
of every training split), bottle, and the hammer for the tasks a solid object does - each in three of
the six :data:`LAYOUTS` (rotating through them, so every layout serves every task): the object 10-35
cm in from the table's near edge, the start 1-4 m away at several approach angles and headings,
tables of 0.60-1.00 m and no table (the object on the floor). Every scene is generated with
``Pipeline.load()`` (the bundled weights unless ``--weights``) with k variants and rendered at its
default frame count, 30 fps; every take gets ``evaluate_take`` and every scene ``evaluate_scene``.
With ``--data CORPUS`` the generated approaches are also compared with the corpus by PSKL-J
(LEMO's, on accelerations; and the earlier position variant), over 64-frame windows.

The JSON: ``takes`` (one row per take: id, scene, seed, variant, and every measure), ``scenes``
(diversity), ``summary`` (per task x measure pass rates and medians, the worst take per measure,
Table 3 statistics, the issue's defects with their counts) and the timings.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from ..body.skeleton import NUM_BODY_JOINTS
from ..tasks import TASKS

K_VARIANTS = 3
SOLID_OBJECT = "hammer"
OBJECTS = ("mug", "wineglass", "bottle")
TABLE_SIZE = (0.8, 0.6)


@dataclass(frozen=True)
class Layout:
    name: str
    table_h: float | None      # None: no table, the object on the floor
    edge_m: float              # object centre this far in from the table's near edge
    start_m: float             # start this far from the object (horizontal)
    approach_deg: float        # start direction about +Y from straight in front of the near edge
    heading_deg: float         # start facing, relative to facing the object


LAYOUTS = (
    Layout("0.75 m table, 30 cm in, 2 m, facing it", 0.75, 0.30, 2.0, 0.0, 0.0),
    Layout("0.60 m table, 10 cm in, 1 m, turned 90 deg", 0.60, 0.10, 1.0, 0.0, 90.0),
    Layout("1.00 m table, 35 cm in, 4 m, back to it", 1.00, 0.35, 4.0, 0.0, 180.0),
    Layout("no table, on the floor, 3 m, turned -45 deg", None, 0.0, 3.0, 30.0, -45.0),
    Layout("0.90 m table, 20 cm in, 1.5 m from 60 deg, turned -90", 0.90, 0.20, 1.5, 60.0, -90.0),
    Layout("0.68 m table, 25 cm in, 3 m from -45 deg, turned 45", 0.68, 0.25, 3.0, -45.0, 45.0),
)


def grid() -> list[tuple[str, str, Layout]]:
    """(task, object, layout) of every scene, in a fixed order."""
    pairs = [(t, o) for t in TASKS for o in OBJECTS]
    pairs += [(t, SOLID_OBJECT) for t in TASKS if t not in ("drink", "pour")]
    return [(t, o, LAYOUTS[(p + 2 * i) % len(LAYOUTS)]) for p, (t, o) in enumerate(pairs) for i in range(3)]


def make_scene(task: str, obj: str, lay: Layout):
    """The Scene of one grid cell: table centred at the origin, near edge at z = -depth/2."""
    from ..data.library import resolve_object, rest_height
    from ..scene import Scene
    s = Scene(task=task)
    s.object.source = obj
    h = rest_height(resolve_object(obj, 0)[1])
    if lay.table_h is None:
        s.table.enabled = False
        pos = (0.0, h, 0.0)
    else:
        s.table.height, s.table.size, s.table.centre = lay.table_h, TABLE_SIZE, (0.0, 0.0)
        pos = (0.0, lay.table_h + h, -TABLE_SIZE[1] / 2 + lay.edge_m)
    s.object.position = pos
    a = math.radians(lay.approach_deg)
    sx, sz = pos[0] + lay.start_m * math.sin(a), pos[2] - lay.start_m * math.cos(a)
    s.human.position = (sx, sz)
    s.human.heading = math.atan2(pos[0] - sx, pos[2] - sz) + math.radians(lay.heading_deg)
    return s


# ------------------------------------------------------------------------------------------ summary
MEASURES = {  # key -> (path into a take's result, higher is worse, label, frame path)
    "table": (("scene_contact", "body_table_top", "past_edge_max_m"), True, "body past the table edge (m)",
              ("scene_contact", "body_table_top", "past_edge_frame")),
    "table_depth": (("scene_contact", "body_table", "max_m"), True, "deepest body point in the table (m)",
                    ("scene_contact", "body_table", "frame")),
    "floor": (("scene_contact", "body_floor", "max_m"), True, "deepest body point below the floor (m)",
              ("scene_contact", "body_floor", "frame")),
    "pops": (("smoothness", "acc_max_ms2"), True, "peak joint acceleration (m/s^2)",
             ("smoothness", "acc_max_frame")),
    "anatomy": (("anatomy", "worst_excess_deg"), True, "worst range-of-motion excess (deg)", None),
    "lunge": (("gait", "initiation", "pelvis_speed_max_ms"), True, "pelvis speed in the first 0.5 s (m/s)",
              ("gait", "initiation", "frame")),
    "swing_foot": (("gait", "swing_foot_peak_ms"), True, "swing-foot peak speed (m/s)",
                   ("gait", "swing_foot_peak_frame")),
    "stance": (("gait", "stance_width_max_m"), True, "feet apart sideways while walking (m)",
               ("gait", "stance_width_frame")),
    "facing": (("gait", "facing", "max_deg"), True, "pelvis facing vs walking direction (deg)",
               ("gait", "facing", "frame")),
    "arm": (("gait", "arms", "elevation_max_deg"), True, "arm elevation while walking (deg)",
            ("gait", "arms", "frame")),
    "crouch": (("gait", "grasp_posture", "knee_flexion_deg"), True, "knee flexion at the grasp (deg)", None),
    "slip": (("hand_object", "slip", "max_mm"), True, "object slip in the hand (mm)",
             ("hand_object", "slip", "frame")),
    "opposition": (("hand_object", "thumb_gap_at_grasp_mm"), True, "thumb off the surface at the grasp (mm)",
                   None),
    "penetration": (("hand_object", "penetration_max_m"), True, "hand in the object (m)",
                    ("hand_object", "penetration_frame")),
    "way_in": (("hand_object", "way_in", "depth_max_m"), True, "hand in the object before the grasp (m)",
               ("hand_object", "way_in", "frame")),
}


def _get(d, path):
    for p in path:
        if not isinstance(d, dict) or p not in d:
            return None
        d = d[p]
    return d


def _pass_flags(r: dict) -> dict[str, bool]:
    """Every pass/fail of one take: the headline five, the gait/hand flags, floor and object."""
    out = {f"headline.{k}": v["pass"] for k, v in r["headline"].items() if k != "pass"}
    sc = r["scene_contact"]
    out["floor"] = sc["body_floor"]["pass"]
    out["object_in_table"] = sc.get("object_table", {"pass": True})["pass"]
    for flag in ("lunge at the start", "snap steps", "fast swing foot", "wide steps", "wide stance",
                 "long steps", "facing away from the walk", "arm out while walking",
                 "fast wrist while walking", "crouch at the grasp"):
        out[f"gait.{flag}"] = flag not in r["gait"]["flags"]
    for flag in ("object slides in the hand", "no thumb opposition", "object moves untouched", "hand in the face",
                 "hand through the object on the way in"):
        out[f"hand.{flag}"] = flag not in r["hand_object"].get("flags", [])
    return out


def summarize(rows: list[dict], scenes: list[dict]) -> dict:
    """Per task x measure pass rates and medians, the worst take per measure, Table 3, defects."""
    from ..quality.paper import table3
    by_task: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        by_task[r["task"]].append(r)
    per_task = {}
    for task, rs in list(by_task.items()) + [("all", rows)]:
        flags = [_pass_flags(r["result"]) for r in rs]
        per_task[task] = {
            "takes": len(rs),
            "pass_rate": {k: round(float(np.mean([f[k] for f in flags])), 3) for k in flags[0]},
            "median": {m: _median([_get(r["result"], spec[0]) for r in rs]) for m, spec in MEASURES.items()}}
    worst = {}
    held = {"slip", "opposition", "penetration"}    # of takes where a hand holds the object
    for m, (path, _, label, fpath) in MEASURES.items():
        vals = [(_get(r["result"], path), r) for r in rows if _get(r["result"], path) is not None
                and (m not in held or (r["result"]["hand_object"].get("contact_ratio") or 0) >= 0.5)]
        if not vals:
            continue
        v, r = max(vals, key=lambda x: x[0])
        frame = _get(r["result"], fpath) if fpath else None
        if m == "anatomy" and r["result"]["anatomy"]["worst_joint"]:
            frame = r["result"]["anatomy"]["worst"][r["result"]["anatomy"]["worst_joint"]]["frame"]
        if m == "opposition" or m == "crouch":
            frame = r["result"]["take"]["grasp_frame"]
        worst[m] = {"id": r["id"], "value": v, "frame": frame, "label": f"{label}: {v:.3g}"}
    drinks = [r for r in rows if r["task"] == "drink" and _get(r["result"], ("task", "rim_mouth_min_m"))]
    if drinks:   # the drink that stays furthest from the mouth, at its closest
        r = max(drinks, key=lambda r: r["result"]["task"]["rim_mouth_min_m"])
        d = r["result"]["task"]["rim_mouth_min_m"]
        worst["task"] = {"id": r["id"], "value": d, "frame": r["result"]["task"]["frame"],
                         "label": f"drink: the rim never within {d:.2f} m of the mouth"}
    untouched = [r for r in rows if "object moves untouched" in r["result"]["hand_object"].get("flags", [])]
    if untouched:
        r = max(untouched, key=lambda r: r["result"]["hand_object"]["object_moved_m"])
        worst["untouched"] = {"id": r["id"], "value": r["result"]["hand_object"]["object_moved_m"],
                              "frame": r["result"]["take"]["frames"] - 1,
                              "label": "the object moves with no hand on it"}
    div = [s["diversity"] for s in scenes]
    return {"per_task": per_task, "worst": worst, "table3": table3([r["result"] for r in rows]),
            "diversity": {"scenes": len(div),
                          "identical_approach": int(sum("identical approach" in d["flags"] for d in div)),
                          "identical_grasp": int(sum("identical grasp" in d["flags"] for d in div)),
                          "apd_whole_m": _median([d.get("apd_whole_m") for d in div]),
                          "apd_approach_m": _median([d.get("apd_approach_m") for d in div]),
                          "apd_grasp_m": _median([d.get("apd_grasp_m") for d in div])},
            "tasks": {t: {"pass": int(sum(r["result"]["task"]["pass"] for r in rs)), "takes": len(rs)}
                      for t, rs in by_task.items()}}


def _median(v):
    v = [x for x in v if x is not None]
    return round(float(np.median(v)), 4) if v else None


# ------------------------------------------------------------------------------------------ PSKL-J
def pskl_vs_corpus(folder: str, body, approach_joints: list[np.ndarray], window: int = 64,
                   stride: int = 16) -> dict:
    """PSKL-J of the generated approaches against a corpus, over ``window``-frame windows."""
    import torch

    from ..data.grab import grab_files, load_grab_sequence
    from ..quality.paper import pskl_j_acc, pskl_j_positions

    def windows(j: np.ndarray) -> list[np.ndarray]:
        return [j[s:s + window] for s in range(0, len(j) - window + 1, stride)]

    gt = []
    for f in grab_files(folder):
        seq = load_grab_sequence(f, body, with_mesh=False)
        b = torch.as_tensor(seq.betas)[None].expand(seq.n_frames, -1)
        with torch.no_grad():
            j = body.joints(b, torch.as_tensor(seq.pose), torch.as_tensor(seq.transl)).double().numpy()
        gt += windows(j[:seq.grasp_frame, :NUM_BODY_JOINTS])
    gen = [w for j in approach_joints for w in windows(j[:, :NUM_BODY_JOINTS])]
    if not gt or not gen:
        return {"windows": [len(gen), len(gt)], "note": "too few 64-frame windows"}
    # the earlier variant on positions depends on where the windows are: centre each on its start
    g0 = np.stack(gen) - np.stack(gen)[:, :1, :1]
    t0 = np.stack(gt) - np.stack(gt)[:, :1, :1]
    a = pskl_j_acc(np.stack(gen), np.stack(gt))
    p = pskl_j_positions(g0, t0)
    return {"windows_generated": len(gen), "windows_corpus": len(gt), "joints": 22,
            "pskl_j_acc": {"gen||gt": round(a[0], 4), "gt||gen": round(a[1], 4)},
            "pskl_j_positions (earlier variant)": {"gen||gt": round(p[0], 6), "gt||gen": round(p[1], 6)}}


# ------------------------------------------------------------------------------------------ run
def evaluate_grid(weights=None, smplx_dir=None, seed: int = 0, limit: int | None = None,
                  k: int = K_VARIANTS, data: str | None = None, per_frame: bool = False,
                  progress: bool = True, plant_feet: bool = True, clear_table: bool = True,
                  hold_grip: bool = True, carry_grasp: bool = True, task_targets: bool = True,
                  place_hand: bool = False, way_in: bool = True) -> dict:
    import torch

    from ..pipeline import Pipeline
    from ..quality import QualityConfig, evaluate_scene
    t_all = time.perf_counter()
    pipe = Pipeline.load(weights, smplx_dir)
    pipe.carry_grasp = carry_grasp
    pipe.task_targets = task_targets
    pipe.place_hand = place_hand
    pipe.way_in = way_in
    cfg = QualityConfig(per_frame=per_frame)
    cells = grid()[:limit] if limit else grid()
    rows, scenes, approach_joints = [], [], []
    gen_s = eval_s = 0.0
    for n, (task, obj, lay) in enumerate(cells):
        scene = make_scene(task, obj, lay)
        t = time.perf_counter()
        inters = pipe.generate(scene, k, seed=seed + n)
        takes = [i.render(with_contact=False, plant_feet=plant_feet, clear_table=clear_table, hold_grip=hold_grip)
                 for i in inters]
        gen_s += time.perf_counter() - t
        t = time.perf_counter()
        res = evaluate_scene(takes, pipe.body, scene, inters[0].obj_sdf, cfg)
        eval_s += time.perf_counter() - t
        sid = f"s{n:03d}"
        scenes.append({"id": sid, "task": task, "object": obj, "layout": lay.name,
                       "diversity": res["diversity"]})
        for v, (take, r) in enumerate(zip(takes, res["takes"])):
            rows.append({"id": f"{sid}v{v}", "scene_id": sid, "task": task, "object": obj,
                         "layout": lay.name, "seed": seed + n, "k": k, "variant": v,
                         "scene": scene.to_dict(), "result": r})
            b = take.betas.reshape(1, -1).expand(take.n_frames, -1)
            with torch.no_grad():
                j = pipe.body.joints(b, take.pose, take.transl).double().numpy()
            approach_joints.append(j[:take.meta["grasp_frame"]])
        if progress:
            h = [r["headline"]["pass"] for r in res["takes"]]
            print(f"[{n + 1}/{len(cells)}] {task:8s} {obj:10s} {lay.name}: headline pass {sum(h)}/{len(h)}",
                  flush=True)
    out = {"date": time.strftime("%Y-%m-%d %H:%M"), "weights": str(pipe.weights_dir), "body": pipe.body.name,
           "k": k, "seed": seed, "plant_feet": plant_feet, "clear_table": clear_table, "hold_grip": hold_grip,
           "carry_grasp": carry_grasp, "task_targets": task_targets, "place_hand": place_hand, "way_in": way_in,
           "scenes": len(cells),
           "takes_count": len(rows),
           "layouts": [lay.__dict__ for lay in LAYOUTS],
           "summary": summarize(rows, scenes), "scenes_diversity": scenes, "takes": rows}
    if data:
        out["summary"]["pskl_j"] = pskl_vs_corpus(data, pipe.body, approach_joints)
    out["timing_s"] = {"generate_and_render": round(gen_s, 1), "evaluate": round(eval_s, 1),
                       "evaluate_per_take": round(eval_s / max(len(rows), 1), 3),
                       "total": round(time.perf_counter() - t_all, 1)}
    return out


def format_table(res: dict) -> str:
    """The per-task pass rates of the headline measures (a Markdown table)."""
    keys = ["headline.table_penetration", "headline.pops", "headline.slip", "headline.task", "headline.anatomy"]
    lines = ["| task | takes | " + " | ".join(k.split(".")[1] for k in keys) + " |",
             "|---|---|" + "---|" * len(keys)]
    for task, row in res["summary"]["per_task"].items():
        rates = " | ".join(f"{row['pass_rate'][k]:.2f}" for k in keys)
        lines.append(f"| {task} | {row['takes']} | {rates} |")
    return "\n".join(lines)


def run(args) -> int:
    res = evaluate_grid(args.weights, args.smplx_dir, int(args.seed or 0), args.limit,
                        data=getattr(args, "data", None), plant_feet=getattr(args, "plant_feet", True),
                        clear_table=getattr(args, "clear_table", True), hold_grip=getattr(args, "hold_grip", True),
                        carry_grasp=getattr(args, "carry_grasp", True),
                        task_targets=getattr(args, "task_targets", True),
                        place_hand=getattr(args, "place_hand", False), way_in=getattr(args, "way_in", True))
    print(format_table(res))
    if args.json:   # ~200 takes x every measure: one line per take keeps the file small and diffable
        import json
        from pathlib import Path

        from ..io_utils import atomic_write_text
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        body = {k: v for k, v in res.items() if k != "takes"}
        text = json.dumps(body, indent=1)[:-2] + ',\n "takes": [\n' + ",\n".join(
            json.dumps(r, separators=(",", ":")) for r in res["takes"]) + "\n ]\n}\n"
        atomic_write_text(args.json, text)
        print(f"wrote {args.json}")
    return 0

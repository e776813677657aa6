"""The issue-#14 figures of a `toho eval quality` JSON: approach-only measures per take, summarised.

    python tools/walk_figures.py docs/quality.json docs/walk_quality.json [--json OUT]

Prints, for each file, the share of takes that meet each of the issue's targets and the medians
(steps scaled to body height 1.7 m as the issue asks: step length 0.5-0.8 m x height / 1.7).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys

TARGETS = "step time 0.45-0.7 s and length 0.5-0.8 m (x h/1.7) in >= 95 % of (walking) steps; swing foot <= 6 m/s; " \
          "pelvis acceleration over the first 0.5 s <= 3 m/s^2; facing within 20 deg while walking; " \
          "wrist <= 2.5 m/s and arm <= 25 deg while walking; no body point in the table during the approach"


def take_figures(row: dict) -> dict:
    r = row["result"]
    g = r["gait"]
    gf = int(g.get("approach_frames", 0))
    sc = r["scene_contact"]
    in_table = sorted(set(sc.get("body_table", {}).get("frames", [])) | set())
    h = 1.7
    st, sl = g.get("step_time_s", []), g.get("step_length_m", [])
    ok_steps = [(0.45 <= t <= 0.7) and (0.5 * h / 1.7 <= x <= 0.8 * h / 1.7) for t, x in zip(st, sl)]
    # walking steps: the pelvis still moving as the step lands (the quality suite's step_walking;
    # absent in files made before it: then every step counts)
    walking = g.get("step_walking", [True] * len(st))
    init = g.get("initiation", {})
    return {
        "table_frames_in_approach": sum(1 for f in in_table if f < gf),
        "steps": len(st), "steps_ok": sum(ok_steps),
        "walking_steps": sum(walking), "walking_steps_ok": sum(o for o, w in zip(ok_steps, walking) if w),
        "swing_foot_ms": g.get("swing_foot_peak_ms", 0.0),
        "init_acc_ms2": init.get("pelvis_mean_acc_ms2", 0.0), "init_peak_acc_ms2": init.get("pelvis_peak_acc_ms2", 0.0),
        "init_speed_ms": init.get("pelvis_speed_max_ms", 0.0),
        "facing_deg": g.get("facing", {}).get("max_deg", 0.0),
        "arm_deg": g.get("arms", {}).get("elevation_max_deg", 0.0),
        "wrist_ms": g.get("arms", {}).get("wrist_speed_max_ms", 0.0),
        "skating_approach": r["paper"].get("skating_mojo_approach"),
        "anatomy_violations": r["anatomy"].get("violations", 0),
        "pops": r["smoothness"].get("pops", 0),
    }


def summarise(path: str) -> dict:
    with open(path) as f:
        d = json.load(f)
    rows = [take_figures(t) for t in d["takes"]]
    n = len(rows)
    med = lambda k: round(statistics.median(r[k] for r in rows if r[k] is not None), 3)
    share = lambda f: round(sum(1 for r in rows if f(r)) / n, 3)
    steps = sum(r["steps"] for r in rows)
    div = [s["diversity"]["apd_approach_m"] for s in d.get("scenes_diversity", [])]
    return {
        "file": path, "date": d.get("date"), "takes": n, "plant_feet": d.get("plant_feet", True),
        "share_no_table_in_approach": share(lambda r: r["table_frames_in_approach"] == 0),
        "steps_in_range": round(sum(r["steps_ok"] for r in rows) / max(steps, 1), 3), "steps": steps,
        "walking_steps_in_range": round(sum(r["walking_steps_ok"] for r in rows)
                                        / max(sum(r["walking_steps"] for r in rows), 1), 3),
        "walking_steps": sum(r["walking_steps"] for r in rows),
        "share_swing_foot_le_6": share(lambda r: r["swing_foot_ms"] <= 6.0),
        "share_init_acc_le_3": share(lambda r: r["init_acc_ms2"] <= 3.0),
        "share_facing_le_20": share(lambda r: r["facing_deg"] <= 20.0),
        "share_arm_le_25": share(lambda r: r["arm_deg"] <= 25.0),
        "share_wrist_le_2_5": share(lambda r: r["wrist_ms"] <= 2.5),
        "share_no_anatomy": share(lambda r: r["anatomy_violations"] == 0),
        "share_no_pops": share(lambda r: r["pops"] == 0),
        "median": {k: med(k) for k in ("swing_foot_ms", "init_acc_ms2", "init_speed_ms", "facing_deg", "arm_deg",
                                       "wrist_ms", "skating_approach", "anatomy_violations", "pops",
                                       "table_frames_in_approach")},
        "approach_apd_m": {"min": round(min(div), 3) if div else None,
                           "median": round(statistics.median(div), 3) if div else None,
                           "share_gt_0_05": round(sum(1 for x in div if x > 0.05) / max(len(div), 1), 3)},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    out = [summarise(f) for f in a.files]
    print(json.dumps(out, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"targets": TARGETS, "runs": out}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Studio benchmark (run under Xvfb): timing-drag latency, playback rate, UI-thread stalls.

    xvfb-run -a -s "-screen 0 1280x800x24" python bench/bench_studio.py --json bench/studio.json

1. Drag latency: a mouse-move event on the timing-curve editor -> the viewport's next rendered
   frame (the doc re-renders the current variant's Interaction at the new timing, skins the shown
   frame, updates the actors, VTK renders). Median and p95 over ``--drags`` moves, at 120 and 512
   frames. Target: median < 33 ms.
2. Playback: frames drawn per second while a 120-frame motion plays at 30 fps (wall-clock playback
   drops frames when drawing is slower), and the unthrottled draw rate. Target >= 30 fps.
3. Responsiveness: a 10 ms QTimer probe on the UI thread while ``--k`` variants generate on the
   worker; the largest gap between probe ticks. Target: never > 100 ms.
4. Key-pose drag latency (issue #18 item 1): the right-hand IK handle of the final grasp dragged
   10 cm (up, then back down, ``--keypose-drags`` times; each drag a new edit) through the
   viewport's drag path (press on the handle, one move, release). Two times from the move:
   ``motion``, to the viewport's first frame of the motion re-inbetweened to the edited keyframe
   (IK on the UI thread, then the hypernetwork re-run for the manipulation on the UI thread,
   ``Interaction.rekeyed``: the approach, foot plan and contact hold are the previous take's);
   and ``median_ms`` (exact), to the first frame of the re-realised motion (the edited plan
   realised in the generation process: hypernetwork, foot plans, arm lifts, contact hold; sent
   back, attached, skinned and drawn), which replaces the first. Medians over the drags, each from
   rest (the previous take's analysis done). Target: motion median < 100 ms. Also the keyframe
   preview: the move to the redraw of the edited keyframe's handles and skeleton.
   ``--only keypose`` runs this part alone (after generating one variant).

Uses the bundled trained weights when present, else untrained networks of the same size (the
compute per drag and per generation is the same). The machine's load average is recorded: these
machines are shared, and software GL (llvmpipe) timings move with the load.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

from _report import emit  # bench/ is the script's folder

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    if not xs:
        return float("nan")
    k = min(len(xs) - 1, max(0, int(round(q / 100 * (len(xs) - 1)))))
    return xs[k]


def run_loop(seconds: float, signal=None, cond=None) -> bool:
    """Run the real Qt event loop for ``seconds`` or until ``signal`` fires / ``cond()`` holds."""
    from PySide6.QtCore import QEventLoop, QTimer
    if cond is not None and cond():
        return True
    loop = QEventLoop()
    done = [False]

    def finish(*_a) -> None:
        if cond is None or cond():
            done[0] = True
            loop.quit()
    conn = signal.connect(finish) if signal is not None else None
    QTimer.singleShot(int(seconds * 1000), loop.quit)
    loop.exec()
    if conn is not None:
        signal.disconnect(conn)
    return done[0]


def keypose_drags(w, n: int) -> dict:
    """Part 4: ``n`` 10 cm drags of the current variant's right-hand IK handle (final grasp)."""
    from app.views.render import display_point
    doc, vp = w.doc, w.viewport
    doc.set_frames(n_frames=120, fps=30)
    doc.apply_preset("uniform")
    w.keypose_panel.set_key(1)
    run_loop(0.5)
    uid = doc.current_uid
    up = vp.look_from(vp.ik_handle_positions()["hand_r"], (0.8, 0.35, 0.9), 1.4)
    ren = vp.plotter.renderer
    rendered: list[float] = []
    attached: list[float] = []
    conn_r = vp.frameRendered.connect(rendered.append)
    conn_t = doc.takeChanged.connect(lambda u: attached.append(time.perf_counter()) if u == uid else None)
    lat, ik, preview, refused, motion = [], [], [], [], []
    conn_x = vp.keyPoseRefused.connect(refused.append)
    for i in range(n):
        p = vp.ik_handle_positions()["hand_r"]
        target = p + (0.1 if i % 2 == 0 else -0.1) * up
        a, b = display_point(ren, p), display_point(ren, target)
        before = doc.rt(uid).interaction
        vp.begin_drag(*a)
        rendered.clear()
        attached.clear()
        t = time.perf_counter()
        vp.drag_to(*b)
        ik.append((time.perf_counter() - t) * 1000)
        if rendered:   # a live drag draws the edited keyframe's handles and skeleton at once
            preview.append((rendered[0] - t) * 1000)
        vp.end_drag()
        if attached:   # the hypernetwork's re-inbetweened motion (Interaction.rekeyed) on show
            t_prev = attached[0]
            run_loop(5, vp.frameRendered, lambda t_prev=t_prev: any(r > t_prev for r in rendered))
            shown = [r for r in rendered if r > t_prev]
            if shown:
                motion.append((shown[0] - t) * 1000)
        done = run_loop(30, doc.takeChanged, lambda before=before: doc.rt(uid).interaction is not before
                        and not doc.runtime_model.key_pose_pending(uid))
        if not done:
            rt = doc.rt(uid)
            print("drag not realised:", rt.state, rt.error, doc.runtime_model.key_pose_pending(uid),
                  doc.undo_stack.count(), file=sys.stderr)
            continue
        t_att = attached[-1] if attached else time.perf_counter()
        run_loop(5, vp.frameRendered, lambda t_att=t_att: any(r > t_att for r in rendered))
        after = [r for r in rendered if r > t_att]
        if after:
            lat.append((after[0] - t) * 1000)
        # the next drag from rest: the new take's contact and figures (the analysis worker) done
        run_loop(30, doc.analysisChanged, lambda: not doc.analysis_pending(uid))
        run_loop(0.2)
    vp.frameRendered.disconnect(conn_r)
    doc.takeChanged.disconnect(conn_t)
    vp.keyPoseRefused.disconnect(conn_x)
    return {"drags": n, "timed": len(lat), "refused": refused[:3], "drag_cm": 10,
            "motion_median_ms": round(statistics.median(motion), 1) if motion else None,
            "motion_p95_ms": round(pct(motion, 95), 1) if motion else None,
            "motion_all_ms": [round(x, 1) for x in motion],
            "median_ms": round(statistics.median(lat), 1) if lat else None,
            "p95_ms": round(pct(lat, 95), 1) if lat else None, "max_ms": round(max(lat), 1) if lat else None,
            "keyframe_preview_median_ms": round(statistics.median(preview), 1) if preview else None,
            "ik_edit_and_draw_on_ui_thread_median_ms": round(statistics.median(ik), 1),
            "all_ms": [round(x, 1) for x in lat]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--drags", type=int, default=80, help="drag moves per frame count")
    ap.add_argument("--k", type=int, default=4, help="variants generated during the probe")
    ap.add_argument("--play-s", type=float, default=4.0, help="seconds of playback to time")
    ap.add_argument("--size", default="1280x800")
    ap.add_argument("--keypose-drags", type=int, default=12, help="right-hand handle drags of 10 cm")
    ap.add_argument("--only", choices=("all", "keypose"), default="all",
                    help="keypose: generate one variant and time the key-pose drags only")
    args = ap.parse_args(argv)
    os.environ.setdefault("XDG_CONFIG_HOME", tempfile.mkdtemp(prefix="toho-bench-config-"))
    if os.environ.get("QT_QPA_PLATFORM") == "offscreen":
        raise SystemExit("run under Xvfb (xvfb-run), not QT_QPA_PLATFORM=offscreen")

    import torch
    from PySide6.QtCore import QEvent, QPointF, QSettings, Qt, QTimer
    from PySide6.QtGui import QMouseEvent
    from PySide6.QtWidgets import QApplication

    _app = QApplication.instance() or QApplication(sys.argv[:1])  # held for the run
    from app.devpipe import load_pipeline
    from app.main_window import MainWindow
    from app.workers import configure_torch_threads
    configure_torch_threads()

    from app.genproc import Recipe
    _, pipe_desc = load_pipeline(describe_only=True)
    settings = QSettings(os.path.join(os.environ["XDG_CONFIG_HOME"], "bench.ini"), QSettings.Format.IniFormat)
    w = MainWindow(loader=Recipe("app.devpipe", "pipeline_only"), qsettings=settings, autosave_s=3600,
                   confirm_close=False)
    wd, ht = (int(x) for x in args.size.split("x"))
    w.resize(wd, ht)
    w.show()
    w.start_pipeline()
    run_loop(300, w.generator._proc_msg, lambda: w.host.pipeline is not None and w.generator.process_mode)
    pipe = w.host.pipeline
    doc, vp, ed = w.doc, w.viewport, w.timing_panel.editor
    res: dict = {"pipeline": pipe_desc, "generation": "child process" if w.generator.process_mode else "thread",
                 "body_vertices": int(pipe.body.num_vertices),
                 "window": args.size, "viewport_px": [vp.plotter.width(), vp.plotter.height()],
                 "renderer": vp.plotter.render_window.ReportCapabilities().splitlines()[1].strip()
                 if vp.plotter.render_window.ReportCapabilities() else "",
                 "cpus": os.cpu_count(), "torch_threads": torch.get_num_threads(),
                 "python": platform.python_version(), "load_avg_start": os.getloadavg()}

    if args.only == "keypose":
        w.open_demo(generate=False)
        w.sample(1)
        run_loop(600, w.generator.allDone, lambda: bool(doc.variants) and not w.generator.busy
                 and all(doc.rt(v.uid).state == "ready" for v in doc.variants))
        res["keypose_drag"] = keypose_drags(w, args.keypose_drags)
        print("keypose", res["keypose_drag"], flush=True)
        res["load_avg_end"] = os.getloadavg()
        res["targets"] = {"keypose_drag_median_ms": 100}
        w.shutdown()
        emit(res, args.json)
        return 0

    # ---------------------------------------------------------------- 3. UI stalls during generation
    gaps: list[float] = []
    busy: list[float] = []   # UI-thread CPU inside each gap: work (vs. waiting for a core)
    last = [time.perf_counter()]
    last_cpu = [time.thread_time()]

    def probe() -> None:
        now, cpu = time.perf_counter(), time.thread_time()
        gaps.append(now - last[0])
        busy.append(cpu - last_cpu[0])
        last[0], last_cpu[0] = now, cpu
    timer = QTimer()
    timer.setTimerType(Qt.TimerType.PreciseTimer)
    timer.timeout.connect(probe)
    w.open_demo(generate=False)
    t0 = time.perf_counter()
    last[0] = t0
    last_cpu[0] = time.thread_time()
    timer.start(10)
    w.sample(args.k)
    def all_generated() -> bool:
        return len(doc.variants) == args.k and not w.generator.busy and \
            all(doc.rt(v.uid).state in ("ready", "failed") for v in doc.variants)
    ok = run_loop(900, w.generator.allDone, all_generated)
    gen_s = time.perf_counter() - t0
    run_loop(1.5)   # keep probing: arriving motions are applied, and analysed, meanwhile
    timer.stop()
    gms = [g * 1000 for g in gaps]
    bms = [b * 1000 for b in busy]
    res["generation_probe"] = {"k": args.k, "finished": ok, "wall_s": round(gen_s, 2),
                         "probe_interval_ms": 10, "probe_ticks": len(gms),
                         "max_gap_ms": round(max(gms), 1), "p99_gap_ms": round(pct(gms, 99), 1),
                         "median_gap_ms": round(statistics.median(gms), 1),
                         "gaps_over_100ms": sum(g > 100 for g in gms),
                         "max_ui_thread_cpu_in_a_gap_ms": round(max(bms), 1),
                         "gaps_with_ui_cpu_over_100ms": sum(b > 100 for b in bms)}
    print("generation", res["generation_probe"], flush=True)

    # ---------------------------------------------------------------- 1. drag latency
    def send(kind: QEvent.Type, pos: QPointF, button=Qt.MouseButton.LeftButton) -> None:
        buttons = Qt.MouseButton.LeftButton if kind != QEvent.Type.MouseButtonRelease else Qt.MouseButton.NoButton
        ev = QMouseEvent(kind, pos, ed.mapToGlobal(pos), button if kind != QEvent.Type.MouseMove
                         else Qt.MouseButton.NoButton, buttons, Qt.KeyboardModifier.NoModifier)
        QApplication.sendEvent(ed, ev)

    rendered: list[float] = []
    vp.frameRendered.connect(rendered.append)
    res["drag"] = {}
    for n in (120, 512):
        doc.set_frames(n_frames=n)
        doc.apply_preset("uniform")
        doc.add_timing_point(0.5, 0.5)
        doc.set_frame(int(n * 0.6))
        run_loop(0.5)
        lat: list[float] = []
        cpu: list[float] = []
        p = ed.point_px(1)
        send(QEvent.Type.MouseButtonPress, p)
        for i in range(args.drags):
            tau = 0.5 + 0.3 * ((i % 20) / 19 - 0.5)
            target = ed.to_px(0.5, tau)
            rendered.clear()
            c = time.process_time()
            t = time.perf_counter()
            send(QEvent.Type.MouseMove, target)
            run_loop(5.0, vp.frameRendered, lambda: bool(rendered))
            if rendered:
                lat.append((rendered[0] - t) * 1000)
                cpu.append((time.process_time() - c) * 1000)
            # let the rest of the UI (curve, hand-speed plot, timeline) catch up, as between real
            # mouse events (~60 Hz)
            run_loop(0.016)
        send(QEvent.Type.MouseButtonRelease, ed.to_px(0.5, 0.5))
        t = time.perf_counter()
        rendered.clear()
        run_loop(10.0, doc.analysisChanged, lambda: not doc.analysis_pending(doc.current_uid))
        release_ms = (time.perf_counter() - t) * 1000
        res["drag"][str(n)] = {"moves": len(lat), "median_ms": round(statistics.median(lat), 1),
                               "cpu_median_ms": round(statistics.median(cpu), 1),
                               "p95_ms": round(pct(lat, 95), 1), "max_ms": round(max(lat), 1),
                               "release_to_contact_and_figures_ms": round(release_ms, 1),
                               "last_render_only_ms": round(vp.last_render_s * 1000, 1)}
        print("drag", n, res["drag"][str(n)], flush=True)

    # ---------------------------------------------------------------- 2. playback
    doc.set_frames(n_frames=120, fps=30)
    doc.apply_preset("uniform")
    run_loop(0.3)
    src = vp.current_source()
    if src is not None:
        src.bake_all()   # what the background baker does after a take settles

    def play(fps: float, seconds: float) -> dict:
        doc.set_frames(fps=fps)
        shown = []
        conn = doc.currentFrameChanged.connect(shown.append)
        r0 = vp.render_count
        doc.set_frame(0)
        doc.play()
        c = time.process_time()
        t = time.perf_counter()
        run_loop(seconds)
        doc.pause()
        dt = time.perf_counter() - t
        dc = time.process_time() - c
        doc.currentFrameChanged.disconnect(conn)
        drawn = vp.render_count - r0
        return {"fps_setting": fps, "seconds": round(dt, 2), "frames_drawn": drawn,
                "drawn_per_s": round(drawn / dt, 1), "distinct_frames_shown": len(set(shown)),
                "cpu_ms_per_frame": round(dc * 1000 / max(drawn, 1), 1),
                "frames_expected": int(dt * fps)}
    res["playback_120"] = play(30.0, args.play_s)
    res["playback_120_unthrottled"] = play(240.0, args.play_s / 2)
    print("playback", res["playback_120"], res["playback_120_unthrottled"], flush=True)
    res["keypose_drag"] = keypose_drags(w, args.keypose_drags)
    print("keypose", res["keypose_drag"], flush=True)
    res["load_avg_end"] = os.getloadavg()
    res["targets"] = {"drag_median_ms": 33, "playback_fps": 30, "ui_gap_ms": 100,
                      "keypose_drag_median_ms": 100}
    w.shutdown()
    emit(res, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())

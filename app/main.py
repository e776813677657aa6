"""Entry point of TOHO Studio (``toho-studio`` and ``python main.py``).

    toho-studio [FILE]                      open a scene (else: restore unsaved work or the demo)
    toho-studio --scene FILE --screenshot PNG [--frame N] [--side-by-side] [--size 1280x800]
                                            render the window for a scene, save a PNG and exit
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="toho-studio", description="TOHO Studio: generate and edit "
                                "task-oriented human-object interactions.")
    p.add_argument("file", nargs="?", help="a .toho.json scene to open")
    p.add_argument("--scene", help="scene file to open (same as FILE)")
    p.add_argument("--screenshot", metavar="PNG", help="render the window to PNG and exit")
    p.add_argument("--frame", type=int, default=None, help="frame to show (with --screenshot)")
    p.add_argument("--side-by-side", action="store_true", help="show the side-by-side grid")
    p.add_argument("--size", default="1280x800", help="window size WxH (default 1280x800)")
    p.add_argument("--smplx-dir", default=None, help="real SMPL-X model folder (default: bundled body)")
    p.add_argument("--weights-dir", default=None, help="trained weights folder (default: bundled)")
    p.add_argument("--no-demo", action="store_true", help="start with an empty scene, not the demo")
    p.add_argument("--timeout", type=float, default=600.0, help="screenshot: max seconds to wait for generation")
    return p.parse_args(argv)


def _size(s: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in s.lower().split("x"))
        return w, h
    except ValueError:
        raise SystemExit(f"--size must look like 1280x800, got {s!r}") from None


def wait_until(app, cond, timeout_s: float) -> bool:
    """Run the event loop until ``cond()`` (True) or the timeout (False)."""
    end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > end:
            return False
        app.processEvents()
        time.sleep(0.005)
    return True


def grab_window(window, path: str) -> None:
    """Save the window as the X server shows it (captures the OpenGL viewports too)."""
    from PySide6.QtWidgets import QApplication
    app = QApplication.instance()
    wait_until(app, lambda: False, 0.2)
    for vp in [window.viewport] + window.side.viewports():
        vp.render_now()
    wait_until(app, lambda: False, 0.3)  # let every widget repaint and flush to the X server
    screen = window.screen() or QApplication.primaryScreen()
    pix = screen.grabWindow(window.winId())
    if pix.isNull() or pix.width() < 10:
        pix = window.grab()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    if not pix.save(path):
        raise SystemExit(f"could not write the screenshot {path}")


def screenshot(window, app, args) -> int:
    """Open ``args.scene``, generate its variants, show the frame, save the PNG."""
    scene = args.scene or args.file
    if scene:
        if not window.open_file(scene, generate=True):
            print(f"toho-studio: {window.last_error[1] if window.last_error else 'cannot open'}", file=sys.stderr)
            return 2
    else:
        window.open_demo(generate=True)
    ok = wait_until(app, lambda: ((window.host.pipeline is not None or window.host.error)
                    and not window.generator.busy and not window.doc.needs_generation())
                    or bool(window.host.error), args.timeout)
    if window.host.error:
        print(f"toho-studio: models not loaded: {window.host.error}", file=sys.stderr)
        wait_until(app, lambda: window.doc.body is not None, 30)  # the display body still loads
    elif not ok:
        print("toho-studio: generation did not finish in time; screenshot shows what is there", file=sys.stderr)
    if args.frame is not None:
        window.doc.set_frame(args.frame)
    if args.side_by_side:
        window.set_side_by_side(True)
        wait_until(app, lambda: False, 0.3)
    grab_window(window, args.screenshot)
    print(args.screenshot)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if os.environ.get("QT_QPA_PLATFORM") == "offscreen":
        print("toho-studio: QT_QPA_PLATFORM=offscreen cannot show the 3D viewport; run under a real X "
              "display or xvfb-run", file=sys.stderr)
    from PySide6.QtCore import QCoreApplication, Qt
    from PySide6.QtWidgets import QApplication
    QCoreApplication.setOrganizationName("TOHO")
    QCoreApplication.setApplicationName("TOHO Studio")
    QApplication.setAttribute(Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
    app = QApplication.instance() or QApplication(sys.argv[:1])
    from .main_window import MainWindow
    from .workers import configure_torch_threads
    configure_torch_threads()
    window = MainWindow(confirm_close=not args.screenshot, smplx_dir=args.smplx_dir,
                        weights_dir=args.weights_dir)
    if args.screenshot:
        window.resize(*_size(args.size))
    window.show()
    window.start_pipeline()
    app.processEvents()
    if args.screenshot:
        code = screenshot(window, app, args)
        window.shutdown()
        return code
    scene = args.scene or args.file
    if scene:
        window.open_file(scene)
    elif not window.offer_recovery(on_done=lambda restored: None if restored or args.no_demo
                                   else window.open_demo()) and not args.no_demo:
        window.open_demo()
    return app.exec()


if __name__ == "__main__":
    sys.exit(main())

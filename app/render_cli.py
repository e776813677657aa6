"""``toho render SCENE.toho.json|take.npz --out preview.mp4|.gif [--camera side|front|orbit|hand]
[--frames N] [--fps F] [--size WxH] [--variant NAME|all]``: preview videos, off-screen.

A plugin subcommand of the core's ``toho`` (entry point group ``toho.commands`` in pyproject.toml):
the renderer is the studio's (``app.video`` over ``app.views.render``), and the core never
imports the app. This module is imported by every ``toho`` call, so it imports nothing heavy at
the top: pyvista, torch and the scene regeneration load only when the command runs.
"""

from __future__ import annotations

import argparse
import sys
import warnings

_EPILOG = """inputs: a studio scene (.toho.json) is regenerated from its saved plans as `toho export`
does it (--weights DIR, --variant NAME|all; default the chosen variant) and filmed with its table;
a motion .npz (ours or AMASS-style) is filmed as it is, resampled by --frames/--fps.

cameras: side (from the body's right, the whole take framed), front, orbit (one turn around the
take), hand (the right hand close up, following it).

several takes (--variant all): one file each, OUT-STEM_<variant name>.EXT. Each frame shows the
task, the take and a frame counter. Without a display, VTK draws through EGL. Files are written
atomically: on an error or Ctrl+C nothing is left behind."""


def add_parser(sub) -> None:
    from toho_core.commands import FPS, FRAMES
    p = sub.add_parser("render", help="render a scene or a motion to a preview video (MP4 or GIF), "
                       "off-screen", description="Render takes off-screen (no display needed) to an "
                       "H.264 MP4 or a looping GIF,\nwith the task's name and a frame counter drawn "
                       "on each frame.", epilog=_EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input", help="studio scene .toho.json or motion .npz")
    p.add_argument("--out", required=True, help="output .mp4 or .gif")
    p.add_argument("--camera", default="side", metavar="NAME",
                   help="side (default) | front | orbit | hand")
    p.add_argument("--size", metavar="WxH", help="WIDTHxHEIGHT in pixels, even (default 960x540 for MP4, "
                   "480x270 for GIF)")
    p.add_argument("--frames", type=FRAMES, help="N frames (as toho export: the duration is kept "
                   "unless --fps is given too)")
    p.add_argument("--fps", type=FPS, help="F frames per second")
    p.add_argument("--variant", help="scene files only: a variant's NAME (or id), or 'all' "
                   "(default: the chosen variant)")
    p.add_argument("--weights", help="scene files only: weights folder (default: the bundled ones)")
    p.add_argument("--no-text", action="store_true", help="no task name or frame counter")
    p.add_argument("--smplx-dir", help="folder with SMPLX_NEUTRAL.npz (else TOHO_SMPLX_DIR, else "
                   "the bundled default body)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run_render)


def _scene_info(path: str) -> tuple[object, str | None]:
    """(table, task) of a scene file, (None, None) for a motion file."""
    if not path.lower().endswith(".toho.json"):
        return None, None
    from toho_core.scene import Scene
    from toho_core.scenefile import read_document_file
    scene = Scene.from_dict(read_document_file(path)["scene"])
    return scene.table, scene.task


def run_render(args) -> int:
    from pathlib import Path

    from toho_core.errors import InputError, TohoError
    from toho_core.export.common import check_output_path

    from . import video
    # everything that can be wrong with the request fails here, before a scene regenerates
    fmt = video.video_format(args.out)
    camera = video.check_camera(args.camera)
    size = video.parse_size(args.size) if args.size else video.DEFAULT_SIZE[fmt]
    check_output_path(args.out)
    if not Path(args.input).is_file():
        raise InputError(f"no such file: {args.input}")
    video.require_renderer()

    from tqdm import tqdm

    from toho_core.body import BodyModel
    from toho_core.export import load_takes
    body = BodyModel.load(args.smplx_dir)
    table, task = _scene_info(args.input)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        takes = load_takes(args.input, body=body, variant=args.variant, n_frames=args.frames,
                           fps=args.fps, weights=args.weights)
    for w in caught:
        print(f"toho: warning: {w.message}", file=sys.stderr)
    bar = tqdm(total=sum(t.n_frames for t in takes), unit="frame", desc=Path(args.out).name,
               file=sys.stderr, disable=True if args.no_progress else None, leave=True)
    try:
        paths = video.render_video(takes, args.out, body, video.VideoOptions(camera, size, not args.no_text),
                                   table=table, task=task,
                                   progress=lambda done, total: bar.update(done - bar.n))
    except OSError as e:   # the disk filled up, the encoder died: nothing was written
        raise TohoError(f"could not write {args.out}: {e}") from e
    finally:
        bar.close()
    for p in paths:
        print(f"wrote {p}")
    return 0

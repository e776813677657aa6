"""Preview videos of takes, off-screen: ``toho render`` and the export dialog's MP4/GIF choice.

Each frame is drawn by the studio's own ``SceneRenderer`` (the one scene-drawing path) into an
off-screen pyvista window, with the task, the take's name and a frame counter on a box in the
upper-left corner, then streamed to an encoder: H.264 MP4 through imageio-ffmpeg (the ffmpeg
binary that wheel ships), or a GIF through Pillow. Output goes to temporary files beside the targets
(``toho_core.io_utils.atomic_outputs``): a failure or a cancel leaves nothing written.

No Qt here (``toho render`` runs without a display; an import-linter contract checks it). Without
a display VTK draws through EGL.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from threading import Event
from typing import Any

import numpy as np

from toho_core.errors import Cancelled, InputError

CAMERAS = ("side", "front", "orbit", "hand")
VIDEO_FORMATS = ("mp4", "gif")
DEFAULT_SIZE = {"mp4": (960, 540), "gif": (480, 270)}
SIZE_RANGE = (32, 4096)           # each side, in pixels; even (H.264's 4:2:0 chroma needs it)
VIEW_ANGLE_DEG = 30.0             # vertical field of view
ELEVATION_DEG = 12.0              # fixed cameras look down this much
FRAME_MARGIN = 1.12               # distance beyond the tightest fit of the joints (the skin, a border)
HAND_DISTANCE_M = 0.8             # the hand camera's distance from the right wrist
HAND_SMOOTH_S = 0.3               # the hand camera follows the wrist averaged over this window
SKIN_CHUNK = 32                   # frames skinned per body call
RIGHT_WRIST = 21
INSTALL_HINT = "pip install 'toho-studio[gui]' (pyvista, VTK, imageio-ffmpeg, Pillow)"


@dataclass(frozen=True)
class VideoOptions:
    """How to film a take: the camera, the frame size (None: the format's default) and whether the
    text box (task, take, frame counter) is drawn."""

    camera: str = "side"
    size: tuple[int, int] | None = None
    text: bool = True


def require_renderer() -> None:
    """InputError naming what to install when pyvista/VTK or the encoders cannot be imported.
    Without a display, VTK is pointed at EGL first (no failed X connection, no warning)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    missing = []
    for mod, what in (("pyvista", "pyvista"), ("vtk", "VTK"), ("imageio_ffmpeg", "imageio-ffmpeg"),
                      ("PIL", "Pillow")):
        try:
            __import__(mod)
        except ImportError:
            missing.append(what)
    if missing:
        raise InputError(f"rendering videos needs {', '.join(missing)}, which cannot be imported "
                         f"here: {INSTALL_HINT}")
    import imageio_ffmpeg
    try:
        imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError as e:   # a wheel without its binary and no system ffmpeg
        raise InputError(f"rendering MP4s needs an ffmpeg binary ({e}); reinstall imageio-ffmpeg "
                         "(pip install --force-reinstall imageio-ffmpeg) or set IMAGEIO_FFMPEG_EXE") from None


def video_format(path: str | os.PathLike) -> str:
    """'mp4' | 'gif' from ``path``'s extension; InputError for anything else."""
    ext = Path(os.fspath(path)).suffix.lower().lstrip(".")
    if ext not in VIDEO_FORMATS:
        raise InputError(f"cannot tell the video format from '{Path(os.fspath(path)).name}': "
                         "give an .mp4 or a .gif file")
    return ext


def parse_size(text: str) -> tuple[int, int]:
    """'960x540' -> (960, 540); InputError unless both are even whole numbers in SIZE_RANGE."""
    m = re.fullmatch(r"\s*(\d{1,5})\s*[xX]\s*(\d{1,5})\s*", str(text))
    if not m:
        raise InputError(f"size must be WIDTHxHEIGHT in pixels, e.g. 960x540; got {text!r}")
    return check_size((int(m.group(1)), int(m.group(2))))


def check_size(size: Sequence[int]) -> tuple[int, int]:
    lo, hi = SIZE_RANGE
    w, h = (int(v) for v in size)
    if not (lo <= w <= hi and lo <= h <= hi) or w % 2 or h % 2:
        raise InputError(f"size must be even numbers of pixels from {lo} to {hi} on each side "
                         f"(H.264 needs even sides); got {w}x{h}")
    return w, h


def check_camera(camera: str) -> str:
    if camera not in CAMERAS:
        raise InputError(f"unknown camera {camera!r}: use one of {', '.join(CAMERAS)}")
    return camera


# ------------------------------------------------------------------------------------ cameras
def _heading(take: Any, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """(forward, right) unit vectors on the floor of the body at ``frame`` (it faces +Z at rest)."""
    from toho_core.geometry.rotations import rot6d_to_matrix
    r = rot6d_to_matrix(take.pose[frame, 0].detach().double()).numpy()
    fwd = r[:, 2] * np.array([1.0, 0.0, 1.0])
    n = float(np.linalg.norm(fwd))
    fwd = fwd / n if n > 1e-6 else np.array([0.0, 0.0, 1.0])
    right = np.cross(fwd, [0.0, 1.0, 0.0])            # facing +Z, the body's right is -X
    return fwd, right / np.linalg.norm(right)


def reference_frame(take: Any) -> int:
    """The frame whose heading the fixed cameras are placed by: the grasp (the task's moment),
    else the first frame in contact, else the last one."""
    g = take.meta.get("grasp_frame") if isinstance(take.meta, dict) else None
    if isinstance(g, (int, np.integer)) and 0 <= int(g) < take.n_frames:
        return int(g)
    if take.contact is not None and bool(take.contact.any()):
        return int(np.flatnonzero(take.contact.detach().cpu().numpy())[0])
    return take.n_frames - 1


def _fit_distance(points: np.ndarray, focus: np.ndarray, back: np.ndarray, aspect: float) -> float:
    """Distance along ``back`` (unit, focus -> eye) at which every point is inside the view."""
    up_w = np.array([0.0, 1.0, 0.0])
    right = np.cross(up_w, back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    rel = points - focus
    x, y, z = np.abs(rel @ right), np.abs(rel @ up), rel @ back
    tv = math.tan(math.radians(VIEW_ANGLE_DEG) / 2)
    th = tv * aspect
    return float(max(0.5, np.max(z + np.maximum(x / th, y / tv))))


def camera_track(take: Any, joints: np.ndarray, camera: str, size: tuple[int, int],
                 extra_points: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(eye (T, 3), focus (T, 3)) of ``camera`` over a take whose joints are ``joints`` (T, 55, 3).

    side/front: fixed, from the body's right or front at :func:`reference_frame`, framing every
    joint of every frame, the object's path and ``extra_points`` (N, 3), e.g. the table's corners;
    orbit: one turn around the same box at a fixed distance; hand: the right wrist from the
    front-right, 0.8 m away, following it smoothly."""
    check_camera(camera)
    t = joints.shape[0]
    aspect = size[0] / size[1]
    fwd, right = _heading(take, reference_frame(take))
    up = np.array([0.0, 1.0, 0.0])
    if camera == "hand":
        wrist = joints[:, RIGHT_WRIST].astype(np.float64)
        k = max(1, int(round(HAND_SMOOTH_S * float(take.fps))) | 1)   # odd box width
        pad = np.pad(wrist, ((k // 2, k // 2), (0, 0)), mode="edge")
        focus = np.stack([np.convolve(pad[:, i], np.ones(k) / k, mode="valid") for i in range(3)], 1)
        back = 0.75 * right + 0.55 * fwd + 0.35 * up
        back /= np.linalg.norm(back)
        return focus + HAND_DISTANCE_M * back, focus
    pts = [joints.reshape(-1, 3).astype(np.float64),
           joints[:, 15].astype(np.float64) + [0.0, 0.12, 0.0],        # the top of the head
           take.obj_transl.detach().cpu().double().numpy(), np.zeros((1, 3)) + joints[0, 0] * [1, 0, 1]]
    if extra_points is not None and len(extra_points):
        pts.append(np.asarray(extra_points, dtype=np.float64).reshape(-1, 3))
    allp = np.concatenate(pts)
    focus = 0.5 * (allp.min(0) + allp.max(0))
    e = math.radians(ELEVATION_DEG)
    if camera in ("side", "front"):
        h = right if camera == "side" else fwd
        back = math.cos(e) * h + math.sin(e) * up
        d = FRAME_MARGIN * _fit_distance(allp, focus, back, aspect)
        return np.tile(focus + d * back, (t, 1)), np.tile(focus, (t, 1))
    angles = 2 * math.pi * np.arange(t) / max(t, 1)                   # orbit, from the right side
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    horiz = c * right + s * fwd
    backs = math.cos(e) * horiz + math.sin(e) * up
    d = FRAME_MARGIN * max(_fit_distance(allp, focus, b, aspect) for b in backs[:: max(1, t // 24)])
    return focus + d * backs, np.tile(focus, (t, 1))


def table_points(table: Any) -> np.ndarray:
    """(8, 3) corners of a TableSpec's box (none when it is off)."""
    if table is None or not table.enabled:
        return np.zeros((0, 3))
    (cx, cz), (sx, sz), h = table.centre, table.size, table.height
    return np.array([[cx + a * sx / 2, y, cz + b * sz / 2] for a in (-1, 1) for b in (-1, 1)
                     for y in (0.0, h)])


# ------------------------------------------------------------------------------------ frames
def skinned(take: Any, body: Any) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """(frame, vertices (V, 3), joints (55, 3)) of every frame, skinned SKIN_CHUNK at a time."""
    import torch
    betas = take.betas.detach().float().reshape(1, -1)
    pose, transl = take.pose.detach().float(), take.transl.detach().float()
    for a in range(0, take.n_frames, SKIN_CHUNK):
        b = min(a + SKIN_CHUNK, take.n_frames)
        with torch.no_grad():
            out = body(betas.expand(b - a, -1), pose[a:b], transl[a:b])
        v, j = out.vertices.numpy(), out.joints.numpy()
        for i in range(b - a):
            yield a + i, v[i], j[i]


def all_joints(take: Any, body: Any) -> np.ndarray:
    """(T, 55, 3) joints of every frame (the cameras frame the whole take before drawing)."""
    import torch
    with torch.no_grad():
        return body.joints(take.betas.detach().float().reshape(1, -1).expand(take.n_frames, -1),
                           take.pose.detach().float(), take.transl.detach().float()).numpy()


def title_of(take: Any, task: str | None = None) -> str:
    """'drink: mug  -  variant 1' (the task from ``task``, else the take's meta, else none)."""
    task = task or (take.meta.get("task") if isinstance(take.meta, dict) else None)
    head = f"{task}: {take.obj_name}" if task else str(take.obj_name)
    return f"{head}  -  {take.name}"


def render_frames(take: Any, body: Any, options: VideoOptions = VideoOptions(), table: Any = None,
                  task: str | None = None) -> Iterator[np.ndarray]:
    """Each frame of ``take`` drawn off-screen, (H, W, 3) uint8, in order (a generator: the
    window is closed when it is exhausted or closed)."""
    require_renderer()
    import pyvista as pv

    from .model.frames import normals_op
    from .views.render import DisplayOptions, SceneRenderer
    camera = check_camera(options.camera)
    w, h = check_size(options.size or DEFAULT_SIZE["mp4"])
    pl = pv.Plotter(off_screen=True, window_size=(w, h))
    pl.ren_win.SetMultiSamples(0)   # as the studio's viewport: MSAA costs 3-5x per frame in software GL
    try:
        r = SceneRenderer(pl, options=DisplayOptions(ghosts=False, handles=False),
                          interactive_handles=False)
        if table is not None:
            r.set_table(table)
        r.set_object_mesh(take.obj_mesh)
        r.set_body(body)
        r.style_text(font_size=max(9, round(h / 30)), box=options.text)
        eyes, foci = camera_track(take, all_joints(take, body), camera, (w, h), table_points(table))
        pl.camera.view_angle = VIEW_ANGLE_DEG
        mats = take.object_matrices()
        op = normals_op(body)
        contact = take.contact.detach().cpu().numpy() if take.contact is not None else None
        title = title_of(take, task)
        n = take.n_frames
        for i, verts, joints in skinned(take, body):
            r.show_body(verts, joints, contact=bool(contact[i]) if contact is not None else False,
                        normals=op(verts))
            r.set_object_matrix(mats[i])
            r.set_text(f"{title}\nframe {i + 1} / {n}   {i / take.fps:5.2f} s" if options.text else "")
            pl.camera_position = [tuple(eyes[i]), tuple(foci[i]), (0.0, 1.0, 0.0)]   # +Y up
            pl.renderer.ResetCameraClippingRange()
            pl.render()
            yield np.asarray(pl.screenshot(return_img=True))[:h, :w, :3]
    finally:
        pl.close()


# ------------------------------------------------------------------------------------ encoders
class _Mp4:
    """H.264 (yuv420p, plays everywhere) through imageio-ffmpeg's ffmpeg, fed frame by frame."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float) -> None:
        import imageio_ffmpeg
        self.gen = imageio_ffmpeg.write_frames(
            str(path), size, fps=float(fps), codec="libx264", pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p", quality=None, macro_block_size=2, ffmpeg_log_level="error",
            output_params=["-crf", "20", "-preset", "veryfast", "-movflags", "+faststart", "-f", "mp4"])
        self.gen.send(None)

    def add(self, frame: np.ndarray) -> None:
        self.gen.send(np.ascontiguousarray(frame))

    def close(self, complete: bool = True) -> None:
        self.gen.close()


def _rgb(hex_colour: str) -> tuple[int, int, int]:
    h = hex_colour.lstrip("#")
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)


class _Gif:
    """An endlessly looping GIF: every frame mapped onto one palette (made from the first frame and
    the studio's highlight colours), so colours do not flicker between frames."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float) -> None:
        self.path, self.fps = path, fps
        self.frames: list[Any] = []
        self.palette: Any = None

    def add(self, frame: np.ndarray) -> None:
        from PIL import Image
        im = Image.fromarray(np.ascontiguousarray(frame), "RGB")
        if self.palette is None:   # the first frame plus rows of the colours contact turns on
            from .views import render
            rows = [render.HAND_CONTACT_RGB, _rgb(render.OBJECT_CONTACT_COLOUR), render.BODY_RGB]
            swatch = np.repeat(np.asarray(rows, np.uint8)[:, None], frame.shape[1], 1).repeat(4, 0)
            both = Image.fromarray(np.concatenate([frame, swatch]), "RGB")
            self.palette = both.quantize(colors=256, method=Image.Quantize.MEDIANCUT)
        self.frames.append(im.quantize(palette=self.palette, dither=Image.Dither.NONE))

    def close(self, complete: bool = True) -> None:
        if not complete or not self.frames:
            return
        first, rest = self.frames[0], self.frames[1:]
        first.save(self.path, format="GIF", save_all=True, append_images=rest, loop=0,
                   duration=max(20, round(1000.0 / self.fps)), optimize=False, disposal=1)


def render_video(takes: Sequence[Any], path: str | os.PathLike, body: Any,
                 options: VideoOptions = VideoOptions(), table: Any = None, task: str | None = None,
                 progress: Callable[[int, int], None] | None = None, cancel: Event | None = None
                 ) -> list[Path]:
    """Render ``takes`` to ``path`` (.mp4 | .gif; several takes: one ``STEM_<take>.ext`` each, as
    ``toho export`` names them); returns the files written.

    ``table`` (a TableSpec) and ``task`` come from the scene when there is one (a motion file
    has neither). ``progress(frames done, frames in all)``; ``cancel`` set: stops at the next
    frame with ``Cancelled``. Everything is checked before the first frame (InputError: format,
    camera, size, output folder, takes); nothing is written unless every file is complete."""
    from toho_core.export import output_paths, validate_take
    from toho_core.export.common import check_output_path
    from toho_core.io_utils import atomic_outputs
    takes = list(takes)
    if not takes:
        raise InputError("nothing to render: no takes given")
    fmt = video_format(path)
    check_camera(options.camera)
    size = check_size(options.size or DEFAULT_SIZE[fmt])
    target = check_output_path(path)
    for t in takes:
        validate_take(t)
    require_renderer()
    targets = output_paths(target, takes)
    total, done = sum(t.n_frames for t in takes), 0
    opts = VideoOptions(options.camera, size, options.text)
    encoder = _Mp4 if fmt == "mp4" else _Gif
    with atomic_outputs(targets) as temps:
        for take, tmp in zip(takes, temps):
            frames = render_frames(take, body, opts, table=table, task=task)
            enc = encoder(tmp, size, take.fps)
            complete = False
            try:
                for frame in frames:
                    if cancel is not None and cancel.is_set():
                        raise Cancelled("rendering the preview video was cancelled")
                    enc.add(frame)
                    done += 1
                    if progress is not None:
                        progress(done, total)
                complete = True
            finally:
                frames.close()
                enc.close(complete)   # ends the encoder either way (a failed file is removed after)
    return targets

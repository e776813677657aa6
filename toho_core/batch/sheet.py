"""Thumbnails and a contact sheet without a renderer: stick figures drawn with numpy, saved as PNG.

The core never imports a GL toolkit, and a batch runs on machines with no display, so a take's
thumbnail is a side view (along the walk: the horizontal axis runs from the start to the object)
of the skeleton at five instants, early frames light, late frames dark, with the object as a
square. Enough to spot a take that walks off, floats or collapses in a sheet of hundreds.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import torch

from ..body.skeleton import PARENTS

W, H = 200, 150
N_POSES = 5
BODY_JOINTS = 22            # pelvis .. wrists: the hands are a blur at this size


def png_bytes(img: np.ndarray) -> bytes:
    """(H, W, 3) uint8 -> PNG (deterministic: fixed compression level, no metadata)."""
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[y].tobytes() for y in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def _line(img: np.ndarray, a: np.ndarray, b: np.ndarray, colour: np.ndarray) -> None:
    n = int(max(abs(b - a).max(), 1)) + 1
    pts = np.rint(a[None] + (b - a)[None] * np.linspace(0, 1, n)[:, None]).astype(int)
    ok = (pts[:, 0] >= 0) & (pts[:, 0] < img.shape[1]) & (pts[:, 1] >= 0) & (pts[:, 1] < img.shape[0])
    img[pts[ok, 1], pts[ok, 0]] = colour


def thumbnail(take, body) -> np.ndarray:
    """(H, W, 3) uint8 side view of ``take`` (see the module docstring)."""
    t = take.n_frames
    idx = np.linspace(0, t - 1, N_POSES).round().astype(int)
    b = take.betas.reshape(1, -1).expand(len(idx), -1)
    with torch.no_grad():
        j = body.joints(b, take.pose[idx], take.transl[idx])[:, :BODY_JOINTS].numpy()   # (P, 22, 3)
    obj = take.obj_transl[idx].numpy()                                                  # (P, 3)
    start, goal = j[0, 0, [0, 2]], obj[0, [0, 2]]
    d = goal - start
    d = d / max(float(np.linalg.norm(d)), 1e-6)
    u = lambda p: (p[..., [0, 2]] - start) @ d
    us, vs = np.concatenate([u(j).ravel(), u(obj)]), np.concatenate([j[..., 1].ravel(), obj[:, 1]])
    lo, hi = np.array([us.min(), 0.0]), np.array([us.max(), max(vs.max(), 1.0)])
    scale = 0.9 * min(W / max(hi[0] - lo[0], 1e-3), H / max(hi[1] - lo[1], 1e-3))
    off = np.array([W, H]) / 2 - scale * (lo + hi) / 2

    def px(uu: np.ndarray, vv: np.ndarray) -> np.ndarray:
        return np.stack([scale * uu + off[0], H - 1 - (scale * vv + off[1])], -1)
    img = np.full((H, W, 3), 250, np.uint8)
    img[int(H - 1 - off[1]):, :] = 226                                                   # the floor
    for k in range(len(idx)):
        shade = np.array([200, 200, 210]) - k * np.array([40, 40, 25])
        p = px(u(j[k]), j[k, :, 1])
        for c in range(1, BODY_JOINTS):
            _line(img, p[PARENTS[c]], p[c], shade.astype(np.uint8))
        o = px(u(obj[k]), obj[k, 1])
        y0, x0 = int(o[1]), int(o[0])
        img[max(y0 - 2, 0):y0 + 3, max(x0 - 2, 0):x0 + 3] = (230, 85, 13)
    return img


def contact_sheet(thumbs: list[Path], out: Path, columns: int = 4) -> Path | None:
    """Tile the thumbnails (PNG files written by ``write_thumbnail``) into one PNG."""
    imgs = [read_png(p) for p in thumbs if p.is_file()]
    if not imgs:
        return None
    rows = (len(imgs) + columns - 1) // columns
    sheet = np.full((rows * (H + 4), columns * (W + 4), 3), 255, np.uint8)
    for i, im in enumerate(imgs):
        r, c = divmod(i, columns)
        sheet[r * (H + 4) + 2:r * (H + 4) + 2 + H, c * (W + 4) + 2:c * (W + 4) + 2 + W] = im
    from ..io_utils import atomic_write_bytes
    return atomic_write_bytes(out, png_bytes(sheet))


def read_png(path: Path) -> np.ndarray:
    """Read back a PNG written by :func:`png_bytes` (8-bit RGB, filter 0 only)."""
    data = path.read_bytes()
    w, h = struct.unpack(">II", data[16:24])
    pos, idat = 8, b""
    while pos < len(data):
        n = struct.unpack(">I", data[pos:pos + 4])[0]
        if data[pos + 4:pos + 8] == b"IDAT":
            idat += data[pos + 8:pos + 8 + n]
        pos += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 3 * w + 1)
    return raw[:, 1:].reshape(h, w, 3).copy()

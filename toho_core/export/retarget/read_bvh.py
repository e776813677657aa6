"""Read a rig's skeleton from a BVH file's HIERARCHY (CMU-style and other motion-capture rigs).

A BVH skeleton's rest pose is its OFFSETs with no rotation; ``End Site`` tips are not bones. BVH
says nothing of units: offsets are read as centimetres when the legs come out longer than
:data:`CM_IF_LEGS_OVER` units (CMU's and most tools' files), else as metres. Y is up, as in every
BVH writer we know of; the facing is found from the hips as for any rig (:mod:`.align`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import InputError
from .skeleton import TargetSkeleton

CM_IF_LEGS_OVER = 3.0
MAX_BYTES = 64 * 2 ** 20


def _hierarchy(text: str, where: str) -> tuple[list[str], list[int], np.ndarray]:
    tok = text.replace("{", " { ").replace("}", " } ").split()
    if not tok or tok[0] != "HIERARCHY":
        raise InputError(f"{where} is not a BVH file (it does not start with HIERARCHY)")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    stack: list[int] = []          # bone index per open brace (-1 for an End Site)
    pending: int | None = None
    i = 1
    try:
        while i < len(tok) and tok[i] != "MOTION":
            t = tok[i]
            if t in ("ROOT", "JOINT"):
                parent = next((b for b in reversed(stack) if b >= 0), -1)
                names.append(tok[i + 1])
                parents.append(parent)
                offsets.append([0.0, 0.0, 0.0])
                pending = len(names) - 1
                i += 2
            elif t == "End":
                pending = -1
                i += 2
            elif t == "{":
                stack.append(-2 if pending is None else pending)
                pending = None
                i += 1
            elif t == "}":
                stack.pop()
                i += 1
            elif t == "OFFSET":
                if stack and stack[-1] >= 0:
                    offsets[stack[-1]] = [float(x) for x in tok[i + 1:i + 4]]
                i += 4
            elif t == "CHANNELS":
                i += 2 + int(tok[i + 1])
            else:
                raise InputError(f"{where}: unexpected '{t}' in the HIERARCHY")
    except (IndexError, ValueError):
        raise InputError(f"{where}: the HIERARCHY is cut short or has a malformed OFFSET/CHANNELS") from None
    if stack:
        raise InputError(f"{where}: the HIERARCHY's braces do not close")
    return names, parents, np.asarray(offsets, dtype=np.float64).reshape(-1, 3)


def read_bvh_skeleton(path: Path) -> TargetSkeleton:
    """The skeleton of a BVH rig in our frame (InputError: unreadable, no joints)."""
    where = f"the rig '{path.name}'"
    if path.stat().st_size > MAX_BYTES:
        raise InputError(f"{where} is over {MAX_BYTES // 2 ** 20} MB; a rig's HIERARCHY is small")
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except (UnicodeDecodeError, OSError) as e:
        raise InputError(f"cannot read {where} as BVH text: {e}") from e
    names, parents, off = _hierarchy(text, where)
    if not names:
        raise InputError(f"{where} has no skeleton: its HIERARCHY holds no ROOT or JOINT")
    pos = off.copy()
    for b, p in enumerate(parents):
        if p >= 0:
            pos[b] = pos[p] + off[b]
    legs = [b for b, n in enumerate(names) if n.casefold().endswith(("upleg", "leg", "foot"))]
    span = float(np.ptp(pos[legs, 1])) if legs else float(np.ptp(pos[:, 1]))
    if span > CM_IF_LEGS_OVER:
        pos = pos * 0.01
    world = np.tile(np.eye(4), (len(names), 1, 1))
    world[:, :3, 3] = pos
    return TargetSkeleton(tuple(names), np.array(parents), world, source=path.name)

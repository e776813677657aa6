"""Corpus check (``toho data check``): read every sequence through the GRAB loader, count, and
measure quality (here, not in ``data``: it runs the quality suite, which reads the data layer).

Nothing is dropped silently: a file that cannot be read or mapped goes into ``unreadable`` with
the reason. Figures (see data/quality.py): skating ratio over all frames, contact ratio over the
manipulation frames (grasp frame to release or end), penetration mean over manipulation frames and
max over all frames, and the number of frames where the object floats.
"""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

import torch

from ..data.grab import grab_files, load_grab_sequence
from ..data.quality import SequenceQuality, sequence_quality, summarize
from ..errors import InputError, TohoError
from ..tasks import TASKS
from .corpus import corpus_summary, sequence_report

_W: dict = {}


def _init(body_spec: str | None) -> None:
    """Per process: the body, and SMPL-X's hand components when a real SMPL-X folder is given
    (GRAB stores PCA hand poses)."""
    from ..data.grab import hand_components_from_smplx
    from ..data.synth.writer import load_body_spec
    torch.set_num_threads(1)
    _W["body"] = load_body_spec(body_spec)
    _W["hands"] = None
    if body_spec and body_spec != "fixture":
        try:
            _W["hands"] = hand_components_from_smplx(body_spec)
        except TohoError:
            pass


def _one(path: str) -> tuple[str, dict | None, SequenceQuality | None, str | None]:
    body = _W["body"]
    try:
        seq = load_grab_sequence(path, body, hand_components=_W.get("hands"))
        q = sequence_quality(seq, body)
        report = sequence_report(seq, body)    # the quality suite, as toho eval quality runs it
    except TohoError as e:
        return path, None, None, str(e)
    except (ValueError, KeyError, IndexError, OSError) as e:  # anything a bad file can provoke
        return path, None, None, f"{type(e).__name__}: {e}"
    return path, {"task": seq.task, "object": seq.object_name, "subject": seq.subject,
                  "quality": report}, q, None


def check_corpus(folder: str | os.PathLike, body_spec: str | None = None, workers: int = 1,
                 limit: int | None = None, progress: bool = True) -> dict:
    """The ``toho data check`` report as a dict (JSON-ready)."""
    from tqdm import tqdm
    files = [str(f) for f in grab_files(folder)]
    if not files:
        raise InputError(f"{folder}: no sequences found; a GRAB-layout corpus holds "
                         "s1..s10/<object>_<intent>_<n>.npz (toho data synth writes one)")
    if limit is not None:
        files = files[:limit]
    results = []
    if workers <= 1:
        _init(body_spec)
        results = [_one(f) for f in tqdm(files, desc="check", unit="seq", disable=not progress)]
    else:
        import multiprocessing as mp
        with mp.get_context("spawn").Pool(workers, initializer=_init, initargs=(body_spec,)) as pool:
            results = list(tqdm(pool.imap(_one, files), total=len(files), desc="check", unit="seq",
                                disable=not progress))
    ok = [(p, m, q) for p, m, q, err in results if err is None and m is not None and q is not None]
    per_task = Counter(m["task"] for _, m, _ in ok)
    per_object = Counter(m["object"] for _, m, _ in ok)
    figures = summarize([q for _, _, q in ok])
    return {
        "folder": str(Path(folder)),
        "sequences": len(ok),
        "per_task": {t: per_task.get(t, 0) for t in TASKS},
        "per_object": dict(sorted(per_object.items())),
        "skating_ratio": figures["skating_ratio"],
        "contact_ratio": figures["contact_ratio"],
        "penetration_mean_m": figures["penetration_mean_m"],
        "penetration_max_m": figures["penetration_max_m"],
        "float_frames": figures["float_frames"],
        "frames": figures.get("frames", 0),
        "manipulation_frames": figures.get("manipulation_frames", 0),
        "quality": corpus_summary([m["quality"] for _, m, _ in ok]),
        "unreadable": [{"path": p, "reason": err} for p, _, _, err in results if err is not None],
    }

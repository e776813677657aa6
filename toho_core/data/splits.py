"""Train/test splits by held-out object or held-out subject, for GRAB and for our corpus.

GRAB's default object split tests on mug, wineglass, camera, binoculars, fryingpan, toothpaste;
SAGA's subject split trains on s1-s8 and tests on s9-s10. Our corpus uses the same names where it
has them (mug, wineglass, fryingpan are in our library), and subjects s1..sK whose number ends in
9 or 0 are test subjects (s9, s10, s19, s20, ...): for K = 10 that is exactly SAGA's split.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from collections.abc import Sequence as Seq

GRAB_TEST_OBJECTS: tuple[str, ...] = ("mug", "wineglass", "camera", "binoculars", "fryingpan",
                                      "toothpaste")
GRAB_TRAIN_SUBJECTS = tuple(f"s{i}" for i in range(1, 9))
GRAB_TEST_SUBJECTS = ("s9", "s10")
SPLIT_MODES = ("object", "subject")


def is_test_subject(subject: str, test_subjects: Iterable[str] | None = None) -> bool:
    """Held out? Explicit list if given, else subjects numbered ...9 or ...0."""
    if test_subjects is not None:
        return subject in set(test_subjects)
    m = re.fullmatch(r"s(\d+)", subject)
    return m is not None and int(m.group(1)) % 10 in (9, 0)


def is_test_object(obj_name: str, test_objects: Iterable[str] | None = None) -> bool:
    return obj_name in set(GRAB_TEST_OBJECTS if test_objects is None else test_objects)


def split_indices(objects: Seq[str], subjects: Seq[str], mode: str = "object",
                  test_objects: Iterable[str] | None = None,
                  test_subjects: Iterable[str] | None = None) -> tuple[list[int], list[int]]:
    """(train, test) indices of sequences given their object names and subjects."""
    if mode not in SPLIT_MODES:
        raise ValueError(f"split mode must be one of {SPLIT_MODES}, got {mode!r}")
    train: list[int] = []
    test: list[int] = []
    for i, (o, s) in enumerate(zip(objects, subjects)):
        held = is_test_object(o, test_objects) if mode == "object" else is_test_subject(s, test_subjects)
        (test if held else train).append(i)
    return train, test

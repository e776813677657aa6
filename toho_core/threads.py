"""Same seed, same motion, whatever the machine's core count.

Multi-threaded reductions sum in another order than single-threaded ones; the grasp refinement
amplifies such last-bit differences into another grasp. Everything a generated motion depends on
(the body model's cached tensors, the networks' weights, the generation itself) is therefore
computed on one intra-op thread.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterator

import torch


@contextlib.contextmanager
def intra_op_threads(n: int | None) -> Iterator[None]:
    """Run the block on ``n`` intra-op threads, restored after (None: leave the setting alone)."""
    before = torch.get_num_threads()
    if n:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        if n:
            torch.set_num_threads(before)


def single_threaded(fn: Callable) -> Callable:
    """Run ``fn`` on one intra-op thread (restored after). A multi-threaded reduction sums in
    another order, and the grasp refinement amplifies such last-bit differences into another
    grasp: without this the same seed gives another motion on a machine with another core count."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with intra_op_threads(1):
            return fn(*args, **kwargs)
    return wrapper

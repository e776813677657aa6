"""Same seed, same motion, whatever the machine's core count.

Multi-threaded reductions sum in another order than single-threaded ones; the grasp refinement
amplifies such last-bit differences into another grasp. Everything a generated motion depends on
(the body model's cached tensors, the networks' weights, the generation itself) is therefore
computed on one intra-op thread.
"""

from __future__ import annotations

import functools
from typing import Callable

import torch


def single_threaded(fn: Callable) -> Callable:
    """Run ``fn`` on one intra-op thread (restored after). A multi-threaded reduction sums in
    another order, and the grasp refinement amplifies such last-bit differences into another
    grasp: without this the same seed gives another motion on a machine with another core count."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        before = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            return fn(*args, **kwargs)
        finally:
            torch.set_num_threads(before)
    return wrapper

"""Wall-time helpers shared by the benchmark scripts."""

from __future__ import annotations

import statistics
import time
from typing import Callable, Sequence

import jax


def alternating(calls: Sequence[Callable[[], object]], repeats: int) -> list:
    """Median wall time of each call, the calls made in turn `repeats` times (after a
    first, untimed call each), so that a change of the machine's load hits them alike."""
    for call in calls:
        jax.block_until_ready(call())
    times = [[] for _ in calls]
    for _ in range(repeats):
        for call, out in zip(calls, times):
            t0 = time.perf_counter()
            jax.block_until_ready(call())
            out.append(time.perf_counter() - t0)
    return [statistics.median(t) for t in times]

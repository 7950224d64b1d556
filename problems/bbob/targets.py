"""COCO's target levels on bbob, as values of f that the accounting compares with.

COCO's observer (`coco_observer.c`, its log-target trigger) logs the error
`f - fopt` of a new best each time it enters a new level: the level of an error e is
`ceil(20 log10 e)` (20 per decade), errors at or below the precision 1e-8 counted at
it. cocopp reads a run's runtime to a target from the first logged line whose error
reaches it, so the runtimes it reads are the evaluations at which the levels were
first entered.

`values(fopt)` turns the levels 10^(k/20), k from `TOP` down to `BOTTOM` (1e8 down to
the precision), into values of f: `values(fopt)[i]` is the largest double f whose
error `f - fopt`, rounded as COCO's double subtraction rounds it, has a level at most
`TOP - i`. So `f <= values(fopt)[i]` exactly when COCO's trigger puts f at that level
or below, and the evaluation that first reached `values(fopt)[i]` (what the
optimizers' accounting records, `Problem.targets`) is the one at which COCO's
observer, fed the same values, writes the line that cocopp reads for the targets of
that level. Levels above 1e8 are not recorded (cocopp's figures use targets from
1e2 down to 1e-8).
"""

from __future__ import annotations

import functools
import math
import struct

import numpy as np

PRECISION = 1e-8  # COCO's final target, the `Precision` of the .info header
PER_DECADE = 20  # COCO's number_target_triggers
TOP = 8 * PER_DECADE  # the highest level recorded: errors up to 1e8
BOTTOM = -8 * PER_DECADE  # the precision's level


def log_level(error: float) -> int:
    """The level of an error, as COCO's log-target trigger computes it: ceil(20 log10
    error), errors below the precision counted at it (0 just below it)."""
    if error <= 0.0:  # COCO's negative branch only matters for unknown optima
        value = PRECISION / 10.0 if error == 0.0 else PRECISION
    else:
        value = max(error, PRECISION)
    return int(math.ceil(math.log10(value) * PER_DECADE))


def _key(x: float) -> int:
    """The double x as an integer, in the order of the doubles (0.0 and -0.0 one)."""
    i = struct.unpack("<q", struct.pack("<d", x))[0]
    return i if i >= 0 else -(i & 0x7FFF_FFFF_FFFF_FFFF)


def _double(k: int) -> float:
    bits = k if k >= 0 else (-k) | (1 << 63)
    return struct.unpack("<d", struct.pack("<Q", bits))[0]


def _largest(below, start: float) -> float:
    """The largest double x with `below(x)` (monotone: true up to some x), searched
    from `start` over the doubles in order (a bracket doubling its width, then
    bisection)."""
    s = _key(start)
    step = 1
    if below(start):
        lo = s
        while below(_double(lo + step)):
            lo, step = lo + step, 2 * step
        hi = lo + step
    else:
        hi = s
        while not below(_double(hi - step)):
            hi, step = hi - step, 2 * step
        lo = hi - step
    while hi - lo > 1:  # below(lo), not below(hi)
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if below(_double(mid)) else (lo, mid)
    return _double(lo)


@functools.lru_cache(maxsize=None)
def error_bounds() -> tuple:
    """Per level k from TOP down to BOTTOM: the largest error whose level is <= k."""
    return tuple(_largest(lambda e, k=k: log_level(e) <= k, 10.0 ** (k / PER_DECADE))
                 for k in range(TOP, BOTTOM - 1, -1))


def values(fopt: float) -> np.ndarray:
    """The targets of a problem with optimum value `fopt`, as values of f (float64,
    decreasing): the largest f with `level(f - fopt) <= k` for each level k."""
    fopt = float(fopt)
    return np.array([_largest(lambda f, b=bound: f - fopt <= b, fopt + bound)
                     for bound in error_bounds()], np.float64)

"""What the baselines share beyond `edmo_jax.core`: progress, repair and DE operators.

Every baseline module is `Config` (a frozen dataclass registered as a pytree:
shape-determining fields static, float hyper-parameters leaves), `PHASES`, `State`
(with `.population`, `.fitness`, `.tracker`), `init`, `step` and `run`, exactly as
`edmo_jax.edmo`. The helpers here keep that plumbing, and the operators that the
three differential-evolution baselines (DE, L-SHADE, LSHADE-cnEpSin) use, in one
place.
"""

from __future__ import annotations

from typing import Callable, Optional, Sequence

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, bounds, loop

# The boundary handling of JADE, SHADE and L-SHADE: a coordinate past a bound is
# put half-way between the bound and the parent's coordinate.
MIDPOINT = "midpoint"


def drawn_population(draw: Callable, problem, config, n_phases: int, phase: int,
                     population: Optional[jax.Array] = None):
    """`loop.initial_population` with an algorithm's own draw: `draw()`'s
    `(pop_size, D)` points, or the warm start `population`, evaluated in `phase`
    on a fresh tracker. Returns `(x, f, tracker)`."""
    x = draw() if population is None else loop.given_population(problem, population,
                                                                 config.pop_size)
    tracker = accounting.new_tracker(n_phases, problem.dim, x.dtype)
    f, tracker = accounting.evaluate(problem, tracker, x, phase, config.max_evals)
    return x, f, tracker


# -- DE and selection helpers --------------------------------------------------

def progress_after(tracker: accounting.Tracker, config) -> jax.Array:
    """Fraction of the budget used once the current iteration is done: `(t + 1) / T`,
    or `evals / max_evals` (read after the iteration's evaluations)."""
    if config.max_evals is None:
        return jnp.minimum((tracker.iteration + 1) / config.max_iters, 1.0)
    return accounting.progress(tracker, config)


def repair(x, parent, problem, method: str, key: Optional[jax.Array]):
    """`bounds.repair`, plus "midpoint": `(bound + parent) / 2` for a coordinate past
    the bound (JADE, SHADE, L-SHADE). `parent` must lie in the box."""
    if method != MIDPOINT:
        return bounds.repair(x, problem.lower, problem.upper, method, key)
    lo, up = problem.lower, problem.upper
    x = jnp.where(jnp.isfinite(x), x, parent)
    x = jnp.where(x < lo, 0.5 * (lo + parent), x)
    x = jnp.where(x > up, 0.5 * (up + parent), x)
    return jnp.clip(x, lo, up)


# -- DE operators ---------------------------------------------------------------------

def randint_below(key, shape, m) -> jax.Array:
    """Uniform integers in `[0, m)` with a traced `m >= 1`."""
    u = jax.random.uniform(key, shape)
    return jnp.minimum(jnp.floor(u * m).astype(jnp.int32), jnp.asarray(m, jnp.int32) - 1)


def distinct_index(key, m, exclude: Sequence[jax.Array]) -> jax.Array:
    """Per row, an index uniform in `[0, m)` minus the row's `exclude` indices
    (distinct, each in `[0, m)`; `m > len(exclude)`)."""
    k = randint_below(key, exclude[0].shape, m - len(exclude))
    excl = jnp.sort(jnp.stack(exclude, axis=-1), axis=-1)
    for j in range(len(exclude)):  # skip past the excluded, in increasing order
        k = k + (k >= excl[..., j])
    return k


def binomial_crossover(key, x, v, cr) -> jax.Array:
    """`u_j = v_j` where `rand < CR_i` or `j = j_rand`, else `x_j` (rows of `(n, D)`)."""
    k_mask, k_j = jax.random.split(key)
    n, d = x.shape
    j_rand = jax.random.randint(k_j, (n,), 0, d)
    take = (jax.random.uniform(k_mask, (n, d), x.dtype) < jnp.reshape(cr, (-1, 1))) | (
        jnp.arange(d)[None, :] == j_rand[:, None])
    return jnp.where(take, v, x)


def lehmer_mean(s, w) -> jax.Array:
    """Weighted Lehmer mean `sum(w s^2) / sum(w s)` (0 weights drop an entry)."""
    return jnp.sum(w * s * s) / jnp.maximum(jnp.sum(w * s), jnp.finfo(s.dtype).tiny)

"""The moves of the original Dwarf Mongoose Optimizer (paper Section 3, Eq. 2-8).

Reference semantics: the authors' MATLAB `DMOA.m` (Agushaka, Ezugwu & Abualigah,
CMAME 391, 2022), with the readings recorded in `docs/algorithm.md`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def alpha_logits(fitness: jax.Array) -> jax.Array:
    """Log-weights of the alpha roulette, `F_i = exp(-f_i / mean(f))` (Eq. 2).

    The paper prints `fit_i / sum(fit)`; the reference code uses the exponential.
    We divide by `|mean f|` over the finite values so that a negative mean cannot
    turn the preference towards the worst; for positive fitness this is exactly
    the reference. Non-finite fitness gets probability zero.
    """
    finite = jnp.isfinite(fitness)
    safe = jnp.where(finite, fitness, 0.0)
    mean = jnp.sum(safe) / jnp.maximum(jnp.sum(finite), 1)
    scale = jnp.maximum(jnp.abs(mean), jnp.finfo(fitness.dtype).tiny)
    logits = -(safe - jnp.min(jnp.where(finite, fitness, jnp.inf))) / scale
    return jnp.where(finite, logits, -jnp.inf)


def alpha_roulette(key: jax.Array, fitness: jax.Array, n_draws: int) -> jax.Array:
    """`n_draws` independent roulette draws of Eq. 2's alpha, `P(i) = F_i / sum F`,
    with `F = exp(alpha_logits(fitness))` (the largest weight is 1: nothing overflows).

    Inverse CDF, as DMOA.m's `RouletteWheelSelection`: one uniform per draw. The same
    distribution as `jax.random.categorical(key, alpha_logits(fitness))`, whose
    Gumbel-max trick draws an `(n_draws, n)` table and takes two logarithms of each
    entry (docs/algorithm.md, "Random draws").
    """
    weights = jnp.exp(alpha_logits(fitness))
    return inverse_cdf(weights, jax.random.uniform(key, (n_draws,), weights.dtype))


def inverse_cdf(weights: jax.Array, u: jax.Array) -> jax.Array:
    """For each `u` in `[0, 1)`, the first index whose interval of the cumulative
    weights holds `u * sum(weights)`: index `i` has probability `weights_i / sum`.

    A zero weight is never chosen, whatever the order in which XLA sums the prefix:
    only members with a positive weight have an interval end (the running maximum of
    their cumulative sums, so the ends are sorted), and `u * total < total` for every
    `u` that `jax.random.uniform` gives (its largest, 1 - ulp, times `total` rounds
    below `total`). With every weight zero (no finite fitness) the index is the last.
    """
    ends = jax.lax.cummax(jnp.where(weights > 0, jnp.cumsum(weights), -jnp.inf))
    total = jnp.maximum(ends[-1], 0.0)
    # n comparisons per draw, no loop: the same index as the default binary search
    # (a while loop in the program), for a smaller program.
    i = jnp.searchsorted(ends, u * total, side="right", method="compare_all")
    return jnp.minimum(i, weights.shape[0] - 1)


def partner_indices(key: jax.Array, i: jax.Array, n: int) -> jax.Array:
    """A uniformly random `k != i` for each entry of `i` (Eq. 3's `x_rand`)."""
    k = jax.random.randint(key, i.shape, 0, n - 1)
    return jnp.where(k >= i, k + 1, k)


def food_source(key: jax.Array, x_i: jax.Array, x_k: jax.Array, peep: float) -> jax.Array:
    """Eq. 3: `x_i + phi * (x_i - x_k)`, `phi = (peep / 2) U(-1, 1)` per dimension."""
    phi = (peep / 2.0) * jax.random.uniform(key, x_i.shape, x_i.dtype, -1.0, 1.0)
    return x_i + phi * (x_i - x_k)


def sleeping_mound(f_new: jax.Array, f_old: jax.Array, use_abs: bool = True) -> jax.Array:
    """Eq. 4: `sm_i = (f_new - f_old) / max(|f_new|, |f_old|)`, in [-2, 2].

    `use_abs=False` is the reference code's `max(f_new, f_old)`. 0/0 gives 0; a
    non-finite value gives +1 (worse) or -1 (better) instead of NaN.
    """
    denom = jnp.maximum(jnp.abs(f_new), jnp.abs(f_old)) if use_abs else jnp.maximum(f_new, f_old)
    sm = jnp.where(denom != 0, (f_new - f_old) / jnp.where(denom != 0, denom, 1.0), 0.0)
    sm = jnp.where(jnp.isfinite(f_new), sm, 1.0)
    sm = jnp.where(jnp.isfinite(f_old) | ~jnp.isfinite(f_new), sm, -1.0)
    return jnp.clip(jnp.nan_to_num(sm), -2.0, 2.0)


DIRECTION_READINGS = ("signed", "convex")


def direction_vector(x: jax.Array, sm: jax.Array, reading: str = "signed") -> jax.Array:
    """Eq. 6 (garbled in print), shape `(D,)`:

    - "signed": `M = sum_i sm_i x_i / sum_i |sm_i|`, the printed product
      `X_i sm_i` with its sign; with mixed signs (as the sm always have) this
      leaves the population's convex hull;
    - "convex": `M = sum_i |sm_i| x_i / sum_i |sm_i|`, a weighted centre inside it.

    The population mean when all `sm_i` vanish.
    """
    weight = jnp.sum(jnp.abs(sm))
    centre = jnp.mean(x, axis=0)
    w = jnp.abs(sm) if reading == "convex" else sm
    weighted = jnp.sum(w[:, None] * x, axis=0) / jnp.where(weight > 0, weight, 1.0)
    return jnp.where(weight > 0, weighted, centre)


def mobility(progress: jax.Array) -> jax.Array:
    """Eq. 7: `CF = (1 - t/T)^(2 t/T)`, the group's mobility (1 at start, 0 at end)."""
    return jnp.power(1.0 - progress, 2.0 * progress)


def scout_move(key: jax.Array, x: jax.Array, m: jax.Array, cf: jax.Array,
               retreat: jax.Array) -> jax.Array:
    """Eq. 8: `x -/+ CF * phi * rand * (x - M)`; `retreat` picks the minus sign.

    `phi ~ U(-1, 1)` per dimension and `rand ~ U(0, 1)` per individual.
    """
    k_phi, k_r = jax.random.split(key)
    phi = jax.random.uniform(k_phi, x.shape, x.dtype, -1.0, 1.0)
    r = jax.random.uniform(k_r, x.shape[:1] + (1,), x.dtype)
    step = cf * phi * r * (x - m)
    return jnp.where(retreat, x - step, x + step)

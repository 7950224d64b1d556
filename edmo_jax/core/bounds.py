"""Boundary handling: every point an optimizer evaluates lies in `[lower, upper]`.

Methods (the `boundary` option of every config):

- ``"clip"`` (default): project onto the box, `min(max(x, lb), ub)`. The reference
  MATLAB DMO clips too; it keeps a move's direction and costs nothing.
- ``"reflect"``: mirror the excess back into the box (repeatedly, so any excess
  lands inside); keeps points off the faces, useful when optima are interior.
- ``"random"``: resample the offending coordinates uniformly in the box.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

METHODS = ("clip", "reflect", "random")


def check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"unknown boundary handling {method!r}; valid: {list(METHODS)}")


def repair(x: jax.Array, lower: jax.Array, upper: jax.Array, method: str = "clip",
           key: jax.Array | None = None) -> jax.Array:
    """Bring `x (..., D)` into the box with `method`; `key` is needed for "random".

    Non-finite coordinates (from a degenerate move) are resampled uniformly for
    "random" and replaced by the box centre otherwise, so nothing non-finite ever
    reaches a position.
    """
    finite = jnp.isfinite(x)
    x = jnp.where(finite, x, 0.5 * (lower + upper))
    if method == "clip":
        return jnp.clip(x, lower, upper)
    if method == "reflect":
        width = upper - lower
        # Unfold onto a period of 2*width: the image of x under repeated mirroring.
        y = jnp.mod(x - lower, 2.0 * width)
        y = jnp.where(y > width, 2.0 * width - y, y)
        return jnp.clip(lower + y, lower, upper)
    if method == "random":
        if key is None:
            raise ValueError('boundary="random" needs a key')
        fresh = jax.random.uniform(key, x.shape, x.dtype, lower, upper)
        outside = (x < lower) | (x > upper) | ~finite
        return jnp.where(outside, fresh, x)
    check_method(method)
    raise AssertionError  # unreachable

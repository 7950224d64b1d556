"""Bio-phototactic dynamic focusing search strategy, BDFSS (paper Section 4.3,
Eq. 17-20)."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def _extremes(fitness: jax.Array):
    finite = jnp.isfinite(fitness)
    best = jnp.min(jnp.where(finite, fitness, jnp.inf))
    worst = jnp.max(jnp.where(finite, fitness, -jnp.inf))
    return best, worst


def light_field(fitness: jax.Array, f_best: jax.Array, f_worst: jax.Array, i_max) -> jax.Array:
    """Eq. 17: `I = (f - f_worst) / (f_best - f_worst) * I_max`.

    The best maps to `I_max`, the worst to 0. When `f_best == f_worst` every
    individual is equally bright (`I_max`); non-finite fitness is dark (0).
    """
    span = f_best - f_worst
    i = jnp.where(span != 0, (fitness - f_worst) / jnp.where(span != 0, span, 1.0), 1.0)
    return jnp.where(jnp.isfinite(fitness), jnp.clip(i, 0.0, 1.0) * i_max, 0.0)


def population_light(fitness: jax.Array, i_max) -> jax.Array:
    """Eq. 17 over a population, with its own best and worst."""
    best, worst = _extremes(fitness)
    return light_field(fitness, best, worst, i_max)


def sensitivity(light: jax.Array, i_max, alpha_min, alpha_max) -> jax.Array:
    """Eq. 18: `alpha_i = alpha_min + (alpha_max - alpha_min) I_i / I_max`."""
    return alpha_min + (alpha_max - alpha_min) * light / i_max


def fd_gradient(f_plus: jax.Array, f_minus: jax.Array, delta: jax.Array,
                f_best: jax.Array, f_worst: jax.Array, i_max) -> jax.Array:
    """Eq. 19: `dI/dx_k ~ (I(x + delta e_k) - I(x - delta e_k)) / (2 delta)`.

    I is affine in f (Eq. 17), so this is the central difference of f times
    `I_max / (f_best - f_worst)`; no clipping of I, which would flatten the
    gradient outside the population's range. Zero where a value is missing.
    """
    span = f_best - f_worst
    scale = jnp.where(span != 0, i_max / jnp.where(span != 0, span, 1.0), 0.0)
    g = (f_plus - f_minus) / (2.0 * delta) * scale
    return jnp.where(jnp.isfinite(g), g, 0.0)


def autodiff_gradient(objective, params, x: jax.Array, f_best, f_worst, i_max) -> jax.Array:
    """`jax.grad` of the light field `I(x)` of Eq. 17, for a differentiable objective."""
    span = f_best - f_worst
    scale = jnp.where(span != 0, i_max / jnp.where(span != 0, span, 1.0), 0.0)
    g = jax.vmap(jax.grad(objective, argnums=1), in_axes=(None, 0))(params, x) * scale
    return jnp.where(jnp.isfinite(g), g, 0.0)


def unit_direction(g: jax.Array) -> jax.Array:
    """The gradient scaled to unit max-norm per row (zero rows stay zero).

    Eq. 20 adds `xi * dI/dx` to a displacement. Eq. 17 divides by `f_best -
    f_worst`, so the raw gradient does not change when f is scaled or shifted; it
    is in light per unit of x, about `I_max` over the population's spread, and so
    depends on the units of x and on that spread (tiny while the population is
    spread, large once it has collapsed). The "scaled" reading uses only its
    direction and gives it the length `light_step (ub - lb)`.
    """
    norm = jnp.max(jnp.abs(g), axis=-1, keepdims=True)
    return jnp.where(norm > 0, g / jnp.where(norm > 0, norm, 1.0), 0.0)


def hybrid_factor(progress: jax.Array) -> jax.Array:
    """`xi = 0.5 (1 - t/T)`, the hybrid perturbation factor of Eq. 20."""
    return 0.5 * (1.0 - progress)


PHI_READINGS = ("symmetric", "positive", "mound")
TERM_READINGS = ("scaled", "literal")


def phototaxis_factor(key: jax.Array, shape, dtype, reading: str, mound=None) -> jax.Array:
    """Eq. 20's factor `varphi`, by reading (docs/algorithm.md):

    - "symmetric": `U(-1, 1)` per dimension, Eq. 3's `phi` (no expected direction);
    - "positive": `U(0, 1)` per dimension (always towards the light);
    - "mound": the mean sleeping mound of Eq. 5 (`mound`, a scalar), whose glyph
      Eq. 20 prints; its sign is that of the scouts' mean loss.
    """
    if reading == "mound":
        return jnp.asarray(mound, dtype)
    low = -1.0 if reading == "symmetric" else 0.0
    return jax.random.uniform(key, shape, dtype, low, 1.0)


def gradient_term(xi: jax.Array, grad: jax.Array, unit: jax.Array, reading: str) -> jax.Array:
    """Eq. 20's `xi * dI/dx`: "literal" the raw gradient of Eq. 19 (units of light
    per unit of x: its size does not depend on the scale of f, which Eq. 17 divides
    out, but on the units of x and the population's spread); "scaled" its unit
    max-norm direction times the length `unit`."""
    if reading == "literal":
        return xi * grad
    return xi * unit_direction(grad) * unit


def sensitivity_term(xi: jax.Array, alpha: jax.Array, unit: jax.Array,
                     reading: str) -> jax.Array:
    """Eq. 20's `xi * alpha_i`, a scalar added to a displacement: "literal" as printed
    (the same number on every coordinate); "scaled" times the length `unit`."""
    if reading == "literal":
        return xi * alpha[:, None]
    return xi * alpha[:, None] * unit


def hybrid_update(key: jax.Array, x: jax.Array, m: jax.Array, x_bright: jax.Array,
                  alpha: jax.Array, grad: jax.Array, cf: jax.Array, progress: jax.Array,
                  retreat: jax.Array, unit: jax.Array, phi: str = "symmetric", mound=None,
                  gradient: str = "scaled", sensitivity: str = "scaled") -> jax.Array:
    """Eq. 20, the hybrid-driven position update:

        retreat:   x - CF * varphi (x) (dX_social + xi * alpha_i)
        otherwise: x + CF * varphi (x) (dX_photo  + xi * dI/dx)

    with `dX_social = rand * (x - M)` (Eq. 8's term), `dX_photo = x_bright - x`
    (towards the brightest), `varphi` by `phototaxis_factor(phi)`, the two `xi`
    terms by `sensitivity_term` and `gradient_term`, and `unit = light_step *
    (ub - lb)` the length the "scaled" readings give them.
    """
    k_phi, k_r = jax.random.split(key)
    factor = phototaxis_factor(k_phi, x.shape, x.dtype, phi, mound)
    r = jax.random.uniform(k_r, x.shape[:1] + (1,), x.dtype)
    xi = hybrid_factor(progress)
    social = r * (x - m) + sensitivity_term(xi, alpha, unit, sensitivity)
    photo = (x_bright - x) + gradient_term(xi, grad, unit, gradient)
    return jnp.where(retreat, x - cf * factor * social, x + cf * factor * photo)

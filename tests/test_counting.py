"""EDMO's non-finite counts in the two settings of their issues: 0 for a finite
objective under an evaluation budget (where masked stencils once gave phantom
counts), and every evaluation of an all-NaN objective with the autodiff gradient.

The same two checks for every registered algorithm run on test_trace_warmstart.py's
one compiled program per algorithm (`test_nonfinite_count_is_exact` there)."""

import jax
import jax.numpy as jnp

import problems
from edmo_jax import edmo


def _sphere_or_nan(params, x):
    return jnp.where(params["nan"], jnp.nan, jnp.sum((x - 0.3) ** 2))


def _problem(nan: bool):
    return problems.Problem(_sphere_or_nan, {"nan": jnp.asarray(nan)}, -jnp.ones(3),
                            jnp.ones(3), name="sphere-or-nan")


def test_edmo_phantom_count_of_the_issue():
    p = problems.from_function(lambda x: jnp.sum(x ** 2), [-1.0] * 3, [1.0] * 3)
    res = jax.jit(edmo.run)(jax.random.key(0), p, edmo.Config(pop_size=10, max_evals=500))
    assert int(res.n_nonfinite) == 0 and int(res.n_evals) == 500


def test_edmo_autodiff_gradient_counts_its_forward_values():
    cfg = edmo.Config(pop_size=8, max_iters=3, gradient="autodiff")
    res = jax.jit(edmo.run)(jax.random.key(0), _problem(True), cfg)
    assert int(res.n_nonfinite) == int(res.n_evals)

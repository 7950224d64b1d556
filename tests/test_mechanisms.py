"""Mechanisms at the algorithm level: paired runs where a mechanism must show.

Each check runs the same seeds with the mechanism intact and broken, and asks for a
strong effect, so that it is deterministic (fixed seeds) and far from flaky.
"""

import jax
import jax.numpy as jnp
import numpy as np

import problems
from edmo_jax import edmo

D = 5
SEEDS = jax.random.split(jax.random.key(2024), 12)


def _quadratic(params, x):
    return jnp.sum(params["weights"] * (x - params["centre"]) ** 2)


def _stencils(params, x, delta):
    """f(x + delta_k e_k) and f(x - delta_k e_k); with `reverse` the two come back
    swapped, so the finite-difference light gradient (Eq. 19) points the wrong way
    while every value the algorithm sees is a true value of the objective."""
    steps = jnp.diag(delta)
    plus = jax.vmap(lambda s: _quadratic(params, x + s))(steps)
    minus = jax.vmap(lambda s: _quadratic(params, x - s))(steps)
    rev = params["reverse"]
    return jnp.where(rev, minus, plus), jnp.where(rev, plus, minus)


def _quadratic_problem(reverse):
    params = dict(weights=jnp.linspace(1.0, 10.0, D), centre=jnp.linspace(-30.0, 40.0, D),
                  reverse=reverse)
    return problems.Problem(_quadratic, params, -100.0 * np.ones(D), 100.0 * np.ones(D),
                            dim=D, axis_objective=_stencils, name="ill-conditioned quadratic",
                            optimum=0.0)


def test_true_light_gradient_beats_a_reversed_one():
    """BDFSS (Eq. 19-20) with EDMO-guided's gradient term (`"scaled"`) on a smooth
    ill-conditioned quadratic, BDMO, 12 paired seeds, 60 iterations: moving along the
    true light gradient ends far below moving against it. Under the readings that do
    not guide (phi ~ U(-1, 1), or the literal gradient term as printed) the sign is
    nearly irrelevant: tests/test_readings.py, rule 2 (c)."""
    cfg = edmo.preset("BDMO", pop_size=12, max_iters=60, gradient_term="scaled")
    runs = jax.jit(jax.vmap(
        lambda rev: jax.vmap(edmo.run, in_axes=(0, None, None))(SEEDS, _quadratic_problem(rev),
                                                                 cfg)))
    res = runs(jnp.array([False, True]))
    true, reversed_ = np.asarray(res.best_fitness)  # errors: f* = 0
    assert np.sum(true < reversed_) >= 11, (true, reversed_)
    assert np.median(true / reversed_) < 0.2, np.median(true / reversed_)


def _population_best_and_alpha_counter(cfg, problem, key):
    """Per iteration: the best fitness of the population (not of the run) and the
    alpha's failure counter before the exchange could act on it."""
    k_init, k_loop = jax.random.split(key)
    limit = round(cfg.exchange_factor * problem.dim * cfg.babysitters)

    def body(state, k):
        alpha_due = state.counters[jnp.argmin(state.fitness)] >= limit
        state, _ = edmo.step(state, k, problem, cfg)
        tr = state.tracker._replace(iteration=state.tracker.iteration + 1)
        return state._replace(tracker=tr), (jnp.min(state.fitness), alpha_due)

    state = edmo.init(k_init, problem, cfg)
    _, out = jax.lax.scan(body, state, jax.random.split(k_loop, cfg.max_iters))
    return (jnp.concatenate([jnp.min(state.fitness)[None], out[0]]), out[1])


def test_babysitter_exchange_never_restarts_the_alpha():
    """Every acceptance is greedy and the exchange spares the alpha (Section 3.3), so
    the population's best never gets worse, although the alpha's counter passes L."""
    p = _quadratic_problem(False)
    cfg = edmo.preset("DMO", pop_size=12, max_iters=40, exchange_factor=0.2)
    best, alpha_due = jax.jit(jax.vmap(
        lambda k: _population_best_and_alpha_counter(cfg, p, k)))(SEEDS[:4])
    best, alpha_due = np.asarray(best), np.asarray(alpha_due)
    assert np.all(np.diff(best, axis=1) <= 0)
    assert alpha_due.sum(axis=1).min() >= 5  # not vacuous: the alpha was often due

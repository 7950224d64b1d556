"""`run_traced` (the per-iteration Info), warm starts (`population=`) and exact
non-finite counts, for every registered algorithm: one compiled program per
algorithm runs two paired keys from a given population and from a random start on
a shifted sphere, and from a random start on the same objective made all-NaN.

The per-algorithm tests take the module-scoped fixture `runs`, so pytest runs them
grouped by algorithm and each program is compiled once, cheaply (fast_compile.py:
its tests compare values within the one program, and counts)."""

from typing import NamedTuple

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fast_compile
import problems
from reference_runs import small_pop
from edmo_jax import algorithms, edmo
from edmo_jax.baselines import cmaes, de, pso

D = 3
SHIFT = np.array([1.5, -2.0, 0.5])
ALGORITHMS = algorithms.available()
KEYS = jax.random.split(jax.random.key(7), 2)


def _sphere_or_nan(params, x):
    # one static objective for the sphere and its all-NaN twin: one program for both
    return jnp.where(params["nan"], jnp.nan, jnp.sum((x - SHIFT) ** 2))


def sphere(nan=False, lower=-5.0 * np.ones(D), upper=5.0 * np.ones(D)):
    """The shifted sphere on [-5, 5]^3, or (nan=True) the objective that is NaN everywhere."""
    return problems.Problem(_sphere_or_nan, {"nan": jnp.asarray(nan)}, lower, upper,
                            name="shifted sphere", dim=D, optimum=0.0)


SPHERE = sphere()
BUDGET = 100  # evaluations: every run spends exactly this many


def tiny_config(algo):
    return algo.config(pop_size=small_pop(algo.name, 8), max_evals=BUDGET)


def population_size(config) -> int:
    """The n of `init`'s population: the alpha group for DMO/EDMO, else pop_size."""
    return getattr(config, "n_foragers", config.pop_size)


def good_populations(config) -> np.ndarray:
    """Per key, n points within 0.01 of the optimum (inside the box)."""
    noise = jax.random.normal(jax.random.key(1), (len(KEYS), population_size(config), D))
    return np.asarray(SHIFT + 0.01 * noise)


class Runs(NamedTuple):
    """One algorithm's runs of both keys (leading axis): Results and Infos."""
    name: str
    warm: object  # from good_populations, on the sphere
    warm_info: object
    rand: object  # from a random start, on the sphere
    rand_info: object
    nan: object  # from a random start, on the all-NaN objective


def paired_runs(name) -> Runs:
    """Every run of `name` in one program. The random starts on the sphere and on
    the all-NaN objective are one trace, vmapped over (key, NaN flag) pairs: one
    batch axis (a second, nested vmap made XLA's compile of L-SHADE's program take
    minutes)."""
    algo = ALGORITHMS[name]
    config = tiny_config(algo)

    def program(keys, populations, nan):
        warm = jax.vmap(lambda k, p: algo.mod.run_traced(k, SPHERE, config, p))(keys, populations)
        rand = jax.vmap(lambda k, f: algo.mod.run_traced(k, sphere(f), config))(
            jnp.concatenate([keys, keys]), nan)
        return warm, rand

    nan = np.repeat([False, True], len(KEYS))
    (warm, warm_info), (rand, rand_info) = fast_compile.jit(program)(
        KEYS, good_populations(config), nan)
    finite, all_nan = (jax.tree.map(lambda a, s=s: a[s], rand)
                       for s in (slice(0, len(KEYS)), slice(len(KEYS), None)))
    return Runs(name, warm, warm_info, finite, jax.tree.map(lambda a: a[:len(KEYS)], rand_info),
                all_nan)


@pytest.fixture(scope="module", params=sorted(ALGORITHMS))
def runs(request) -> Runs:
    return paired_runs(request.param)


def test_trace_is_stacked_per_iteration_and_agrees_with_the_result(runs):
    """The Info of every iteration, stacked; the counts and the best-so-far per
    iteration are the Result's `evals` and `curve`, not repeated in Info."""
    algo = ALGORITHMS[runs.name]
    n_iters = algo.mod.n_iterations(SPHERE, tiny_config(algo))
    assert not {"n_evals", "best_fitness"} & set(algo.mod.Info._fields)
    for result, info in ((runs.warm, runs.warm_info), (runs.rand, runs.rand_info)):
        assert type(info) is algo.mod.Info
        chex.assert_tree_shape_prefix(info, (len(KEYS), n_iters))
        chex.assert_shape((result.evals, result.curve), (len(KEYS), n_iters))
        chex.assert_trees_all_equal(result.evals[:, -1], result.n_evals)
        chex.assert_trees_all_equal(result.curve[:, -1], result.best_fitness)


def test_warm_start_evaluates_exactly_the_given_points(runs):
    algo = ALGORITHMS[runs.name]
    config = tiny_config(algo)
    warm, rand = runs.warm, runs.rand
    pops = good_populations(config)
    init = list(algo.phases).index("init")
    np.testing.assert_array_equal(warm.evals_by_phase[:, init], population_size(config))
    chex.assert_trees_all_equal(warm.initial_best, jax.vmap(SPHERE)(pops).min(axis=1))
    np.testing.assert_array_equal(rand.evals_by_phase[:, init], warm.evals_by_phase[:, init])


def test_warm_start_beats_a_random_start_at_equal_budget(runs):
    warm, rand = runs.warm, runs.rand
    np.testing.assert_array_equal(warm.n_evals, BUDGET)  # equal evaluations
    np.testing.assert_array_equal(rand.n_evals, BUDGET)
    assert np.all(warm.best_fitness < rand.best_fitness), (warm.best_fitness, rand.best_fitness)


def test_nonfinite_count_is_exact(runs):
    """Under an evaluation budget (where masked stencils once gave phantom counts):
    0 for the finite sphere, every evaluation for the all-NaN objective, gradient
    passes included. (Moved here from test_counting.py, which ran `run` at N = 10
    and 500 evaluations in a program of its own; the counts are kept by the same
    Tracker whatever the budget, and `run_traced` is `run` with the trace kept.)"""
    finite, nan = runs.rand, runs.nan
    assert np.all(np.asarray(finite.n_nonfinite) == 0) and np.all(np.asarray(finite.n_evals) > 0)
    assert np.all(np.asarray(nan.n_nonfinite) == np.asarray(nan.n_evals))  # every value NaN
    assert np.all(np.asarray(nan.n_evals) > 0)


@pytest.mark.parametrize("name", ["DE", "CMA-ES", "PSO", "EDMO", "GD-Adam"])
def test_the_best_position_is_in_the_box_even_with_no_finite_value(name):
    """With nothing finite evaluated, best_fitness is +inf and best_position a point
    of the box (the first point evaluated), never a placeholder outside it: the box
    [1, 2]^3 excludes zeros. One algorithm per way of evaluating (a batch, an own
    init, the gradient's charge, BDFSS's stencils)."""
    lower, upper = np.ones(D), 2.0 * np.ones(D)
    algorithm = algorithms.get(name)
    result = algorithm.run(KEYS[0], sphere(True, lower, upper),
                           algorithm.config(pop_size=8, max_iters=2))
    x = np.asarray(result.best_position)
    assert np.all((x >= lower) & (x <= upper)), (name, x)
    assert np.isinf(float(result.best_fitness)) and int(result.n_evals) > 0


@pytest.mark.parametrize("module, config", [
    (de, de.Config(pop_size=6, max_iters=3)),  # run_scan's trace flag, on the cheapest
    (cmaes, cmaes.Config(pop_size=6, max_iters=3)),  # an init of its own
])
def test_traced_result_is_the_plain_result_bit_for_bit(module, config):
    plain = jax.jit(jax.vmap(module.run, in_axes=(0, None, None)))(KEYS, SPHERE, config)
    traced, _ = jax.jit(jax.vmap(module.run_traced, in_axes=(0, None, None)))(
        KEYS, SPHERE, config)
    chex.assert_trees_all_equal(traced, plain)


def test_cmaes_warm_start_centres_the_distribution_on_the_best_point():
    config = cmaes.Config(pop_size=6, max_iters=3)
    pops = np.asarray(SHIFT + 0.3 * jax.random.normal(jax.random.key(2), (6, D)))
    state = jax.jit(cmaes.init)(KEYS[0], SPHERE, config, pops)
    f = np.asarray(jax.vmap(SPHERE)(pops))
    chex.assert_trees_all_equal(state.mean, jnp.asarray(pops[np.argmin(f)]))
    chex.assert_trees_all_equal(state.population, jnp.asarray(pops))
    assert float(state.sigma) == config.sigma0 and int(state.tracker.counts[cmaes.INIT]) == 6


def test_pso_warm_start_points_are_the_personal_bests():
    config = pso.Config(pop_size=5, max_iters=2)
    pops = np.asarray(SHIFT + 0.1 * jax.random.normal(jax.random.key(3), (5, D)))
    state = jax.jit(pso.init)(KEYS[0], SPHERE, config, pops)
    chex.assert_trees_all_equal(state.best_x, jnp.asarray(pops))
    chex.assert_trees_all_equal(state.velocity, jnp.zeros((5, D)))


@pytest.mark.parametrize("bad, match", [
    (np.zeros((4, D)), r"shape \(n, D\) = \(5, 3\)"),
    (np.zeros((5, D + 1)), r"shape \(n, D\) = \(5, 3\)"),
    (np.full((5, D), np.nan), "non-finite"),
    (np.full((5, D), 6.0), "outside the box"),
])
def test_bad_population_is_a_host_value_error(bad, match):
    config = de.Config(pop_size=5, max_iters=2)
    with pytest.raises(ValueError, match=match):
        de.run(KEYS[0], SPHERE, config, population=bad)
    with pytest.raises(ValueError, match=match):
        de.init(KEYS[0], SPHERE, config, bad)


def test_inside_jit_a_population_keeps_its_shape_check_and_is_repaired():
    # n = 5 foragers; OLOBL off so that init keeps the (repaired) given points
    config = edmo.Config(pop_size=8, max_iters=2, olobl=False)
    init = jax.jit(edmo.init)
    with pytest.raises(ValueError, match=r"\(5, 3\)"):
        init(KEYS[0], SPHERE, config, np.zeros((8, D)))
    bad = np.array([[np.nan, 0.0, 0.0], [9.0, -9.0, 0.0], [1.0, 2.0, 3.0],
                    [np.inf, 0.0, 1.0], [0.0, 0.0, 0.0]])
    state = init(KEYS[0], SPHERE, config, bad)
    expected = np.array([[0.0, 0.0, 0.0], [5.0, -5.0, 0.0], [1.0, 2.0, 3.0],
                         [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    chex.assert_trees_all_equal(state.population, jnp.asarray(expected))
    chex.assert_tree_all_finite(state.fitness)

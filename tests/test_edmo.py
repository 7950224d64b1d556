"""DMO/EDMO: purity, vmap, bounds, accounting, budgets, presets, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fast_compile
import problems
from edmo_jax.experiments import stats
from edmo_jax import edmo
from edmo_jax.core import accounting
from reference_runs import preset_run, rastrigin, sphere

D = 10


def _boxed(params, x):
    inside = jnp.all((x >= params["lower"]) & (x <= params["upper"]))
    return jnp.where(inside, jnp.sum((x - params["target"]) ** 2), jnp.nan)


def boxed(lo, hi, dim=4):
    """NaN anywhere outside [lo, hi]: an evaluated point out of bounds shows up in
    `n_nonfinite`. The optimum lies near a face."""
    lower, upper = lo * jnp.ones(dim), hi * jnp.ones(dim)
    params = dict(lower=lower, upper=upper, target=lo + 0.9 * (hi - lo) * jnp.ones(dim))
    return problems.Problem(_boxed, params, lower, upper, name="boxed")


SMALL = dict(pop_size=10, max_iters=15)
run = jax.jit(edmo.run)
# for the tests of properties inside one program (bounds, counts, determinism):
# cheaper compilation, whatever the last bits (tests/fast_compile.py)
fast_run = fast_compile.jit(edmo.run)


def test_same_key_same_result_and_different_key_differs():
    p, cfg = sphere(), edmo.Config(**SMALL)
    a, b = fast_run(jax.random.key(3), p, cfg), fast_run(jax.random.key(3), p, cfg)
    c = fast_run(jax.random.key(4), p, cfg)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert float(a.best_fitness) != float(c.best_fitness)


def test_vmap_over_30_keys_equals_30_runs():
    p, cfg = sphere(5), edmo.Config(pop_size=8, max_iters=10)
    keys = jax.random.split(jax.random.key(0), 30)
    batch = jax.jit(jax.vmap(edmo.run, in_axes=(0, None, None)))(keys, p, cfg)
    for i in range(30):
        single = run(keys[i], p, cfg)
        np.testing.assert_allclose(batch.curve[i], single.curve, rtol=1e-12)
        np.testing.assert_allclose(batch.best_position[i], single.best_position, rtol=1e-12)
        assert int(batch.n_evals[i]) == int(single.n_evals)


BOUNDARY_CASES = [(name, ("clip", "reflect", "random")[i % 3])
                  for i, name in enumerate(sorted(edmo.PRESETS))] + [("EDMO", "reflect"),
                                                                     ("EDMO", "random")]


def test_stencils_stay_in_the_box_exactly():
    p = boxed(0.0625, 1.0625)
    x = jnp.stack([p.lower, p.upper, 0.5 * (p.lower + p.upper)])
    tracker = accounting.new_tracker(1, p.dim, x.dtype)
    delta = 0.01 * (p.upper - p.lower)
    f_plus, f_minus, _, tracker = accounting.evaluate_axis(p, tracker, x, delta, 0, None)
    assert int(tracker.n_nonfinite) == 0
    assert np.all(np.isfinite(np.asarray(f_plus))) and np.all(np.isfinite(np.asarray(f_minus)))


@pytest.mark.parametrize("name,boundary", BOUNDARY_CASES)
@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), lo=st.floats(-1e3, 1e3), width=st.floats(1e-3, 1e3))
def test_every_evaluated_point_is_in_bounds(name, boundary, seed, lo, width):
    # (found by this test: lo=0.0625, width=1 put a BDFSS stencil point one ulp
    # below the box, see accounting.stencil_limits)
    p = boxed(lo, lo + width)
    cfg = edmo.preset(name, pop_size=8, max_iters=6, boundary=boundary)
    res = fast_run(jax.random.key(seed), p, cfg)
    assert int(res.n_nonfinite) == 0
    assert np.all(np.asarray(res.population) >= np.asarray(p.lower))
    assert np.all(np.asarray(res.population) <= np.asarray(p.upper))
    assert np.all(np.isfinite(np.asarray(res.population)))


@pytest.mark.parametrize("name", ["EDMO", "DMO"])
def test_evaluation_budget_stops_exactly_and_curve_stays_flat(name):
    p = sphere(5)
    budget = 1234
    cfg = edmo.preset(name, pop_size=10, max_iters=10**6, max_evals=budget)
    res = fast_run(jax.random.key(0), p, cfg)
    assert int(res.n_evals) == budget
    evals, curve = np.asarray(res.evals), np.asarray(res.curve)
    assert evals[-1] == budget
    done = np.argmax(evals == budget)
    assert np.all(curve[done:] == curve[done])
    assert np.all(np.diff(curve) <= 0)
    assert done >= len(evals) - 2  # the scan is not much longer than the budget


def _random_search_error(problem, n_evals, seed=0):
    """The best error of n_evals uniform points in the box (numpy, f* = 0)."""
    rng = np.random.default_rng(seed)
    lo, up = np.asarray(problem.lower), np.asarray(problem.upper)
    shift, amp = np.asarray(problem.params["shift"]), float(problem.params["amplitude"])
    best = np.inf
    for chunk in np.array_split(np.arange(n_evals), max(1, n_evals // 20000)):
        z = rng.uniform(lo, up, (chunk.size, lo.size)) - shift
        best = min(best, float(np.min(np.sum(z**2 - amp * (np.cos(2 * np.pi * z) - 1), 1))))
    return best


# Errors (f - f*, f* = 0) of every preset after T = 200 iterations with N = 30 at
# D = 10, against random search with the same number of evaluations (an error of
# about 3000 on both functions at 1e4 to 1e5 evaluations). When this was written the
# presets reached 3e-7 to 0.09 on the sphere and 13 to 51 on Rastrigin; the bounds
# (3 and 150) leave margins of 30x and 3x and still fail an algorithm that does not
# do far better than sampling.
QUALITY = {"sphere": 1e-3, "rastrigin": 5e-2}


@pytest.mark.parametrize("name", sorted(edmo.PRESETS))
@pytest.mark.parametrize("problem", sorted(QUALITY))
def test_every_preset_beats_random_search_by_far(name, problem):
    p, cfg, res = preset_run(name, problem)
    error = float(res.best_fitness) - p.optimum
    random_search = _random_search_error(p, int(res.n_evals))
    assert error < QUALITY[problem] * random_search, (error, random_search)
    assert float(res.curve[-1]) == float(res.best_fitness)
    np.testing.assert_allclose(p(res.best_position), res.best_fitness, rtol=1e-12)


@pytest.mark.parametrize("name", sorted(edmo.PRESETS))
def test_every_preset_spends_its_evals_per_run(name):
    """A run's evaluations are `evals_per_run` and what the data-dependent phases
    (the exchanges, DQTOS's jumps) spent."""
    p, cfg, res = preset_run(name, "sphere")
    extra = sum(int(res.evals_by_phase[edmo.PHASES.index(phase)])
                for phase in edmo.DATA_DEPENDENT_PHASES)
    assert int(res.n_evals) == edmo.evals_per_run(cfg, p.dim) + extra


def test_best_position_evaluates_to_best_fitness():
    p = rastrigin()
    res = run(jax.random.key(2), p, edmo.Config(**SMALL))
    np.testing.assert_allclose(p(res.best_position), res.best_fitness, rtol=1e-12)


def test_non_finite_values_never_reach_positions():
    # NaN on half of the box, +inf on a slab: counted, never selected
    def f(x):
        v = jnp.sum(x**2)
        v = jnp.where(x[0] > 50, jnp.nan, v)
        return jnp.where((x[1] > 20) & (x[1] < 30), jnp.inf, v)
    p = problems.from_function(f, -100 * jnp.ones(4), 100 * jnp.ones(4))
    res = fast_run(jax.random.key(0), p, edmo.Config(pop_size=20, max_iters=30))
    assert int(res.n_nonfinite) > 0
    assert np.all(np.isfinite(np.asarray(res.population)))
    assert np.isfinite(float(res.best_fitness))
    assert float(res.best_position[0]) <= 50


def test_summary_inside_one_compiled_call():
    p, cfg = sphere(4), edmo.Config(pop_size=8, max_iters=5)

    @jax.jit
    def study(keys):
        res = jax.vmap(edmo.run, in_axes=(0, None, None))(keys, p, cfg)
        return stats.describe(res.best_fitness), res.best_fitness
    keys = jax.random.split(jax.random.key(0), 5)
    s, finals = study(keys)
    assert float(s.best) == pytest.approx(float(jnp.min(finals)))
    assert float(s.std) == pytest.approx(float(np.std(np.asarray(finals), ddof=1)))
    assert float(s.best) <= float(s.median) <= float(s.worst)


@pytest.mark.parametrize("kwargs,match", [
    (dict(pop_size=4), "babysitters"),
    (dict(max_iters=0), "max_iters"),
    (dict(max_iters=-3), "max_iters"),
    (dict(gradient="exact"), "fd"),
    (dict(boundary="wrap"), "clip"),
    (dict(max_evals=5), "max_evals"),
])
def test_bad_configuration_raises_before_tracing(kwargs, match):
    with pytest.raises(ValueError, match=match):
        edmo.Config(**kwargs)


def test_bad_problem_raises_before_tracing():
    with pytest.raises(ValueError, match="lower < upper"):
        problems.from_function(jnp.sum, jnp.ones(3), jnp.ones(3))
    with pytest.raises(ValueError, match="dim"):
        problems.Problem(objective=lambda p, x: jnp.sum(x), params=(), lower=jnp.zeros(3),
                         upper=jnp.ones(3), dim=4)
    with pytest.raises(ValueError, match="unknown preset"):
        edmo.preset("XDMO")
    nondiff = sphere().replace(differentiable=False)
    with pytest.raises(ValueError, match="autodiff"):
        edmo.run(jax.random.key(0), nondiff, edmo.Config(gradient="autodiff"))


def test_config_leaves_vmap_over_a_hyperparameter():
    """gamma (a leaf) vmapped: every lane is the run with that gamma, and gamma matters
    (under EDMO-guided's E = mean V; with the printed E_k = mean f every member of
    this positive objective jumps whatever gamma is)."""
    p = sphere(4)
    base = edmo.preset("EDMO-guided", pop_size=8, max_iters=5)
    gammas = [0.01, 1.0, 100.0]
    configs = jax.vmap(lambda g: base.replace(gamma=g))(jnp.array(gammas))
    key = jax.random.key(0)
    res = jax.jit(jax.vmap(edmo.run, in_axes=(None, None, 0)))(key, p, configs)
    assert res.best_fitness.shape == (3,)
    for i, g in enumerate(gammas):
        one = run(key, p, base.replace(gamma=g))
        np.testing.assert_allclose(res.curve[i], one.curve, rtol=1e-12)
        np.testing.assert_array_equal(res.evals_by_phase[i], one.evals_by_phase)
    # the tunnelling coefficient sets who jumps (Eq. 15): more jumps as gamma grows
    jumps = np.asarray(res.evals_by_phase[:, edmo.DQTOS])
    assert np.all(np.diff(jumps) > 0), jumps

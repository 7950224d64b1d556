"""problems.from_callback: a NumPy objective through jax.pure_callback, one host call
per batch, against the JAX objective it computes (CEC2017 F5, D = 10)."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fast_compile
import problems
from reference_runs import small_pop
from edmo_jax import algorithms, edmo
from edmo_jax.baselines import gradient

CEC = problems.make("cec2017", 5, dim=10)
RATE = 5.12 / 100.0  # CEC2017's Rastrigin scales the shifted point by 5.12 / 100


class NumpyF5:
    """CEC2017 F5, f(x) = g(M (x - o) rate) + 500 with Rastrigin g, in NumPy from the
    problem's own shift `o` and rotation `M`; records the shape of every host call."""

    def __init__(self, problem):
        self.o = np.asarray(problem.params["o"])
        self.m = np.asarray(problem.params["M"])
        self.bias = problem.optimum
        self.calls = []

    def __call__(self, x):
        self.calls.append(x.shape)
        v = ((x - self.o) * RATE) @ self.m.T
        return np.sum(v * v - 10.0 * np.cos(2.0 * np.pi * v) + 10.0, axis=1) + self.bias


HOST_F5 = NumpyF5(CEC)
HOST = problems.from_callback(HOST_F5, CEC.lower, CEC.upper, name="F5 numpy", optimum=500.0)
BATCH = jax.jit(jax.vmap(edmo.run, in_axes=(0, None, None)))  # one compile per shape
EDMO_CONFIG = edmo.Config(pop_size=12, max_iters=3)


def _points(key, shape):
    return jax.random.uniform(key, shape + (CEC.dim,), jnp.float64, CEC.lower, CEC.upper)


def test_values_and_stencils_match_the_jax_objective():
    wrapped = HOST
    assert not wrapped.differentiable and wrapped.dim == CEC.dim
    x = jnp.concatenate([_points(jax.random.key(0), (64,)),
                         CEC.params["o"] + 1e-3 * _points(jax.random.key(1), (4,))])
    np.testing.assert_allclose(wrapped(x), CEC(x), rtol=1e-12)
    np.testing.assert_allclose(jax.jit(lambda y: wrapped(y))(x), CEC(x), rtol=1e-12)
    for got, want in zip(wrapped.axis_perturbations(x, 0.5), CEC.axis_perturbations(x, 0.5)):
        np.testing.assert_allclose(got, want, rtol=1e-12)
    assert wrapped(x.astype(jnp.float32)).dtype == jnp.float32  # the dtype of the points


def test_one_host_call_per_batch():
    fn, wrapped = HOST_F5, HOST
    fn.calls.clear()
    b, d, runs = 7, CEC.dim, 3
    wrapped(_points(jax.random.key(0), (b,)))
    assert fn.calls == [(b, d)]
    fn.calls.clear()
    wrapped.axis_perturbations(_points(jax.random.key(1), (b,)), 0.5)  # the BDFSS stencils
    assert fn.calls == [(b * 2 * d, d)]
    fn.calls.clear()
    stencils = jax.jit(jax.vmap(lambda x: wrapped.axis_perturbations(x, 0.5)))  # over runs
    stencils(_points(jax.random.key(2), (runs, b)))
    assert fn.calls == [(runs * b * 2 * d, d)]


def test_a_vmapped_run_makes_the_same_host_calls_as_one_run():
    """EDMO over 1 and 4 runs: the same host calls, each 4x the rows, far fewer calls
    than evaluations. Compared as multisets: XLA may run two calls that do not depend
    on each other (the initial population's and OLOBL's on it) in either order, and
    did so once in a full suite run."""
    shapes = {}
    for runs in (1, 4):
        HOST_F5.calls.clear()
        res = BATCH(jax.random.split(jax.random.key(0), runs), HOST, EDMO_CONFIG)
        shapes[runs] = list(HOST_F5.calls)
    assert sorted((4 * r, d) for r, d in shapes[1]) == sorted(shapes[4])
    assert len(shapes[1]) < int(res.n_evals[0]) / EDMO_CONFIG.n_foragers
    assert sum(r for r, _ in shapes[1]) >= int(res.n_evals[0])  # every evaluation made


@pytest.mark.parametrize("config", [EDMO_CONFIG, edmo.preset("DMO", pop_size=12, max_iters=20)],
                         ids=["EDMO", "DMO"])
def test_runs_match_the_jax_objective(config):
    """Same keys, same best fitness. NumPy's cos and matrix product round differently
    from XLA's (~1e-16 relative); a decision of EDMO's (a DQTOS trigger, an OLOBL
    level) can then flip after a few iterations, hence EDMO's short run."""
    keys = jax.random.split(jax.random.key(1), 4)
    host, jaxed = BATCH(keys, HOST, config), BATCH(keys, CEC, config)
    chex.assert_trees_all_equal(host.n_evals, jaxed.n_evals)
    np.testing.assert_allclose(host.best_fitness, jaxed.best_fitness, rtol=1e-9)
    np.testing.assert_allclose(host.curve, jaxed.curve, rtol=1e-9)


def _sphere_numpy(x):
    return np.sum((x - 0.5) ** 2, axis=1)


SPHERE_HOST = problems.from_callback(_sphere_numpy, -np.ones(3), np.ones(3))


@pytest.mark.parametrize("name", sorted(set(algorithms.BASELINES) - {"GD-Adam"}))
def test_every_baseline_runs_a_host_objective_under_jit_and_vmap(name):
    algo = algorithms.get(name)
    config = algo.config(pop_size=small_pop(name, 8), max_iters=3)
    keys = jax.random.split(jax.random.key(2), 2)
    res = fast_compile.jit(jax.vmap(algo.run, in_axes=(0, None, None)))(
        keys, SPHERE_HOST, config)
    chex.assert_tree_all_finite(res.best_fitness)
    assert np.all(res.n_evals > 0) and np.all(np.abs(res.best_position) <= 1.0)
    f = _sphere_numpy(np.asarray(res.best_position))
    np.testing.assert_allclose(res.best_fitness, f, rtol=1e-12)


def test_gradients_are_refused():
    with pytest.raises(ValueError, match="differentiable"):
        gradient.run(jax.random.key(0), SPHERE_HOST, gradient.Config(pop_size=4, max_iters=2))
    with pytest.raises(ValueError, match="autodiff"):
        edmo.run(jax.random.key(0), SPHERE_HOST,
                 edmo.Config(pop_size=6, max_iters=2, gradient="autodiff"))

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


def test_a_vmapped_run_sends_the_host_exactly_the_rows_it_counts():
    """EDMO over 1 and 4 runs: the host receives exactly the evaluations the runs
    count (rows masked out, such as DQTOS jumps that do not fire, never reach it), in
    far fewer calls than evaluations: one call per evaluation site and iteration
    for all the runs together."""
    for runs in (1, 4):
        HOST_F5.calls.clear()
        res = BATCH(jax.random.split(jax.random.key(0), runs), HOST, EDMO_CONFIG)
        rows = sum(r for r, _ in HOST_F5.calls)
        assert rows == int(np.sum(res.n_evals))
        assert len(HOST_F5.calls) < int(res.n_evals[0]) / EDMO_CONFIG.n_foragers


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


class CountingSphere:
    """The sphere in NumPy, counting the rows it is sent."""

    def __init__(self):
        self.rows = 0

    def __call__(self, x):
        self.rows += x.shape[0]
        return _sphere_numpy(x)


HOST_BUDGET = 60  # evaluations; not a multiple of any population size used here


@pytest.mark.parametrize("name", sorted(set(algorithms.available()) - {"GD-Adam"}))
def test_every_algorithm_sends_the_host_only_the_rows_it_counts(name):
    """Under jit and vmap, with an evaluation budget: the host is sent exactly the
    evaluations counted (`n_evals`), so never more than the budget."""
    algo, counter = algorithms.get(name), CountingSphere()
    host = problems.from_callback(counter, -np.ones(3), np.ones(3))
    config = algo.config(pop_size=small_pop(name, 8), max_iters=10**6, max_evals=HOST_BUDGET)
    keys = jax.random.split(jax.random.key(2), 2)
    res = fast_compile.jit(jax.vmap(algo.run, in_axes=(0, None, None)))(keys, host, config)
    chex.assert_tree_all_finite(res.best_fitness)
    assert np.all(res.n_evals == HOST_BUDGET) and np.all(np.abs(res.best_position) <= 1.0)
    assert counter.rows == int(np.sum(res.n_evals))
    f = _sphere_numpy(np.asarray(res.best_position))
    np.testing.assert_allclose(res.best_fitness, f, rtol=1e-12)


def test_only_the_rows_that_count_reach_the_host():
    counter = CountingSphere()
    host = problems.from_callback(counter, -np.ones(3), np.ones(3))
    x = _points(jax.random.key(3), (5,))[:, :3]
    counts = jnp.array([True, False, True, False, False])
    f = jax.jit(host.evaluate)(x, counts)
    assert counter.rows == 2 and np.all(np.isnan(np.asarray(f)[~np.asarray(counts)]))
    np.testing.assert_allclose(np.asarray(f)[np.asarray(counts)],
                               _sphere_numpy(np.asarray(x)[np.asarray(counts)]))
    fp, fm = host.axis_perturbations(x, 0.1, counts)
    assert counter.rows == 2 + 2 * 2 * 3  # the 2D stencil points of the two rows
    jax.jit(host.evaluate)(x, jnp.zeros(5, bool))
    assert counter.rows == 14  # no row counts: no host call


def test_a_failing_callback_is_named_with_its_own_error():
    def broken(x):
        raise KeyError("the simulator lost its licence")
    host = problems.from_callback(broken, -np.ones(3), np.ones(3), name="simulator")
    with pytest.raises(Exception, match=r"host objective 'simulator' raised KeyError: "
                                        r".the simulator lost its licence"):
        jax.block_until_ready(jax.jit(lambda x: host(x))(jnp.zeros((2, 3))))
    with pytest.raises(problems.CallbackError, match="raised KeyError"):
        host.objective._values(np.zeros((2, 3)))  # the host side, without JAX around it


def test_non_real_objectives_are_refused():
    complex_host = problems.from_callback(lambda x: x[:, 0] + 1j, -np.ones(3), np.ones(3),
                                          name="complex")
    with pytest.raises(Exception, match="'complex' returned complex values"):
        jax.block_until_ready(jax.jit(lambda x: complex_host(x))(jnp.zeros((2, 3))))
    complex_jax = problems.from_function(lambda x: jnp.sum(x) * 1j, -np.ones(3), np.ones(3))
    with pytest.raises(ValueError, match="must return a real number; it returned complex"):
        complex_jax(jnp.zeros((2, 3)))
    with pytest.raises(ValueError, match="must return a real number"):
        edmo.run(jax.random.key(0), complex_jax, edmo.Config(pop_size=6, max_iters=2))


def test_gradients_are_refused():
    with pytest.raises(ValueError, match="differentiable"):
        gradient.run(jax.random.key(0), SPHERE_HOST, gradient.Config(pop_size=4, max_iters=2))
    with pytest.raises(ValueError, match="autodiff"):
        edmo.run(jax.random.key(0), SPHERE_HOST,
                 edmo.Config(pop_size=6, max_iters=2, gradient="autodiff"))

"""Evaluation accounting checked without the algorithms' own diagnostics.

The objective here counts the rows it is really asked to evaluate (a host callback),
and the expected count of every phase is derived from the configuration or from a
probability the test imposes, never from `Info`. Masked lanes (DQTOS jumps that do
not trigger, babysitters that are not due) are computed by a fixed-shape program but
must not be charged; everything else that is computed must be. Counts hold whatever
the last bits, so the programs compile cheaply (fast_compile.py).
"""

import math
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fast_compile
import problems
from edmo_jax import edmo
from edmo_jax.baselines import de, lshade
from edmo_jax.core import accounting, loop
from edmo_jax.strategies import dqtos, olobl


class RowCounter:
    """An objective that counts, on the host, every row it evaluates: constant (1), or
    the sphere around 0.3 with `sphere=True`."""

    def __init__(self, dim, sphere=False):
        self.rows = 0
        self.sphere = sphere
        self.problem = problems.from_function(self._objective, -np.ones(dim), np.ones(dim),
                                              name="row-counter")

    def _host(self, x):
        x = np.asarray(x)
        self.rows += int(np.prod(x.shape[:-1]))
        if self.sphere:
            return np.sum((x - 0.3) ** 2, axis=-1)
        return np.ones(x.shape[:-1], x.dtype)

    def _objective(self, x):
        return jax.pure_callback(self._host, jax.ShapeDtypeStruct(x.shape[:-1], x.dtype), x,
                                 vmap_method="expand_dims")


def _flat(dim):
    """A constant objective that jax.grad can differentiate (the row counter cannot)."""
    return problems.from_function(lambda x: 0.0 * jnp.sum(x) + 1.0, -np.ones(dim), np.ones(dim))


@pytest.mark.parametrize("name,gradient,exchange_factor", [
    ("EDMO", "fd", 0.6), ("BDMO", "autodiff", 0.6), ("DMO", "fd", 0.0),
    ("DMO-MATLAB", "fd", 0.6)])
def test_every_phase_counts_what_the_objective_evaluates(name, gradient, exchange_factor):
    """On a flat objective every trial is accepted (`<=`): the failure counters stay 0,
    so no babysitter is due unless the limit L is 0 (exchange_factor = 0: the bs most
    stalled restart every iteration), and every potential is 0, so every member
    tunnels (P_t = 1). The expected counts follow from the configuration alone. T = 8
    passes L = round(0.6 D bs) = 5: a member that failed every trial would be due."""
    d, n_pop, t = 3, 9, 8
    counter = RowCounter(d)
    problem = counter.problem if gradient == "fd" else _flat(d)
    cfg = edmo.preset(name, pop_size=n_pop, max_iters=t, exchange_factor=exchange_factor,
                      gradient=gradient)
    res = fast_compile.jit(edmo.run)(jax.random.key(0), problem, cfg)
    counts = loop.phase_counts(res, edmo.PHASES)
    n, bs, m = cfg.n_foragers, cfg.babysitters, olobl.n_rows(d)
    relocate = 0 if cfg.matlab_defects else n  # DMOA.m never evaluates the move (Eq. 5-8)
    expected = {
        "init": n,
        "foraging": n * t,
        "scout": (n + relocate) * t,
        "babysitter": bs * t if exchange_factor == 0 else 0,
        # every iteration on the leader; with olobl_init also on each initial member
        "olobl": m * (t + (n if cfg.olobl_init else 0)) if cfg.olobl else 0,
        "dqtos": n * t if cfg.dqtos else 0,
        # Eq. 19: 2D stencil points per member; jax.grad: one evaluation per member
        "bdfss": (2 * d * n * t if gradient == "fd" else n * t) if cfg.bdfss else 0,
    }
    assert counts == expected
    assert int(res.n_evals) == sum(expected.values()) == int(res.evals[-1])
    if gradient == "fd":  # computed = charged + the babysitter lanes that were not due
        assert counter.rows == sum(expected.values()) + bs * t - expected["babysitter"]


def test_dqtos_charges_exactly_the_triggered_jumps(monkeypatch):
    """Impose P_t = 1 on even members and 0 on odd ones: exactly ceil(n/2) jump and are
    charged per iteration, whatever the population (a sphere, not flat)."""
    d, t = 3, 5
    p = problems.from_function(lambda x: jnp.sum((x - 0.3) ** 2), -np.ones(d), np.ones(d))
    cfg = edmo.preset("DDMO", pop_size=10, max_iters=t)
    n = cfg.n_foragers
    monkeypatch.setattr(dqtos, "tunnelling_probability",
                        lambda v, gamma, energy=None: (jnp.arange(v.shape[0]) % 2 == 0).astype(v.dtype))
    # a fresh function, so that no program traced before the patch is reused
    res = fast_compile.jit(lambda key, problem: edmo.run(key, problem, cfg))(jax.random.key(1), p)
    assert int(res.evals_by_phase[edmo.DQTOS]) == math.ceil(n / 2) * t


def test_evaluation_budget_with_autodiff_gradients_is_exact():
    """`charge` (the autodiff light gradient) obeys the budget like `evaluate`."""
    p = problems.from_function(lambda x: jnp.sum((x - 0.3) ** 2), -np.ones(4), np.ones(4))
    budget = 501
    cfg = edmo.preset("BDMO", pop_size=10, max_iters=10**6, max_evals=budget,
                      gradient="autodiff")
    res = fast_compile.jit(edmo.run)(jax.random.key(2), p, cfg)
    assert int(res.n_evals) == budget == int(res.evals[-1])
    done = int(np.argmax(np.asarray(res.evals) == budget))
    assert done >= len(res.evals) - 2  # the scan is not much longer than the budget


# -- the t/T schedule every algorithm reads -------------------------------------------

class _ProbeState(NamedTuple):
    population: jax.Array
    fitness: jax.Array
    tracker: accounting.Tracker


class _ProbeConfig(NamedTuple):
    max_iters: int
    max_evals: Optional[int] = None


def _probe_init(key, problem, config, population=None):
    x, f, tracker = loop.initial_population(key, problem, 1, 1, 0, config.max_evals)
    return _ProbeState(x, f, tracker)


def _probe_step(state, key, problem, config):
    """Evaluate the point whose coordinate is the progress this iteration reads."""
    p = accounting.progress(state.tracker, config)
    x = jnp.full((1, 1), p, problem.lower.dtype)
    f, tracker = accounting.evaluate(problem, state.tracker, x, 0, config.max_evals)
    return _ProbeState(x, f, tracker), None


def _progress_read(config, n_iters):
    """A one-point "algorithm" on f(x) = -x_0 through `loop.run_scan`: the best so far
    after each iteration is minus the largest progress read, so the curve shows the
    schedule iteration by iteration. The initial point, in the box [-3, -2], is worse
    than any progress in [0, 1] (evaluated as it is, outside the box)."""
    problem = problems.from_function(lambda x: -x[0], np.full(1, -3.0), np.full(1, -2.0))
    res = loop.run_scan(_probe_init, _probe_step, jax.random.key(0), problem, config, n_iters)
    return -np.asarray(res.curve)


def test_progress_reads_t_over_T_before_each_iteration():
    t_max = 8
    np.testing.assert_allclose(_progress_read(_ProbeConfig(t_max), t_max),
                               np.arange(t_max) / t_max)  # the first iteration reads 0
    # under an evaluation budget: evals / max_evals (1 initial + 1 per iteration)
    np.testing.assert_allclose(_progress_read(_ProbeConfig(10**6, 8), 7), np.arange(1, 8) / 8)


# -- baselines ------------------------------------------------------------------------

def _round_half_up(v):
    return int(math.floor(v + 0.5))  # MATLAB's round, as Tanabe & Fukunaga's code


def _lshade_sizes(n_init, n_min, max_iters=None, max_evals=None):
    """Linear population size reduction by hand: N_{G+1} = round(N_init + (N_min -
    N_init) NFE / MAX_NFE), NFE / MAX_NFE read as (G + 1) / T under an iteration budget."""
    sizes, nfe = [n_init], n_init
    for g in range(10**6):
        if max_evals is None and g == max_iters or max_evals is not None and nfe >= max_evals:
            break
        nfe += sizes[-1] if max_evals is None else min(sizes[-1], max_evals - nfe)
        frac = (g + 1) / max_iters if max_evals is None else nfe / max_evals
        sizes.append(max(_round_half_up(n_init + (n_min - n_init) * frac), n_min))
    return sizes


def _lshade_states(problem, cfg, key):
    """Every generation's state (the archive is not in the Result)."""
    k_init, k_loop = jax.random.split(key)

    def body(state, k):
        state, _ = lshade.step(state, k, problem, cfg)
        tr = state.tracker._replace(iteration=state.tracker.iteration + 1)
        state = state._replace(tracker=tr)
        return state, (state.size, state.archive_size, jnp.sum(jnp.isfinite(state.fitness)),
                       tr.total)

    state = lshade.init(k_init, problem, cfg)
    n_gens = lshade.n_iterations(problem, cfg)
    return fast_compile.jit(lambda s, ks: jax.lax.scan(body, s, ks))(
        state, jax.random.split(k_loop, n_gens))


@pytest.mark.parametrize("budget", [dict(max_iters=3), dict(max_iters=10**6, max_evals=60)])
def test_lshade_population_and_archive_shrink(budget):
    """N_init = 10 -> N_min = 4 over a short budget, so that the last generations differ
    in size (10, 8, 6, 4 over T = 3; under 60 evaluations the schedule passes
    round(6.5) = 7, MATLAB's rounding). The archive holds at most round(1.4 N_{G+1})."""
    d = 4
    counter = RowCounter(d, sphere=True)
    cfg = lshade.Config(pop_size=10, **budget)
    sizes = _lshade_sizes(10, 4, cfg.max_iters, cfg.max_evals)
    if cfg.max_evals is not None:
        assert sizes == [10, 8, 7, 7, 6, 5, 5, 4, 4]
    _, (size, archive, active, total) = _lshade_states(counter.problem, cfg, jax.random.key(3))
    np.testing.assert_array_equal(size, sizes[1:])
    np.testing.assert_array_equal(active, sizes[1:])  # the final population is reduced
    charged = np.cumsum([sizes[0]] + sizes[:-1])[1:]
    if cfg.max_evals is not None:
        charged = np.minimum(charged, cfg.max_evals)
    np.testing.assert_array_equal(total, charged)
    capacity = np.array([_round_half_up(1.4 * s) for s in sizes[1:]])
    assert np.all(np.asarray(archive) <= capacity)
    # not vacuous: the archive is full and its capacity shrank below what it held
    assert int(archive[-1]) == capacity[-1] < int(np.max(archive))
    # every generation computes the N_init rows of its fixed shape, charges the active
    assert counter.rows == 10 * len(sizes)


def test_de_charges_what_the_objective_evaluates():
    counter = RowCounter(3)
    res = fast_compile.jit(de.run)(jax.random.key(0), counter.problem,
                                   de.Config(pop_size=6, max_iters=5))
    assert counter.rows == int(res.n_evals) == 6 + 6 * 5


def _first(problem_values, targets):
    """From the values of every evaluation in order: the number of the first to reach
    each target (0: none) and its value (+inf: none)."""
    best = np.minimum.accumulate(np.asarray(problem_values, np.float64))
    n = [int(np.argmax(best <= t)) + 1 if np.any(best <= t) else 0 for t in targets]
    return n, [best[i - 1] if i else np.inf for i in n]


def test_first_hits_of_targets_follow_the_evaluation_order():
    """f(x) = x_0 with targets: batches with inactive rows, a non-finite value, rows
    past the budget and a stencil of evaluate_axis (row by row, x + delta_k e_k then
    x - delta_k e_k). The recorded hits are those of the trace of every evaluation
    counted, numbered in order; a problem without targets records none."""
    targets = np.array([5.0, 3.0, 1.0, 0.5, -1.0, -10.0])
    p = problems.from_function(lambda x: x[0], -5 * np.ones(2), 5 * np.ones(2)).replace(
        targets=jnp.asarray(targets))
    t = accounting.new_tracker(1, 2, jnp.float64)
    col = lambda *v: jnp.stack([jnp.array(v, jnp.float64), jnp.zeros(len(v))], axis=1)
    trace = []
    _, t = accounting.evaluate(p, t, col(6.0, 4.0, 7.0, 3.5), 0, None)
    trace += [6.0, 4.0, 7.0, 3.5]
    active = jnp.array([False, True, True, False, True])
    _, t = accounting.evaluate(p, t, col(0.1, 2.9, 8.0, 0.2, jnp.nan), 0, None, active)
    trace += [2.9, 8.0, np.inf]  # the NaN is counted, and reaches nothing
    _, t = accounting.evaluate(p, t, col(0.7, 0.4, 0.3), 0, 9)  # the third is past 9
    trace += [0.7, 0.4]
    *_, t = accounting.evaluate_axis(p, t, col(0.0, -0.8), jnp.array([0.5, 0.5]), 0, None)
    trace += [0.5, 0.0, -0.5, 0.0, -0.3, -0.8, -1.3, -0.8]
    assert int(t.total) == len(trace) == 17
    n, v = _first(trace, targets)
    assert n == [2, 5, 8, 9, 16, 0]
    np.testing.assert_array_equal(t.hits.evals, n)
    np.testing.assert_array_equal(t.hits.values, v)
    plain = p.replace(targets=None)
    _, t0 = accounting.evaluate(plain, accounting.new_tracker(1, 2, jnp.float64),
                                col(1.0), 0, None)
    assert t0.hits is None
    jaxpr = str(jax.make_jaxpr(lambda x: accounting.evaluate(
        plain, accounting.new_tracker(1, 2, jnp.float64), x, 0, None))(col(1.0, 2.0)))
    assert "cummin" not in jaxpr and "cummin" in str(jax.make_jaxpr(lambda x: accounting.evaluate(
        p, accounting.new_tracker(1, 2, jnp.float64), x, 0, None))(col(1.0, 2.0)))


def test_results_carry_the_first_hits_per_run():
    """Through `run` under vmap (DE: init then generations of N): one row of hits per
    run, equal to those of the run's own trace of every evaluation; without targets
    the Result has none."""
    counter = RowCounter(3, sphere=True)
    values = []
    host = counter._host

    def keep(x):
        f = host(x)
        values.append(np.asarray(f).reshape(-1))
        return f

    counter._host = keep
    targets = 10.0 ** -np.arange(0, 4, 0.5)
    p = counter.problem.replace(targets=jnp.asarray(targets))
    cfg = de.Config(pop_size=6, max_iters=15)
    res = fast_compile.jit(de.run)(jax.random.key(0), p, cfg)
    trace = np.concatenate(values)
    assert len(trace) == int(res.n_evals) == 6 * 16
    n, v = _first(trace, targets)
    assert sum(x > 0 for x in n) >= 2
    np.testing.assert_array_equal(res.target_evals, n)
    np.testing.assert_array_equal(res.target_values, v)
    runs = jax.vmap(lambda k: de.run(k, p, cfg))(jax.random.split(jax.random.key(1), 3))
    assert runs.target_evals.shape == runs.target_values.shape == (3, len(targets))
    plain = fast_compile.jit(de.run)(jax.random.key(0), counter.problem.replace(), cfg)
    assert plain.target_evals is None and plain.target_values is None



@pytest.mark.parametrize("name", ["DMO", "EDMO"])
def test_the_value_kept_is_the_objective_at_the_point_kept(name):
    """`accounting.materialised`: in a run compiled as the library compiles, the fitness
    kept for each member is, bit for bit, the objective at the position kept. Without
    it XLA recomputed the candidates inside the objective's kernels and rounded them
    otherwise there (DMO on this sphere: an ulp apart)."""
    from edmo_jax import algorithms
    sphere = problems.from_function(lambda x: jnp.sum((x - 0.5) ** 2), -5.0 * np.ones(3),
                                    5.0 * np.ones(3))
    algorithm = algorithms.get(name)
    config = algorithm.config(pop_size=10, max_iters=5)
    result = jax.jit(algorithm.run)(jax.random.key(7), sphere, config)
    again = jax.jit(sphere.__call__)(result.population)
    np.testing.assert_array_equal(result.fitness, again)


@pytest.mark.parametrize("name", ["DMO", "L-SHADE", "PSO", "jSO"])
def test_a_sweep_keeps_the_objective_at_its_best_point(name):
    """The same under `vmap` over runs, where the cond is a select: the sweep's cell
    program, compiled with the sweep's options, reports for every run a best fitness
    that is the objective at its best position, bit for bit. Without
    `materialised` it was not, in 5 to 13 of these 30 runs for each of these four."""
    from edmo_jax import algorithms
    from edmo_jax.experiments import distributed, programs
    sphere = problems.from_function(lambda x: jnp.sum((x - 0.5) ** 2), -5.0 * np.ones(3),
                                    5.0 * np.ones(3))
    algorithm = algorithms.get(name)
    program = programs.cell_program(algorithm, algorithm.config(pop_size=20, max_iters=10))
    key_data = jax.random.key_data(jax.random.split(jax.random.key(3), 30))
    out = jax.jit(program).lower(key_data, sphere).compile(
        compiler_options=distributed.CPU_COMPILER_OPTIONS)(key_data, sphere)
    again = jax.jit(jax.vmap(sphere.__call__))(out["best_position"])
    np.testing.assert_array_equal(out["best_fitness"], again)

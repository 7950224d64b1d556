"""The loop every algorithm runs: `init`, then `lax.scan` over `step`, into a `Result`.

An algorithm module provides `init(key, problem, config, population=None) -> state`
and `step(state, key, problem, config) -> (state, info)`; `state.tracker` is an
`accounting.Tracker` and `state.population` / `state.fitness` the current
population. `run_scan` assembles the `Result` (and, with `trace=True`, the
per-iteration `Info` stacked along a leading iterations axis).

Every algorithm module exposes the two on top of `run_scan`:

    run(key, problem, config, population=None) -> Result
    run_traced(key, problem, config, population=None) -> (Result, Info)

Both are pure functions of arrays and pytrees, so `jax.jit(run_traced)` and
`jax.vmap(run_traced, in_axes=(0, None, None))` need no static arguments (a
`trace=` flag on `run` would: jit would trace the bool). `population` is a warm
start, the `(n, D)` points `init` evaluates instead of drawing (`initial_population`).
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple, Optional, Sequence, Tuple, Union

import jax
import jax.numpy as jnp
import numpy as np

from edmo_jax.core import rng
from edmo_jax.core.accounting import Tracker, count_dtype, evaluate, new_tracker, with_targets

class Result(NamedTuple):
    """The outcome of one run (or, under vmap, a batch of runs)."""

    best_fitness: jax.Array  # ()
    best_position: jax.Array  # (D,)
    curve: jax.Array  # (iterations,) best-so-far after each iteration
    evals: jax.Array  # (iterations,) cumulative evaluations after each iteration
    n_evals: jax.Array  # () total evaluations
    evals_by_phase: jax.Array  # (n_phases,) in the order of the algorithm's PHASES
    population: jax.Array  # (n, D) final population
    fitness: jax.Array  # (n,) its fitness
    initial_best: jax.Array  # () best fitness after initialisation
    n_nonfinite: jax.Array  # () non-finite objective values seen
    # With a problem's `targets` (K values of f; None without): per target, the
    # number of the evaluation that first reached it (0: not reached) and f there
    # (+inf: not reached), evaluation by evaluation (`accounting.Hits`).
    target_evals: Optional[jax.Array] = None  # (K,)
    target_values: Optional[jax.Array] = None  # (K,)


def n_iterations(config, init_evals: int, min_evals_per_iter: int) -> int:
    """Scan length: `max_iters`, or enough iterations to spend `max_evals`."""
    if config.max_evals is None:
        return config.max_iters
    return max(1, math.ceil((config.max_evals - init_evals) / max(min_evals_per_iter, 1)))


def check_problem(problem) -> None:
    """An optimizer needs a `Problem` with a box of its own dimension."""
    lower = getattr(problem, "lower", None)
    if lower is None or not callable(problem):
        raise ValueError(f"expected a problems.Problem, got {type(problem).__name__}")
    if lower.shape != (problem.dim,) or problem.upper.shape != (problem.dim,):
        raise ValueError(
            f"dimension mismatch: problem.dim={problem.dim} but bounds have shapes "
            f"{lower.shape} and {problem.upper.shape}")


def check_counts_fit(config) -> None:
    """`max_evals` within what the evaluation counters hold (`accounting.count_dtype`,
    int32 unless `jax_enable_x64`): checked when a Config is made and again when it
    runs, since the flag may change in between."""
    most = int(np.iinfo(count_dtype()).max)
    if config.max_evals is not None and config.max_evals > most:
        raise ValueError(
            f"max_evals must be at most {most} (the evaluation counters' "
            f"{np.dtype(count_dtype()).name}"
            f"{'; enable jax_enable_x64 for int64 counters' if most < 2**32 else ''}), "
            f"got {config.max_evals}")


def check_key(key) -> None:
    """A run needs one PRNG key: `jax.random.key(seed)` (or a legacy uint32[2] key)."""
    dtype = getattr(key, "dtype", None)
    shape = getattr(key, "shape", None)
    if dtype is not None and jax.dtypes.issubdtype(dtype, jax.dtypes.prng_key):
        if shape == ():
            return
    elif dtype == jnp.uint32 and shape == (2,):
        return
    raise ValueError(f"expected one PRNG key, jax.random.key(seed), got "
                     f"{type(key).__name__} {shape if shape is not None else key!r}; "
                     "for several runs vmap over jax.random.split(key, runs)")


def entry_points(init: Callable, step: Callable, n_iterations: Callable,
                 validate: Callable, default_config, module: str):
    """The public `run` and `run_traced` of an algorithm module, from its parts:

        run, run_traced = loop.entry_points(init, step, n_iterations, validate,
                                            Config(), __name__)

    `validate(problem, config)` runs on the host before anything is traced (bad
    input is a one-line ValueError); `n_iterations(problem, config)` is the scan's
    length. Both functions are pure: jit and vmap them (`population` is a warm start
    of the algorithm's own population size, see the module's `init`)."""

    def checked(problem, config):
        validate(problem, config)
        check_counts_fit(config)  # max_evals is static: always a Python int here

    def run(key: jax.Array, problem, config=default_config,
            population: Optional[jax.Array] = None) -> Result:
        """A whole run: `init` and `lax.scan` over `step`. Pure; jit and vmap it.
        `population`: a warm start of the algorithm's own population (see `init`)."""
        checked(problem, config)
        return run_scan(init, step, key, problem, config, n_iterations(problem, config),
                        population)

    def run_traced(key: jax.Array, problem, config=default_config,
                   population: Optional[jax.Array] = None) -> Tuple[Result, Any]:
        """`run`, and every step's `Info` stacked along a leading iterations axis.
        Jit and vmap it as `run`."""
        checked(problem, config)
        return run_scan(init, step, key, problem, config, n_iterations(problem, config),
                        population, trace=True)

    for f in (run, run_traced):
        f.__module__ = module
        f.__qualname__ = f.__name__
    return run, run_traced


def run_scan(init: Callable, step: Callable, key: jax.Array, problem, config,
             n_iters: int, population: Optional[jax.Array] = None,
             trace: bool = False) -> Union[Result, Tuple[Result, Any]]:
    """`init` then `lax.scan` over `step`; assembles the `Result`.

    `population` (or None: drawn at random) is handed to `init` as a warm start;
    the keys are split the same way either way, so a warm and a random start with
    one key are paired. `trace` (a static Python bool) also returns each step's
    `Info`, stacked along a leading axis of `n_iters`.

    A threefry key is re-wrapped by `rng.unrolled`: the same random numbers, from a
    hash that XLA:CPU compiles to fewer, faster kernels."""
    k_init, keys = run_keys(key, n_iters)
    state = started(init(k_init, problem, config, population), problem)

    def body(state, k):
        state, info = step(state, k, problem, config)
        state = next_iteration(state)
        tr = state.tracker
        return state, (tr.best_fitness, tr.total, info if trace else None)

    state, (curve, evals, infos) = jax.lax.scan(body, state, keys)
    result = make_result(state, curve, evals)
    return (result, infos) if trace else result


def run_keys(key: jax.Array, n_iters: int) -> Tuple[jax.Array, jax.Array]:
    """`init`'s key and the `(n_iters,)` keys of the iterations, from a run's key."""
    check_key(key)
    k_init, k_loop = jax.random.split(rng.unrolled(key))
    return k_init, jax.random.split(k_loop, n_iters)


def started(state, problem):
    """The state `init` made, ready for the first `step`: the tracker's
    `initial_best` set, and the problem's targets attached (their first hits are
    recorded also where init evaluates nothing)."""
    tr = with_targets(state.tracker, problem)
    return state._replace(tracker=tr._replace(initial_best=tr.best_fitness))


def next_iteration(state):
    """The state a `step` made, with the tracker's iteration count advanced."""
    tr = state.tracker
    return state._replace(tracker=tr._replace(iteration=tr.iteration + 1))


def make_result(state, curve: jax.Array, evals: jax.Array) -> Result:
    """The `Result` of a final state and the per-iteration best and evaluations."""
    tr = state.tracker
    return Result(
        best_fitness=tr.best_fitness,
        best_position=tr.best_position,
        curve=curve,
        evals=evals,
        n_evals=tr.total,
        evals_by_phase=tr.counts,
        population=state.population,
        fitness=state.fitness,
        initial_best=tr.initial_best,
        n_nonfinite=tr.n_nonfinite,
        target_evals=None if tr.hits is None else tr.hits.evals,
        target_values=None if tr.hits is None else tr.hits.values,
    )


def phase_counts(result: Result, phases: Sequence[str]) -> dict:
    """`{phase: evaluations}` of a result (summed over any batch axes)."""
    counts = jnp.asarray(result.evals_by_phase)
    counts = counts.reshape((-1, counts.shape[-1])).sum(axis=0)
    return {name: int(c) for name, c in zip(phases, counts)}


def uniform_population(key: jax.Array, problem, n: int) -> jax.Array:
    return jax.random.uniform(key, (n, problem.dim), problem.lower.dtype,
                              problem.lower, problem.upper)


def given_population(problem, population, n: int) -> jax.Array:
    """A warm start's `(n, D)` points, checked, in the problem's dtype.

    On the host (a concrete array: an un-jitted `init` or `run`) a wrong shape, a
    non-finite value or a point outside the box is a ValueError. Inside `jax.jit`
    or `jax.vmap` over populations only the shape can be checked (at trace time);
    the values are then made safe instead: a non-finite coordinate becomes the
    box centre's and every point is clipped into the box, so nothing non-finite or
    outside reaches the state. A valid population passes both ways unchanged."""
    lo, up = problem.lower, problem.upper
    shape = tuple(np.shape(population))
    if shape != (n, problem.dim):
        raise ValueError(f"population must have shape (n, D) = ({n}, {problem.dim}) "
                         f"(this algorithm's population size and the problem's dimension), "
                         f"got {shape}")
    check_population_values(problem, population)
    x = jnp.asarray(population, lo.dtype)
    return jnp.clip(jnp.where(jnp.isfinite(x), x, 0.5 * (lo + up)), lo, up)


def check_population_values(problem, population) -> None:
    """On the host (concrete arrays), a ValueError for a warm start's non-finite value
    or point outside the box; rows `(..., D)` are numbered in row-major order. Traced
    values are left to `given_population` to make safe."""
    lo, up = problem.lower, problem.upper
    if any(isinstance(a, jax.core.Tracer) for a in (population, lo, up)):
        return
    d = np.shape(lo)[-1]
    x, lo_, up_ = np.asarray(population).reshape(-1, d), np.asarray(lo), np.asarray(up)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"population has non-finite values in rows "
                         f"{np.flatnonzero(~np.isfinite(x).all(axis=1))[:5].tolist()}")
    outside = ~((x >= lo_) & (x <= up_)).all(axis=1)
    if outside.any():
        raise ValueError(f"population rows {np.flatnonzero(outside)[:5].tolist()} lie "
                         f"outside the box [problem.lower, problem.upper]")


def initial_population(key: jax.Array, problem, n: int, n_phases: int, phase: int,
                       max_evals: Optional[int], population: Optional[jax.Array] = None
                       ) -> Tuple[jax.Array, jax.Array, Tracker]:
    """`n` points uniform in the box, or the given `population` (`given_population`),
    evaluated in `phase` on a fresh tracker."""
    if population is None:
        x = uniform_population(key, problem, n)
    else:
        x = given_population(problem, population, n)
    tracker = new_tracker(n_phases, problem.dim, x.dtype)
    f, tracker = evaluate(problem, tracker, x, phase, max_evals)
    return x, f, tracker

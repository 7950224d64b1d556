"""Evaluation accounting: every objective evaluation of every algorithm goes through here.

An algorithm module provides `init(key, problem, config) -> state` and
`step(state, key, problem, config) -> (state, info)`, where `state.tracker` is a
`Tracker`, `state.population` and `state.fitness` are the current population, and
all objective evaluations go through `evaluate` / `evaluate_axis` here. That is
where the accounting, the evaluation budget and the non-finite policy live, once:

- every evaluation is counted, in the phase the algorithm names;
- under an evaluation budget (`config.max_evals`) points past the budget are not
  evaluated (masked), so a run stops exactly at the budget and its curve stays flat;
- a non-finite objective value is the worst fitness (+inf), counted in
  `tracker.n_nonfinite`; callers accept a point only if its fitness is finite, so
  no NaN reaches a position or a selection probability;
- the best point ever evaluated is tracked, whatever the algorithm keeps; with no
  finite value at all it is the first point evaluated, with `best_fitness` +inf;
- for a problem with `targets` (values of f: bbob's are COCO's target levels above
  fopt), the evaluation that first reached each target is recorded with its value
  (`tracker.hits`): a run's evaluations are numbered in order, a batch's rows in
  their order (a stencil's `x_i + delta_k e_k` for every k, then `x_i - delta_k e_k`,
  row by row). A problem without targets costs nothing here.

Values that a fixed-shape implementation computes in masked lanes and throws away
(for example the DQTOS jumps that do not trigger) are not counted: they never
influence the run, and a sequential implementation would not compute them.
"""

from __future__ import annotations

from typing import NamedTuple, Optional, Tuple

import jax
import jax.numpy as jnp



def count_dtype():
    """The counters' dtype: int64 where JAX has it (`jax_enable_x64`), else int32 (a
    run then makes fewer than 2^31 evaluations: `configs.validate_budget` refuses a
    larger `max_evals`). Read while tracing, so the flag in force then decides."""
    return jax.dtypes.canonicalize_dtype(jnp.int64)


class Hits(NamedTuple):
    """Per target of the problem (`Problem.targets`, K values of f): the number of
    the evaluation that first reached it (f <= target; 1 is the run's first
    evaluation, 0: not reached) and f there (+inf: not reached)."""

    evals: jax.Array  # (K,)
    values: jax.Array  # (K,)


class Tracker(NamedTuple):
    """Evaluation accounting and the best point seen so far."""

    counts: jax.Array  # (n_phases,) evaluations per phase
    best_fitness: jax.Array  # ()
    best_position: jax.Array  # (D,)
    n_nonfinite: jax.Array  # () non-finite objective values seen
    iteration: jax.Array  # () completed iterations
    initial_best: jax.Array  # () best fitness after initialisation
    hits: Optional[Hits] = None  # a problem's targets' first hits (`with_targets`)

    @property
    def total(self) -> jax.Array:
        return jnp.sum(self.counts)


def new_tracker(n_phases: int, dim: int, dtype) -> Tracker:
    return Tracker(
        counts=jnp.zeros((n_phases,), count_dtype()),
        best_fitness=jnp.asarray(jnp.inf, dtype),
        best_position=jnp.zeros((dim,), dtype),
        n_nonfinite=jnp.zeros((), count_dtype()),
        # int32 whatever the flag: `t / T` (accounting.progress and the schedules)
        # is then float32-rounded as it always was, and max_iters < 2^31 is checked
        iteration=jnp.zeros((), jnp.int32),
        initial_best=jnp.asarray(jnp.inf, dtype),
    )


def with_targets(tracker: Tracker, problem) -> Tracker:
    """The tracker with no target reached yet, if the problem has `targets` and the
    tracker does not record them already; otherwise the tracker unchanged."""
    targets = getattr(problem, "targets", None)
    if targets is None or tracker.hits is not None:
        return tracker
    k = jnp.shape(targets)[0]
    return tracker._replace(hits=Hits(jnp.zeros((k,), count_dtype()),
                                      jnp.full((k,), jnp.inf, tracker.best_fitness.dtype)))


def _first_hits(tracker: Tracker, problem, f: jax.Array, allowed: jax.Array) -> Tracker:
    """Record the rows of `f (B,)` that are `allowed`, evaluated in row order after
    `tracker.total` evaluations, that first reach each of the problem's targets."""
    if getattr(problem, "targets", None) is None:
        return tracker
    tracker = with_targets(tracker, problem)
    f = jnp.where(allowed & jnp.isfinite(f), f, jnp.inf)
    running = jax.lax.cummin(f)  # the batch's best so far, row by row (nonincreasing)
    targets = jnp.asarray(problem.targets, f.dtype)
    row = jnp.searchsorted(-running, -targets, side="left")  # first row <= each target
    reached = row < f.shape[0]
    row = jnp.minimum(row, f.shape[0] - 1)
    number = tracker.total + jnp.cumsum(allowed.astype(count_dtype()))[row]
    # A target reached before this batch keeps its hit; one reached here was above
    # the best so far, so the batch's running best there is the run's.
    new = reached & (tracker.hits.evals == 0)
    return tracker._replace(hits=Hits(jnp.where(new, number, tracker.hits.evals),
                                      jnp.where(new, running[row], tracker.hits.values)))


def _budget_mask(tracker: Tracker, active: jax.Array, cost: int,
                 max_evals: Optional[int]) -> jax.Array:
    """Which active items (each costing `cost` evaluations, in order) fit the budget."""
    if max_evals is None:
        return active
    used_after = tracker.total + jnp.cumsum(active.astype(count_dtype())) * cost
    return active & (used_after <= max_evals)


def charge(tracker: Tracker, phase: int, active: jax.Array, cost: int,
           max_evals: Optional[int], values: Optional[jax.Array] = None
           ) -> Tuple[jax.Array, Tracker]:
    """Count evaluations made outside `evaluate` (e.g. inside `jax.grad`): each
    active item costs `cost`; returns which fit the budget and the tracker.
    `values (B,)`, the objective values those evaluations gave (e.g. the forward
    pass of `jax.value_and_grad`), are counted in `n_nonfinite` where not finite."""
    allowed = _budget_mask(tracker, active, cost, max_evals)
    n = jnp.sum(allowed).astype(count_dtype()) * cost
    tracker = tracker._replace(counts=tracker.counts.at[phase].add(n))
    if values is not None:
        n_bad = jnp.sum(allowed & ~jnp.isfinite(values)).astype(count_dtype())
        tracker = tracker._replace(n_nonfinite=tracker.n_nonfinite + n_bad)
    return allowed, tracker


def _record(tracker: Tracker, phase: int, n_done, f: jax.Array, x: jax.Array,
            allowed: jax.Array) -> Tuple[jax.Array, Tracker]:
    """Count, apply the non-finite policy, and update the best of `f (B,)` at `x (B, D)`."""
    finite = jnp.isfinite(f)
    n_bad = jnp.sum(allowed & ~finite).astype(count_dtype())
    f = jnp.where(allowed & finite, f, jnp.inf)
    i = jnp.argmin(f)
    better = f[i] < tracker.best_fitness
    # Until a finite value is seen the best point is the first point evaluated (row
    # 0 of the first batch when none is finite), so it always lies in the box.
    first = tracker.total == 0
    tracker = tracker._replace(
        counts=tracker.counts.at[phase].add(jnp.asarray(n_done, count_dtype())),
        n_nonfinite=tracker.n_nonfinite + n_bad,
        best_fitness=jnp.where(better, f[i], tracker.best_fitness),
        best_position=jnp.where(better | first, x[i], tracker.best_position),
    )
    return f, tracker


def materialised(x: jax.Array) -> jax.Array:
    """`x`, computed once into an array of its own before the objective reads it.

    XLA's CPU fusion copies a cheap producer into each consumer: the move that makes
    the candidates would be computed again inside the objective's kernels, and there
    it may round otherwise (a multiply-add contracted) than the copy the algorithm
    keeps, so the value kept would not be the objective's at the point kept (an ulp
    apart), and `run` would not be the ask/tell loop, which evaluates the points
    asked. A `lax.cond`'s operand is materialised (`lax.optimization_barrier` is
    dropped before fusion on CPU); its predicate, true for every x (nothing is
    greater than +inf, NaN included), depends on x, so XLA cannot fold it. Under
    `vmap` over runs that predicate is batched and JAX makes the cond a select of
    both branches; the objective then reads the select, computed once, and vmapped
    runs (a sweep's cell program) keep the value at the point kept as well
    (tests/test_accounting.py checks both)."""
    always = ~(x.reshape(-1)[0] > jnp.inf)
    return jax.lax.cond(always, lambda v: v, lambda v: -v, x)


def evaluate(problem, tracker: Tracker, x: jax.Array, phase: int, max_evals: Optional[int],
             active: Optional[jax.Array] = None) -> Tuple[jax.Array, Tracker]:
    """Evaluate the rows of `x (B, D)` that are `active` and within the budget.

    Returns the fitness `(B,)`, +inf where a row was not evaluated or its value is
    not finite, and the updated tracker.
    """
    if active is None:
        active = jnp.ones(x.shape[:1], bool)
    allowed = _budget_mask(tracker, active, 1, max_evals)
    x = materialised(x)
    f = problem.evaluate(x, allowed)  # a host objective sees only the allowed rows
    tracker = _first_hits(tracker, problem, f, allowed)
    return _record(tracker, phase, jnp.sum(allowed), f, x, allowed)


def stencil_limits(lower: jax.Array, upper: jax.Array, delta: jax.Array):
    """The box of stencil centres c with `c - delta >= lower` and `c + delta <= upper`
    exactly in floating point (`lower + delta - delta` can round below `lower`)."""
    lo, hi = lower + delta, upper - delta
    for _ in range(2):  # one ulp fixes a rounding; two for safety
        lo = jnp.where(lo - delta < lower, jnp.nextafter(lo, jnp.inf), lo)
        hi = jnp.where(hi + delta > upper, jnp.nextafter(hi, -jnp.inf), hi)
    return lo, hi


def evaluate_axis(problem, tracker: Tracker, x: jax.Array, delta: jax.Array, phase: int,
                  max_evals: Optional[int]) -> Tuple[jax.Array, jax.Array, jax.Array, Tracker]:
    """Central-difference stencils `f(x_i +/- delta_k e_k)` for every row, in one call.

    The stencil centre is `x` moved at most `delta` inward so that all 2D points lie
    in the box. A row's 2D evaluations are made only if all fit in the budget.
    Returns `(f_plus, f_minus, centre, tracker)`, `f_*` of shape `(B, D)`, +inf
    where not evaluated or not finite.
    """
    centre = jnp.clip(x, *stencil_limits(problem.lower, problem.upper, delta))
    b, d = x.shape
    allowed = _budget_mask(tracker, jnp.ones((b,), bool), 2 * d, max_evals)
    f_plus, f_minus = problem.axis_perturbations(centre, delta, allowed)
    f_all = jnp.concatenate([f_plus, f_minus], axis=1).reshape(-1)  # (B * 2D,)
    steps = jnp.concatenate([jnp.diag(delta), -jnp.diag(delta)], axis=0)  # (2D, D)
    # Positions are only needed for the one point that may become the best.
    flat_allowed = jnp.repeat(allowed, 2 * d)
    tracker = _first_hits(tracker, problem, f_all, flat_allowed)
    finite = jnp.where(flat_allowed & jnp.isfinite(f_all), f_all, jnp.inf)
    j = jnp.argmin(finite)
    best_x = centre[j // (2 * d)] + steps[j % (2 * d)]
    # The best value updates the best point; it is counted by `n_bad` below, once,
    # not again here when it is +inf (every value non-finite or past the budget).
    _, tracker = _record(tracker, phase, jnp.sum(allowed) * 2 * d, finite[j][None],
                         best_x[None], jnp.isfinite(finite[j])[None])
    n_bad = jnp.sum(flat_allowed & ~jnp.isfinite(f_all)).astype(count_dtype())
    tracker = tracker._replace(n_nonfinite=tracker.n_nonfinite + n_bad)
    mask = allowed[:, None] & jnp.isfinite(f_plus) & jnp.isfinite(f_minus)
    return (jnp.where(mask, f_plus, jnp.inf), jnp.where(mask, f_minus, jnp.inf),
            centre, tracker)


def progress(tracker: Tracker, config) -> jax.Array:
    """Fraction of the budget used, `t / T` (iterations) or `evals / max_evals`.

    Every schedule of the paper written with `t / T` reads this, so the same
    algorithm runs under the paper's protocol and under the CEC protocol.
    """
    if config.max_evals is None:
        return tracker.iteration / config.max_iters
    return jnp.minimum(used_fraction(tracker.total, config.max_evals), 1.0)


def used_fraction(used: jax.Array, budget: int) -> jax.Array:
    """`used / budget` for evaluation counts, in the default float dtype as the
    schedules have always read it: a sum of int32 counts is JAX's default int, so
    the quotient was float64 under x64 and float32 without; the counters are now
    that int, and the quotient is unchanged."""
    return jnp.asarray(used, count_dtype()) / budget

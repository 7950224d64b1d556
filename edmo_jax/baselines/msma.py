"""MSMA, multi-strategy improved slime mould algorithm: Deng & Liu (2023), "A
multi-strategy improved slime mould algorithm for global optimization and
engineering design problems", CMAME 404, 115764; reference code
`denglingyun123/Multi-strategy-improved-slime-mould-algorithm` (`MSMA.m`,
`local_search.m`). It extends SMA (Li et al., FGCS 2020).

The population is kept sorted, best first (f_1 <= ... <= f_N); GB, f_GB is the best
point so far. Iteration l = 1..T, tau = l / T:

    W_k = 1 +/- r log10((f_1 - f_k) / (f_1 - f_N - eps) + 1), r ~ U(0, 1)^D,
          + for the ranks k < N / 2, - for the others               (SMA's weights)
    a = atanh(1 - tau), b = 1 - tau, P = exp(tau) / 3
    with probability z:  x_i <- x_r1 + F (x_r2 - x_r3), F ~ U(0.5, 1),
                         r1, r2, r3 distinct and != i                (DE/rand/1)
    otherwise, with p_i = tanh(|f_i - f_GB|), per coordinate d:
        x_i^d <- GB^d + vb^d (W_i^d GB^d - x_B^d)  if U(0, 1) < p_i   (B uniform)
        x_i^d <- vc^d x_i^d                           otherwise
        vb ~ U(-a, a)^D, vc ~ U(-b, b)^D;
        then, with probability P, adaptive mutation: a point X uniform in the box
        replaces x_i if f(X) < f(x_i)
    clip to the box; evaluate; sort; GB <- the best if better.
    Every 90 iterations, a dynamic random search from GB ("local search", below).

Local search (`local_search.m`): x_c = x_b = GB, alpha = GB (the step scale is the
best point itself, as the code); trials dx ~ U(-alpha, alpha)^D: evaluate x_c + dx,
and if it is no success x_c - dx; a success is f < f_b (x_b moves there) or else
f < f_c (x_c moves there). After N_loc = 10 successes alpha halves; the search ends
at the end of such a round once E = 100 trials were made, or at a failed trial once
40000 evaluations were made. GB <- x_b if better. Trial points are clipped to the
box before evaluation (the code evaluates them wherever they fall).

Evaluations. Every evaluation is counted, in phases "move" (the N moved members),
"mutation" (the adaptive mutation's uniform points) and "local_search". An
iteration costs N + (number of adaptive mutations), about N (1 + (1 - z) P), so
1.55 N on average over a run; each local search costs 2 to 40000 and more (its
rounds wait for 10 successes; a search from a point where successes are rare runs
to the 40000 cap). The EDMO paper's "25000 evaluations" counts none of this.

Parameters: z = 0.03, E = 100, N_loc = 10 (EDMO Table 3, as the code); the period
90 and the 40000 cap from the code.

Defects of `MSMA.m`, fixed by default; `reference_defects=True` reproduces them:
1. the adaptive mutation compares with `fobj(X(i,:))`, an evaluation of the moved
   x_i the code does not count, and x_i is evaluated again with the population: 2
   evaluations plus the population's for each mutation. Fixed, x_i is evaluated
   once (its value serves both), so a mutation costs 1 more. With the defect they
   are all made and counted (the comparison is made on x_i clipped into the box,
   as nothing outside it is evaluated here);
2. the uniform point is `lb + rand (ub - lb)` with one scalar `rand`: a point on
   the box's diagonal. Fixed, one uniform number per coordinate;
3. after the local search the code re-evaluates the best point it found (1 more
   evaluation); fixed, its known value is used.

Readings. The code updates members one after the other, and the DE donors and the
x_B of later members may already be moved; here the move is synchronous (donors
and x_B from the population at the start of the iteration). The code runs
l = 2..T (T - 1 iterations); here l = 1..T. Under `max_evals`, tau is the fraction
of the budget spent, and the local search stays every 90 iterations.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, configs, contract, loop
from edmo_jax.baselines import _common

PHASES = ("init", "move", "mutation", "local_search")
INIT, MOVE, MUTATION, LOCAL_SEARCH = range(len(PHASES))
EPS = 2.220446049250313e-16  # MATLAB's eps, as the code adds it to f_1 - f_N


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """MSMA settings.

    Attributes:
      pop_size: N (50).
      boundary: "clip" (as the code), "reflect" or "random".
      z: probability of the DE/rand/1 move (0.03).
      local_epochs: E, the trials after which the local search may end (100).
      local_successes: N_loc, successes per step-size round (10).
      local_period: a local search every this many iterations (90).
      local_max_evals: the local search's cap on evaluations (40000).
      reference_defects: reproduce `MSMA.m`'s evaluations and diagonal mutation.
    """

    z: float = 0.03
    local_epochs: int = 100
    local_successes: int = 10
    local_period: int = 90
    local_max_evals: int = 40000
    reference_defects: bool = False

    def __post_init__(self):
        configs.check_config(self, unit=("z",), min_pop=4)
        for name in ("local_epochs", "local_successes", "local_period", "local_max_evals"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"msma: {name} must be an int >= 1, got {v!r}")


configs.register(Config)


class State(NamedTuple):
    population: jax.Array  # (N, D), sorted best first
    fitness: jax.Array  # (N,)
    best_x: jax.Array  # (D,) GB
    best_f: jax.Array  # ()
    tracker: accounting.Tracker


class Info(NamedTuple):
    mutations: jax.Array
    local_evals: jax.Array


def sma_weights(key, f, dim):
    """SMA's W (N, D) for a sorted `f`: 1 + r log10(...) for the ranks k < N / 2
    (1-based, as `MSMA.m`), 1 - r log10(...) for the others; a non-finite f_k
    counts as the worst."""
    n = f.shape[0]
    finite = jnp.isfinite(f)
    best = jnp.min(f)
    worst = jnp.max(jnp.where(finite, f, -jnp.inf))
    ratio = (best - f) / (best - worst - EPS)
    ratio = jnp.where(finite & jnp.isfinite(ratio), jnp.clip(ratio, 0.0, 1.0), 1.0)
    r = jax.random.uniform(key, (n, dim), f.dtype)
    sign = jnp.where(jnp.arange(1, n + 1) < n / 2, 1.0, -1.0)
    return 1 + sign[:, None] * r * jnp.log10(ratio + 1)[:, None]


def schedule(tau):
    """a = atanh(1 - tau), b = 1 - tau, P = exp(tau) / 3."""
    return jnp.arctanh(1 - tau), 1 - tau, jnp.exp(tau) / 3


def slime_move(key, x, f, best_x, best_f, w, a, b, z):
    """The new positions (unclipped) and which members took the SMA branch."""
    n, d = x.shape
    k_z, k_idx, k_f, k_p, k_b, k_vb, k_vc = jax.random.split(key, 7)
    i = jnp.arange(n)
    r1 = _common.distinct_index(jax.random.fold_in(k_idx, 1), n, [i])
    r2 = _common.distinct_index(jax.random.fold_in(k_idx, 2), n, [i, r1])
    r3 = _common.distinct_index(jax.random.fold_in(k_idx, 3), n, [i, r1, r2])
    scale = 0.5 + 0.5 * jax.random.uniform(k_f, (n, 1), x.dtype)
    de = x[r1] + scale * (x[r2] - x[r3])
    p = jnp.tanh(jnp.abs(f - best_f))
    p = jnp.where(jnp.isnan(p), 1.0, p)[:, None]  # f = f_GB = +inf: no information
    partner = jax.random.randint(k_b, (n, d), 0, n)
    x_b = jnp.take_along_axis(x, partner, axis=0)
    vb = jax.random.uniform(k_vb, (n, d), x.dtype, -a, a)
    vc = jax.random.uniform(k_vc, (n, d), x.dtype, -b, b)
    approach = best_x + vb * (w * best_x - x_b)
    slime = jnp.where(jax.random.uniform(k_p, (n, d), x.dtype) < p, approach, vc * x)
    use_de = jax.random.uniform(k_z, (n,), x.dtype) < z
    return jnp.where(use_de[:, None], de, slime), ~use_de


def uniform_points(key, problem, n, reference: bool):
    """Points uniform in the box; `reference`: one number per point (the diagonal)."""
    shape = (n, 1) if reference else (n, problem.dim)
    u = jax.random.uniform(key, shape, problem.lower.dtype)
    return problem.lower + u * (problem.upper - problem.lower)


class _Search(NamedTuple):
    key: jax.Array
    x_best: jax.Array
    f_best: jax.Array
    x_cur: jax.Array
    f_cur: jax.Array
    alpha: jax.Array
    trials: jax.Array  # the code's `epoch`
    successes: jax.Array  # `n`, in the current round
    count: jax.Array  # evaluations made
    done: jax.Array
    tracker: accounting.Tracker


def local_search(key, x0, f0, tracker, problem, config, start):
    """`local_search.m` from (x0, f0) when `start`, else nothing; every evaluation
    counted (phase "local_search"), trial points clipped into the box."""
    budget_left = (tracker.total < config.max_evals) if config.max_evals is not None else True

    def trial_point(x, k):
        return _common.repair(x[None], x0[None], problem, config.boundary, k)

    def body(s: _Search) -> _Search:
        key, k_dx, k_fix1, k_fix2 = jax.random.split(s.key, 4)
        dx = s.alpha * (2 * jax.random.uniform(k_dx, s.alpha.shape, s.alpha.dtype) - 1)
        p1 = trial_point(s.x_cur + dx, k_fix1)
        f1, tr = accounting.evaluate(problem, s.tracker, p1, LOCAL_SEARCH, config.max_evals)
        best1 = f1[0] < s.f_best
        cur1 = ~best1 & (f1[0] < s.f_cur)
        second = ~(best1 | cur1)
        p2 = trial_point(s.x_cur - dx, k_fix2)
        f2, tr = accounting.evaluate(problem, tr, p2, LOCAL_SEARCH, config.max_evals,
                                     active=second[None])
        best2 = second & (f2[0] < s.f_best)
        cur2 = second & ~best2 & (f2[0] < s.f_cur)
        to_best, to_cur = best1 | best2, cur1 | cur2
        p = jnp.where(best1 | cur1, p1[0], p2[0])
        fp = jnp.where(best1 | cur1, f1[0], f2[0])
        count = s.count + 1 + second.astype(s.count.dtype)
        successes = s.successes + (to_best | to_cur).astype(s.successes.dtype)
        trials = s.trials + 1
        failed = ~(to_best | to_cur)
        round_over = successes >= config.local_successes
        capped = count >= config.local_max_evals
        done = ((failed & capped) | (round_over & (capped | (trials >= config.local_epochs))))
        if config.max_evals is not None:
            done = done | (tr.total >= config.max_evals)
        return _Search(key, jnp.where(to_best, p, s.x_best), jnp.where(to_best, fp, s.f_best),
                       jnp.where(to_cur, p, s.x_cur), jnp.where(to_cur, fp, s.f_cur),
                       jnp.where(round_over, 0.5 * s.alpha, s.alpha), trials,
                       jnp.where(round_over, 0, successes), count, done, tr)

    zero = jnp.zeros((), jnp.int32)
    s = _Search(key, x0, f0, x0, f0, x0, zero, zero, zero, ~(start & budget_left), tracker)
    s = jax.lax.while_loop(lambda s: ~s.done, body, s)
    return s.x_best, s.f_best, s.count, s.tracker


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """The initial state; `population` (None: drawn as the algorithm draws) is a warm
    start, checked by `loop.given_population` and evaluated in the init phase."""
    x, f, tracker = loop.initial_population(key, problem, config.pop_size, len(PHASES), INIT,
                                            config.max_evals, population)
    order = jnp.argsort(f)
    return State(x[order], f[order], x[order[0]], f[order[0]], tracker)


def step(state: State, key: jax.Array, problem, config: Config):
    x, f = state.population, state.fitness
    n, d = x.shape
    k_w, k_move, k_mut, k_u, k_fix, k_ls = jax.random.split(key, 6)
    ref = config.reference_defects
    tau = jnp.clip(_common.progress_after(state.tracker, config), 1e-12, 1.0)
    a, b, p_mut = schedule(tau)
    w = sma_weights(k_w, f, d)
    x_new, slime = slime_move(k_move, x, f, state.best_x, state.best_f, w, a, b, config.z)
    x_new = _common.repair(x_new, x, problem, config.boundary, k_fix)
    mutate = slime & (jax.random.uniform(k_mut, (n,), x.dtype) < p_mut)
    x_mut = uniform_points(k_u, problem, n, ref)
    tracker = state.tracker
    f_mut, tracker = accounting.evaluate(problem, tracker, x_mut, MUTATION, config.max_evals,
                                         active=mutate)
    if ref:  # the uncounted comparison in the code, and the population's evaluation
        f_cmp, tracker = accounting.evaluate(problem, tracker, x_new, MUTATION,
                                             config.max_evals, active=mutate)
        x_new = jnp.where((mutate & (f_mut < f_cmp))[:, None], x_mut, x_new)
        f_new, tracker = accounting.evaluate(problem, tracker, x_new, MOVE, config.max_evals)
    else:
        f_move, tracker = accounting.evaluate(problem, tracker, x_new, MOVE, config.max_evals)
        take = mutate & (f_mut < f_move)
        x_new = jnp.where(take[:, None], x_mut, x_new)
        f_new = jnp.where(take, f_mut, f_move)
    order = jnp.argsort(f_new)
    x_new, f_new = x_new[order], f_new[order]
    better = f_new[0] < state.best_f
    best_x = jnp.where(better, x_new[0], state.best_x)
    best_f = jnp.where(better, f_new[0], state.best_f)
    # Local search every `local_period` iterations (l = t + 1), from GB.
    start = (state.tracker.iteration + 1) % config.local_period == 0
    ls_x, ls_f, ls_count, tracker = local_search(k_ls, best_x, best_f, tracker, problem,
                                                 config, start)
    if ref:  # the code evaluates its result once more
        f_again, tracker = accounting.evaluate(problem, tracker, ls_x[None], LOCAL_SEARCH,
                                               config.max_evals, active=start[None])
        ls_f = jnp.where(start, f_again[0], ls_f)
        ls_count = ls_count + start.astype(ls_count.dtype)
    improved = ls_f < best_f
    best_x = jnp.where(improved, ls_x, best_x)
    best_f = jnp.where(improved, ls_f, best_f)
    return (State(x_new, f_new, best_x, best_f, tracker),
            Info(jnp.sum(mutate), ls_count))


init_evals = contract.pop_size  # N evaluations at init
evals_per_iteration = contract.pop_size  # and N moves an iteration
# The adaptive mutations and the local searches spend what the draws and the
# search decide.
DATA_DEPENDENT_PHASES = ("mutation", "local_search")


contract.complete(__name__)

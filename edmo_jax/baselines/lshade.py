"""L-SHADE: Tanabe & Fukunaga (2014), "Improving the search performance of SHADE
using linear population size reduction", IEEE CEC 2014, 1658-1665.

Generation G, population P of N_G members sorted best first, archive A:

    r_i ~ U{1..H};  CR_i ~ N(M_CR[r_i], 0.1) clipped to [0, 1] (0 if M_CR[r_i] is
    the terminal value);  F_i ~ Cauchy(M_F[r_i], 0.1), drawn again while <= 0,
    truncated to 1
    v_i = x_i + F_i (x_pbest - x_i) + F_i (x_r1 - x_r2)   (current-to-pbest/1)
        x_pbest uniform among the best max(round(p N_G), 2), r1 in P, r2 in P u A,
        r1, r2, i distinct
    u_i = binomial crossover of x_i and v_i with CR_i, repaired into the box
    x_i <- u_i if f(u_i) <= f(x_i); a parent beaten strictly goes to A
    memory (position k, cycling): with S the strictly successful (F, CR) and weights
    w = |f(u) - f(x)| / sum: M_F[k] = mean_WL(S_F); M_CR[k] = terminal if M_CR[k]
    is terminal or max(S_CR) = 0, else mean_WL(S_CR)        (weighted Lehmer means)
    N_{G+1} = round(N_init + (N_min - N_init) NFE / MAX_NFE), the worst removed;
    |A| <= round(r_arc N_{G+1}), random members removed

Defaults. The EDMO paper's Table 3 gives p = 0.11, |A| = 1.4 (r_arc) and H = 5,
used here; Tanabe & Fukunaga use r_arc = 2.6, H = 6 and N_init = 18 D
(`TANABE_FUKUNAGA`, `cec_config`). N_min = 4, memories start at 0.5.
`pop_size` is N_init. Under `max_iters`, NFE / MAX_NFE reads t / T.

Fixed shapes: the state holds N_init rows, sorted so that the N_G active ones come
first (inactive rows have fitness +inf); the archive holds round(r_arc N_init) rows,
the first `archive_size` valid. The size of every generation is known in advance
(it depends only on the evaluations made, which do not depend on the run), so
`population_sizes` computes the schedule on the host, once.

Readings: replacement on `<=` as the paper (the authors' code keeps the parent on
ties); the archive keeps duplicates; the original bound handling, a coordinate
past a bound set half-way between the bound and the parent, is
`boundary="midpoint"` (the default is "clip", as every algorithm here).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from edmo_jax.core import accounting, configs, contract, loop, selection
from edmo_jax.baselines import _common

PHASES = ("init", "generation")
INIT, GENERATION = range(len(PHASES))
BOUNDARIES = ("clip", "reflect", "random", _common.MIDPOINT)
TERMINAL = -1.0  # the terminal value of M_CR
TANABE_FUKUNAGA = dict(archive_rate=2.6, memory_size=6, p_best=0.11, min_pop_size=4,
                       boundary=_common.MIDPOINT)


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """L-SHADE settings.

    Attributes:
      pop_size: N_init (Tanabe & Fukunaga: 18 D).
      boundary: "clip", "reflect", "random" or "midpoint" (the original).
      memory_size: H (5, EDMO Table 3; 6 in the original).
      archive_rate: r_arc, |A| = round(r_arc N) (1.4, EDMO Table 3; 2.6 original).
      p_best: p of current-to-pbest (0.11).
      min_pop_size: N_min (4).
    """

    memory_size: int = 5
    archive_rate: float = 1.4
    p_best: float = 0.11
    min_pop_size: int = 4

    def __post_init__(self):
        check(self)


# archive_rate is static: the archive's capacity, round(archive_rate * N), is a shape
configs.register(Config, static=("archive_rate",))


def check(config) -> None:
    """Host-side checks shared with LSHADE-cnEpSin."""
    configs.check_config(config, unit=("p_best",), min_pop=4, boundaries=BOUNDARIES)
    if not isinstance(config.memory_size, int) or config.memory_size < 1:
        raise ValueError(f"memory_size must be an int >= 1, got {config.memory_size!r}")
    if not isinstance(config.min_pop_size, int) or not 4 <= config.min_pop_size <= config.pop_size:
        raise ValueError(f"min_pop_size must be an int in [4, pop_size], "
                         f"got {config.min_pop_size!r}")
    if not config.archive_rate >= 0:
        raise ValueError(f"archive_rate must be >= 0, got {config.archive_rate!r}")


def cec_config(dim: int, **overrides) -> "Config":
    """The original setting under the CEC protocol: N_init = 18 D, MAX_NFE = 10000 D,
    r_arc = 2.6, H = 6, midpoint bound handling."""
    return Config(**{**dict(pop_size=18 * dim, max_iters=1, max_evals=10000 * dim),
                  **TANABE_FUKUNAGA, **overrides})


def _round(v: float) -> int:
    return int(math.floor(v + 0.5))  # MATLAB's round for v >= 0


def population_sizes(config) -> np.ndarray:
    """N_G of every generation G = 0..n_gens, host-side: `sizes[g]` members are
    active in generation g (`sizes[n_gens]` is the final population). Its length
    minus one is the number of generations of the run."""
    n_init, n_min = config.pop_size, config.min_pop_size
    sizes, nfe, g = [n_init], n_init, 0
    while (nfe < config.max_evals) if config.max_evals is not None else (g < config.max_iters):
        if config.max_evals is not None:
            nfe += min(sizes[-1], config.max_evals - nfe)
            frac = nfe / config.max_evals
        else:
            nfe += sizes[-1]
            frac = (g + 1) / config.max_iters
        g += 1
        nxt = _round(n_init + (n_min - n_init) * frac)
        sizes.append(min(max(nxt, n_min), sizes[-1]))
    return np.asarray(sizes, np.int32)


def evals_per_run(config, dim: int) -> int:
    """Evaluations of a whole run (initial population included), from the schedule
    (any `dim`: the schedule does not depend on it)."""
    sizes = population_sizes(config)
    total = int(sizes[0] + sizes[:-1].sum())
    return min(total, config.max_evals) if config.max_evals is not None else total


def archive_capacity(config) -> int:
    return _round(config.archive_rate * config.pop_size)


class State(NamedTuple):
    population: jax.Array  # (N_init, D), best first; rows >= size inactive
    fitness: jax.Array  # (N_init,), +inf on inactive rows
    size: jax.Array  # () N_G, active members
    archive: jax.Array  # (A_max, D), the first archive_size rows valid
    archive_size: jax.Array  # ()
    memory_cr: jax.Array  # (H,)
    memory_f: jax.Array  # (H,)
    memory_pos: jax.Array  # () k
    tracker: accounting.Tracker


class Info(NamedTuple):
    size: jax.Array
    archive_size: jax.Array
    successes: jax.Array


# -- the pieces, shared with LSHADE-cnEpSin ------------------------------------------

def sort_population(x, f, active):
    """Active rows first, best first; inactive rows get fitness +inf."""
    f = jnp.where(active, f, jnp.inf)
    order = jnp.lexsort((f, ~active))
    return x[order], f[order]


def init_arrays(key, problem, config, n_phases, population=None):
    """The N_init uniform (or given) members, evaluated and sorted; empty archive;
    the tracker."""
    x, f, tracker = loop.initial_population(key, problem, config.pop_size, n_phases, INIT,
                                              config.max_evals, population)
    x, f = sort_population(x, f, jnp.ones(f.shape, bool))
    archive = jnp.zeros((max(archive_capacity(config), 1), problem.dim), x.dtype)
    return x, f, archive, tracker


def cauchy_positive(key, loc, scale=0.1):
    """Cauchy(loc, scale) draws, each drawn again while <= 0, then truncated to 1."""
    def draw(k):
        return loc + scale * jnp.tan(jnp.pi * (jax.random.uniform(k, loc.shape, loc.dtype) - 0.5))

    def cond(c):
        return jnp.any(c[1] <= 0) & (c[2] < 1000)

    def body(c):
        k, v, i = c
        k, sub = jax.random.split(k)
        return k, jnp.where(v <= 0, draw(sub), v), i + 1

    k0, k1 = jax.random.split(key)
    _, v, _ = jax.lax.while_loop(cond, body, (k0, draw(k1), 0))
    return jnp.minimum(jnp.where(v > 0, v, loc), 1.0)


def sample_cr(key, m_cr):
    cr = jnp.clip(m_cr + 0.1 * jax.random.normal(key, m_cr.shape, m_cr.dtype), 0.0, 1.0)
    return jnp.where(m_cr == TERMINAL, 0.0, cr)


def current_to_pbest(key, x, f_scale, size, archive, archive_size, p_best, *,
                     f_pbest=None, n_pbest=None, pbest_not_self=None):
    """v_i = x_i + F_i (x_pbest - x_i) + F_i (x_r1 - x_r2); x sorted best first.

    jSO's current-to-pBest-w/1 passes `f_pbest` (F_w,i on the first term), `n_pbest`
    (the count of p-best members) and `pbest_not_self` (pbest != i, per row)."""
    n = x.shape[0]
    k_p, k1, k2 = jax.random.split(key, 3)
    i = jnp.arange(n)
    if n_pbest is None:
        n_p = jnp.maximum(jnp.floor(p_best * size + 0.5), 2).astype(jnp.int32)
    else:
        n_p = jnp.asarray(n_pbest, jnp.int32)
    if pbest_not_self is None:
        pbest = _common.randint_below(k_p, (n,), n_p)
    else:  # uniform among the top n_p without i itself, where i is one of them
        own = pbest_not_self & (i < n_p)
        pbest = _common.randint_below(k_p, (n,), n_p - own.astype(jnp.int32))
        pbest = pbest + (own & (pbest >= i)).astype(jnp.int32)
    r1 = _common.distinct_index(k1, size, [jnp.minimum(i, size - 1)])
    r2 = _common.distinct_index(k2, size + archive_size, [jnp.minimum(i, size - 1), r1])
    r2_in_pop = r2 < size
    x_r2 = jnp.where(r2_in_pop[:, None], x[jnp.minimum(r2, n - 1)],
                     archive[jnp.clip(r2 - size, 0, archive.shape[0] - 1)])
    f_col = f_scale[:, None]
    fw_col = f_col if f_pbest is None else f_pbest[:, None]
    return x + fw_col * (x[pbest] - x) + f_col * (x[r1] - x_r2)


def select(x, f, u, f_u, active):
    """Greedy `<=` replacement; returns x, f, strict improvements and their |df|."""
    x_new, f_new, _ = selection.greedy(x, f, u, jnp.where(active, f_u, jnp.inf))
    improved = active & jnp.isfinite(f_u) & (f_u < f)
    delta = jnp.where(improved & jnp.isfinite(f), jnp.abs(f - f_u), 0.0)
    return x_new, f_new, improved, delta


def update_memory(memory, pos, values, delta, terminal: bool):
    """Write the weighted Lehmer mean of the successful `values` at `pos` (no success:
    unchanged). With `terminal`, the M_CR rule: terminal if it was or max S_CR = 0."""
    any_success = jnp.sum(delta) > 0
    w = delta / jnp.where(any_success, jnp.sum(delta), 1.0)
    mean = _common.lehmer_mean(values, w)
    if terminal:
        max_s = jnp.max(jnp.where(delta > 0, values, -jnp.inf))
        mean = jnp.where((memory[pos] == TERMINAL) | (max_s == 0), TERMINAL, mean)
    return memory.at[pos].set(jnp.where(any_success, mean, memory[pos]))


def update_archive(key, archive, archive_size, parents, improved, capacity):
    """Add the beaten parents; keep a uniformly random subset of at most `capacity`."""
    cand = jnp.concatenate([archive, parents])
    valid = jnp.concatenate([jnp.arange(archive.shape[0]) < archive_size, improved])
    prio = jnp.where(valid, jax.random.uniform(key, valid.shape), 2.0)
    keep = jnp.argsort(prio)[: archive.shape[0]]
    return cand[keep], jnp.minimum(jnp.sum(valid), capacity).astype(jnp.int32)


def sizes_now(config, tracker):
    """(N_G, N_{G+1}, archive capacity for N_{G+1}) from the host-side schedule."""
    sizes = jnp.asarray(population_sizes(config))
    g = jnp.minimum(tracker.iteration, sizes.shape[0] - 2)
    nxt = sizes[g + 1]
    cap = jnp.floor(config.archive_rate * nxt + 0.5).astype(jnp.int32)
    return sizes[g], nxt, cap


# -- the algorithm --------------------------------------------------------------------

def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """N_init members uniform in the box, or the warm start `population`
    (N_init = pop_size, D), evaluated and sorted best first. Only the population is
    given: the archive starts empty, the memories M_F = M_CR = 0.5 and the size
    schedule at N_init, as in a random start."""
    x, f, archive, tracker = init_arrays(key, problem, config, len(PHASES), population)
    h = config.memory_size
    half = jnp.full((h,), 0.5, x.dtype)
    return State(x, f, jnp.asarray(config.pop_size, jnp.int32), archive,
                 jnp.zeros((), jnp.int32), half, half, jnp.zeros((), jnp.int32), tracker)


def step(state: State, key: jax.Array, problem, config: Config):
    x, f = state.population, state.fitness
    n = x.shape[0]
    size, nxt, cap = sizes_now(config, state.tracker)
    active = jnp.arange(n) < size
    k_r, k_cr, k_f, k_mut, k_cross, k_fix, k_arc = jax.random.split(key, 7)
    r = jax.random.randint(k_r, (n,), 0, config.memory_size)
    cr = sample_cr(k_cr, state.memory_cr[r])
    f_scale = cauchy_positive(k_f, state.memory_f[r])
    v = current_to_pbest(k_mut, x, f_scale, size, state.archive, state.archive_size,
                         config.p_best)
    u = _common.binomial_crossover(k_cross, x, v, cr)
    u = _common.repair(u, x, problem, config.boundary, k_fix)
    f_u, tracker = accounting.evaluate(problem, state.tracker, u, GENERATION, config.max_evals,
                                   active=active)
    x_new, f_new, improved, delta = select(x, f, u, f_u, active)
    m_cr = update_memory(state.memory_cr, state.memory_pos, cr, delta, terminal=True)
    m_f = update_memory(state.memory_f, state.memory_pos, f_scale, delta, terminal=False)
    pos = jnp.where(jnp.sum(delta) > 0, (state.memory_pos + 1) % config.memory_size,
                    state.memory_pos)
    archive, arc_n = update_archive(k_arc, state.archive, state.archive_size, x, improved, cap)
    x_new, f_new = sort_population(x_new, f_new, active)
    x_new, f_new = sort_population(x_new, f_new, jnp.arange(n) < nxt)
    new = State(x_new, f_new, nxt, archive, arc_n, m_cr, m_f, pos, tracker)
    return new, Info(nxt, arc_n, jnp.sum(improved))


init_evals = contract.pop_size  # N_init evaluations at init


def evals_per_iteration(config, dim: int) -> int:
    """N_min: the fewest a generation makes (the population shrinks to it)."""
    return config.min_pop_size


def n_iterations(problem, config) -> int:
    """The generations of the population schedule (`population_sizes`)."""
    return len(population_sizes(config)) - 1


contract.complete(__name__)

"""LSHADE-cnEpSin: Awad, Ali & Suganthan (2017), "Ensemble sinusoidal differential
covariance matrix adaptation with Euclidean neighborhood for solving CEC2017
benchmark problems", IEEE CEC 2017, 372-379. It extends LSHADE-EpSin (Awad, Ali,
Suganthan & Reynolds, CEC 2016), itself L-SHADE (`edmo_jax.baselines.lshade`) with
sinusoidal F.

What differs from L-SHADE (everything else, memories, archive, current-to-pbest/1,
linear population size reduction, is `lshade`'s):

1. F in the first half of the run (NFE <= MAX_NFE / 2), an ensemble of two
   sinusoidal schedules, one chosen per generation g (1-based) out of G_max:

       (1) non-adaptive, decreasing:  F = 0.5 (sin(2 pi freq g + pi) (G_max - g) / G_max + 1)
       (2) adaptive, increasing:      F_i = 0.5 (sin(2 pi freq_i g) g / G_max + 1),
           freq_i ~ Cauchy(M_freq[r_i], 0.1) (drawn again while <= 0, truncated to 1)

   with freq = 0.5. Performance adaptation: schedule k is chosen with probability
   S_k / (S_1 + S_2), S_k = ns_k / (ns_k + nf_k) + 0.01 over the generations of
   the last learning period LP = 20 (0.5 each before LP generations have passed);
   ns_k / nf_k count the trials of the generations that used k which did / did not
   improve. M_freq is updated like M_F, from the frequencies of successful trials,
   in generations that used (2). In the second half, F is L-SHADE's Cauchy draw.
2. Covariance matrix learning with Euclidean neighbourhood, in a generation with
   probability pc = 0.4: the round(ps N_G) members nearest to the best (ps = 0.5,
   at least 2) give a covariance matrix C = B diag B^T; target and mutant are
   rotated into its eigenbasis (x B, v B), crossed over there (binomial with
   CR_i) and rotated back. Otherwise the crossover is L-SHADE's.

Defaults. EDMO paper Table 3: p = 0.11, |A| = 1.4, H = 5 (these are also the
authors' values); N_init = 18 D, N_min = 4, memories 0.5, freq = 0.5, LP = 20,
pc = 0.4, ps = 0.5 (the authors'). G_max is the number of generations of the run,
computed from the size schedule (the authors hard-code 2163 for D = 10 and 2745 for
D = 30, the same count for their setting). The local search of LSHADE-EpSin is not
part of cnEpSin.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, configs, contract
from edmo_jax.baselines import _common, lshade

PHASES = lshade.PHASES
INIT, GENERATION = lshade.INIT, lshade.GENERATION
TANABE_FUKUNAGA = lshade.TANABE_FUKUNAGA  # noqa: F401  (the L-SHADE defaults, for cec_config)
AWAD = dict(archive_rate=1.4, memory_size=5, p_best=0.11, min_pop_size=4,
            boundary=_common.MIDPOINT)


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """LSHADE-cnEpSin settings (the L-SHADE fields, then its own).

    Attributes:
      pop_size, max_iters, max_evals, boundary, memory_size, archive_rate, p_best,
        min_pop_size: as `lshade.Config`.
      freq: the frequency of the non-adaptive schedule and the initial M_freq (0.5).
      learning_period: LP, generations of success statistics (20).
      pc: probability of the covariance-matrix crossover in a generation (0.4).
      ps: neighbourhood size as a fraction of the population (0.5).
    """

    memory_size: int = 5
    archive_rate: float = 1.4
    p_best: float = 0.11
    min_pop_size: int = 4
    freq: float = 0.5
    learning_period: int = 20
    pc: float = 0.4
    ps: float = 0.5

    def __post_init__(self):
        lshade.check(self)
        configs.check_config(self, positive=("freq", "ps"), unit=("pc", "ps"), min_pop=4,
                             boundaries=lshade.BOUNDARIES)
        if not isinstance(self.learning_period, int) or self.learning_period < 1:
            raise ValueError(f"learning_period must be an int >= 1, "
                             f"got {self.learning_period!r}")


# archive_rate is static: the archive's capacity, round(archive_rate * N), is a shape
configs.register(Config, static=("archive_rate",))


def cec_config(dim: int, **overrides) -> Config:
    """The authors' setting under the CEC protocol: N_init = 18 D, 10000 D evaluations."""
    return Config(**{**dict(pop_size=18 * dim, max_iters=1, max_evals=10000 * dim),
                     **AWAD, **overrides})


class State(NamedTuple):
    population: jax.Array  # (N_init, D), best first; rows >= size inactive
    fitness: jax.Array
    size: jax.Array
    archive: jax.Array
    archive_size: jax.Array
    memory_cr: jax.Array  # (H,)
    memory_f: jax.Array  # (H,)
    memory_freq: jax.Array  # (H,)
    memory_pos: jax.Array
    success: jax.Array  # (LP, 2) ns_k of the last LP generations
    failure: jax.Array  # (LP, 2) nf_k
    tracker: accounting.Tracker


class Info(NamedTuple):
    size: jax.Array
    schedule: jax.Array  # 0: L-SHADE's F, 1 or 2: the sinusoidal schedule used
    rotated: jax.Array  # the covariance-matrix crossover was used
    successes: jax.Array


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """As `lshade.init` (a warm start `population` is N_init = pop_size points; archive,
    memories, M_freq and the schedule statistics start as in a random start)."""
    x, f, archive, tracker = lshade.init_arrays(key, problem, config, len(PHASES), population)
    h, lp = config.memory_size, config.learning_period
    half = jnp.full((h,), 0.5, x.dtype)
    zeros = jnp.zeros((lp, 2), jnp.int32)
    return State(x, f, jnp.asarray(config.pop_size, jnp.int32), archive,
                 jnp.zeros((), jnp.int32), half, half, jnp.full((h,), config.freq, x.dtype),
                 jnp.zeros((), jnp.int32), zeros, zeros, tracker)


def _schedule_probability(state: State, gen):
    """P(schedule 1): S_1 / (S_1 + S_2) over the last LP generations (0.5 before)."""
    ns, nf = jnp.sum(state.success, axis=0), jnp.sum(state.failure, axis=0)
    rate = ns / jnp.maximum(ns + nf, 1) + 0.01
    return jnp.where(gen > state.success.shape[0], rate[0] / jnp.sum(rate), 0.5)


def _rotated_crossover(key, x, v, cr, size, ps):
    """Binomial crossover in the eigenbasis of the covariance of the round(ps N_G)
    members nearest to the best (row 0)."""
    n, d = x.shape
    active = jnp.arange(n) < size
    dist = jnp.where(active, jnp.sum((x - x[0]) ** 2, axis=1), jnp.inf)
    n_sub = jnp.maximum(jnp.floor(ps * size + 0.5), 2)
    near = (jnp.argsort(jnp.argsort(dist)) < n_sub).astype(x.dtype)
    mean = near @ x / jnp.sum(near)
    dev = (x - mean) * near[:, None]
    cov = dev.T @ dev / jnp.maximum(jnp.sum(near) - 1, 1)
    _, b = jnp.linalg.eigh(0.5 * (cov + cov.T))
    return _common.binomial_crossover(key, x @ b, v @ b, cr) @ b.T


def step(state: State, key: jax.Array, problem, config: Config):
    x, f = state.population, state.fitness
    n = x.shape[0]
    size, nxt, cap = lshade.sizes_now(config, state.tracker)
    active = jnp.arange(n) < size
    keys = jax.random.split(key, 11)
    g_max = n_iterations(problem, config)
    gen = state.tracker.iteration + 1  # 1-based generation
    r = jax.random.randint(keys[0], (n,), 0, config.memory_size)
    cr = lshade.sample_cr(keys[1], state.memory_cr[r])
    f_cauchy = lshade.cauchy_positive(keys[2], state.memory_f[r])
    freq_i = lshade.cauchy_positive(keys[3], state.memory_freq[r])
    sin1 = 0.5 * (jnp.sin(2 * jnp.pi * config.freq * gen + jnp.pi) * (g_max - gen) / g_max + 1)
    sin2 = 0.5 * (jnp.sin(2 * jnp.pi * freq_i * gen) * gen / g_max + 1)
    first_half = accounting.progress(state.tracker, config) <= 0.5
    use1 = jax.random.uniform(keys[4]) < _schedule_probability(state, gen)
    schedule = jnp.where(first_half, jnp.where(use1, 1, 2), 0)
    f_scale = jnp.where(schedule == 1, sin1, jnp.where(schedule == 2, sin2, f_cauchy))
    f_scale = jnp.broadcast_to(f_scale, (n,)).astype(x.dtype)
    v = lshade.current_to_pbest(keys[5], x, f_scale, size, state.archive, state.archive_size,
                                config.p_best)
    rotated = jax.random.uniform(keys[6]) < config.pc
    u = jnp.where(rotated, _rotated_crossover(keys[7], x, v, cr, size, config.ps),
                  _common.binomial_crossover(keys[7], x, v, cr))
    u = _common.repair(u, x, problem, config.boundary, keys[8])
    f_u, tracker = accounting.evaluate(problem, state.tracker, u, GENERATION, config.max_evals,
                                   active=active)
    x_new, f_new, improved, delta = lshade.select(x, f, u, f_u, active)
    pos = state.memory_pos
    m_cr = lshade.update_memory(state.memory_cr, pos, cr, delta, terminal=True)
    m_f = lshade.update_memory(state.memory_f, pos, f_scale, delta, terminal=False)
    m_freq = lshade.update_memory(state.memory_freq, pos, freq_i,
                                  jnp.where(schedule == 2, delta, 0.0), terminal=False)
    pos = jnp.where(jnp.sum(delta) > 0, (pos + 1) % config.memory_size, pos)
    n_ok = jnp.sum(improved).astype(jnp.int32)
    n_bad = jnp.sum(active & ~improved).astype(jnp.int32)
    slot = (gen - 1) % config.learning_period
    which = jnp.arange(2) == schedule - 1  # no statistics in the second half
    success = state.success.at[slot].set(jnp.where(which, n_ok, 0))
    failure = state.failure.at[slot].set(jnp.where(which, n_bad, 0))
    archive, arc_n = lshade.update_archive(keys[9], state.archive, state.archive_size, x,
                                           improved, cap)
    x_new, f_new = lshade.sort_population(x_new, f_new, active)
    x_new, f_new = lshade.sort_population(x_new, f_new, jnp.arange(n) < nxt)
    new = State(x_new, f_new, nxt, archive, arc_n, m_cr, m_f, m_freq, pos, success, failure,
                tracker)
    return new, Info(nxt, schedule, rotated, n_ok)


# L-SHADE's population schedule, and so its counts (G_max is its generations)
init_evals, evals_per_iteration = lshade.init_evals, lshade.evals_per_iteration
n_iterations, evals_per_run = lshade.n_iterations, lshade.evals_per_run

contract.complete(__name__)

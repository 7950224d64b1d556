"""jSO: Brest, Maucec & Boskovic (2017), "Single objective real-parameter
optimization: algorithm jSO", IEEE CEC 2017, 1311-1318. An iL-SHADE (Brest et al.,
CEC 2016), itself an L-SHADE (`edmo_jax.baselines.lshade`), with a weighted mutation.

What differs from L-SHADE (the archive, the selection, the weighted Lehmer means and
the linear population size reduction are `lshade`'s code). With `nfe` the
evaluations made so far, read per trial vector, and MAX the budget:

    r_i ~ U{1..H}; (mu_F, mu_CR) = (M_F[r_i], M_CR[r_i]), or (0.9, 0.9) if r_i = H
    CR_i ~ N(mu_CR, 0.1) clipped to [0, 1]; 0 if mu_CR < 0;
        CR_i >= 0.7 while nfe < MAX / 4, CR_i >= 0.6 while nfe < MAX / 2
    F_i ~ Cauchy(mu_F, 0.1), drawn again while <= 0, truncated to 1;
        F_i <= 0.7 while nfe < 0.6 MAX
    v_i = x_i + F_w,i (x_pbest - x_i) + F_i (x_r1 - x_r2)      (current-to-pBest-w/1)
        F_w,i = 0.7 F_i (nfe < 0.2 MAX), 0.8 F_i (nfe < 0.4 MAX), 1.2 F_i otherwise;
        pbest uniform among the best n_p, and != i while nfe < MAX / 2
    memory at k after a generation with successes:
        M_F[k] <- (mean_WL(S_F) + M_F[k]) / 2
        M_CR[k] <- (mean_WL(S_CR) + M_CR[k]) / 2, mean_WL(S_CR) read as -1 if max S_CR = 0
    n_p = round(p N_G), p = p_max (1 - nfe / (2 MAX)), recomputed when N_G shrinks

Defaults (the authors'): N_init = round(25 ln(D) sqrt(D)) (`cec_config`), N_min = 4,
H = 5, M_F = 0.3 and M_CR = 0.8 at the start, |A| = round(1.0 N) (`archive_rate`),
p_max = 0.25 (`p_best`), midpoint bound handling in `cec_config` ("clip" by default,
as every algorithm here).

Sources and readings. The semantics are those of the authors' C++ code as carried by
the EARS framework of their university (`org.um.feri.ears.algorithms.so.jso.jSO`):
p decreases from 0.25 to 0.125 as above (pyade's `jso.py` and the paper's text
read p increasing), the phases follow evaluations, not generations (pyade uses
generations for CR and F), and M_CR is averaged with its old value even when the new
mean is the terminal -1 (so M_CR can be negative, and every mu_CR < 0 gives CR = 0).
Our population is sorted best first, so the evaluation order within a generation
(which sets nfe for each trial) is by rank instead of by slot. n_p is at least 2
(the code relies on round(0.25 N_init) >= 2). The archive is L-SHADE's here: the
beaten parents join and a random subset of at most round(N_{G+1}) is kept (the code
overwrites random slots; with rate 1.0 the capacities agree). The size schedule is
`lshade.population_sizes` (the code's `round((4 - N_init) / MAX * nfe + N_init)`
agrees with it except for a possible one-ulp rounding at an exact half).
Under `max_iters`, nfe / MAX reads t / T.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from edmo_jax.core import accounting, configs, contract
from edmo_jax.baselines import _common, lshade

PHASES = lshade.PHASES
INIT, GENERATION = lshade.INIT, lshade.GENERATION
State, Info = lshade.State, lshade.Info
FIXED_MU = 0.9  # the last memory slot always proposes mu_F = mu_CR = 0.9


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """jSO settings.

    Attributes:
      pop_size: N_init (jSO: round(25 ln(D) sqrt(D)), `cec_config`).
      boundary: "clip", "reflect", "random" or "midpoint" (the authors').
      memory_size: H, the last slot being the fixed 0.9 (5).
      archive_rate: |A| = round(archive_rate N) (1.0).
      p_best: p_max of current-to-pBest-w/1 (0.25).
      min_pop_size: N_min (4).
      init_memory_f, init_memory_cr: the memories' initial values (0.3, 0.8).
    """

    memory_size: int = 5
    archive_rate: float = 1.0
    p_best: float = 0.25
    min_pop_size: int = 4
    init_memory_f: float = 0.3
    init_memory_cr: float = 0.8

    def __post_init__(self):
        lshade.check(self)
        if self.memory_size < 2:
            raise ValueError(f"jso: memory_size must be >= 2 (the last slot is fixed), "
                             f"got {self.memory_size}")
        configs.check_config(self, positive=("init_memory_f",), unit=("init_memory_cr",),
                             min_pop=4, boundaries=lshade.BOUNDARIES)


# archive_rate is static: the archive's capacity, round(archive_rate * N), is a shape
configs.register(Config, static=("archive_rate",))


def default_pop_size(dim: int) -> int:
    """N_init = round(25 ln(D) sqrt(D)): 182 at D = 10, 466 at D = 30."""
    return int(math.floor(25 * math.log(dim) * math.sqrt(dim) + 0.5))


def cec_config(dim: int, **overrides) -> Config:
    """The authors' setting under the CEC protocol: N_init = round(25 ln(D) sqrt(D)),
    MAX_NFE = 10000 D, midpoint bound handling."""
    return Config(**{**dict(pop_size=default_pop_size(dim), max_iters=1,
                            max_evals=10000 * dim, boundary=_common.MIDPOINT), **overrides})


def pbest_schedule(config):
    """Host-side, per generation g: the population size and budget fraction at the
    last reduction before g (N_init and 0 before the first), from which
    n_p = round(p_max (1 - frac / 2) size)."""
    sizes = lshade.population_sizes(config)
    g = np.arange(len(sizes) - 1)
    if config.max_evals is None:
        frac = (g + 1) / config.max_iters
    else:
        nfe = np.minimum(sizes[0] + np.cumsum(sizes[:-1]), config.max_evals)
        frac = nfe / config.max_evals
    p_size, p_frac = [int(sizes[0])], [0.0]
    for k in g[:-1]:  # the value used in generation k + 1
        shrunk = sizes[k + 1] < sizes[k]
        p_size.append(int(sizes[k + 1]) if shrunk else p_size[-1])
        p_frac.append(float(frac[k]) if shrunk else p_frac[-1])
    return np.asarray(p_size, np.int32), np.asarray(p_frac)


def _row_progress(tracker, config, n):
    """nfe / MAX as each of the n trial vectors (in row order) is evaluated."""
    if config.max_evals is None:
        return jnp.full((n,), accounting.progress(tracker, config))
    return accounting.used_fraction(tracker.total + jnp.arange(n), config.max_evals)


def sample_parameters(key, memory_f, memory_cr, prog):
    """CR_i, F_i and F_w,i of jSO's stage rules, for budget fractions `prog (n,)`."""
    n, h = prog.shape[0], memory_f.shape[0]
    k_r, k_cr, k_f = jax.random.split(key, 3)
    r = jax.random.randint(k_r, (n,), 0, h)
    mu_f = jnp.where(r == h - 1, FIXED_MU, memory_f[r])
    mu_cr = jnp.where(r == h - 1, FIXED_MU, memory_cr[r])
    cr = jnp.clip(mu_cr + 0.1 * jax.random.normal(k_cr, (n,), prog.dtype), 0.0, 1.0)
    cr = jnp.where(mu_cr < 0, 0.0, cr)
    cr = jnp.where(prog < 0.25, jnp.maximum(cr, 0.7),
                   jnp.where(prog < 0.5, jnp.maximum(cr, 0.6), cr))
    f = lshade.cauchy_positive(k_f, mu_f)
    f = jnp.where(prog < 0.6, jnp.minimum(f, 0.7), f)
    f_w = f * jnp.where(prog < 0.2, 0.7, jnp.where(prog < 0.4, 0.8, 1.2))
    return cr, f, f_w


def update_memory(memory, pos, values, delta, terminal: bool):
    """iL-SHADE's rule: the average of L-SHADE's new entry and the old one."""
    new = lshade.update_memory(memory, pos, values, delta, terminal)
    return memory.at[pos].set(0.5 * (new[pos] + memory[pos]))


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """The initial state; `population` (None: drawn as the algorithm draws) is a warm
    start, checked by `loop.given_population` and evaluated in the init phase."""
    x, f, archive, tracker = lshade.init_arrays(key, problem, config, len(PHASES), population)
    h = config.memory_size
    return State(x, f, jnp.asarray(config.pop_size, jnp.int32), archive,
                 jnp.zeros((), jnp.int32), jnp.full((h,), config.init_memory_cr, x.dtype),
                 jnp.full((h,), config.init_memory_f, x.dtype), jnp.zeros((), jnp.int32),
                 tracker)


def step(state: State, key: jax.Array, problem, config: Config):
    x, f = state.population, state.fitness
    n = x.shape[0]
    size, nxt, cap = lshade.sizes_now(config, state.tracker)
    active = jnp.arange(n) < size
    k_par, k_mut, k_cross, k_fix, k_arc = jax.random.split(key, 5)
    prog = _row_progress(state.tracker, config, n)
    cr, f_scale, f_w = sample_parameters(k_par, state.memory_f, state.memory_cr, prog)
    p_size, p_frac = (jnp.asarray(a) for a in pbest_schedule(config))
    g = jnp.minimum(state.tracker.iteration, p_size.shape[0] - 1)
    n_p = jnp.maximum(jnp.floor(config.p_best * (1 - 0.5 * p_frac[g]) * p_size[g] + 0.5), 2)
    v = lshade.current_to_pbest(k_mut, x, f_scale, size, state.archive, state.archive_size,
                                config.p_best, f_pbest=f_w, n_pbest=jnp.minimum(n_p, size),
                                pbest_not_self=prog < 0.5)
    u = _common.binomial_crossover(k_cross, x, v, cr)
    u = _common.repair(u, x, problem, config.boundary, k_fix)
    f_u, tracker = accounting.evaluate(problem, state.tracker, u, GENERATION, config.max_evals,
                                       active=active)
    x_new, f_new, improved, delta = lshade.select(x, f, u, f_u, active)
    m_cr = update_memory(state.memory_cr, state.memory_pos, cr, delta, terminal=True)
    m_f = update_memory(state.memory_f, state.memory_pos, f_scale, delta, terminal=False)
    pos = jnp.where(jnp.sum(delta) > 0, (state.memory_pos + 1) % config.memory_size,
                    state.memory_pos)
    archive, arc_n = lshade.update_archive(k_arc, state.archive, state.archive_size, x,
                                           improved, cap)
    x_new, f_new = lshade.sort_population(x_new, f_new, active)
    x_new, f_new = lshade.sort_population(x_new, f_new, jnp.arange(n) < nxt)
    new = State(x_new, f_new, nxt, archive, arc_n, m_cr, m_f, pos, tracker)
    return new, Info(nxt, arc_n, jnp.sum(improved))


# L-SHADE's population schedule, and so its counts
init_evals, evals_per_iteration = lshade.init_evals, lshade.evals_per_iteration
n_iterations, evals_per_run = lshade.n_iterations, lshade.evals_per_run

contract.complete(__name__)

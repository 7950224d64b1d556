"""BDMSAO, the hybrid binary dwarf mongoose optimizer with simulated annealing
(Akinola, Ezugwu, Oyelade & Agushaka 2022, "A hybrid binary dwarf mongoose
optimization algorithm with simulated annealing for feature selection on high
dimensional multi-class datasets", Scientific Reports 12:14945), in a continuous
form: a reading, since the method selects features (binary positions through a
transfer function) and neither its code nor the EDMO paper says how it was run on
continuous problems. docs/rivals.md (part 2) records the reading; in short:

BDMO is the global search and SA the acceptance: the moves of the original DMO
(Agushaka et al. 2022; `edmo_jax.strategies.dmo`, with the readings of
docs/algorithm.md), each candidate accepted by the Metropolis rule instead of
greedily,
    accept if f' <= f, else with probability exp(-sm / T_t),
    sm = (f' - f) / max(|f'|, |f|)        (DMO's sleeping mound, Eq. 4),
    T_t = T0 alpha^t                      (geometric cooling, once an iteration),
with EDMO Table 3's peep, T0, alpha = 2, 0.1, 0.99. The relative change sm is the
scale on which T0 = 0.1 was set (a feature-selection fitness lies in [0, 1]); it
makes the rule independent of the objective's scale. Table 3's mu = 0.5 has no
continuous counterpart (our reading: the binarisation threshold of the transfer
function), so it is not used.

One iteration (n = N - bs foragers):
1. alpha-led foraging (Eq. 2-3): n trials, each from a member drawn by the alpha
   roulette with a random partner; each member's best trial competes with it;
2. scouts (Eq. 3-4): a move for every member, giving the sleeping mounds sm;
3. the move to the next sleeping mound (Eq. 5-8);
4. babysitter exchange: members that failed L = round(0.6 D bs) times since they
   last improved restart uniformly (at most bs an iteration; the best stays).
3n evaluations an iteration, plus the exchanges. A failed trial is one that does
not improve (an accepted worse move counts as failed). The best point ever
evaluated is the result (SA may leave it).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, bounds, configs, contract, loop
from edmo_jax.strategies import dmo

PHASES = ("init", "foraging", "scout", "relocation", "babysitter")
INIT, FORAGING, SCOUT, RELOCATION, BABYSITTER = range(len(PHASES))


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """BDMSAO settings (EDMO Table 3: peep, T0, alpha = 2, 0.1, 0.99).

    Attributes:
      pop_size: N, babysitters included (n = N - babysitters forage).
      boundary: "clip" (default), "reflect" or "random".
      babysitters: bs = 3, also the most exchanges an iteration.
      exchange_factor: L = round(exchange_factor D bs) (0.6, as DMO).
      peep: Eq. 3's step scale (2).
      t0: the initial temperature T0 (0.1).
      cooling: alpha, T_t = T0 alpha^t (0.99).
    """

    babysitters: int = 3
    exchange_factor: float = 0.6
    peep: float = 2.0
    t0: float = 0.1
    cooling: float = 0.99

    def __post_init__(self):
        configs.check_config(self, positive=("peep", "t0", "exchange_factor"),
                             unit=("cooling",))
        if not isinstance(self.babysitters, int) or self.babysitters < 0:
            raise ValueError(f"bdmsao: babysitters must be an int >= 0, "
                             f"got {self.babysitters!r}")
        if self.pop_size < self.babysitters + 2:
            raise ValueError(f"bdmsao: pop_size must be >= babysitters + 2 = "
                             f"{self.babysitters + 2}, got {self.pop_size}")

    @property
    def n_foragers(self) -> int:
        return self.pop_size - self.babysitters


configs.register(Config)


class State(NamedTuple):
    population: jax.Array  # (n, D)
    fitness: jax.Array  # (n,)
    counters: jax.Array  # (n,) failed trials since the member last improved
    mound_mean: jax.Array  # () mean sleeping mound of the previous iteration (Eq. 5)
    tracker: accounting.Tracker


class Info(NamedTuple):
    temperature: jax.Array
    accepted_worse: jax.Array  # worse candidates accepted by the Metropolis rule
    exchanged: jax.Array


def temperature(iteration, config: Config):
    """T_t = T0 alpha^t, t = 0 at the first iteration."""
    return config.t0 * config.cooling ** iteration


def metropolis(u, f_old, f_new, temp):
    """Accept a finite candidate if not worse, else if u < exp(-sm / T), u ~ U(0, 1)
    (sm the relative change of Eq. 4). Returns (accept, accepted while worse)."""
    sm = dmo.sleeping_mound(f_new, f_old)
    lucky = u < jnp.exp(-sm / temp)
    better = f_new <= f_old
    accept = jnp.isfinite(f_new) & (better | lucky)
    return accept, accept & ~better


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """The initial state; `population` (None: drawn as the algorithm draws) is a warm
    start, checked by `loop.given_population` and evaluated in the init phase."""
    n = config.n_foragers
    x, f, tracker = loop.initial_population(key, problem, n, len(PHASES), INIT,
                                              config.max_evals, population)
    return State(x, f, jnp.zeros((n,), jnp.int32), jnp.asarray(jnp.inf, x.dtype), tracker)


def _move(key, u, x, f, counters, cand, phase, temp, problem, config, tracker):
    """Evaluate one candidate per member, accept by the Metropolis rule, count."""
    cand = bounds.repair(cand, problem.lower, problem.upper, config.boundary, key)
    f_c, tracker = accounting.evaluate(problem, tracker, cand, phase, config.max_evals)
    accept, worse = metropolis(u, f, f_c, temp)
    improved = f_c <= f
    counters = jnp.where(improved, 0, counters + 1)
    x = jnp.where(accept[:, None], cand, x)
    return x, jnp.where(accept, f_c, f), counters, f_c, jnp.sum(worse), tracker


def _forage(key, u, x, f, counters, temp, problem, config, tracker):
    """Eq. 2-3: n roulette-led trials; each member's best trial competes with it.
    `u` (n, n + 1) ~ U(0, 1): the roulette (Gumbel-max) and the acceptance."""
    n = x.shape[0]
    k_partner, k_move, k_fix = jax.random.split(key, 3)
    gumbel = -jnp.log(-jnp.log(jnp.clip(u[:, :n], jnp.finfo(u.dtype).tiny, 1.0)))
    target = jnp.argmax(dmo.alpha_logits(f)[None, :] + gumbel, axis=1)
    cand = dmo.food_source(k_move, x[target], x[dmo.partner_indices(k_partner, target, n)],
                           config.peep)
    cand = bounds.repair(cand, problem.lower, problem.upper, config.boundary, k_fix)
    f_c, tracker = accounting.evaluate(problem, tracker, cand, FORAGING, config.max_evals)
    # Each member's best trial: the lowest f, the first such trial on a tie.
    trial = jnp.lexsort((jnp.arange(n), f_c, target))
    first = jnp.ones((n,), bool).at[1:].set(target[trial][1:] != target[trial][:-1])
    best = jnp.full((n,), n).at[target[trial]].min(jnp.where(first, trial, n))
    has = best < n
    f_best = jnp.where(has, f_c[jnp.minimum(best, n - 1)], jnp.inf)
    accept, worse = metropolis(u[:, n], f, f_best, temp)
    fails = jax.ops.segment_sum((f_c > f[target]).astype(jnp.int32), target, num_segments=n)
    counters = jnp.where(has & (f_best <= f), 0, counters + fails)
    x = jnp.where(accept[:, None], cand[jnp.minimum(best, n - 1)], x)
    return x, jnp.where(accept, f_best, f), counters, jnp.sum(worse), tracker


def _exchange(key, x, f, counters, problem, config, tracker):
    """Babysitter exchange: the (at most bs) most stalled members with a counter of at
    least L restart uniformly; the best stays."""
    bs = config.babysitters
    if bs == 0:
        return x, f, counters, jnp.zeros((), jnp.int32), tracker
    limit = round(config.exchange_factor * problem.dim * bs)
    _, idx = jax.lax.top_k(counters.at[jnp.argmin(f)].set(-1), bs)
    due = counters[idx] >= limit
    fresh = loop.uniform_population(key, problem, bs)
    f_fresh, tracker = accounting.evaluate(problem, tracker, fresh, BABYSITTER,
                                           config.max_evals, active=due)
    done = due & jnp.isfinite(f_fresh)
    x = x.at[idx].set(jnp.where(done[:, None], fresh, x[idx]))
    f = f.at[idx].set(jnp.where(done, f_fresh, f[idx]))
    counters = counters.at[idx].set(jnp.where(done, 0, counters[idx]))
    return x, f, counters, jnp.sum(done), tracker


def step(state: State, key: jax.Array, problem, config: Config):
    x, f, counters, tracker = state.population, state.fitness, state.counters, state.tracker
    n = x.shape[0]
    k = jax.random.split(key, 8)
    u = jax.random.uniform(k[7], (n, n + 3), x.dtype)  # roulette and the three acceptances
    temp = temperature(tracker.iteration, config)
    p = accounting.progress(tracker, config)
    x, f, counters, worse1, tracker = _forage(k[0], u[:, :n + 1], x, f, counters, temp,
                                              problem, config, tracker)
    # Scouts (Eq. 3-4).
    partner = dmo.partner_indices(k[1], jnp.arange(n), n)
    f_before = f
    cand = dmo.food_source(k[3], x, x[partner], config.peep)
    x, f, counters, f_scout, worse2, tracker = _move(k[2], u[:, n + 1], x, f, counters, cand,
                                                     SCOUT, temp, problem, config, tracker)
    sm = dmo.sleeping_mound(f_scout, f_before)
    # The next sleeping mound (Eq. 5-8).
    mound_mean = jnp.mean(sm)
    retreat = mound_mean > state.mound_mean
    cand = dmo.scout_move(k[4], x, dmo.direction_vector(x, sm), dmo.mobility(p), retreat)
    x, f, counters, _, worse3, tracker = _move(k[5], u[:, n + 2], x, f, counters, cand,
                                               RELOCATION, temp, problem, config, tracker)
    x, f, counters, exchanged, tracker = _exchange(k[6], x, f, counters, problem, config,
                                                   tracker)
    state = State(x, f, counters, mound_mean, tracker)
    return state, Info(temp, worse1 + worse2 + worse3, exchanged)


def init_evals(config: Config, dim: int) -> int:
    """n = N - bs foragers."""
    return config.n_foragers


def evals_per_iteration(config: Config, dim: int) -> int:
    """3n: foraging, scouts and the relocation, a trial each per forager."""
    return 3 * config.n_foragers


DATA_DEPENDENT_PHASES = ("babysitter",)  # the exchanges the counters trigger


contract.complete(__name__)

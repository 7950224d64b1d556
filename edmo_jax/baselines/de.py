"""DE/rand/1/bin, Storn & Price (1997), J. Global Optim. 11:341-359.

For every target `x_i`, with `r1, r2, r3` distinct and different from `i`:

    v_i = x_r1 + F (x_r2 - x_r3)                       (mutation)
    u_ij = v_ij if rand_ij < CR or j = j_rand, else x_ij   (binomial crossover)
    x_i <- u_i if f(u_i) <= f(x_i)                      (greedy selection)

F = 0.5 and CR = 0.9 (Storn & Price's recommended setting; the EDMO paper's
Table 3 gives none). All targets of a generation are processed in parallel from
the same population (the synchronous DE of the original). One generation costs
`pop_size` evaluations; the initial population costs `pop_size` more.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, configs, contract, loop, selection
from edmo_jax.baselines import _common

PHASES = ("init", "generation")
INIT, GENERATION = range(len(PHASES))
BOUNDARIES = ("clip", "reflect", "random", _common.MIDPOINT)


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """DE/rand/1/bin settings.

    Attributes:
      pop_size: NP (>= 4: three distinct partners besides the target).
      boundary: "clip", "reflect", "random" (`edmo_jax.core.bounds`) or "midpoint"
        (half-way between the bound and the target).
      f: the differential weight F (0.5).
      cr: the crossover rate CR (0.9).
    """

    f: float = 0.5
    cr: float = 0.9

    def __post_init__(self):
        configs.check_config(self, positive=("f",), unit=("cr",), min_pop=4,
                             boundaries=BOUNDARIES)


configs.register(Config)


class State(NamedTuple):
    population: jax.Array  # (n, D)
    fitness: jax.Array  # (n,)
    tracker: accounting.Tracker


class Info(NamedTuple):
    accepted: jax.Array  # trials that replaced their target


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """NP points uniform in the box, or the warm start `population` (NP, D), evaluated."""
    x, f, tracker = loop.initial_population(key, problem, config.pop_size, len(PHASES), INIT,
                                              config.max_evals, population)
    return State(x, f, tracker)


def step(state: State, key: jax.Array, problem, config: Config):
    x, f = state.population, state.fitness
    n = x.shape[0]
    k1, k2, k3, k_cross, k_fix = jax.random.split(key, 5)
    i = jnp.arange(n)
    r1 = _common.distinct_index(k1, n, [i])
    r2 = _common.distinct_index(k2, n, [i, r1])
    r3 = _common.distinct_index(k3, n, [i, r1, r2])
    v = x[r1] + config.f * (x[r2] - x[r3])
    u = _common.binomial_crossover(k_cross, x, v, config.cr)
    u = _common.repair(u, x, problem, config.boundary, k_fix)
    f_u, tracker = accounting.evaluate(problem, state.tracker, u, GENERATION, config.max_evals)
    x, f, accept = selection.greedy(x, f, u, f_u)
    return State(x, f, tracker), Info(jnp.sum(accept))


init_evals = contract.pop_size  # N evaluations at init
evals_per_iteration = contract.pop_size  # and N an iteration


contract.complete(__name__)

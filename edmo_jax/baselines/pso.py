"""Inertia-weight PSO: Kennedy & Eberhart (1995) with the linearly decreasing
inertia weight of Shi & Eberhart (1998, "A modified particle swarm optimizer",
IEEE ICEC; and "Empirical study of particle swarm optimization", CEC 1999).

    v_i <- w v_i + c1 r1 (p_i - x_i) + c2 r2 (g - x_i),   r1, r2 ~ U(0, 1)^D
    v_i <- clip(v_i, -v_max, v_max),                      v_max = vmax_fraction (ub - lb)
    x_i <- repair(x_i + v_i)
    w = w_max - (w_max - w_min) t / T                     (0.9 -> 0.4)

c1 = c2 = 2 (Kennedy & Eberhart; Shi & Eberhart). The velocity clamp is
v_max = 0.2 (ub - lb), a common choice (Shi & Eberhart 1998 study v_max as a
fraction of the dynamic range); velocities start at 0. `p_i` is the personal best
and `g` the global best of the swarm (gbest topology). `t / T` is
`accounting.progress`, so under `max_evals` the weight follows the evaluations.
The state's `population`/`fitness` are the current positions and their values;
the personal bests are `State.best_x`/`best_f`. One iteration costs `pop_size`
evaluations.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, configs, contract, loop, selection
from edmo_jax.baselines import _common

PHASES = ("init", "move")
INIT, MOVE = range(len(PHASES))


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """PSO settings.

    Attributes:
      pop_size: swarm size.
      boundary: "clip", "reflect" or "random" (`edmo_jax.core.bounds`).
      w_max, w_min: inertia weight, linearly from w_max to w_min (0.9, 0.4).
      c1, c2: cognitive and social coefficients (2, 2).
      vmax_fraction: velocity clamp as a fraction of (ub - lb) (0.2).
    """

    w_max: float = 0.9
    w_min: float = 0.4
    c1: float = 2.0
    c2: float = 2.0
    vmax_fraction: float = 0.2

    def __post_init__(self):
        configs.check_config(self, positive=("c1", "c2", "vmax_fraction"))
        if not 0 <= self.w_min <= self.w_max:
            raise ValueError("pso: need 0 <= w_min <= w_max")


configs.register(Config)


class State(NamedTuple):
    population: jax.Array  # (n, D) positions
    fitness: jax.Array  # (n,) their values
    velocity: jax.Array  # (n, D)
    best_x: jax.Array  # (n, D) personal bests
    best_f: jax.Array  # (n,)
    tracker: accounting.Tracker


class Info(NamedTuple):
    inertia: jax.Array


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """Positions uniform in the box, or the warm start `population` (pop_size, D),
    evaluated; either way they are the personal bests and the velocities start at 0."""
    x, f, tracker = loop.initial_population(key, problem, config.pop_size, len(PHASES), INIT,
                                              config.max_evals, population)
    return State(x, f, jnp.zeros_like(x), x, f, tracker)


def step(state: State, key: jax.Array, problem, config: Config):
    x, v = state.population, state.velocity
    k1, k2, k_fix = jax.random.split(key, 3)
    w = config.w_max - (config.w_max - config.w_min) * accounting.progress(state.tracker, config)
    g = state.best_x[jnp.argmin(state.best_f)]
    r1 = jax.random.uniform(k1, x.shape, x.dtype)
    r2 = jax.random.uniform(k2, x.shape, x.dtype)
    v = w * v + config.c1 * r1 * (state.best_x - x) + config.c2 * r2 * (g - x)
    v_max = config.vmax_fraction * (problem.upper - problem.lower)
    v = jnp.clip(v, -v_max, v_max)
    x = _common.repair(x + v, x, problem, config.boundary, k_fix)
    f, tracker = accounting.evaluate(problem, state.tracker, x, MOVE, config.max_evals)
    best_x, best_f, _ = selection.greedy(state.best_x, state.best_f, x, f)
    return (State(x, f, v, best_x, best_f, tracker),
            Info(w))


init_evals = contract.pop_size  # N evaluations at init
evals_per_iteration = contract.pop_size  # and N an iteration


contract.complete(__name__)

"""Gravitational Search Algorithm, Rashedi, Nezamabadi-pour & Saryazdi (2009),
"GSA: A Gravitational Search Algorithm", Information Sciences 179:2232-2248.

Per iteration, with the current fitness `fit` (minimised; Eq. 14-18):

    m_i = (fit_i - worst) / (best - worst),   M_i = m_i / sum_j m_j
    G(t) = G0 exp(-alpha t / T)                                     (Eq. 28)
    a_i^d = sum_{j in Kbest, j != i} rand_j G M_j (x_j^d - x_i^d) / (R_ij + eps)
    v_i^d <- rand_i^d v_i^d + a_i^d,   x_i <- repair(x_i + v_i)     (Eq. 11-12)

with R_ij the Euclidean distance, eps = 2^-52, and Kbest the agents with the
largest masses, their number decreasing linearly from N to 1 with t / T
(Section 3). G0 = 100 and alpha = 20, as in the paper and in Table 3 of the EDMO
paper. The attraction coefficient rand_j is one draw per pair (i, j) and the
velocity factor one per coordinate, as in the authors' MATLAB code. Agents with a
non-finite fitness get mass 0; when all fitness values are equal every mass is 1/N.
The authors' code re-initialises coordinates that leave the box (`boundary="random"`);
the default here is "clip" like every other algorithm of the project. One
iteration costs `pop_size` evaluations.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, configs, contract, loop
from edmo_jax.baselines import _common

PHASES = ("init", "move")
INIT, MOVE = range(len(PHASES))
EPS = 2.0 ** -52


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """GSA settings.

    Attributes:
      pop_size: N agents.
      boundary: "clip", "reflect" or "random" (`edmo_jax.core.bounds`).
      g0: initial gravitational constant G0 (100).
      alpha: decay rate of G (20).
      final_kbest: Kbest at the end of the run as a fraction of N; 0 means 1 agent
        (the paper). The authors' code uses 2 %.
    """

    g0: float = 100.0
    alpha: float = 20.0
    final_kbest: float = 0.0

    def __post_init__(self):
        configs.check_config(self, positive=("g0",), unit=("final_kbest",))
        if not self.alpha >= 0:
            raise ValueError(f"gsa: alpha must be >= 0, got {self.alpha!r}")


configs.register(Config)


class State(NamedTuple):
    population: jax.Array  # (n, D)
    fitness: jax.Array  # (n,)
    velocity: jax.Array  # (n, D)
    tracker: accounting.Tracker


class Info(NamedTuple):
    kbest: jax.Array
    g: jax.Array


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """Agents uniform in the box, or the warm start `population` (N, D), evaluated;
    velocities start at 0 either way."""
    x, f, tracker = loop.initial_population(key, problem, config.pop_size, len(PHASES), INIT,
                                              config.max_evals, population)
    return State(x, f, jnp.zeros_like(x), tracker)


def masses(f: jax.Array) -> jax.Array:
    """Eq. 15-16 for minimisation: normalised masses, 0 for non-finite fitness."""
    finite = jnp.isfinite(f)
    best = jnp.min(f)
    worst = jnp.max(jnp.where(finite, f, -jnp.inf))
    span = best - worst
    m = jnp.where(span < 0, (f - worst) / jnp.where(span < 0, span, 1.0), 1.0)
    m = jnp.where(finite, m, 0.0)
    total = jnp.sum(m)
    return jnp.where(total > 0, m / jnp.where(total > 0, total, 1.0), 1.0 / f.shape[0])


def step(state: State, key: jax.Array, problem, config: Config):
    x, f, v = state.population, state.fitness, state.velocity
    n = x.shape[0]
    k_pair, k_vel, k_fix = jax.random.split(key, 3)
    p = accounting.progress(state.tracker, config)
    g = config.g0 * jnp.exp(-config.alpha * p)
    final = jnp.maximum(config.final_kbest * n, 1.0)
    kbest = jnp.round(n - (n - final) * p).astype(jnp.int32)
    m = masses(f)
    rank = jnp.argsort(jnp.argsort(-m))  # 0 for the heaviest (stable)
    in_kbest = rank < kbest  # (n,) the attracting agents j
    diff = x[None, :, :] - x[:, None, :]  # (i, j, D): x_j - x_i
    r = jnp.sqrt(jnp.sum(diff * diff, axis=-1))  # (i, j)
    coef = jax.random.uniform(k_pair, (n, n), x.dtype) * g * m[None, :] / (r + EPS)
    coef = jnp.where(in_kbest[None, :] & ~jnp.eye(n, dtype=bool), coef, 0.0)
    a = jnp.einsum("ij,ijd->id", coef, diff)
    v = jax.random.uniform(k_vel, x.shape, x.dtype) * v + a
    x = _common.repair(x + v, x, problem, config.boundary, k_fix)
    f, tracker = accounting.evaluate(problem, state.tracker, x, MOVE, config.max_evals)
    return State(x, f, v, tracker), Info(kbest, g)


init_evals = contract.pop_size  # N evaluations at init
evals_per_iteration = contract.pop_size  # and N an iteration


contract.complete(__name__)

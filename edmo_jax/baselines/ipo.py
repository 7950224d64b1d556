"""IPO, inclined planes system optimization: Mozaffari, Abdy & Zahiri (2016),
"IPO: an inclined planes system optimization algorithm", Computing and Informatics
35(1), 222-240; reference code `ali-ece/IPO-Inclined-Planes-system-Optimization-Algorithm`
(`IPO.m`, `initialization.m`).

N balls slide down the planes that join them to the balls below them (the paper's
Eq. 3-9, Delta t = 1; the global version):

    phi_ij^d = atan((f_j - f_i) / (x_i^d - x_j^d))                      (Eq. 3)
    a_i^d    = sum over j with f_j < f_i of sin(phi_ij^d)              (Eq. 6)
    x_i^d   <- x_i^d + k1(t) r1 a_i^d + k2(t) r2 (x_best^d - x_i^d)    (Eq. 8-9)
    k1(t) = c1 / (1 + exp((t - shift1) scale1))      decreasing        (Eq. 16)
    k2(t) = c2 / (1 + exp(-(t - shift2) scale2))     increasing        (Eq. 17)

r1, r2 ~ U(0, 1)^D, x_best the best ball of all iterations so far (replaced only
when strictly better, as `IPO.m`), t = 1, 2, ... the iteration. Points leaving the
box are clipped (as `IPO.m`). One iteration costs N evaluations.

Parameters. The EDMO paper's Table 3 gives k1, k2 = 0.7184, 2.7613: they are c1, c2
of the code's setting for its first test function (`initialization.m`, 'testfunc1'),
whose other four constants are shift1 = 72.4684, shift2 = 188.5077, scale1 = 0.035,
scale2 = 0.8245, used here (tuned there for T = 500 iterations of N = 50 balls).

Readings. Eq. 6 as printed takes U(f_j - f_i) with U(w) = 1 for w > 0, that is the
balls above; the text ("acceleration is evaluated only for balls with lower
heights") and `IPO.m` (`dheight < 0`) take the balls below, as here. The schedules
follow the absolute iteration t, as `IPO.m` (under `max_evals` too, t counts
iterations of N evaluations). A coordinate shared by two balls gives
atan(-inf) = -pi/2, as the code's division by zero. The code's stall stop
(`stallgenlimit`, `TolFun`) is not used: a run spends its whole budget.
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


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """IPO settings.

    Attributes:
      pop_size: N, the balls (50).
      boundary: "clip" (as `IPO.m`), "reflect" or "random".
      c1, c2: the sigmoid heights of k1 and k2 (0.7184, 2.7613; EDMO Table 3).
      shift1, shift2, scale1, scale2: the sigmoids' centres and slopes, in
        iterations (72.4684, 188.5077, 0.035, 0.8245; `initialization.m`).
    """

    c1: float = 0.7184
    c2: float = 2.7613
    shift1: float = 72.4684
    shift2: float = 188.5077
    scale1: float = 0.035
    scale2: float = 0.8245

    def __post_init__(self):
        configs.check_config(self, positive=("c1", "c2", "scale1", "scale2"), min_pop=2)


configs.register(Config)


class State(NamedTuple):
    population: jax.Array  # (N, D) the balls
    fitness: jax.Array  # (N,) their heights
    best_x: jax.Array  # (D,) the best ball of all iterations
    best_f: jax.Array  # ()
    tracker: accounting.Tracker


class Info(NamedTuple):
    k1: jax.Array
    k2: jax.Array


def coefficients(t, config):
    """k1(t), k2(t) of Eq. 16-17 at iteration t (1-based)."""
    k1 = config.c1 / (1 + jnp.exp((t - config.shift1) * config.scale1))
    k2 = config.c2 / (1 + jnp.exp(-(t - config.shift2) * config.scale2))
    return k1, k2


def acceleration(x, f):
    """Eq. 3 and 6: a_i^d = sum_{j: f_j < f_i} sin(atan((f_j - f_i) / (x_i^d - x_j^d)))."""
    dh = f[None, :] - f[:, None]  # dh[i, j] = f_j - f_i
    below = dh < 0  # False for NaN (two infinite heights)
    dx = x[:, None, :] - x[None, :, :]  # (N, N, D)
    ratio = jnp.where(below, dh, -1.0)[:, :, None] / dx
    return jnp.sum(jnp.where(below[:, :, None], jnp.sin(jnp.arctan(ratio)), 0.0), axis=1)


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """The initial state; `population` (None: drawn as the algorithm draws) is a warm
    start, checked by `loop.given_population` and evaluated in the init phase."""
    x, f, tracker = loop.initial_population(key, problem, config.pop_size, len(PHASES), INIT,
                                            config.max_evals, population)
    i = jnp.argmin(f)
    return State(x, f, x[i], f[i], tracker)


def step(state: State, key: jax.Array, problem, config: Config):
    x, f = state.population, state.fitness
    k1_key, k2_key, k_fix = jax.random.split(key, 3)
    k1, k2 = coefficients(state.tracker.iteration + 1, config)
    r1 = jax.random.uniform(k1_key, x.shape, x.dtype)
    r2 = jax.random.uniform(k2_key, x.shape, x.dtype)
    x = x + k1 * r1 * acceleration(x, f) + k2 * r2 * (state.best_x - x)  # Eq. 8
    x = _common.repair(x, state.population, problem, config.boundary, k_fix)
    f, tracker = accounting.evaluate(problem, state.tracker, x, MOVE, config.max_evals)
    i = jnp.argmin(f)
    better = f[i] < state.best_f
    best_x = jnp.where(better, x[i], state.best_x)
    best_f = jnp.where(better, f[i], state.best_f)
    return (State(x, f, best_x, best_f, tracker),
            Info(k1, k2))


init_evals = contract.pop_size  # N evaluations at init
evals_per_iteration = contract.pop_size  # and N an iteration


contract.complete(__name__)

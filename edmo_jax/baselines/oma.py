"""OMA, optical microscope algorithm: Cheng & Sholeh (2023), "Optical microscope
algorithm: a new metaheuristic inspired by microscope magnification for solving
engineering optimization problems", Knowledge-Based Systems, doi
10.1016/j.knosys.2023.110939; reference code `avl-am/optimization-algorithm`
(`OMA/OMA.m`, by the second author).

Two phases an iteration, each a trial for every target object followed by a strict
greedy replacement (`<`, as the code):

    objective lens:  x_i' = x_i + r (m_o (x_best - x_i)),  m_o = 1.40
    eyepiece:        x_i' = x_i + r (m_e s_i),            m_e = 0.55
                     s_i = x_j - x_i if f_j < f_i else x_i - x_j,  j != i uniform

with r ~ U(0, 1)^D and x_best the best object at the start of the iteration. The
initial population ("naked eyes") is a logistic chaotic sequence down the
population, c_1 ~ U(0, 1)^D, c_{k+1} = 4 c_k (1 - c_k), x_k = lb + c_k (ub - lb).
Two evaluations per object an iteration: 2N (the code reports `iter * NP`, half of
what it spends, and leaves out the N of the initial population).

Parameters: the magnifications 1.40 and 0.55 are the code's; the EDMO paper's
Table 3 lists only "m^r in [0, 1]", the uniform r.

Defects of `OMA.m`, fixed by default; `reference_defects=True` reproduces the first
two and `boundary="wrap"` the third (`REFERENCE` sets both):
1. the objective-lens step is `x + r 1.40 x_best`, a step along the best position
   itself (towards or away from the origin), not towards the best;
2. the logistic map lacks its factor 4, c_{k+1} = c_k (1 - c_k), which decays to 0,
   so the population crowds at the lower bound;
3. bounds wrap around: a coordinate past a bound re-enters from the other side by
   its excess. The code leaves a point still outside when the excess is over a
   width; here the excess wraps modulo the width, so every evaluated point lies in
   the box.

Reading: the code updates the best, and the eyepiece partners, one object at a
time; here each phase is a synchronous population update (the best and the partners
are read at the phase's start).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, bounds, configs, contract
from edmo_jax.baselines import _common

PHASES = ("init", "objective", "eyepiece")
INIT, OBJECTIVE, EYEPIECE = range(len(PHASES))
WRAP = "wrap"
BOUNDARIES = bounds.METHODS + (WRAP,)
REFERENCE = dict(reference_defects=True, boundary=WRAP)


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """OMA settings.

    Attributes:
      pop_size: NP, the target objects (50).
      boundary: "clip", "reflect", "random" or "wrap" (the code's).
      objective_mag, eyepiece_mag: m_o, m_e (1.40, 0.55).
      reference_defects: reproduce `OMA.m`'s objective-lens step and logistic map.
    """

    objective_mag: float = 1.40
    eyepiece_mag: float = 0.55
    reference_defects: bool = False

    def __post_init__(self):
        configs.check_config(self, positive=("objective_mag", "eyepiece_mag"), min_pop=2,
                             boundaries=BOUNDARIES)


configs.register(Config)


class State(NamedTuple):
    population: jax.Array  # (N, D)
    fitness: jax.Array  # (N,)
    tracker: accounting.Tracker


class Info(NamedTuple):
    objective_accepted: jax.Array
    eyepiece_accepted: jax.Array


def wrap(x, lower, upper):
    """Re-enter from the opposite bound by the excess (modulo the width)."""
    x = jnp.where(jnp.isfinite(x), x, 0.5 * (lower + upper))
    outside = (x < lower) | (x > upper)
    wrapped = lower + jnp.mod(x - lower, upper - lower)
    return jnp.clip(jnp.where(outside, wrapped, x), lower, upper)


def repair(x, parent, problem, config, key):
    if config.boundary == WRAP:
        return wrap(x, problem.lower, problem.upper)
    return _common.repair(x, parent, problem, config.boundary, key)


def logistic_population(key, problem, n, reference: bool = False):
    """c_1 ~ U(0, 1)^D, c_{k+1} = 4 c_k (1 - c_k) (`reference`: c_k (1 - c_k))."""
    gain = 1.0 if reference else 4.0

    def next_c(c, _):
        return gain * c * (1 - c), c

    c0 = jax.random.uniform(key, (problem.dim,), problem.lower.dtype)
    _, c = jax.lax.scan(next_c, c0, None, length=n)
    return problem.lower + c * (problem.upper - problem.lower)


def _replace_strict(x, f, cand, f_cand):
    """Keep a candidate strictly better (`<`, as `OMA.m`; +inf never is)."""
    accept = f_cand < f
    return jnp.where(accept[:, None], cand, x), jnp.where(accept, f_cand, f), accept


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """The initial state; `population` (None: drawn as the algorithm draws) is a warm
    start, checked by `loop.given_population` and evaluated in the init phase."""
    x, f, tracker = _common.drawn_population(
        lambda: logistic_population(key, problem, config.pop_size, config.reference_defects),
        problem, config, len(PHASES), INIT, population)
    return State(x, f, tracker)


def objective_lens(key, x, f, config):
    """x_i + r (m_o (x_best - x_i)); `reference_defects`: x_i + r (m_o x_best)."""
    best = x[jnp.argmin(f)]
    towards = best if config.reference_defects else best - x
    return x + jax.random.uniform(key, x.shape, x.dtype) * (config.objective_mag * towards)


def eyepiece(key, x, f, config):
    """x_i + r (m_e s_i), s_i towards a random other object if it is better, else away."""
    k_j, k_r = jax.random.split(key)
    n = x.shape[0]
    j = _common.distinct_index(k_j, n, [jnp.arange(n)])
    space = jnp.where((f[j] < f)[:, None], x[j] - x, x - x[j])
    return x + jax.random.uniform(k_r, x.shape, x.dtype) * (config.eyepiece_mag * space)


def step(state: State, key: jax.Array, problem, config: Config):
    x, f = state.population, state.fitness
    k_obj, k_fix1, k_eye, k_fix2 = jax.random.split(key, 4)
    cand = repair(objective_lens(k_obj, x, f, config), x, problem, config, k_fix1)
    f_cand, tracker = accounting.evaluate(problem, state.tracker, cand, OBJECTIVE,
                                          config.max_evals)
    x, f, acc_o = _replace_strict(x, f, cand, f_cand)
    cand = repair(eyepiece(k_eye, x, f, config), x, problem, config, k_fix2)
    f_cand, tracker = accounting.evaluate(problem, tracker, cand, EYEPIECE, config.max_evals)
    x, f, acc_e = _replace_strict(x, f, cand, f_cand)
    return (State(x, f, tracker),
            Info(jnp.sum(acc_o), jnp.sum(acc_e)))


init_evals = contract.pop_size  # N evaluations at init


def evals_per_iteration(config: Config, dim: int) -> int:
    """2N: one evaluation per lens, per member."""
    return 2 * config.pop_size


contract.complete(__name__)

"""Information acquisition optimizer (IAO): Wu, Li, Jiang & Zhou (2024),
"Information acquisition optimizer: a new efficient algorithm for solving
numerical and constrained engineering optimization problems", The Journal of
Supercomputing, doi:10.1007/s11227-024-06384-3. Reference code: MathWorks File
Exchange 169331 (MATLAB; a Python port follows it line by line). The EDMO
paper's Table 3 gives "beta, epsilon in [0, 1]", the code's U(0, 1) draws; the
identification is discussed in docs/rivals.md (part 2).

One iteration, t = 1..T, with p = t / T, three phases, each evaluated and kept
if not worse, every draw per agent:

1. Information collection (Eq. 1): x' = x + theta (x_r1 - x_r2), theta ~ U(-1, 1),
   r1, r2 uniform (with replacement, as `randi`).
2. Information filtering and evaluation (Eq. 2-6):
       xi    = 2 mod(3.468 a (1 - b z), 1),        a, b ~ U(0, 1)
       phi   = (cos 2c + 1)(1 - p),                 c ~ U(0, 1)
       gamma = sin((pi / 4)^p) + phi + ln(p) / 8
       delta = cos(pi/2 sqrt|gamma|) / xi,  lambda = 2^(sqrt|gamma| - 2)
       x' = x - delta r (x_r3 - x)  or  x' = x + delta r (x_r4 - x)   (probability 1/2 each),
   r3 != r4.
3. Information analysis and organisation (Eq. 7), with g the best so far:
       phi >= 0.5:  x' = g cos(pi/2 lambda^(1/6)) - r (mean_d g_d - x)
       otherwise:   x' = g cos(pi/2 lambda^(1/6)) - 0.8 (r r' g - (2 r'' - 1) x)

3N evaluations an iteration. The reference updates agents one at a time (each
agent's filtering and organisation read the population as the earlier agents left
it, and the best is updated after every evaluation); here each phase moves the
whole population at once, with the best updated between phases (a documented
reading). Bounds: the reference clips, as our default.

The reference's z is `cos(acos(rand * 1e4))`: the argument of acos lies outside
[-1, 1] for all but one draw in 10^4; MATLAB then computes in complex arithmetic,
where cos(acos(z)) = z, so its z is `rand * 1e4` (a real-arithmetic port gets
NaN there: the Python port never accepts a filtering move). We read the map
with its argument in the domain of acos, z = cos(acos(u)) = u, u ~ U(0, 1).
`matlab_defects=True` reproduces the MATLAB values (z = 1e4 u) and the
reference's re-evaluation of the whole population at the start of every
iteration after the first (N more evaluations, of unchanged points: 4N an
iteration, 4 N T a run as the reference's).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, configs, contract, loop, selection
from edmo_jax.baselines import _common

PHASES = ("init", "collection", "filtering", "organisation", "reevaluation")
INIT, COLLECTION, FILTERING, ORGANISATION, REEVALUATION = range(len(PHASES))
CHAOS_SCALE_MATLAB = 1e4  # the reference's acos(rand * 10^4)


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """IAO settings (the algorithm has no tuned constants).

    Attributes:
      pop_size: N (at least 2: r3 != r4).
      boundary: "clip" (default and the reference), "reflect" or "random".
      matlab_defects: the reference's z = 1e4 u and its re-evaluation of every
        agent each iteration (module docstring).
    """

    matlab_defects: bool = False

    def __post_init__(self):
        configs.check_config(self, min_pop=2)


configs.register(Config)


class State(NamedTuple):
    population: jax.Array  # (N, D)
    fitness: jax.Array  # (N,)
    tracker: accounting.Tracker


class Info(NamedTuple):
    mean_phi: jax.Array


# -- closed-form parts --------------------------------------------------------

def chaotic_xi(a, b, z):
    """Eq. 3: xi = 2 mod(3.468 a (1 - b z), 1), in [0, 2)."""
    return 2.0 * jnp.mod(3.468 * a * (1.0 - b * z), 1.0)


def schedule(p, c):
    """Eq. 4-6 at progress p in (0, 1] and c ~ U(0, 1): (phi, gamma, lambda)."""
    phi = (jnp.cos(2.0 * c) + 1.0) * (1.0 - p)
    gamma = jnp.sin((jnp.pi / 4) ** p) + phi + jnp.log(p) / 8.0
    lam = 2.0 ** (jnp.sqrt(jnp.abs(gamma)) - 2.0)
    return phi, gamma, lam


def filter_step(gamma, xi):
    """Eq. 2's delta = cos(pi/2 sqrt|gamma|) / xi."""
    return jnp.cos(jnp.pi / 2 * jnp.sqrt(jnp.abs(gamma))) / xi


def organise(x, g, phi, lam, u):
    """Eq. 7, both branches, chosen per agent by phi >= 0.5; `u` (N, 4) ~ U(0, 1)."""
    head = g * jnp.cos(jnp.pi / 2 * jnp.sqrt(lam ** (1.0 / 3.0)))[:, None]
    near = head - u[:, :1] * (jnp.mean(g) - x)
    far = head - 0.8 * (u[:, 1:2] * u[:, 2:3] * g - (2.0 * u[:, 3:4] - 1.0) * x)
    return jnp.where((phi >= 0.5)[:, None], near, far)


# -- the run -------------------------------------------------------------------------

def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """The initial state; `population` (None: drawn as the algorithm draws) is a warm
    start, checked by `loop.given_population` and evaluated in the init phase."""
    x, f, tracker = loop.initial_population(key, problem, config.pop_size, len(PHASES), INIT,
                                              config.max_evals, population)
    return State(x, f, tracker)


def _evaluate_greedy(cand, x, f, tracker, phase, problem, config, key):
    cand = _common.repair(cand, x, problem, config.boundary, key)
    f_c, tracker = accounting.evaluate(problem, tracker, cand, phase, config.max_evals)
    x, f, _ = selection.greedy(x, f, cand, f_c)
    return x, f, tracker


def step(state: State, key: jax.Array, problem, config: Config):
    x, f, tracker = state.population, state.fitness, state.tracker
    n = config.pop_size
    k_draw, k_r4, k1, k2, k3 = jax.random.split(key, 5)
    # Every per-agent draw of the iteration from one block (fewer random kernels).
    u = jax.random.uniform(k_draw, (n, 15), x.dtype)
    r1, r2, r3 = (jnp.minimum(jnp.floor(u[:, j] * n).astype(jnp.int32), n - 1)
                  for j in range(3))
    theta = 2.0 * u[:, 3:4] - 1.0
    a, b, z, c, r, minus = u[:, 4], u[:, 5], u[:, 6], u[:, 7], u[:, 8:9], u[:, 9:10] < 0.5
    p = _common.progress_after(tracker, config)  # t / T with t = 1..T
    if config.matlab_defects:  # the reference evaluates every agent again (its first
        # such sweep is the initial evaluation, made by `init` here)
        again = jnp.full((n,), tracker.iteration > 0)
        f_again, tracker = accounting.evaluate(problem, tracker, x, REEVALUATION,
                                               config.max_evals, active=again)
        f = jnp.where(jnp.isfinite(f_again), f_again, f)
        z = CHAOS_SCALE_MATLAB * z
    # 1. Collection (Eq. 1).
    x, f, tracker = _evaluate_greedy(x + theta * (x[r1] - x[r2]), x, f, tracker, COLLECTION,
                                     problem, config, k1)
    # 2. Filtering and evaluation (Eq. 2-6).
    r4 = _common.distinct_index(k_r4, n, [r3])
    phi, gamma, lam = schedule(p, c)
    delta = filter_step(gamma, chaotic_xi(a, b, z))[:, None]
    cand = jnp.where(minus, x - delta * r * (x[r3] - x), x + delta * r * (x[r4] - x))
    x, f, tracker = _evaluate_greedy(cand, x, f, tracker, FILTERING, problem, config, k2)
    # 3. Analysis and organisation (Eq. 7).
    cand = organise(x, tracker.best_position, phi, lam, u[:, 10:14])
    x, f, tracker = _evaluate_greedy(cand, x, f, tracker, ORGANISATION, problem, config, k3)
    return State(x, f, tracker), Info(jnp.mean(phi))


init_evals = contract.pop_size  # N evaluations at init


def evals_per_iteration(config: Config, dim: int) -> int:
    """3N: one a phase; 4N with `matlab_defects` (the re-evaluation)."""
    return (4 if config.matlab_defects else 3) * config.pop_size


def evals_per_run(config: Config, dim: int) -> int:
    """Evaluations of a run: N, then `evals_per_iteration` an iteration, less the
    first iteration's re-evaluation with `matlab_defects` (4 N T under `max_iters`,
    as the reference's), within `max_evals`."""
    n, per = config.pop_size, evals_per_iteration(config, dim)
    total = n + loop.n_iterations(config, n, per) * per - (n if config.matlab_defects else 0)
    return total if config.max_evals is None else min(total, config.max_evals)


contract.complete(__name__)

"""GWCA, great wall construction algorithm: Guan, Ren et al. (2023), "Great wall
construction algorithm: a novel meta-heuristic algorithm for global optimization",
Expert Systems with Applications 233, 120905; reference code
`guangian/Great-Wall-Construction-Algorithm-...` (`GWCA.m`, whose comments give the
paper's equation numbers used below).

Leaders W1, W2, W3 (the best, second and third worker), personal bests pb_i,
tau = t / T, C = ln((C_max - C_min)(1 - tau) + C_min) with C_max, C_min = e^3, e^2
(Eq. 7), g = 9.8, gamma(x) = the Gamma(P, Q) density at x. Each agent takes one of
three roles, uniformly at random, each iteration:

    engineer (Eq. 3-6):  a = T_w (1 - tau) / M - g (1 - tau) / sin(theta)
                         x <- W1 + s r1 (W1 - x) + r2 x a C gamma(t)
    soldier  (Eq. 9-10): v = M g ((1 - tau) / sin(theta)) C gamma(tau)
                         x <- x + sign(f_k - f_i) (x_k - x) v r1 + r2 (W2 - x)
    labourer (Eq. 11):   x <- x + 2 r1 (W3 - x) + (pb_i - x) gamma(tau)

with theta ~ 80 U(0, 1)^D (radians, as the code), s = +/-1, r1, r2 ~ U(0, 1)^D and
k the agent whose fitness is nearest to f_i. Points leaving the box are clipped (as
the code), every moved agent is evaluated, pb_i is replaced when strictly better.
Then the ceil(e N) worst agents (e = 0.1) restart uniformly in the box, unevaluated:
they move from there in the next iteration, carrying their last fitness until then
(as the code; we draw the restarts at the start of the next iteration, which is the
same process and keeps the state's population and fitness matched). The initial
population is a logistic map of uniform draws, x = lb + 4 u (1 - u) (ub - lb)
(Eq. 1). One iteration costs N evaluations.

Parameters: P, Q, T_w, M = 9, 6, 8.3, 3 (EDMO Table 3, as the code); e = 0.1,
g = 9.8 from the code.

Defects of `GWCA.m`, fixed by default; `reference_defects=True` reproduces them:
1. its `gampdf` divides by Gamma(x) instead of Gamma(P): every gamma term is below
   about 1e-7, and 0 once Gamma(t) overflows (t > 171). Fixed, the engineer's
   gamma(t) peaks at about 0.023 near t = 48; the soldier's and labourer's
   gamma(tau), tau <= 1, stay below 3e-12 either way (the code evaluates them at
   t / T; we keep that);
2. the soldier's nearest neighbour is an index into the list without agent i,
   used as an index into the population (off by one past i; it can pick i itself);
3. the logistic map is applied to the first D entries of the N x D matrix only
   (MATLAB's linear indexing), the rest stays uniform;
4. the agents move one after the other, and each evaluation updates the leaders at
   once, by a rule that never demotes a replaced leader (a new best replaces W1
   and the old W1 is lost; W2 and W3 start at 0 with fitness +inf).
Fixed, the population moves synchronously: the leaders are the best three distinct
fitness values evaluated so far, updated after the iteration, and the soldier's
neighbour is read from the population at the start of the iteration. With
`reference_defects` the agents move sequentially, as the code (a `lax.scan` over
them: slower, same count of evaluations).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
from jax.scipy.special import gamma as gamma_fn, gammaln

from edmo_jax.core import accounting, configs, contract, loop
from edmo_jax.baselines import _common

PHASES = ("init", "move")
INIT, MOVE = range(len(PHASES))
ENGINEER, SOLDIER, LABOURER = range(3)
EPS = 2.220446049250313e-16  # MATLAB's eps, as the code adds it


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """GWCA settings.

    Attributes:
      pop_size: N (50).
      boundary: "clip" (as the code), "reflect" or "random".
      gamma_shape, gamma_scale: P, Q of the Gamma density (9, 6).
      tension: T_w, the engineer's driving term (8.3).
      mass: M (3).
      gravity: g (9.8).
      c_max, c_min: the bounds of C's argument (e^3, e^2).
      eliminated: e, the fraction of worst agents restarted each iteration (0.1).
      reference_defects: reproduce `GWCA.m` (see the module docstring).
    """

    gamma_shape: float = 9.0
    gamma_scale: float = 6.0
    tension: float = 8.3
    mass: float = 3.0
    gravity: float = 9.8
    c_max: float = math.exp(3.0)
    c_min: float = math.exp(2.0)
    eliminated: float = 0.1
    reference_defects: bool = False

    def __post_init__(self):
        configs.check_config(self, positive=("gamma_shape", "gamma_scale", "mass", "c_min"),
                             min_pop=4)
        if not self.c_max >= self.c_min:
            raise ValueError(f"gwca: need c_max >= c_min, got {self.c_max}, {self.c_min}")
        if not 0 <= self.eliminated < 1:
            raise ValueError(f"gwca: eliminated must be in [0, 1), got {self.eliminated!r}")

    @property
    def n_eliminated(self) -> int:
        return int(math.ceil(self.pop_size * self.eliminated))


# eliminated is static: the number of agents restarted, ceil(N * eliminated), is a shape
configs.register(Config, static=("eliminated",))


class State(NamedTuple):
    population: jax.Array  # (N, D)
    fitness: jax.Array  # (N,)
    pbest_x: jax.Array  # (N, D) personal bests
    pbest_f: jax.Array  # (N,)
    leaders_x: jax.Array  # (3, D) W1, W2, W3
    leaders_f: jax.Array  # (3,)
    tracker: accounting.Tracker


class Info(NamedTuple):
    roles: jax.Array  # (3,) how many engineers, soldiers, labourers


def gamma_pdf(x, shape, scale, reference: bool = False):
    """The Gamma(shape, scale) density at x > 0; `reference`: `GWCA.m`'s formula,
    with Gamma(x) in place of Gamma(shape)."""
    if reference:
        return x ** (shape - 1) * jnp.exp(-x / scale) / (gamma_fn(x) * scale ** shape)
    return jnp.exp((shape - 1) * jnp.log(x) - x / scale - gammaln(shape)
                   - shape * jnp.log(scale))


def logistic_population(key, problem, n, reference: bool = False):
    """Eq. 1: lb + 4 u (1 - u) (ub - lb), u ~ U(0, 1); `reference`: the map on the
    first D entries in column-major order only, as `GWCA.m`."""
    u = jax.random.uniform(key, (n, problem.dim), problem.lower.dtype)
    mapped = 4 * u * (1 - u)
    if reference:
        col_major = jnp.arange(n)[:, None] + n * jnp.arange(problem.dim)[None, :]
        mapped = jnp.where(col_major < problem.dim, mapped, u)
    return problem.lower + mapped * (problem.upper - problem.lower)


def best_distinct(x, f, k: int = 3):
    """The k best rows with distinct fitness values (first occurrences first; if
    fewer are distinct, repeated values fill the rest)."""
    order = jnp.argsort(f, stable=True)
    fs = f[order]
    dup = jnp.concatenate([jnp.zeros((1,), bool), fs[1:] == fs[:-1]])
    pick = order[jnp.lexsort((fs, dup))[:k]]
    return x[pick], f[pick]


def reference_leaders(wx, wf, x, f):
    """`GWCA.m`'s leader rule for one evaluated point: a better point replaces W1
    (nothing is demoted); one strictly between W1 and W2 replaces W2; one strictly
    between W2 and W3 replaces W3."""
    to1 = f < wf[0]
    to2 = ~to1 & (f > wf[0]) & (f < wf[1])
    to3 = ~to1 & ~to2 & (f > wf[0]) & (f > wf[1]) & (f < wf[2])
    hit = jnp.stack([to1, to2, to3])
    return jnp.where(hit[:, None], x, wx), jnp.where(hit, f, wf)


def nearest_fitness(f, i, reference: bool = False):
    """Index of the agent whose fitness is nearest to f_i, among the others (the
    first on ties); `reference`: the code's index into the list without i."""
    d = jnp.abs(f - f[i])
    d = jnp.where(jnp.isnan(d) | (jnp.arange(f.shape[0]) == i), jnp.inf, d)
    j = jnp.argmin(d)
    return j - (j > i) if reference else j


def _draws(key, n, d, dtype):
    """Per agent: role, sign s, theta, r1, r2."""
    k_role, k_sign, k_theta, k1, k2 = jax.random.split(key, 5)
    role = jax.random.randint(k_role, (n,), 0, 3)
    sign = jnp.where(jax.random.bernoulli(k_sign, 0.5, (n,)), 1.0, -1.0).astype(dtype)
    theta = 80.0 * jax.random.uniform(k_theta, (n, d), dtype)
    return (role, sign, theta, jax.random.uniform(k1, (n, d), dtype),
            jax.random.uniform(k2, (n, d), dtype))


def move(draw, x, f, x_nb, f_nb, leaders, pbest, t, tau, config):
    """The new position of one agent (Eq. 3-11); `draw` is its row of `_draws`."""
    role, sign, theta, r1, r2 = draw
    ref = config.reference_defects
    c = jnp.log((config.c_max - config.c_min) * (1 - tau) + config.c_min)  # Eq. 7
    h = 1 - tau  # Eq. 6
    a = config.tension * (h + EPS) / config.mass - config.gravity * h / jnp.sin(theta)
    v_eng = a * c * gamma_pdf(t, config.gamma_shape, config.gamma_scale, ref)  # Eq. 5
    engineer = leaders[0] + sign * (leaders[0] - x) * r1 + x * v_eng * r2  # Eq. 3-4
    g_tau = gamma_pdf(tau, config.gamma_shape, config.gamma_scale, ref)
    v_sol = config.mass * config.gravity * ((h + EPS) / jnp.sin(theta)) * c * g_tau  # Eq. 9
    direction = jnp.nan_to_num(jnp.sign(f_nb - f))
    soldier = x + direction * (x_nb - x) * v_sol * r1 + (leaders[1] - x) * r2  # Eq. 10
    labourer = x + 2 * (leaders[2] - x) * r1 + (pbest - x) * g_tau  # Eq. 11
    return jnp.where(role == ENGINEER, engineer, jnp.where(role == SOLDIER, soldier, labourer))


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """The initial state; `population` (None: drawn as the algorithm draws) is a warm
    start, checked by `loop.given_population` and evaluated in the init phase."""
    x, f, tracker = _common.drawn_population(
        lambda: logistic_population(key, problem, config.pop_size, config.reference_defects),
        problem, config, len(PHASES), INIT, population)
    if config.reference_defects:
        start = (jnp.zeros((3, problem.dim), x.dtype), jnp.full((3,), jnp.inf, x.dtype))
        (wx, wf), _ = jax.lax.scan(lambda w, xf: (reference_leaders(*w, *xf), None), start,
                                   (x, f))
    else:
        wx, wf = best_distinct(x, f)
    return State(x, f, x, f, wx, wf, tracker)


def _restart_worst(key, state, problem, config):
    """The ceil(e N) worst agents restart uniformly in the box (not evaluated)."""
    k = config.n_eliminated
    if k == 0:
        return state.population
    worst = jnp.argsort(-state.fitness, stable=True)[:k]
    fresh = loop.uniform_population(key, problem, k)
    restart = state.tracker.iteration > 0  # the code restarts after each iteration
    return state.population.at[worst].set(jnp.where(restart, fresh, state.population[worst]))


def step(state: State, key: jax.Array, problem, config: Config):
    k_restart, k_draw, k_fix = jax.random.split(key, 3)
    x = _restart_worst(k_restart, state, problem, config)
    f = state.fitness
    n, d = x.shape
    t = (state.tracker.iteration + 1).astype(x.dtype)
    tau = _common.progress_after(state.tracker, config)
    draws = _draws(k_draw, n, d, x.dtype)
    if config.reference_defects:
        state, x, f = _sequential(state, x, draws, k_fix, t, tau, problem, config)
        tracker, pbest_x, pbest_f = state.tracker, state.pbest_x, state.pbest_f
        wx, wf = state.leaders_x, state.leaders_f
    else:
        nb = jax.vmap(nearest_fitness, in_axes=(None, 0))(f, jnp.arange(n))
        x_new = jax.vmap(move, in_axes=(0, 0, 0, 0, 0, None, 0, None, None, None))(
            draws, x, f, x[nb], f[nb], state.leaders_x, state.pbest_x, t, tau, config)
        x_new = _common.repair(x_new, x, problem, config.boundary, k_fix)
        f, tracker = accounting.evaluate(problem, state.tracker, x_new, MOVE, config.max_evals)
        x = x_new
        better = f < state.pbest_f
        pbest_x = jnp.where(better[:, None], x, state.pbest_x)
        pbest_f = jnp.where(better, f, state.pbest_f)
        wx, wf = best_distinct(jnp.concatenate([state.leaders_x, x]),
                               jnp.concatenate([state.leaders_f, f]))
    roles = jnp.sum(draws[0][:, None] == jnp.arange(3)[None, :], axis=0)
    return (State(x, f, pbest_x, pbest_f, wx, wf, tracker),
            Info(roles))


def _sequential(state, x, draws, key, t, tau, problem, config):
    """`GWCA.m`'s loop: agent i moves with the leaders and fitness values left by
    agents 0..i-1, is evaluated, and updates them at once."""
    keys = jax.random.split(key, x.shape[0])

    def one(carry, inputs):
        x, f, pbx, pbf, wx, wf, tracker = carry
        i, draw, k = inputs
        nb = nearest_fitness(f, i, reference=True)
        xi = move(draw, x[i], f[i], x[nb], f[nb], wx, pbx[i], t, tau, config)
        xi = _common.repair(xi[None], x[i][None], problem, config.boundary, k)
        fi, tracker = accounting.evaluate(problem, tracker, xi, MOVE, config.max_evals)
        xi, fi = xi[0], fi[0]
        better = fi < pbf[i]
        pbx = pbx.at[i].set(jnp.where(better, xi, pbx[i]))
        pbf = pbf.at[i].set(jnp.where(better, fi, pbf[i]))
        wx, wf = reference_leaders(wx, wf, xi, fi)
        return (x.at[i].set(xi), f.at[i].set(fi), pbx, pbf, wx, wf, tracker), None

    carry = (x, state.fitness, state.pbest_x, state.pbest_f, state.leaders_x,
             state.leaders_f, state.tracker)
    (x, f, pbx, pbf, wx, wf, tracker), _ = jax.lax.scan(
        one, carry, (jnp.arange(x.shape[0]), draws, keys))
    return state._replace(pbest_x=pbx, pbest_f=pbf, leaders_x=wx, leaders_f=wf,
                          tracker=tracker), x, f


init_evals = contract.pop_size  # N evaluations at init
evals_per_iteration = contract.pop_size  # and N an iteration


contract.complete(__name__)

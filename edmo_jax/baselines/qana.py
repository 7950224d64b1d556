"""Quantum-based avian navigation optimizer (QANA): Zamani, Nadimi-Shahraki &
Gandomi (2021), "QANA: Quantum-based avian navigation optimizer algorithm",
Engineering Applications of Artificial Intelligence 104:104314.

A differential-evolution algorithm on k flocks of N / k agents (EDMO Table 3:
k, K, K2 = 10, 9, 50). Semantics from the authors' MATLAB code
(`HodaZamani/HodaZamani.github.io`, `Codes/QANA-CEC2017/`); one iteration:

1. Long-term memory (Definition 1): agent i keeps up to K = 9 of its own past
   positions; its current position is stored when it beats the last one stored,
   appended while there is room, else in place of the stored position farthest
   (Euclidean) from it.
2. Self-adaptive quantum orientation (Definition 5): per agent
       S_i = mu_r + (U(0, 1) - 0.5) + rand (Phi_i - mean_j Phi_j),
       Phi_i = (6 k^2 + 5 w^2 + w^2 cos 2 y_i) / (16 (k^2 + w^2)),  w = 1.760859708, k = 0.3,
   mu_r a random entry of the memory M_S (D entries, 0.5 at start), redrawn until
   0 < S_i <= 1 (drawn directly from that truncation).
3. Qubit-crossover probability (Definition 6): theta_i ~ U(0, pi/2), u_ij ~ U(0, 1),
       CR_ij = |u cos(theta/2)|^2 + |e^{i theta/2} sin(theta/2)|^2
             = u^2 cos^2(theta/2) + sin^2(theta/2)                       (in [0, 1]).
4. V-echelon topology (Definition 3): a flock sorted by fitness has its best as
   header H; the others alternate into a left line L (sorted positions 1, 3, 5...)
   and a right line R (2, 4, 6...); each member follows the one ahead of it in its
   line (H for the first). Each flock mutates with its policy's strategy, with
   x_f the member ahead, a, b two distinct positions from the pooled long-term
   memories of the member's line, s a short-term memory entry, g the best so far:
       DE/quantum/I:   v = g + S (x_f - a) + S (x_f - g) + S (b - s)
       DE/quantum/II:  v = S (g - x_f) + S (x + a - s)
       header (both):  v_H = S_H g + U(lb, ub)
5. Bounds (`boundary`), then the qubit crossover: u_ij = x_ij where rand <= CR_ij
   (the parent is kept), else v_ij; one random coordinate always takes v.
   Every child is evaluated: N evaluations an iteration.
6. Selection keeps a child only if strictly better (the reference). The
   success-based population distribution (Definition 4) then gives
   round(0.7 k) flocks to the strategy whose flocks had the higher mean success
   rate (half each on a tie), in random order; the short-term memory (Definition 2,
   K2 = 50 entries) takes the parents that were improved upon, filled up with
   random old entries; the memory M_S takes the improvement-weighted Lehmer mean
   of the successful S (SHADE), one entry per iteration in turn; the flocks are
   redrawn at random.

Defects of the reference code fixed here, each reproduced by `matlab_defects=True`:
`y` is one scalar draw, so `Phi - mean(Phi)` is 0 and Definition 5 reduces to
`mu + U(-0.5, 0.5)` redrawn into (0, 1] (we draw y per agent); when more than K2
parents improved, the
short-term memory takes rows `Pop(randperm(n_improved, K2))`, the first
n_improved agents by index, instead of K2 of the improved parents. The initial
flocks are drawn, as in the code, uniformly between the smallest and largest
coordinate of a random "geographic position" per flock, in the unit cube mapped
to the box (identical to the code for equal bounds; the code leaves the box when
the bounds differ by coordinate). `docs/rivals.md` (part 2) records the readings.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, configs, contract
from edmo_jax.baselines import _common

PHASES = ("init", "migration")
INIT, MIGRATION = range(len(PHASES))
BOUNDARIES = ("clip", "reflect", "random", _common.MIDPOINT)
W, K_OSC = 1.760859708, 0.3  # Definition 5's constants, from the reference code
STRATEGY_I, STRATEGY_II = 0, 1


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """QANA settings (EDMO Table 3: k, K, K2 = 10, 9, 50).

    Attributes:
      pop_size: N, a multiple of `flocks` with at least 2 agents a flock.
      boundary: "clip" (default, as every algorithm here), "reflect", "random" or
        "midpoint" (the reference: half-way between the bound and the parent).
      flocks: k, the number of flocks (10).
      ltm_size: K, the long-term memory of each agent (9).
      stm_size: K2, the short-term memory (50; min(K2, N) rows are kept).
      policy_share: the share of flocks given to the winning strategy (0.7).
      matlab_defects: reproduce the reference code's defects (module docstring).
    """

    flocks: int = 10
    ltm_size: int = 9
    stm_size: int = 50
    policy_share: float = 0.7
    matlab_defects: bool = False

    def __post_init__(self):
        configs.check_config(self, unit=("policy_share",), boundaries=BOUNDARIES)
        for name in ("flocks", "ltm_size", "stm_size"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise ValueError(f"qana: {name} must be a positive int, "
                                 f"got {getattr(self, name)!r}")
        if self.pop_size % self.flocks or self.pop_size < 2 * self.flocks:
            raise ValueError(
                f"qana: pop_size must be a multiple of flocks={self.flocks} with at least "
                f"2 agents a flock, got pop_size={self.pop_size}")

    @property
    def flock_size(self) -> int:
        return self.pop_size // self.flocks

    @property
    def stm_rows(self) -> int:
        return min(self.stm_size, self.pop_size)


configs.register(Config)


class State(NamedTuple):
    population: jax.Array  # (N, D)
    fitness: jax.Array  # (N,)
    flocks: jax.Array  # (k, N / k) agent indices of each flock, this iteration
    policy: jax.Array  # (k,) STRATEGY_I or STRATEGY_II of each flock
    ltm_x: jax.Array  # (N, K, D) long-term memories
    ltm_f: jax.Array  # (N, K) their fitness
    ltm_size: jax.Array  # (N,) stored entries (1..K)
    stm: jax.Array  # (min(K2, N), D) short-term memory
    orientation: jax.Array  # (D,) the memory M_S of mean orientations
    memory_pos: jax.Array  # () next entry of M_S to overwrite
    tracker: accounting.Tracker


class Info(NamedTuple):
    n_success: jax.Array  # children strictly better than their parent
    n_strategy_i: jax.Array  # flocks on DE/quantum/I for the next iteration
    mean_orientation: jax.Array  # mean of M_S


# -- closed-form parts ---------------------------------------------------------

def qubit_crossover_rate(u: jax.Array, theta: jax.Array) -> jax.Array:
    """Definition 6: the squared norm of `u cos(theta/2)|0> + e^{i theta/2} sin(theta/2)|1>`,
    `u^2 cos^2(theta/2) + sin^2(theta/2)`, clipped to [0, 1] as the reference."""
    return jnp.clip((u * jnp.cos(theta / 2)) ** 2 + jnp.sin(theta / 2) ** 2, 0.0, 1.0)


def oscillator_phase(y: jax.Array) -> jax.Array:
    """Definition 5's Phi(y) = (6 k^2 + 5 w^2 + w^2 cos 2y) / (16 (k^2 + w^2))."""
    return (6 * K_OSC ** 2 + 5 * W ** 2 + W ** 2 * jnp.cos(2 * y)) / (16 * (K_OSC ** 2 + W ** 2))


def echelon_front(flock_size: int):
    """Definition 3: the sorted position each member follows, `max(p - 2, 0)`
    (the header for positions 1 and 2), and the positions of the left (1, 3, ...)
    and right (2, 4, ...) lines."""
    front = [max(p - 2, 0) for p in range(flock_size)]
    return front, list(range(1, flock_size, 2)), list(range(2, flock_size, 2))


def initial_population(key, problem, config: Config) -> jax.Array:
    """Flock j's agents uniform on [min_d g_jd, max_d g_jd]^D for a random g_j in the
    unit cube, mapped to the box (the reference's geographic positions)."""
    k_geo, k_agents = jax.random.split(key)
    dtype = problem.lower.dtype
    g = jax.random.uniform(k_geo, (config.flocks, problem.dim), dtype)
    lo, hi = jnp.min(g, axis=1), jnp.max(g, axis=1)
    u = jax.random.uniform(k_agents, (config.flocks, config.flock_size, problem.dim), dtype)
    unit = hi[:, None, None] + (lo - hi)[:, None, None] * u
    return (problem.lower + (problem.upper - problem.lower) * unit).reshape(-1, problem.dim)


def _alternating_policy(key, n_flocks):
    """Half the flocks on each strategy, in random order."""
    rank = jnp.argsort(jax.random.uniform(key, (n_flocks,)))
    return (rank % 2).astype(jnp.int32)


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """The initial state; `population` (None: drawn as the algorithm draws) is a warm
    start, checked by `loop.given_population` and evaluated in the init phase."""
    k_pop, k_policy = jax.random.split(key)
    x, f, tracker = _common.drawn_population(lambda: initial_population(k_pop, problem, config),
                                             problem, config, len(PHASES), INIT, population)
    n, d, k = config.pop_size, problem.dim, config.ltm_size
    ltm_x = jnp.zeros((n, k, d), x.dtype).at[:, 0].set(x)
    ltm_f = jnp.full((n, k), jnp.inf, x.dtype).at[:, 0].set(f)
    worst = jnp.argsort(f)[::-1][:config.stm_rows]  # the reference: the K2 worst
    return State(
        population=x, fitness=f,
        flocks=jnp.arange(n).reshape(config.flocks, config.flock_size),
        policy=_alternating_policy(k_policy, config.flocks),
        ltm_x=ltm_x, ltm_f=ltm_f, ltm_size=jnp.ones((n,), jnp.int32),
        stm=x[worst], orientation=jnp.full((d,), 0.5, x.dtype),
        memory_pos=jnp.zeros((), jnp.int32), tracker=tracker)


def update_long_term_memory(ltm_x, ltm_f, ltm_size, x, f):
    """Definition 1: store x_i when f_i beats the last stored fitness, appended while
    there is room, else over the stored position farthest from x_i."""
    n, k, _ = ltm_x.shape
    rows = jnp.arange(k)
    last = jnp.take_along_axis(ltm_f, (ltm_size - 1)[:, None], axis=1)[:, 0]
    better = f < last
    full = ltm_size >= k
    dist = jnp.sum((ltm_x - x[:, None, :]) ** 2, axis=-1)
    far = jnp.argmax(jnp.where(rows[None, :] < ltm_size[:, None], dist, -1.0), axis=1)
    slot = jnp.where(full, far, ltm_size)
    write = better[:, None] & (rows[None, :] == slot[:, None])
    ltm_x = jnp.where(write[..., None], x[:, None, :], ltm_x)
    ltm_f = jnp.where(write, f[:, None], ltm_f)
    return ltm_x, ltm_f, ltm_size + (better & ~full).astype(jnp.int32)


def orientation(u, memory, matlab_defects=False):
    """Definition 5 for every agent from `u` (N, 4) ~ U(0, 1): the picks of mu_r and
    y, the scale of the Phi term (its first row: one draw), and S itself.

    S = c - 0.5 + U with c = mu_r + rand (Phi - mean Phi), U ~ U(0, 1), redrawn until
    0 < S <= 1, is U uniform on (0.5 - c, 1.5 - c] within [0, 1): drawn so, exactly,
    without a loop. (The reference redraws S <= 0, then S > 1; for c in (-0.5, 1.5),
    which holds here, the two loops give this same law.) `matlab_defects`: one y
    for all agents, so the Phi term is 0."""
    d = memory.shape[0]
    mu = memory[jnp.minimum(jnp.floor(u[:, 0] * d).astype(jnp.int32), d - 1)]
    phi = oscillator_phase(u[0, 1] if matlab_defects else u[:, 1])
    c = mu + u[0, 2] * (phi - jnp.mean(phi))
    lo, hi = jnp.clip(0.5 - c, 0.0, 1.0), jnp.clip(1.5 - c, 0.0, 1.0)
    return jnp.clip(c - 0.5 + lo + (hi - lo) * u[:, 3], jnp.finfo(u.dtype).tiny, 1.0)


def _line_memories(key, members, ltm_x, ltm_size, stm):
    """For the members `(k, m)` of one line of every flock: two distinct positions
    a, b of the line's pooled long-term memories (a without replacement over the
    line, b != a for each member) and one short-term memory row each (without
    replacement over the line), each `(k, m, D)`."""
    n_flocks, m = members.shape
    n_ltm, rows = ltm_x.shape[1], stm.shape[0]
    pool = ltm_x[members].reshape(n_flocks, m * n_ltm, -1)
    valid = (jnp.arange(n_ltm)[None, None, :] < ltm_size[members][..., None]).reshape(
        n_flocks, m * n_ltm)
    u = jax.random.uniform(key, (n_flocks, (m + 1) * m * n_ltm + rows))
    prio = jnp.where(valid, u[:, :m * n_ltm], 2.0)
    a = jnp.argsort(prio, axis=1)[:, :m]
    prio_b = u[:, m * n_ltm:(m + 1) * m * n_ltm].reshape(n_flocks, m, m * n_ltm)
    taken = jnp.arange(m * n_ltm)[None, None, :] == a[..., None]
    b = jnp.argmin(jnp.where(taken | ~valid[:, None, :], 2.0, prio_b), axis=-1)
    b = jnp.where(jnp.sum(valid, axis=1, keepdims=True) > 1, b, a)  # one stored position
    s = jnp.argsort(u[:, (m + 1) * m * n_ltm:], axis=1)[:, :m]
    take = jax.vmap(lambda p, i: p[i])
    return take(pool, a), take(pool, b), stm[s]


def _mutate(key, u_header, state, si, best, problem, config):
    """Definition 3 and the two quantum mutation strategies, every flock at once;
    `u_header` (k, D) ~ U(0, 1) gives the headers' random points."""
    x, f = state.population, state.fitness
    front, left, right = echelon_front(config.flock_size)
    order = jnp.take_along_axis(state.flocks, jnp.argsort(f[state.flocks], axis=1), axis=1)
    xs, ss = x[order], si[order][..., None]  # (k, FS, D), (k, FS, 1)
    x_front = xs[:, jnp.asarray(front)]
    ltm_a = ltm_b = stm_c = jnp.zeros(xs.shape, x.dtype)
    for line, k_line in zip((left, right), jax.random.split(key)):
        if line:
            pos = jnp.asarray(line)
            a, b, s = _line_memories(k_line, order[:, pos], state.ltm_x, state.ltm_size,
                                     state.stm)
            ltm_a, ltm_b, stm_c = (ltm_a.at[:, pos].set(a), ltm_b.at[:, pos].set(b),
                                   stm_c.at[:, pos].set(s))
    v1 = best + ss * (x_front - ltm_a) + ss * (x_front - best) + ss * (ltm_b - stm_c)
    v2 = ss * (best - x_front) + ss * (xs + ltm_a - stm_c)
    v = jnp.where((state.policy == STRATEGY_I)[:, None, None], v1, v2)
    rand_point = problem.lower + (problem.upper - problem.lower) * u_header
    v = v.at[:, 0].set(ss[:, 0] * best + rand_point)  # the header
    return jnp.zeros_like(x).at[order.reshape(-1)].set(v.reshape(-1, problem.dim))


def qubit_crossover(x, v, theta, u, j_rand):
    """Definition 6: keep the parent's coordinate where rand <= CR; `j_rand` takes v.
    `u` (2, N, D) ~ U(0, 1): the qubit amplitudes and the comparisons."""
    cr = qubit_crossover_rate(u[0], theta[:, None])
    keep = (u[1] <= cr) & (jnp.arange(x.shape[1])[None, :] != j_rand[:, None])
    return jnp.where(keep, x, v)


def success_policy(u_rank, policy, flocks, success, share):
    """Definition 4: the winning strategy (higher mean success rate over its flocks)
    gets round(share k) flocks, in random order (`u_rank` (k,) ~ U(0, 1)); half
    each on a tie."""
    n_flocks = policy.shape[0]
    rate = jnp.mean(success[flocks].astype(jnp.float32), axis=1)

    def mean_rate(strategy):
        on = policy == strategy
        return jnp.where(jnp.any(on), jnp.sum(jnp.where(on, rate, 0.0)) / jnp.sum(on), jnp.nan)

    m1, m2 = mean_rate(STRATEGY_I), mean_rate(STRATEGY_II)
    rank = jnp.argsort(jnp.argsort(u_rank))
    major = rank < jnp.round(share * n_flocks)
    winner = jnp.where(m1 > m2, STRATEGY_I, STRATEGY_II)
    decided = (m1 > m2) | (m1 < m2)
    return jnp.where(decided, jnp.where(major, winner, 1 - winner), rank % 2).astype(jnp.int32)


def update_short_term_memory(u_new, u_old, stm, parents, success, matlab_defects=False):
    """Definition 2: the parents that were improved upon, in random order (`u_new`
    (N,)), filled up with random old entries (`u_old` (K2,)); K2 of them when more
    improved."""
    rows, n = stm.shape[0], parents.shape[0]
    n_success = jnp.sum(success)
    chosen = success
    if matlab_defects:  # Pop(randperm(n_success, K2)): the first n_success agents
        chosen = jnp.where(n_success > rows, jnp.arange(n) < n_success, success)
    new = jnp.argsort(jnp.where(chosen, u_new, 2.0))[:rows]
    old = jnp.argsort(u_old)
    j = jnp.arange(rows)
    from_old = stm[old[jnp.clip(j - n_success, 0, rows - 1)]]
    return jnp.where((j < n_success)[:, None], parents[new], from_old)


def update_orientation(memory, pos, si, f_old, f_new, success):
    """SHADE's memory update: M_S[pos] = the improvement-weighted Lehmer mean of the
    successful S, then pos moves on (cyclically over the D entries)."""
    gain = jnp.where(success, jnp.abs(f_old - f_new), 0.0)
    huge = success & ~jnp.isfinite(gain)  # a parent of non-finite fitness improved
    top = jnp.max(jnp.where(huge, 0.0, gain))
    w = jnp.where(jnp.any(huge), huge.astype(gain.dtype),
                  gain / jnp.where(top > 0, top, 1.0))
    any_success = jnp.any(success)
    mean = _common.lehmer_mean(si, w)
    mean = jnp.where(jnp.sum(w) > 0, mean, memory[pos])
    memory = memory.at[pos].set(jnp.where(any_success, mean, memory[pos]))
    pos = jnp.where(any_success, (pos + 1) % memory.shape[0], pos)
    return memory, pos


def step(state: State, key: jax.Array, problem, config: Config):
    x, f = state.population, state.fitness
    n, d, n_flocks = config.pop_size, problem.dim, config.flocks
    k_agent, k_coord, k_flock, k_stm, k_lines, k_fix = jax.random.split(key, 6)
    # The iteration's draws in a few blocks (fewer random kernels to compile).
    ua = jax.random.uniform(k_agent, (n, 7), x.dtype)  # S (4), theta, j_rand, order
    uc = jax.random.uniform(k_coord, (2, n, d), x.dtype)  # crossover
    uf = jax.random.uniform(k_flock, (n_flocks, d + 1), x.dtype)  # headers, policy order
    us = jax.random.uniform(k_stm, (n + config.stm_rows,), x.dtype)  # short-term memory
    ltm_x, ltm_f, ltm_size = update_long_term_memory(state.ltm_x, state.ltm_f,
                                                     state.ltm_size, x, f)
    state = state._replace(ltm_x=ltm_x, ltm_f=ltm_f, ltm_size=ltm_size)
    si = orientation(ua[:, :4], state.orientation, config.matlab_defects)
    theta = ua[:, 4] * (jnp.pi / 2)
    v = _mutate(k_lines, uf[:, :d], state, si, state.tracker.best_position, problem, config)
    v = _common.repair(v, x, problem, config.boundary, k_fix)
    j_rand = jnp.minimum(jnp.floor(ua[:, 5] * d).astype(jnp.int32), d - 1)
    u = qubit_crossover(x, v, theta, uc, j_rand)
    f_u, tracker = accounting.evaluate(problem, state.tracker, u, MIGRATION, config.max_evals)
    success = f_u < f  # strictly better (not evaluated or non-finite: +inf)
    policy = success_policy(uf[:, d], state.policy, state.flocks, success,
                            config.policy_share)
    stm = update_short_term_memory(us[:n], us[n:], state.stm, x, success,
                                   config.matlab_defects)
    memory, pos = update_orientation(state.orientation, state.memory_pos, si, f, f_u, success)
    x = jnp.where(success[:, None], u, x)
    f = jnp.where(success, f_u, f)
    flocks = jnp.argsort(ua[:, 6]).reshape(n_flocks, config.flock_size)
    state = State(x, f, flocks, policy, ltm_x, ltm_f, ltm_size, stm, memory, pos, tracker)
    return state, Info(jnp.sum(success),
                       jnp.sum(policy == STRATEGY_I), jnp.mean(memory))


init_evals = contract.pop_size  # N evaluations at init
evals_per_iteration = contract.pop_size  # and N an iteration


contract.complete(__name__)

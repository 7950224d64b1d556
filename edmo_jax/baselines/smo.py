"""Starling murmuration optimizer (SMO): Zamani, Nadimi-Shahraki & Gandomi (2022),
"Starling murmuration optimizer: A novel bio-inspired algorithm for global and
engineering optimization", CMAME 392:114616. (Not mealpy's spider monkey `SMO`.)

Semantics from the authors' MATLAB `SMO.m` (as distributed with the CEC2017
benchmark harnesses) and its binary sibling `BSMO.m` (`Zahra-Asghari/BSMO`).
EDMO Table 3: k, lambda, mu = 10, 20, 0.5. One iteration, t = 1..T:

1. Separating (Eq. 1-2): |P_sep| = max(round(N log(t + D) / (2 log T)), 2) random
   starlings; a random subset Q of the coordinates (of random size 1..D) moves,
       x_Q <- g_Q + F_sep,Q (y_Q - x_r,Q),
   g the best starling, y a random row of [archive of bests; P_sep], x_r a random
   separated starling (a permutation of P_sep), F_sep = psi_1(U), U ~ U(0, 1), the
   first excited state of the quantum harmonic oscillator clipped to [0, 1]:
       psi_1(u) = (alpha / (2 sqrt(pi)))^(1/2) 2 alpha u exp(-alpha^2 u^2 / 2),
       alpha = (m k / hbar)^(1/4) (m, k, hbar as the reference: alpha ~ 482).
   Evaluated, greedy.
2. Dynamic multi-flock construction (Definition 2): the others, sorted by fitness;
   the k best are the flocks' representatives, the rest go in blocks of
   floor(M / k) - 1 consecutive sorted members to flocks 1..k (the remainder to
   flock k). Flock quality (Eq. 7): Q_j = sum_l F_l / F_j, F_j the flock's mean
   fitness; flocks with Q_j > mean Q whirl, the others dive (Eq. 8).
3. Whirling (Eq. 16): x <- x + cos(r) (x_RW - x_N), x_RW a random representative
   and r ~ U(0, 1) per flock, x_N a random member of the flock (a permutation).
4. Diving (Definition 4, Eq. 12-15): per member two inverse-Gaussian draws
   IG(mu, lambda) truncated to <= 1 (redrawn), scaled by the rotation matrix C
   (two of its entries drawn per flock): UP = (C11 + C12) IG_1, DOWN = (C21 + C22) IG_2;
   if UP <= DOWN:  x <- R - DOWN (x - x_r)            (x_r a random flock member)
   else:           x <- R + UP (x - x_j + delta)      (x_j a random row of the union
   of the population and the archive, delta uniform in that union's bounding box),
   R the flock's representative. Whirling and diving members are evaluated
   (N - |P_sep| evaluations) and kept if not worse.
5. The best starling is written to row t of the archive of bests (which starts as
   the 20 best initial starlings, so it holds max(20, t) rows).

N evaluations an iteration. Readings (docs/rivals.md (part 2)): the flocks whirl and dive
from one snapshot (the reference updates the population flock by flock, so later
diving flocks see earlier moves in the union set); random rows are drawn with
replacement where the reference draws a permutation of a larger set; |P_sep| is
capped at N - k so that every flock has its representative; T is the scan length
under `max_evals`; acceptance is `<=` (the reference keeps the parent on a tie in
whirling and diving).

Defects fixed, reproduced by `matlab_defects=True`: the oscillator `QHO(U)` returns
its argument (`Out = [y, psi(y)]` cropped to the size of y), so F_sep = U (set
`separation="uniform"` for that alone; psi_1 is nearly 0 for all but ~1 % of the
draws, and SMO with it stalls: docs/rivals.md (part 2)); the diving mean is mu = 1 where
Table 3 says 0.5 (`dive_mu=1.0` for that alone);
three indexing defects: `EPop = Pop(sorted_index)` takes the representatives'
positions with indices into the non-separated subset applied to the whole
population, `Pop(Ind(WhirIdx))` moves the non-separated starlings in index order
while the flock qualities are computed in fitness order, and the separation's x_r
(`Pop(r1)`) and the upward dive's x_j (`UnionSet(a1)`) take the first |P_sep| /
flock-size rows of the population instead of random members of P_sep / of the union.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, configs, contract, loop, selection
from edmo_jax.baselines import _common

PHASES = ("init", "separating", "flocks")
INIT, SEPARATING, FLOCKS = range(len(PHASES))
BOUNDARIES = ("clip", "reflect", "random", _common.MIDPOINT)
SEPARATIONS = ("oscillator", "uniform")
ARCHIVE_SEED = 20  # the archive starts as the 20 best initial starlings
# The reference's oscillator constants: electron mass, force constant 2 pi 1e6, hbar.
QHO_ALPHA = (9.1093826e-31 * 2 * math.pi * 1e6 / 1.05457168e-34) ** 0.25
C12 = math.sin(0.5) * 0.9  # sin(.5) angle(exp(1i 1.8/2)) and -sin(.5) angle(exp(-1i 1.8/2))


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """SMO settings (EDMO Table 3: k, lambda, mu = 10, 20, 0.5).

    Attributes:
      pop_size: N (at least `flocks` + 2).
      boundary: "clip" (default), "reflect", "random" or "midpoint" (the reference).
      flocks: k, the number of flocks (10).
      dive_lambda, dive_mu: the inverse Gaussian of the quantum dive (20, 0.5; the
        reference code uses mu = 1).
      separation: F_sep of Eq. 2, "oscillator" (psi_1(U), the paper's operator) or
        "uniform" (U itself, what the reference's `QHO` returns).
      matlab_defects: reproduce the reference's defects (module docstring); with it
        `dive_mu` and `separation` default to the code's 1 and "uniform" (defaults
        filled in when the Config is made: `replace(matlab_defects=True)` on a
        made Config keeps its `dive_mu` and `separation`).
    """

    flocks: int = 10
    dive_lambda: float = 20.0
    dive_mu: Optional[float] = None
    separation: Optional[str] = None
    matlab_defects: bool = False

    def __post_init__(self):
        if self.dive_mu is None:
            object.__setattr__(self, "dive_mu", 1.0 if self.matlab_defects else 0.5)
        if self.separation is None:
            object.__setattr__(self, "separation",
                               "uniform" if self.matlab_defects else "oscillator")
        if self.separation not in SEPARATIONS:
            raise ValueError(f"smo: unknown separation {self.separation!r}; "
                             f"valid: {list(SEPARATIONS)}")
        configs.check_config(self, positive=("dive_lambda", "dive_mu"),
                             boundaries=BOUNDARIES)
        if not isinstance(self.flocks, int) or self.flocks < 1:
            raise ValueError(f"smo: flocks must be a positive int, got {self.flocks!r}")
        if self.pop_size < self.flocks + 2:
            raise ValueError(f"smo: pop_size must be >= flocks + 2 = {self.flocks + 2} "
                             f"(2 separated, a representative a flock), got {self.pop_size}")


configs.register(Config)


class State(NamedTuple):
    population: jax.Array  # (N, D)
    fitness: jax.Array  # (N,)
    archive: jax.Array  # (rows, D) best starling of each iteration (PosConvergance)
    tracker: accounting.Tracker


class Info(NamedTuple):
    n_separated: jax.Array
    n_whirling: jax.Array  # starlings in whirling flocks


# -- closed-form parts -------------------------------------------------------------

def oscillator(u: jax.Array) -> jax.Array:
    """The separation operator F_sep = psi_1(u) clipped to [0, 1] (Definition 1)."""
    a = QHO_ALPHA
    psi = jnp.sqrt(a / (2 * jnp.sqrt(jnp.pi))) * 2 * a * u * jnp.exp(-0.5 * (a * u) ** 2)
    return jnp.clip(psi, 0.0, 1.0)


def separation_rate(t, horizon: int, dim: int):
    """Eq. 1: log(t + D) / (2 log T)."""
    return jnp.log(t + dim) / (2 * math.log(max(horizon, 2)))


def inverse_gaussian(key, shape, mu, lam, dtype):
    """IG(mu, lambda) (Michael, Schucany & Haas 1976)."""
    k_n, k_u = jax.random.split(key)
    y = jax.random.normal(k_n, shape, dtype) ** 2
    x = mu + mu * mu * y / (2 * lam) - mu / (2 * lam) * jnp.sqrt(4 * mu * lam * y + (mu * y) ** 2)
    return jnp.where(jax.random.uniform(k_u, shape, dtype) <= mu / (mu + x), x, mu * mu / x)


def truncated_inverse_gaussian(key, shape, mu, lam, dtype, max_rounds: int = 100):
    """IG(mu, lambda) redrawn until <= 1 (Eq. 15, the reference's `while` loops):
    elementwise rejection; entries still above 1 after `max_rounds` rounds (never,
    at the acceptance rates of mu <= 1) are clipped. Under vmap the loop runs until
    every lane is done and a finished lane keeps its values, as a loop would."""
    def cond(carry):
        i, _, v = carry
        return (i < max_rounds) & jnp.any(v > 1)

    def body(carry):
        i, k, v = carry
        k, sub = jax.random.split(k)
        return i + 1, k, jnp.where(v > 1, inverse_gaussian(sub, shape, mu, lam, dtype), v)

    k0, k1 = jax.random.split(key)
    v = jax.lax.while_loop(cond, body, (0, k0, inverse_gaussian(k1, shape, mu, lam, dtype)))[2]
    return jnp.minimum(v, 1.0)


def rotation_gains(r):
    """C11 + C12 and C21 + C22 of the dive's rotation matrix, from four U(0, 1) draws:
    C11 = cos(r0) angle(e^{i r1 / 2}), C22 = cos(-r2 / 2) angle(e^{i r3 / 4})."""
    return jnp.cos(r[0]) * r[1] / 2 + C12, C12 + jnp.cos(0.5 * r[2]) * r[3] / 4


def flock_of_rank(rank, m, k):
    """Definition 2: the flock (0..k-1) of the member of sorted rank `rank` among m:
    ranks < k are the representatives; the rest fill blocks of floor(m/k) - 1."""
    block = m // k - 1
    j = rank - k
    rest = jnp.where(block > 0, jnp.minimum(j // jnp.maximum(block, 1), k - 1), k - 1)
    return jnp.where(rank < k, rank, rest)


def flock_quality(f_sorted, flock, k):
    """Eq. 7: Q_j = sum_l F_l / F_j with F_j the mean fitness of flock j (members by
    sorted rank); non-finite means count as the worst flock (Q = 0)."""
    total = jax.ops.segment_sum(f_sorted, flock, num_segments=k)
    count = jax.ops.segment_sum(jnp.ones_like(f_sorted), flock, num_segments=k)
    mean = total / jnp.maximum(count, 1)
    finite = jnp.isfinite(mean)
    return jnp.where(finite, jnp.sum(jnp.where(finite, mean, 0.0)) / mean, 0.0)


def group_permutation(u, group):
    """A random permutation inside each group, from `u` (2, n) ~ U(0, 1): agent i's
    partner is a uniformly random member of its own group, each member being some
    agent's partner once."""
    base = 2.0 * group.astype(u.dtype)
    a = jnp.argsort(base + u[0])
    b = jnp.argsort(base + u[1])
    return jnp.zeros_like(group).at[a].set(b.astype(group.dtype))  # same blocks in a and b


def position_in_group(group):
    """Each agent's position (0, 1, ...) among the members of its group, by index."""
    n = group.shape[0]
    order = jnp.argsort(group, stable=True)
    start = jnp.searchsorted(group[order], group[order], side="left")
    return jnp.zeros((n,), jnp.int32).at[order].set((jnp.arange(n) - start).astype(jnp.int32))


# -- the run ----------------------------------------------------------------------

def archive_rows(problem, config: Config) -> int:
    return max(min(ARCHIVE_SEED, config.pop_size), n_iterations(problem, config))


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """The initial state; `population` (None: drawn as the algorithm draws) is a warm
    start, checked by `loop.given_population` and evaluated in the init phase."""
    x, f, tracker = loop.initial_population(key, problem, config.pop_size, len(PHASES), INIT,
                                              config.max_evals, population)
    seed = jnp.argsort(f)[:min(ARCHIVE_SEED, config.pop_size)]
    archive = jnp.zeros((archive_rows(problem, config), problem.dim), x.dtype)
    return State(x, f, archive.at[:seed.shape[0]].set(x[seed]), tracker)


def _separate(key, x, f, archive, n_archive, t, problem, config):
    """Step 1: the separated set and its moves (Eq. 1-2)."""
    n, d = x.shape
    k_agent, k_dim = jax.random.split(key)
    u = jax.random.uniform(k_agent, (n, d + 3), x.dtype)  # F_sep, order, x_r, y
    ud = jax.random.uniform(k_dim, (d + 1,), x.dtype)  # the subset Q and its size
    rate = separation_rate(t, n_iterations(problem, config), d)
    size = jnp.clip(jnp.floor(rate * n + 0.5), 2, n - config.flocks).astype(jnp.int32)  # round
    order = jnp.argsort(u[:, d])  # the first `size` separate
    rank = jnp.zeros((n,), jnp.int32).at[order].set(jnp.arange(n, dtype=jnp.int32))
    sep = rank < size
    fsep = u[:, :d] if config.separation == "uniform" else oscillator(u[:, :d])
    n_q = 1 + jnp.minimum(jnp.floor(ud[d] * d), d - 1)
    dims = jnp.argsort(jnp.argsort(ud[:d])) < n_q
    perm = jnp.argsort(jnp.where(jnp.arange(n) < size, u[:, d + 1], 2.0))
    r1 = perm[rank] if config.matlab_defects else order[perm[rank]]
    pick = jnp.minimum(jnp.floor(u[:, d + 2] * (n_archive + size)).astype(jnp.int32),
                       n_archive + size - 1)
    from_archive = pick < n_archive
    y = jnp.where(from_archive[:, None], archive[jnp.minimum(pick, archive.shape[0] - 1)],
                  x[order[jnp.clip(pick - n_archive, 0, n - 1)]])
    best = x[jnp.argmin(f)]
    moved = best + fsep * (y - x[r1])
    return jnp.where(sep[:, None] & dims[None, :], moved, x), sep


def _flocks(key, x, f, sep, archive, n_archive, config):
    """Steps 2-4: flocks of the non-separated starlings, whirling and diving."""
    n, d = x.shape
    k = config.flocks
    k_agent, k_flock, k_ig = jax.random.split(key, 3)
    u = jax.random.uniform(k_agent, (n, d + 7), x.dtype)  # delta, 3 permutations, x_j
    uf = jax.random.uniform(k_flock, (k, 6), x.dtype)  # x_RW, r, the rotation's four
    m = n - jnp.sum(sep)
    by_fitness = jnp.lexsort((f, sep))  # slot s < m: the non-separated, best first
    by_index = jnp.argsort(sep, stable=True)  # slot s < m: the non-separated by index
    slot = jnp.arange(n, dtype=jnp.int32)
    flock_slot = jnp.where(slot < m, flock_of_rank(slot, m, k), k).astype(jnp.int32)
    quality = flock_quality(jnp.where(slot < m, f[by_fitness], 0.0), flock_slot, k + 1)[:k]
    whirl_flock = quality > jnp.mean(quality)
    if config.matlab_defects:
        # EPop = Pop(sorted_index): positions in the non-separated list used as
        # population indices; Pop(Ind(WhirIdx)): slots filled in index order.
        in_list = jnp.zeros((n,), jnp.int32).at[by_index].set(slot)
        reps, movers = x[in_list[by_fitness[:k]]], by_index
    else:
        reps, movers = x[by_fitness[:k]], by_fitness
    flock = jnp.full((n,), k, jnp.int32).at[movers].set(flock_slot)
    in_flock = flock < k
    fl = jnp.minimum(flock, k - 1)
    whirls = in_flock & whirl_flock[fl]
    # Whirling (Eq. 16): a random representative and cos(r) per flock.
    x_rw = reps[jnp.minimum(jnp.floor(uf[:, 0] * k).astype(jnp.int32), k - 1)][fl]
    x_whirl = x + jnp.cos(uf[:, 1])[fl][:, None] * (
        x_rw - x[group_permutation(u[:, d:d + 2].T, flock)])
    # Diving (Eq. 12-15).
    ig = truncated_inverse_gaussian(k_ig, (2, n), config.dive_mu, config.dive_lambda, x.dtype)
    g_up, g_down = rotation_gains(uf[:, 2:6].T)
    up, down = (g_up[fl] * ig[0])[:, None], (g_down[fl] * ig[1])[:, None]
    stored = (jnp.arange(archive.shape[0]) < n_archive)[:, None]
    lo = jnp.minimum(jnp.min(x, 0), jnp.min(jnp.where(stored, archive, jnp.inf), 0))
    hi = jnp.maximum(jnp.max(x, 0), jnp.max(jnp.where(stored, archive, -jnp.inf), 0))
    delta = lo + (hi - lo) * u[:, :d]
    if config.matlab_defects:  # UnionSet(randperm(flock size)): the first rows of Pop
        x_j = x[position_in_group(flock)[group_permutation(u[:, d + 2:d + 4].T, flock)]]
    else:
        j = jnp.minimum(jnp.floor(u[:, d + 6] * (n + n_archive)).astype(jnp.int32),
                        n + n_archive - 1)
        x_j = jnp.where((j < n)[:, None], x[jnp.minimum(j, n - 1)],
                        archive[jnp.clip(j - n, 0, archive.shape[0] - 1)])
    rep = reps[fl]
    x_mate = x[group_permutation(u[:, d + 4:d + 6].T, flock)]
    x_dive = jnp.where(up <= down, rep - down * (x - x_mate), rep + up * (x - x_j + delta))
    cand = jnp.where(whirls[:, None], x_whirl, jnp.where(in_flock[:, None], x_dive, x))
    return cand, in_flock, jnp.sum(whirls)


def step(state: State, key: jax.Array, problem, config: Config):
    x, f, archive = state.population, state.fitness, state.archive
    k_sep, k_fix1, k_flock, k_fix2 = jax.random.split(key, 4)
    t = state.tracker.iteration + 1
    n_archive = jnp.maximum(min(ARCHIVE_SEED, config.pop_size), t - 1)
    cand, sep = _separate(k_sep, x, f, archive, n_archive, t, problem, config)
    cand = _common.repair(cand, x, problem, config.boundary, k_fix1)
    f_c, tracker = accounting.evaluate(problem, state.tracker, cand, SEPARATING,
                                       config.max_evals, active=sep)
    x, f, _ = selection.greedy(x, f, cand, f_c)
    cand, moving, n_whirl = _flocks(k_flock, x, f, sep, archive, n_archive, config)
    cand = _common.repair(cand, x, problem, config.boundary, k_fix2)
    f_c, tracker = accounting.evaluate(problem, tracker, cand, FLOCKS, config.max_evals,
                                       active=moving)
    x, f, _ = selection.greedy(x, f, cand, f_c)
    archive = archive.at[t - 1].set(x[jnp.argmin(f)])
    return (State(x, f, archive, tracker),
            Info(jnp.sum(sep), n_whirl))


init_evals = contract.pop_size  # N evaluations at init
evals_per_iteration = contract.pop_size  # and N an iteration
# the horizon of the separation rate and the archive's rows
n_iterations = contract.generic_n_iterations(init_evals, evals_per_iteration)


contract.complete(__name__)

"""DMO and EDMO as a pure state transition (paper Sections 3 and 4).

    from edmo_jax import edmo
    config = edmo.Config(pop_size=50, max_iters=500)           # EDMO
    res = jax.jit(edmo.run)(jax.random.key(0), problem, config)
    runs = jax.jit(jax.vmap(edmo.run, in_axes=(0, None, None)))(keys, problem, config)
    res, info = jax.jit(edmo.run_traced)(key, problem, config)  # Info per iteration
    res = edmo.run(key, problem, config, population=x0)        # warm start, x0 (n, D)

EDMO is DMO plus three switches: `olobl` (Section 4.1), `dqtos` (4.2) and `bdfss`
(4.3). With all three off this is DMO; the ablation variants are presets
(`edmo.preset("LDMO", ...)`), with the defaults' readings. `Config()` is EDMO as
printed; `preset("EDMO-guided")` repairs the readings under which a strategy does
not do what Section 4 says. One iteration, in the order of Section 4.4:

1. foraging led by the alpha female (Eq. 2-3), n trials;
2. scouts (Eq. 3-4), n trials, with the sleeping mounds `sm`;
3. OLOBL on the leader (Eq. 9-13), M evaluations;               [olobl]
4. the move to the next sleeping mound: Eq. 5-8 for DMO, or the hybrid
   phototactic update Eq. 17-20 with its finite-difference gradient [bdfss];
5. quantum tunnelling jumps (Eq. 14-16), for the triggered ones;  [dqtos]
6. babysitter exchange: members whose counter reached L restart.

Every acceptance is greedy (`<=`, as the reference code). `docs/algorithm.md`
maps each equation to code and records each reading the paper leaves open.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, bounds, configs, contract, loop, selection
from edmo_jax.strategies import bdfss, dmo, dqtos, olobl

PHASES = ("init", "foraging", "scout", "babysitter", "olobl", "dqtos", "bdfss")
INIT, FORAGING, SCOUT, BABYSITTER, OLOBL, DQTOS, BDFSS = range(len(PHASES))
GRADIENTS = ("fd", "autodiff")
PHOTOTAXIS_PHI = bdfss.PHI_READINGS


@dataclasses.dataclass(frozen=True)
class Config:
    """Settings of a DMO/EDMO run. Defaults: EDMO as printed (N=50, T=500): where
    the paper prints a formula, that formula; where it prints none (Eq. 20's
    `Delta X` terms, the garbled Eq. 6), the choice of docs/algorithm.md ("How
    defaults are chosen"). Preset "EDMO-guided" takes the repairs that make each
    strategy do what Section 4 says (`GUIDED`); "EDMO-v0.1" the readings used
    before the readings study (`V0_1`).

    Static (shape-determining) fields are pytree metadata; the float
    hyper-parameters are leaves, so a sweep over them can be vmapped.

    Attributes:
      pop_size: N, babysitters included (the alpha group has N - babysitters).
      max_iters: T, iterations (the paper's budget).
      max_evals: evaluation budget (the CEC protocol, 10000 * D); when set the run
        lasts until it is spent, exactly, and `t/T` schedules read `evals/max_evals`.
      babysitters: bs = 3; also the most exchanges per iteration.
      exchange_factor: L = round(exchange_factor * D * bs), the exchange threshold.
      olobl, dqtos, bdfss: the three EDMO strategies.
      gradient: "fd" (Eq. 19, 2D evaluations per individual, the default) or
        "autodiff" (`jax.grad` of the light field, counted as one evaluation).
      boundary: "clip" (default), "reflect" or "random"; see `edmo_jax.core.bounds`.
      matlab_defects: reproduce the reference DMOA.m (constant CF, scalar M, an
        unevaluated last phase, the babysitter check of the first bs members only,
        and `max(f_new, f)` without absolute values in Eq. 4).
      The readings of Sections 3-4 (docs/algorithm.md, "Readings" and "How
      defaults are chosen"):
      phototaxis_phi: Eq. 20's factor: "mound" (default: Eq. 5's mean sleeping
        mound, the glyph Eq. 20 prints), "symmetric" (U(-1, 1) per dimension,
        Eq. 3's phi) or "positive" (U(0, 1) per dimension).
      gradient_term, alpha_term: Eq. 20's `xi dI/dx` and `xi alpha_i`: "literal"
        (default, as printed: the raw gradient of Eq. 19, the bare number alpha_i)
        or "scaled" (the gradient's unit max-norm direction, and alpha_i, times
        light_step (ub - lb)). EDMO-guided: gradient_term="scaled".
      olobl_init: with olobl, OLOBL also on every member of the initial population
        (default, Sections 4.4 (b), 4.5 (1)); M evaluations each, counted in "olobl".
      tunnel_energy: Eq. 15's energy: "fitness" (default, E_k = mean f, as
        printed) or "potential" (mean V, in V's units; EDMO-guided).
      direction: Eq. 6's M: "signed" (default, sum sm_i x_i / sum |sm_i|) or
        "convex" (sum |sm_i| x_i / sum |sm_i|, inside the population). Also DMO's.
      peep: Eq. 3's step scale, phi = peep/2 * U(-1, 1) (paper: 2).
      v0, gamma, tau_fraction: DQTOS barrier height, tunnelling coefficient and
        tau / T_max (0.5, 0.1, 0.1).
      i_max, alpha_min, alpha_max: BDFSS light and sensitivity range (1, 0.1, 0.9).
      fd_step: delta = fd_step * (ub - lb) in Eq. 19 (0.01).
      light_step: length of Eq. 20's sensitivity and gradient terms under their
        "scaled" readings, as a fraction of (ub - lb) (0.1); see docs/algorithm.md.
    """

    pop_size: int = 50
    max_iters: int = 500
    max_evals: Optional[int] = None
    babysitters: int = 3
    exchange_factor: float = 0.6
    olobl: bool = True
    dqtos: bool = True
    bdfss: bool = True
    gradient: str = "fd"
    boundary: str = "clip"
    matlab_defects: bool = False
    phototaxis_phi: str = "mound"
    gradient_term: str = "literal"
    alpha_term: str = "literal"
    olobl_init: bool = True
    tunnel_energy: str = "fitness"
    direction: str = "signed"
    peep: float = 2.0
    v0: float = 0.5
    gamma: float = 0.1
    tau_fraction: float = 0.1
    i_max: float = 1.0
    alpha_min: float = 0.1
    alpha_max: float = 0.9
    fd_step: float = 0.01
    light_step: float = 0.1

    def __post_init__(self):
        # Types were checked by configs.register; this runs on host values only.
        configs.validate_budget(self)
        if self.babysitters < 0:
            raise ValueError(f"babysitters must be an int >= 0, got {self.babysitters!r}")
        need = min_pop_size(self.babysitters)
        if self.pop_size < need:
            raise ValueError(
                f"pop_size={self.pop_size} is too small for babysitters={self.babysitters}: "
                f"DMO needs at least max(babysitters + 2, 2 * babysitters) = {need} (two "
                "foragers to pair, and as many foragers as babysitters to exchange); "
                "raise pop_size or lower babysitters")
        for name, valid in _CHOICES.items():
            configs.check_choice(name, getattr(self, name), valid)
        for name in ("olobl", "dqtos", "bdfss", "matlab_defects", "olobl_init"):
            configs.check_choice(name, getattr(self, name), (True, False))
        bounds.check_method(self.boundary)
        for name in ("v0", "gamma", "tau_fraction", "i_max", "fd_step", "light_step", "peep"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if not self.exchange_factor >= 0:
            raise ValueError(f"exchange_factor must be >= 0, got {self.exchange_factor!r}")
        if not self.tau_fraction <= 1:
            raise ValueError(f"tau_fraction must be in (0, 1] (tau / T_max), "
                             f"got {self.tau_fraction!r}")
        if not 0 <= self.alpha_min <= self.alpha_max <= 1:
            raise ValueError(f"need 0 <= alpha_min <= alpha_max <= 1, got alpha_min="
                             f"{self.alpha_min!r}, alpha_max={self.alpha_max!r}")
        if not self.fd_step < 0.5:
            raise ValueError(f"fd_step must be < 0.5 (a fraction of the range), got {self.fd_step}")

    @property
    def n_foragers(self) -> int:
        """n = N - bs, the alpha group: the population the algorithm keeps."""
        return self.pop_size - self.babysitters


def min_pop_size(babysitters: int) -> int:
    """The smallest N: two foragers to pair (Eq. 2) and, for the exchange, at
    least as many foragers (N - bs) as babysitters bs (it restarts bs of them)."""
    return max(babysitters + 2, 2 * babysitters)


_CHOICES = {"gradient": GRADIENTS, "phototaxis_phi": PHOTOTAXIS_PHI,
            "gradient_term": bdfss.TERM_READINGS, "alpha_term": bdfss.TERM_READINGS,
            "tunnel_energy": dqtos.ENERGY_READINGS, "direction": dmo.DIRECTION_READINGS}


# exchange_factor is static: the exchange's limit L = round(exchange_factor * D * bs)
# is computed on the host
configs.register(Config, static=("exchange_factor",))


# EDMO-v0.1: every non-budget field as first chosen, before the readings study
# (docs/algorithm.md), so that results made with those readings compare with new ones.
V0_1 = dict(olobl=True, dqtos=True, bdfss=True, babysitters=3, exchange_factor=0.6,
            gradient="fd", boundary="clip", matlab_defects=False, phototaxis_phi="symmetric",
            gradient_term="scaled", alpha_term="scaled", olobl_init=False,
            tunnel_energy="potential", direction="signed", peep=2.0, v0=0.5, gamma=0.1,
            tau_fraction=0.1, i_max=1.0, alpha_min=0.1, alpha_max=0.9, fd_step=0.01,
            light_step=0.1)

# EDMO-guided: every non-budget field of the defaults (EDMO as printed) but the
# repairs that make a strategy do what Section 4 says, each passing its mechanism
# test of tests/test_readings.py (docs/algorithm.md, "How defaults are chosen"):
# gradient_term="scaled" (BDFSS guides whole runs, rule 2 (c); adds light_step = 0.1)
# and tunnel_energy="potential" (DQTOS has both regimes of Section 4.2; no constant).
GUIDED = dict(olobl=True, dqtos=True, bdfss=True, babysitters=3, exchange_factor=0.6,
              gradient="fd", boundary="clip", matlab_defects=False, phototaxis_phi="mound",
              gradient_term="scaled", alpha_term="literal", olobl_init=True,
              tunnel_energy="potential", direction="signed", peep=2.0, v0=0.5, gamma=0.1,
              tau_fraction=0.1, i_max=1.0, alpha_min=0.1, alpha_max=0.9, fd_step=0.01,
              light_step=0.1)

PRESETS = {
    "EDMO": dict(olobl=True, dqtos=True, bdfss=True),
    "EDMO-guided": GUIDED,
    "EDMO-v0.1": V0_1,
    "DMO": dict(olobl=False, dqtos=False, bdfss=False),
    "DMO-MATLAB": dict(olobl=False, dqtos=False, bdfss=False, matlab_defects=True),
    "LDMO": dict(olobl=True, dqtos=False, bdfss=False),
    "DDMO": dict(olobl=False, dqtos=True, bdfss=False),
    "BDMO": dict(olobl=False, dqtos=False, bdfss=True),
    "LDDMO": dict(olobl=True, dqtos=True, bdfss=False),
    "LBDMO": dict(olobl=True, dqtos=False, bdfss=True),
    "DBDMO": dict(olobl=False, dqtos=True, bdfss=True),
}


def preset(name: str, **overrides) -> Config:
    """A named variant: EDMO (as printed), EDMO-guided (the repaired readings),
    EDMO-v0.1 (every reading as first chosen), DMO,
    DMO-MATLAB, the single-strategy ablations LDMO (OLOBL), DDMO (DQTOS), BDMO
    (BDFSS) and the pairs LDDMO, LBDMO, DBDMO (these with the defaults' readings,
    as printed)."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid: {list(PRESETS)}")
    return Config(**{**PRESETS[name], **overrides})


class State(NamedTuple):
    population: jax.Array  # (n, D)
    fitness: jax.Array  # (n,)
    counters: jax.Array  # (n,) C_i, failed trials since the last exchange
    mound_mean: jax.Array  # () phi_bar of the previous iteration (Eq. 5)
    tracker: accounting.Tracker


class Info(NamedTuple):
    """Diagnostics of one step."""

    tunnelled: jax.Array  # DQTOS jumps made
    tunnel_accepted: jax.Array
    exchanged: jax.Array  # babysitter exchanges
    olobl_improved: jax.Array  # OLOBL replaced the leader
    retreat: jax.Array  # the minus branch of Eq. 8 / 20 was taken
    n_nonfinite: jax.Array


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """Eq. 1: n = N - bs foragers uniform in the box, evaluated.

    A warm start `population` `(n, D)` (n = `config.n_foragers`, the alpha group)
    replaces the uniform draw (`loop.given_population`); the n points are evaluated
    in the init phase, every counter starts at 0 and the babysitters stay outside
    the population, as in a random start."""
    n = config.n_foragers
    x, f, tracker = loop.initial_population(key, problem, n, len(PHASES), INIT,
                                              config.max_evals, population)
    if config.olobl and config.olobl_init:  # Sections 4.4 (b), 4.5 (1)
        x, f, _, tracker = _olobl(x, f, jnp.zeros((), x.dtype), problem, config, tracker)
    return State(x, f, jnp.zeros((n,), jnp.int32), jnp.asarray(jnp.inf, x.dtype), tracker)


def _count_failures(counters, accept, fails, config):
    """C_i counts the failed trials since member i last improved (reset on success,
    as the trial counter of artificial bee colony that DMO's exchange derives
    from). DMOA.m never resets it on success."""
    if config.matlab_defects:
        return counters + jnp.where(accept, 0, fails)
    return jnp.where(accept, 0, counters + fails)


def _forage(key, state, problem, config, tracker):
    """Eq. 2-3: n trials, each led by a roulette-chosen i with a random partner k.

    The trials are made in parallel from the same population; when several hit
    the same i, the best candidate competes with x_i (see docs/algorithm.md).
    """
    x, f = state.population, state.fitness
    n = x.shape[0]
    k_sel, k_partner, k_move, k_fix = jax.random.split(key, 4)
    target = dmo.alpha_roulette(k_sel, f, n)
    partner = dmo.partner_indices(k_partner, target, n)
    cand = dmo.food_source(k_move, x[target], x[partner], config.peep)
    cand = bounds.repair(cand, problem.lower, problem.upper, config.boundary, k_fix)
    f_cand, tracker = accounting.evaluate(problem, tracker, cand, FORAGING, config.max_evals)
    best = jax.ops.segment_min(f_cand, target, num_segments=n)
    trial = jnp.arange(n)
    winner = jax.ops.segment_min(jnp.where(f_cand == best[target], trial, n), target,
                                 num_segments=n)
    has = winner < n
    cand_best = cand[jnp.where(has, winner, 0)]
    x, f_new, accept = selection.greedy(x, f, cand_best, jnp.where(has, best, jnp.inf))
    fails = jax.ops.segment_sum((~(f_cand <= f[target])).astype(jnp.int32), target,
                                num_segments=n)
    return x, f_new, _count_failures(state.counters, accept, fails, config), tracker


def _scout(key, x, f, counters, problem, config, tracker):
    """Eq. 3-4 for every member: a move, its sleeping mound sm_i, greedy replacement."""
    n = x.shape[0]
    k_partner, k_move, k_fix = jax.random.split(key, 3)
    partner = dmo.partner_indices(k_partner, jnp.arange(n), n)
    cand = dmo.food_source(k_move, x, x[partner], config.peep)
    cand = bounds.repair(cand, problem.lower, problem.upper, config.boundary, k_fix)
    f_cand, tracker = accounting.evaluate(problem, tracker, cand, SCOUT, config.max_evals)
    sm = dmo.sleeping_mound(f_cand, f, use_abs=not config.matlab_defects)
    x, f, accept = selection.greedy(x, f, cand, f_cand)
    return x, f, _count_failures(counters, accept, 1, config), sm, tracker


def _olobl(x, f, p, problem, config, tracker):
    """Section 4.1 on each row of `x (B, D)`: the orthogonal design over the row and
    its lens opposite (M - 1 evaluated rows) and the factor-analysis prediction
    (1 more), M evaluations per row; the best of the row, the design rows and the
    prediction replaces it. Returns (x, f, improved (B,), tracker)."""
    b, d = x.shape
    array = jnp.asarray(olobl.orthogonal_array(d))
    m = array.shape[0]
    opposite = olobl.lens_opposite(x, problem.lower, problem.upper, olobl.lens_factor(p))
    opposite = jnp.clip(opposite, problem.lower, problem.upper)
    trials = jax.vmap(olobl.trial_solutions, in_axes=(0, 0, None))(x, opposite, array)
    f_rows, tracker = accounting.evaluate(problem, tracker, trials[:, 1:].reshape(-1, d),
                                          OLOBL, config.max_evals)
    f_trials = jnp.concatenate([f[:, None], f_rows.reshape(b, m - 1)], axis=1)
    levels = jax.vmap(olobl.factor_analysis, in_axes=(None, 0))(array, f_trials)
    predicted = jnp.where(levels.astype(bool), opposite, x)
    f_pred, tracker = accounting.evaluate(problem, tracker, predicted, OLOBL, config.max_evals)
    cands = jnp.concatenate([trials, predicted[:, None]], axis=1)
    f_cands = jnp.concatenate([f_trials, f_pred[:, None]], axis=1)
    j = jnp.argmin(f_cands, axis=1)
    best = jnp.take_along_axis(f_cands, j[:, None], axis=1)[:, 0]
    improved = best < f
    x = jnp.where(improved[:, None], jnp.take_along_axis(cands, j[:, None, None], axis=1)[:, 0], x)
    return x, jnp.where(improved, best, f), improved, tracker


def _olobl_leader(x, f, p, problem, config, tracker):
    """Section 4.1: OLOBL on the leader only, every iteration."""
    b = jnp.argmin(f)
    xb, fb, improved, tracker = _olobl(x[b][None], f[b][None], p, problem, config, tracker)
    return x.at[b].set(xb[0]), f.at[b].set(fb[0]), improved[0], tracker


def _light_gradient(x, f, problem, config, tracker):
    """Eq. 17 and 19: the light gradient of every member, all stencils in one call."""
    f_best = jnp.min(f)
    f_worst = jnp.max(jnp.where(jnp.isfinite(f), f, -jnp.inf))
    if config.gradient == "fd":
        delta = config.fd_step * (problem.upper - problem.lower)
        f_plus, f_minus, _, tracker = accounting.evaluate_axis(
            problem, tracker, x, delta, BDFSS, config.max_evals)
        g = bdfss.fd_gradient(f_plus, f_minus, delta, f_best, f_worst, config.i_max)
        return g, tracker
    # jax.grad runs the objective forward once per member: one evaluation each, whose
    # value is the member's fitness (+inf where it was not finite).
    allowed, tracker = accounting.charge(tracker, BDFSS, jnp.ones(x.shape[:1], bool), 1,
                                     config.max_evals, values=f)
    g = bdfss.autodiff_gradient(problem.objective, problem.params, x, f_best, f_worst,
                                config.i_max)
    return jnp.where(allowed[:, None], g, 0.0), tracker


def _relocate(key, x, f, sm, mound_mean, p, problem, config, tracker):
    """Eq. 5-8 (DMO) or Eq. 17-20 (BDFSS): the move to the next sleeping mound."""
    new_mean = jnp.mean(sm)  # Eq. 5
    retreat = new_mean > mound_mean
    k_move, k_fix = jax.random.split(key)
    if config.matlab_defects:
        m = sm[:, None]  # DMOA.m: (x .* sm) / x is a matrix division, the scalar sm
        cf = dmo.mobility(jnp.asarray(1.0 / config.max_iters, x.dtype))  # Iter stays 1
    else:
        m = dmo.direction_vector(x, sm, config.direction)
        cf = dmo.mobility(p)
    if config.bdfss:
        light = bdfss.population_light(f, config.i_max)
        alpha = bdfss.sensitivity(light, config.i_max, config.alpha_min, config.alpha_max)
        grad, tracker = _light_gradient(x, f, problem, config, tracker)
        unit = config.light_step * (problem.upper - problem.lower)
        cand = bdfss.hybrid_update(k_move, x, m, x[jnp.argmin(f)], alpha, grad, cf, p,
                                   retreat, unit, phi=config.phototaxis_phi, mound=new_mean,
                                   gradient=config.gradient_term,
                                   sensitivity=config.alpha_term)
    elif config.matlab_defects:
        return x, f, new_mean, retreat, tracker  # DMOA.m never evaluates this move
    else:
        cand = dmo.scout_move(k_move, x, m, cf, retreat)
    cand = bounds.repair(cand, problem.lower, problem.upper, config.boundary, k_fix)
    f_cand, tracker = accounting.evaluate(problem, tracker, cand, SCOUT, config.max_evals)
    x, f, _ = selection.greedy(x, f, cand, f_cand)
    return x, f, new_mean, retreat, tracker


def _tunnel(key, x, f, p, problem, config, tracker):
    """Eq. 14-16: members with rand < P_t jump; a jump is kept if not worse."""
    k_trigger, k_jump, k_fix = jax.random.split(key, 3)
    v = dqtos.potential(f, config.v0)
    energy = dqtos.kinetic_energy(v, f, config.tunnel_energy)
    prob = dqtos.tunnelling_probability(v, config.gamma, energy)
    trigger = jax.random.uniform(k_trigger, f.shape, x.dtype) < prob
    cand = dqtos.jump(k_jump, x, p, problem.lower, problem.upper, config.tau_fraction)
    cand = bounds.repair(cand, problem.lower, problem.upper, config.boundary, k_fix)
    before = tracker.counts[DQTOS]
    f_cand, tracker = accounting.evaluate(problem, tracker, cand, DQTOS, config.max_evals,
                                      active=trigger)
    x, f, accept = selection.greedy(x, f, cand, f_cand)
    return x, f, tracker.counts[DQTOS] - before, jnp.sum(accept), tracker


def _exchange(key, x, f, counters, problem, config, tracker):
    """Section 3.3: members whose counter reached L restart uniformly (at most bs
    per iteration, the most stalled first) and their counters reset."""
    bs = config.babysitters
    if bs == 0:
        return x, f, counters, jnp.zeros((), jnp.int32), tracker
    limit = round(config.exchange_factor * problem.dim * bs)
    if config.matlab_defects:  # DMOA.m only ever checks members 1..bs
        idx = jnp.arange(bs)
    else:  # the most stalled first; the alpha (current best) stays
        stalled = counters.at[jnp.argmin(f)].set(-1)
        _, idx = jax.lax.top_k(stalled, bs)
    due = counters[idx] >= limit
    fresh = loop.uniform_population(key, problem, bs)
    f_fresh, tracker = accounting.evaluate(problem, tracker, fresh, BABYSITTER, config.max_evals,
                                       active=due)
    done = due & (f_fresh < jnp.inf)  # evaluated, within budget, finite
    x = x.at[idx].set(jnp.where(done[:, None], fresh, x[idx]))
    f = f.at[idx].set(jnp.where(done, f_fresh, f[idx]))
    counters = counters.at[idx].set(jnp.where(done, 0, counters[idx]))
    return x, f, counters, jnp.sum(done), tracker


def step(state: State, key: jax.Array, problem, config: Config):
    """One iteration of DMO/EDMO (see the module docstring). Returns (state, Info)."""
    k = jax.random.split(key, 6)
    tracker = state.tracker
    p = accounting.progress(tracker, config)
    zero = jnp.zeros((), jnp.int32)

    x, f, counters, tracker = _forage(k[0], state, problem, config, tracker)
    x, f, counters, sm, tracker = _scout(k[1], x, f, counters, problem, config, tracker)
    improved = jnp.zeros((), bool)
    if config.olobl:
        x, f, improved, tracker = _olobl_leader(x, f, p, problem, config, tracker)
    x, f, mound_mean, retreat, tracker = _relocate(
        k[2], x, f, sm, state.mound_mean, p, problem, config, tracker)
    tunnelled = accepted = zero
    if config.dqtos:
        x, f, tunnelled, accepted, tracker = _tunnel(k[3], x, f, p, problem, config, tracker)
    x, f, counters, exchanged, tracker = _exchange(k[4], x, f, counters, problem, config,
                                                   tracker)
    state = State(x, f, counters, mound_mean, tracker)
    info = Info(tunnelled, accepted, exchanged, improved, retreat, tracker.n_nonfinite)
    return state, info


def init_evals(config: Config, dim: int) -> int:
    """Evaluations of `init`: n, plus M per member with olobl_init."""
    n = config.n_foragers
    return n * (1 + olobl.n_rows(dim)) if config.olobl and config.olobl_init else n


def evals_per_iteration(config: Config, dim: int) -> int:
    """The fewest evaluations an iteration makes (babysitters and DQTOS may add)."""
    n = config.n_foragers
    per = 2 * n  # foraging and scouts
    if config.olobl:
        per += olobl.n_rows(dim)
    if config.bdfss:
        per += n + (2 * dim * n if config.gradient == "fd" else n)
    elif not config.matlab_defects:
        per += n
    return per


DATA_DEPENDENT_PHASES = ("babysitter", "dqtos")  # the exchanges and jumps triggered


def validate(problem, config: Config) -> None:
    """Host-side checks of a (problem, config) pair, before anything is traced: the
    generic ones, except that `max_evals` may stop OLOBL on the initial population
    (it must cover the n foragers only), and a differentiable problem for autodiff."""
    if not isinstance(config, Config):
        raise ValueError(f"expected an edmo.Config, got {type(config).__name__}")
    loop.check_problem(problem)
    if config.max_evals is not None and config.max_evals < config.n_foragers:
        raise ValueError(f"max_evals={config.max_evals} is below the initial population "
                         f"({config.n_foragers} evaluations)")
    if config.bdfss and config.gradient == "autodiff" and not problem.differentiable:
        raise ValueError(f'gradient="autodiff" needs a differentiable problem; '
                         f'{problem.name} is not: use gradient="fd"')


contract.complete(__name__)

"""The readings of Sections 3-4: each strategy's mechanism under each reading, the
checks of docs/algorithm.md "How defaults are chosen", the defaults (EDMO as
printed), the repairs of the preset EDMO-guided, and the EDMO-v0.1 preset that
reproduces the results made before the readings were chosen.

A mechanism test here tests the move itself on fixed inputs, never a benchmark
score. Where a reading does not do what the paper's text says, the expectation is
parametrised with `xfail(strict=True)`: it must keep failing.
"""

import dataclasses
import os
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import problems
from edmo_jax import edmo
from edmo_jax.core import accounting, bounds
from edmo_jax.strategies import bdfss, dmo, dqtos, olobl

D, N, T = 10, 23, 100  # dimension, population (n = 20 foragers), iterations of the run
FAILS = dict(marks=pytest.mark.xfail(strict=True, reason="does not do what the text says"))


def _sphere(x):
    return jnp.sum((x - jnp.linspace(-40.0, 60.0, x.shape[-1])) ** 2)


SMOOTH = {"shifted sphere": lambda: problems.from_function(_sphere, -100.0 * jnp.ones(D),
                                                           100.0 * jnp.ones(D), name="sphere"),
          "CEC2017 F1": lambda: problems.make("cec2017", 1, D)}


# ------------------------------------------------------------------- run states
def _dmo_states(problem, key):
    """The populations a DMO run visits (N = 23, T = 100), each with its own t/T:
    the initial one and the one after each of the first T - 1 iterations."""
    cfg = edmo.preset("DMO", pop_size=N, max_iters=T)
    return _dmo_trajectory(key, problem, cfg)


@jax.jit
def _dmo_trajectory(key, problem, cfg):
    k_init, k_loop = jax.random.split(key)
    state = edmo.init(k_init, problem, cfg)

    def body(s, k):
        s, _ = edmo.step(s, k, problem, cfg)
        s = s._replace(tracker=s.tracker._replace(iteration=s.tracker.iteration + 1))
        return s, (s.population, s.fitness)
    _, (xs, fs) = jax.lax.scan(body, state, jax.random.split(k_loop, T - 1))
    xs = jnp.concatenate([state.population[None], xs])
    fs = jnp.concatenate([state.fitness[None], fs])
    return xs, fs, jnp.arange(T) / T


def run_states():
    """One DMO run per smooth objective: (problem, xs, fs, progress)."""
    out = {}
    for i, (name, make) in enumerate(SMOOTH.items()):
        problem = make()
        out[name] = (problem,) + _dmo_states(problem, jax.random.key(i))
    return out


@pytest.fixture(scope="module")
def states():
    return run_states()


def _photo_inputs(key, x, f, p, problem, config):
    """What Eq. 20's photo branch sees after the scouts of `x`: the population, its
    fitness, M (Eq. 6), the mean sleeping mound (Eq. 5), CF, the light gradient and
    the step length, computed by edmo's own phases."""
    tracker = accounting.new_tracker(len(edmo.PHASES), problem.dim, x.dtype)
    counters = jnp.zeros(x.shape[:1], jnp.int32)
    x, f, _, sm, tracker = edmo._scout(key, x, f, counters, problem, config, tracker)
    grad, _ = edmo._light_gradient(x, f, problem, config, tracker)
    m = dmo.direction_vector(x, sm, config.direction)
    unit = config.light_step * (problem.upper - problem.lower)
    return x, f, m, jnp.mean(sm), dmo.mobility(p), grad, unit


def _photo_move(key, x, f, m, mound, cf, grad, p, unit, config):
    """Eq. 20's photo branch (retreat = False) for every member."""
    light = bdfss.population_light(f, config.i_max)
    alpha = bdfss.sensitivity(light, config.i_max, config.alpha_min, config.alpha_max)
    return bdfss.hybrid_update(key, x, m, x[jnp.argmin(f)], alpha, grad, cf, p,
                               jnp.asarray(False), unit, phi=config.phototaxis_phi,
                               mound=mound, gradient=config.gradient_term,
                               sensitivity=config.alpha_term)


def _config(**readings):
    return edmo.Config(pop_size=N, max_iters=T, **readings)


PAIRS = [("symmetric", "scaled"), ("symmetric", "literal"), ("positive", "scaled"),
         ("positive", "literal"), ("mound", "scaled"), ("mound", "literal")]


def _expected(pairs_that_fail):
    return [pytest.param(phi, g, **FAILS) if (phi, g) in pairs_that_fail else (phi, g)
            for phi, g in PAIRS]


# ---------------------------------------------- BDFSS (a): the step goes up the light
@jax.jit
def _brightest_projections(keys, x0, f0, p, problem):
    """Projection on +dI/dx of the brightest member's photo-branch step, one per key
    and reading pair; the gradient is fixed (that of the population x0), the
    scouts' sm (for "mound") and Eq. 20's random factors vary with the key."""
    config = _config()
    tracker = accounting.new_tracker(len(edmo.PHASES), problem.dim, x0.dtype)
    grad, _ = edmo._light_gradient(x0, f0, problem, config, tracker)
    unit = config.light_step * (problem.upper - problem.lower)
    b = jnp.argmin(f0)
    g = grad[b] / jnp.linalg.norm(grad[b])

    def one(key):
        k_scout, k_move = jax.random.split(key)
        _, _, m, mound, cf, _, _ = _photo_inputs(k_scout, x0, f0, p, problem, config)
        return {pair: (_photo_move(k_move, x0, f0, m, mound, cf, grad, p, unit, _config(
            phototaxis_phi=pair[0], gradient_term=pair[1])) - x0)[b] @ g for pair in PAIRS}
    return jax.vmap(one)(keys)


PROJECTION_STATES = (0, T // 2, 9 * T // 10)  # start, middle and late in the run


def brightest_projections(states):
    """Rule 2 (a): {pair: [projections of 4000 keys] at each of PROJECTION_STATES}."""
    problem, xs, fs, ps = states["CEC2017 F1"]
    keys = jax.random.split(jax.random.key(11), 4000)
    out = {}
    for t in PROJECTION_STATES:
        res = _brightest_projections(keys, xs[t], fs[t], ps[t], problem)
        for pair, v in res.items():
            out.setdefault(pair, []).append(np.asarray(v))
    return out


@pytest.fixture(scope="module")
def projections(states):
    return brightest_projections(states)


@pytest.mark.parametrize("phi,gradient", _expected({("symmetric", "scaled"),
                                                    ("symmetric", "literal")}))
def test_expected_photo_step_goes_up_the_light(projections, phi, gradient):
    """Rule 2 (a): the brightest member's expected step projects on +dI/dx by more
    than 5 standard errors, at the start, middle and end of a run. U(-1, 1) has
    expectation zero, so the symmetric reading fails."""
    for v in projections[(phi, gradient)]:
        assert v.mean() > 5 * v.std(ddof=1) / np.sqrt(v.size), (v.mean(), v.std())


def test_symmetric_phi_has_no_expected_direction(projections):
    """The symmetric reading's failure is not noise: its mean projection is within
    5 standard errors of zero, and a small fraction of the positive reading's."""
    for sym, pos in zip(projections[("symmetric", "scaled")],
                        projections[("positive", "scaled")]):
        assert abs(sym.mean()) < 5 * sym.std(ddof=1) / np.sqrt(sym.size)
        assert abs(sym.mean()) < 0.1 * pos.mean()


# ------------------------------------- BDFSS (b): +dI/dx improves more than -dI/dx
@jax.jit
def _improvements(xs, fs, ps, keys, problem):
    """Over the states of a run: per reading pair, (members improved by the +dI/dx
    move only, by the -dI/dx move only), the two moves made from one key."""
    def one(x0, f0, p, key):
        k_scout, k_move, k_fix = jax.random.split(key, 3)
        x, f, m, mound, cf, grad, unit = _photo_inputs(k_scout, x0, f0, p, problem, _config())
        out = {}
        for pair in PAIRS:
            config = _config(phototaxis_phi=pair[0], gradient_term=pair[1])
            better = []
            for sign in (1.0, -1.0):
                cand = _photo_move(k_move, x, f, m, mound, cf, sign * grad, p, unit, config)
                cand = bounds.repair(cand, problem.lower, problem.upper, "clip", k_fix)
                better.append(problem(cand) < f)
            out[pair] = (jnp.sum(better[0] & ~better[1]), jnp.sum(better[1] & ~better[0]))
        return out
    per_state = jax.vmap(one)(xs, fs, ps, keys)
    return {pair: (jnp.sum(up), jnp.sum(down)) for pair, (up, down) in per_state.items()}


def discordant_moves(states):
    """Rule 2 (b): {(objective, pair): (improved by +dI/dx only, by -dI/dx only)}."""
    out = {}
    for name, (problem, xs, fs, ps) in states.items():
        keys = jax.random.split(jax.random.key(12), T)
        for pair, (up, down) in _improvements(xs, fs, ps, keys, problem).items():
            out[(name, pair)] = (int(up), int(down))
    return out


@pytest.fixture(scope="module")
def discordant(states):
    return discordant_moves(states)


def _sign_test_z(up, down):
    return (up - down) / np.sqrt(up + down) if up + down else 0.0


@pytest.mark.parametrize("objective", list(SMOOTH))
@pytest.mark.parametrize("phi,gradient", _expected({("symmetric", "scaled"),
                                                    ("symmetric", "literal")}))
def test_move_up_the_light_improves_more_often_than_down(discordant, objective, phi,
                                                        gradient):
    """Rule 2 (b): of the members that exactly one of the two moves (+dI/dx and
    -dI/dx, same key) improves, the +dI/dx move is that one more often, one-sided
    sign test z >= 3, on the states of a DMO run on a smooth objective."""
    up, down = discordant[(objective, (phi, gradient))]
    assert _sign_test_z(up, down) >= 3, (up, down)


# ------------------- BDFSS (c): whole runs along +dI/dx end below runs along -dI/dx
RUN_PAIRS = [("mound", "scaled"), ("positive", "scaled"), ("mound", "literal"),
             ("symmetric", "scaled")]
RUN_SEEDS = jax.random.split(jax.random.key(7), 30)


RUN_T = 60  # the test's run length; docs/algorithm.md reports T in RUN_T_RANGE too
RUN_T_RANGE = (15, 30, 60, 120)  # stated before it was measured at these T


def _true_vs_reversed(phi, gradient, max_iters=RUN_T, base="EDMO-guided"):
    """Rule 2 (c): 30 paired EDMO runs (N = 12, T = `max_iters`) on the
    ill-conditioned quadratic of tests/test_mechanisms.py, D = 5, with the true
    finite-difference light gradient and with its sign flipped (every objective
    value stays true); every other reading is the preset `base`'s. Returns (pairs
    where the true run ends lower, pairs where the reversed one does)."""
    from test_mechanisms import _quadratic_problem
    cfg = edmo.preset(base, pop_size=12, max_iters=max_iters, phototaxis_phi=phi,
                      gradient_term=gradient)
    runs = jax.jit(jax.vmap(lambda rev: jax.vmap(edmo.run, in_axes=(0, None, None))(
        RUN_SEEDS, _quadratic_problem(rev), cfg)))
    true, reversed_ = np.asarray(runs(jnp.array([False, True])).best_fitness)
    return int(np.sum(true < reversed_)), int(np.sum(reversed_ < true))


@pytest.fixture(scope="module")
def whole_runs():
    return {pair: _true_vs_reversed(*pair) for pair in RUN_PAIRS}


@pytest.mark.parametrize("phi,gradient", [
    pytest.param(phi, g, **FAILS) if (phi, g) in {("mound", "literal"), ("symmetric", "scaled")}
    else (phi, g) for phi, g in RUN_PAIRS])
def test_runs_along_the_light_gradient_end_below_runs_against_it(whole_runs, phi, gradient):
    """Rule 2 (c) (a gradient that guides must make the true gradient and a reversed
    one give different results): one-sided sign test z >= 3 over 30 paired runs. The
    literal gradient term, as printed, passes (a) and (b) through the brightest
    member alone and fails here; the symmetric phi fails as in (a)."""
    up, down = whole_runs[(phi, gradient)]
    assert _sign_test_z(up, down) >= 3, (up, down)


def test_guided_readings_pass_every_bdfss_check(projections, discordant, whole_runs):
    """EDMO-guided's readings are among those that pass rule 2 (a), (b) and (c)."""
    cfg = edmo.preset("EDMO-guided")
    pair = (cfg.phototaxis_phi, cfg.gradient_term)
    for v in projections[pair]:
        assert v.mean() > 5 * v.std(ddof=1) / np.sqrt(v.size)
    for objective in SMOOTH:
        assert _sign_test_z(*discordant[(objective, pair)]) >= 3
    assert _sign_test_z(*whole_runs[pair]) >= 3


# ------------------------------------------- sensitivity: "fine adjustments"
@jax.jit
def _step_lengths(x, f, p, keys, lower, upper):
    """Mean length of the retreat-branch step (Eq. 20) with every alpha_i = alpha_max
    and with every alpha_i = alpha_min, same keys, per (phi, alpha_term) reading."""
    config = _config()
    sm = dmo.sleeping_mound(f * 1.01, f)  # every scout worse by 1%: mound > 0
    m, unit = dmo.direction_vector(x, sm), config.light_step * (upper - lower)
    out = {}
    for phi in bdfss.PHI_READINGS:
        for term in bdfss.TERM_READINGS:
            def length(alpha, key):
                cand = bdfss.hybrid_update(key, x, m, x[jnp.argmin(f)], jnp.full(f.shape, alpha),
                                           jnp.zeros_like(x), dmo.mobility(p), p,
                                           jnp.asarray(True), unit, phi=phi, mound=jnp.mean(sm),
                                           sensitivity=term)
                return jnp.mean(jnp.linalg.norm(cand - x, axis=1))
            out[(phi, term)] = tuple(jnp.mean(jax.vmap(lambda k: length(a, k))(keys))
                                     for a in (config.alpha_max, config.alpha_min))
    return out


def retreat_step_lengths(states):
    """{(phi, alpha_term): (mean step with alpha_max, with alpha_min)}, 500 keys."""
    problem, xs, fs, ps = states["shifted sphere"]
    keys = jax.random.split(jax.random.key(13), 500)
    return _step_lengths(xs[T // 2], fs[T // 2], ps[T // 2], keys, problem.lower, problem.upper)


@pytest.fixture(scope="module")
def step_lengths(states):
    return retreat_step_lengths(states)


@pytest.mark.parametrize("alpha_term", [pytest.param("scaled", **FAILS),
                                        pytest.param("literal", **FAILS)])
@pytest.mark.parametrize("phi", bdfss.PHI_READINGS)
def test_high_sensitivity_makes_finer_moves(step_lengths, phi, alpha_term):
    """Section 4.3: "under high sensitivity, individuals make fine adjustments".
    Eq. 20 adds `xi alpha_i` to the retreat step, so under every reading a larger
    alpha_i makes the expected step longer, not shorter (expected to fail)."""
    fine, coarse = step_lengths[(phi, alpha_term)]
    assert float(fine) < float(coarse)


# ---------------------------------------------------------------------- DQTOS
@pytest.fixture(scope="module")
def cec_population(states):
    """A population of CEC2017 F1 (D = 10) from the middle of a DMO run: f >= 100."""
    return states["CEC2017 F1"][2][T // 2]


OFFSETS = {"as is": lambda f: f, "all negative": lambda f: f - jnp.max(f) - 1e3,
           "+1e4": lambda f: f + 1e4}


@pytest.mark.parametrize("offset", list(OFFSETS))
@pytest.mark.parametrize("energy", ["potential", pytest.param("fitness", **FAILS)])
def test_tunnelling_has_both_regimes_of_section_4_2(cec_population, energy, offset):
    """Rule 2, DQTOS: some members tunnel freely (P_t = 1, V <= E), the others with a
    probability that falls as V grows, whatever constant is added to f. With the
    printed E_k = mean f, a CEC population (f >= 100 > V0) has P_t = 1 everywhere,
    and the same population shifted below zero has P_t ~ 0 everywhere."""
    f = OFFSETS[offset](cec_population)
    v = dqtos.potential(f, 0.5)
    prob = dqtos.tunnelling_probability(v, 0.1, dqtos.kinetic_energy(v, f, energy))
    assert bool(jnp.any(prob == 1.0)) and bool(jnp.any(prob < 0.5))
    order = jnp.argsort(v)
    assert bool(jnp.all(jnp.diff(prob[order]) <= 0))


def _regimes(f, config):
    """(some member has P_t = 1, some has P_t < 0.5) under `config`'s Eq. 15."""
    v = dqtos.potential(f, config.v0)
    prob = dqtos.tunnelling_probability(
        v, config.gamma, dqtos.kinetic_energy(v, f, config.tunnel_energy))
    return bool(jnp.any(prob == 1.0)), bool(jnp.any(prob < 0.5))


def test_guided_energy_has_both_regimes_and_the_printed_one_not(cec_population):
    """EDMO-guided's repair of Eq. 15 has both regimes on a CEC population; the
    default, E_k = mean f as printed, triggers every member (f >= 100 > V0)."""
    assert _regimes(cec_population, edmo.preset("EDMO-guided")) == (True, True)
    assert _regimes(cec_population, edmo.Config()) == (True, False)


@pytest.mark.parametrize("energy", ["potential", "fitness"])
def test_worse_members_never_tunnel_more_often(cec_population, energy):
    """Section 4.2: "a high potential barrier ... impedes the movement". Under both
    readings of Eq. 15 the worse half of a population (higher V) is triggered at
    most as often as the better half (strictly less under "potential"; equally,
    always, under "fitness"): no reading of Eq. 14-15 makes worse members tunnel
    more often."""
    f = cec_population
    v = dqtos.potential(f, 0.5)
    prob = dqtos.tunnelling_probability(v, 0.1, dqtos.kinetic_energy(v, f, energy))
    keys = jax.random.split(jax.random.key(7), 2000)
    fired = jax.vmap(lambda k: jax.random.uniform(k, f.shape, f.dtype) < prob)(keys)
    worse = v > jnp.median(v)
    rate_worse = float(jnp.mean(fired[:, worse]))
    rate_better = float(jnp.mean(fired[:, ~worse]))
    assert rate_worse <= rate_better
    if energy == "potential":
        assert rate_worse < rate_better - 0.1
    else:
        assert rate_worse == rate_better == 1.0


# ---------------------------------------------------------------------- OLOBL
@pytest.mark.parametrize("on", [True, False])
def test_olobl_on_the_initial_population_is_applied_and_counted(states, on):
    """Sections 4.4 (b), 4.5 (1): with olobl_init every member of the initial
    population gets its orthogonal design and prediction (M evaluations each, in
    the olobl phase) and is replaced by the best of them; off, init is Eq. 1 only."""
    problem = states["shifted sphere"][0]
    cfg = edmo.Config(pop_size=N, max_iters=T, olobl_init=on)
    init = jax.jit(edmo.init, static_argnums=2)
    plain = init(jax.random.key(8), problem, cfg.replace(olobl_init=False))
    state = init(jax.random.key(8), problem, cfg)
    n, m = cfg.n_foragers, olobl.n_rows(D)
    counts = np.asarray(state.tracker.counts)
    assert counts[edmo.INIT] == n
    assert counts[edmo.OLOBL] == (n * m if on else 0)
    assert np.all(counts[[edmo.FORAGING, edmo.SCOUT, edmo.BABYSITTER, edmo.DQTOS,
                          edmo.BDFSS]] == 0)
    assert edmo.init_evals(cfg, D) == counts.sum()
    f, f0 = np.asarray(state.fitness), np.asarray(plain.fitness)
    np.testing.assert_allclose(np.asarray(problem(state.population)), f, rtol=1e-12)
    assert np.all(f <= f0)
    if on:
        assert np.sum(f < f0) >= n // 2  # at t = 0 the lens opposite is lb + ub - x
    else:
        np.testing.assert_array_equal(state.population, plain.population)


# -------------------------------------------------------------------- Eq. 6
def test_convex_direction_stays_inside_and_signed_leaves():
    x = jax.random.uniform(jax.random.key(10), (20, 3), minval=-1.0, maxval=1.0)
    sm = jnp.concatenate([jnp.full(10, 0.9), jnp.full(10, -0.5)])
    lo, hi = jnp.min(x, axis=0), jnp.max(x, axis=0)
    convex = dmo.direction_vector(x, sm, "convex")
    assert bool(jnp.all((convex >= lo) & (convex <= hi)))
    np.testing.assert_allclose(dmo.direction_vector(x, jnp.abs(sm), "signed"), convex)
    signed = dmo.direction_vector(x * 0 + x[0] + 5.0, sm)  # all members at one point
    np.testing.assert_allclose(signed, (x[0] + 5.0) * 0.4 / 1.4)  # not at the point


# ------------------------------------------------------------- configuration
@pytest.mark.parametrize("field,value", [("phototaxis_phi", "negative"),
                                         ("gradient_term", "raw"), ("alpha_term", "unit"),
                                         ("tunnel_energy", "mean"), ("direction", "abs")])
def test_unknown_reading_raises_naming_the_valid_ones(field, value):
    with pytest.raises(ValueError, match=rf"unknown {field} .*valid: \["):
        edmo.Config(**{field: value})


# Every non-budget field of edmo.Config as printed (hard-coded: the reference, not
# read from code). Where the paper prints a formula, the field reads it as printed:
# Eq. 20's factor is Eq. 5's glyph varphi, its gradient term the raw dI/dx and its
# sensitivity term the bare alpha_i, Eq. 15's energy E_k = mean f, OLOBL also on the
# initial population (4.4 (b), 4.5 (1)); Section 5's constants (peep = 2, V0 = 0.5,
# gamma = 0.1, tau = 0.1 T_max, I_max = 1, alpha in [0.1, 0.9], delta = 0.01 (ub -
# lb), bs = 3, L = 0.6 D bs). Where it prints none: Eq. 6 (garbled) "signed", the
# gradient by finite differences (Eq. 19), bounds clipped as DMOA.m, DMOA.m's
# defects off; light_step is used by the "scaled" readings only.
PRINTED = dict(olobl=True, dqtos=True, bdfss=True, babysitters=3, exchange_factor=0.6,
               gradient="fd", boundary="clip", matlab_defects=False, phototaxis_phi="mound",
               gradient_term="literal", alpha_term="literal", olobl_init=True,
               tunnel_energy="fitness", direction="signed", peep=2.0, v0=0.5, gamma=0.1,
               tau_fraction=0.1, i_max=1.0, alpha_min=0.1, alpha_max=0.9, fd_step=0.01,
               light_step=0.1)
# EDMO-guided's repairs: field -> (value, the mechanism test it passes where the
# printed reading fails, the constant it adds). docs/algorithm.md lists the same.
REPAIRS = {
    "gradient_term": ("scaled", "test_runs_along_the_light_gradient_end_below_runs_against_it",
                      "light_step"),
    "tunnel_energy": ("potential", "test_tunnelling_has_both_regimes_of_section_4_2", None),
}
BUDGET_FIELDS = {"pop_size", "max_iters", "max_evals"}


def _non_budget_fields():
    return {f.name for f in dataclasses.fields(edmo.Config)} - BUDGET_FIELDS


def test_defaults_are_edmo_as_printed():
    """Each field of edmo.Config() against the printed reading; preset EDMO is the
    same run."""
    assert _non_budget_fields() == set(PRINTED)  # a new field needs a decision
    for cfg in (edmo.Config(), edmo.preset("EDMO")):
        for name, value in PRINTED.items():
            assert getattr(cfg, name) == value, name
            assert type(getattr(cfg, name)) is type(value), name
    assert edmo.Config().pop_size == 50 and edmo.Config().max_iters == 500


def test_edmo_guided_is_the_printed_edmo_with_its_documented_repairs():
    """Each field of EDMO-guided: the repair documented for it, else the printed
    reading; every repair names a mechanism test of this module that its value
    passes and the printed value fails (parametrised above), and a constant of
    Config's that it uses."""
    cfg = edmo.preset("EDMO-guided")
    assert set(edmo.PRESETS["EDMO-guided"]) == _non_budget_fields()  # independent of defaults
    for name, value in PRINTED.items():
        want = REPAIRS[name][0] if name in REPAIRS else value
        assert getattr(cfg, name) == want, name
        assert type(getattr(cfg, name)) is type(want), name
    for name, (value, test, constant) in REPAIRS.items():
        assert callable(globals()[test]), test
        assert PRINTED[name] != value
        assert constant is None or constant in PRINTED


def _doc_table():
    """{field: (default, EDMO-guided, EDMO-v0.1)} of docs/algorithm.md's table "The
    choice and its evidence", each cell's first backticked value."""
    path = os.path.join(os.path.dirname(__file__), "..", "docs", "algorithm.md")
    text = open(path).read().split("### The choice and its evidence", 1)[1]
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        field = re.search(r"`(\w+)`", cells[0]) if line.startswith("| ") else None
        if field and field.group(1) in PRINTED and len(cells) == 5:
            first = [re.search(r"`([^`]+)`", cells[i]).group(1).strip('"') for i in (1, 3, 4)]
            rows[field.group(1)] = tuple(first)
    return rows


def test_the_doc_table_states_each_reading_of_the_three_presets():
    """docs/algorithm.md's table gives, for every reading, the default as printed,
    EDMO-guided's value and EDMO-v0.1's, as the code has them."""
    rows = _doc_table()
    assert set(rows) == {"phototaxis_phi", "gradient_term", "alpha_term", "olobl_init",
                         "tunnel_energy", "direction"}
    guided, v0_1 = edmo.preset("EDMO-guided"), edmo.preset("EDMO-v0.1")
    for name, (default, g, v) in rows.items():
        assert default == str(PRINTED[name]), name
        assert g == str(getattr(guided, name)), name
        assert v == str(getattr(v0_1, name)), name


def test_guided_repairs_pass_where_the_printed_readings_fail(whole_runs, cec_population):
    """The mechanism behind each repair, at the two presets: rule 2 (c) (z >= 3 for
    the guided gradient term, not for the printed one) and Section 4.2's regimes."""
    printed, guided = edmo.Config(), edmo.preset("EDMO-guided")
    assert _sign_test_z(*whole_runs[(guided.phototaxis_phi, guided.gradient_term)]) >= 3
    assert _sign_test_z(*whole_runs[(printed.phototaxis_phi, printed.gradient_term)]) < 3
    for offset in OFFSETS.values():
        assert _regimes(offset(cec_population), guided) == (True, True), offset
        assert _regimes(offset(cec_population), printed) != (True, True), offset


# Every non-budget field of edmo.Config as it was at commit ee2e7d0, before the
# readings were chosen (hard-coded: the reference, not read from code).
OLD_DEFAULTS = dict(olobl=True, dqtos=True, bdfss=True, babysitters=3, exchange_factor=0.6,
                    gradient="fd", boundary="clip", matlab_defects=False,
                    phototaxis_phi="symmetric", peep=2.0, v0=0.5, gamma=0.1,
                    tau_fraction=0.1, i_max=1.0, alpha_min=0.1, alpha_max=0.9,
                    fd_step=0.01, light_step=0.1)
# Readings that did not exist then, with the behaviour the code had.
OLD_READINGS = dict(gradient_term="scaled", alpha_term="scaled", olobl_init=False,
                    tunnel_energy="potential", direction="signed")


def test_edmo_v0_1_selects_every_old_reading():
    cfg = edmo.preset("EDMO-v0.1")
    assert _non_budget_fields() == set(OLD_DEFAULTS) | set(OLD_READINGS)  # a new field needs a decision
    for name, value in {**OLD_DEFAULTS, **OLD_READINGS}.items():
        assert getattr(cfg, name) == value, name
        assert type(getattr(cfg, name)) is type(value), name


# best_fitness of runs at commit ee2e7d0 (x64, CEC2017 F5, D = 10, N = 20), keys 0-2:
# EDMO with T = 10, EDMO with max_evals = 3000, DMO with T = 10.
OLD_RESULTS = {
    ("EDMO-v0.1", None): [565.208426485091, 567.5029892360743, 552.9384823585403],
    ("EDMO-v0.1", 3000): [555.6590525930575, 578.613031287009, 576.3091535466034],
    ("DMO", None): [569.5695548000564, 567.7987565570327, 573.7990259397628],
}


@pytest.mark.parametrize("name,max_evals", list(OLD_RESULTS))
def test_old_results_reproduce(name, max_evals, monkeypatch):
    # with the alpha roulette drawn by Gumbel-max, as these runs were: the same
    # distribution, other numbers (docs/algorithm.md, "Random draws")
    monkeypatch.setattr(dmo, "alpha_roulette", lambda key, fitness, n: jax.random.categorical(
        key, dmo.alpha_logits(fitness), shape=(n,)))
    problem = problems.make("cec2017", 5, D)
    cfg = edmo.preset(name, pop_size=20, max_iters=10 if max_evals is None else 10**6,
                      max_evals=max_evals)
    run = jax.jit(edmo.run)
    got = [float(run(jax.random.key(k), problem, cfg).best_fitness) for k in range(3)]
    # bit for bit on the machine that stored them; another CPU's vector instructions
    # add in another order (2e-16 apart seen on an AVX2 AMD EPYC). A changed reading
    # moves these bests by percents.
    np.testing.assert_allclose(got, OLD_RESULTS[(name, max_evals)], rtol=1e-12, atol=0)

"""The rivals jSO, IPO, GWCA, OMA and MSMA (edmo_jax.baselines): their equations by
value, bounds, budgets and evaluation accounting, determinism under vmap (the
reference modes; the defaults are in test_baselines.py) and convergence on a
shifted sphere and a shifted Rastrigin function at D = 10."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

import fast_compile
from problems.core import Problem
from edmo_jax.baselines import gwca, ipo, jso, lshade, msma, oma

D = 10
SHIFT = np.linspace(-6.0, 6.0, D) + 0.123


def _objective(params, x):
    """a = 0: shifted sphere; a = 1: shifted Rastrigin. NaN outside the box, so an
    evaluated point outside it shows up as a non-finite value."""
    z = x - params["shift"]
    f = jnp.sum(z * z) + params["a"] * jnp.sum(10.0 - 10.0 * jnp.cos(2 * jnp.pi * z))
    inside = jnp.all((x >= params["lo"]) & (x <= params["up"]))
    return jnp.where(inside, f, jnp.nan)


def _problem(a, lo, up, shift=SHIFT):
    """All test problems share one pytree structure: one compile per config."""
    lo = jnp.broadcast_to(jnp.asarray(lo, float), (D,))
    up = jnp.broadcast_to(jnp.asarray(up, float), (D,))
    params = dict(a=jnp.asarray(float(a)), shift=jnp.asarray(shift, float), lo=lo, up=up)
    return Problem(objective=_objective, params=params, lower=lo, upper=up, name="test",
                   dim=D, optimum=0.0)


SPHERE, RASTRIGIN = _problem(0, -10, 10), _problem(1, -10, 10)
# A tiny asymmetric box with the optimum outside it, beyond alternating faces.
TINY_LO = np.linspace(-0.5, 0.4, D)
TINY_UP = TINY_LO + np.linspace(0.01, 0.3, D)
TINY = _problem(1, TINY_LO, TINY_UP, shift=np.where(np.arange(D) % 2, TINY_UP + 1, TINY_LO - 1))

_FNS = {}


def _batch(module):
    if module not in _FNS:
        _FNS[module] = fast_compile.jit(jax.vmap(module.run, in_axes=(0, None, None)))
    return _FNS[module]


KEYS = jax.random.split(jax.random.key(2024), 3)


# -- convergence ----------------------------------------------------------------------
# N = 30, T = 200, 3 runs. Thresholds: about 2x (or more) past the worst of 12
# measured runs (other seeds) of the same setting.
CONVERGENCE = [
    # module, options, sphere: best below, Rastrigin: best below ratio x initial best
    (jso, {}, 1e-5, 0.35),  # measured: sphere <= 4.6e-8, Rastrigin ratio <= 0.16
    (ipo, {}, 1e-2, 0.15),  # <= 2.7e-4, <= 0.05
    (gwca, {}, 1e-4, 0.3),  # <= 4.1e-7, <= 0.15
    (oma, oma.REFERENCE, 1.0, 0.4),  # <= 0.37, <= 0.18
    (msma, dict(local_max_evals=4000), 1.0, 0.35),  # <= 0.25, <= 0.16
]


@pytest.mark.parametrize("module, options, sphere_tol, ras_ratio", CONVERGENCE,
                         ids=["jso", "ipo", "gwca", "oma-reference", "msma"], scope="module")
def test_converges_on_shifted_sphere_and_rastrigin(module, options, sphere_tol, ras_ratio):
    config = module.Config(pop_size=30, max_iters=200, **options)
    for problem, tol in ((SPHERE, None), (RASTRIGIN, ras_ratio)):
        res = _batch(module)(KEYS, problem, config)
        best, start = np.asarray(res.best_fitness), np.asarray(res.initial_best)
        assert int(res.n_nonfinite.sum()) == 0
        if tol is None:
            assert np.all(best < sphere_tol), best
            assert np.all(best < 1e-2 * start)
        else:
            assert np.all(best < tol * start), (best, start)
        np.testing.assert_allclose(jax.vmap(problem)(res.best_position), best)


def test_oma_default_improves_then_collapses():
    """The default reading of the objective lens (a step towards the best) makes the
    population collapse onto its best long before the budget ends (docs/rivals.md):
    measured on the sphere, best <= 0.10 x initial and spread <= 3e-7 (12 runs)."""
    res = _batch(oma)(KEYS, SPHERE, oma.Config(pop_size=30, max_iters=200))
    best, start = np.asarray(res.best_fitness), np.asarray(res.initial_best)
    assert np.all(best < 0.3 * start)
    assert np.all(np.asarray(res.population).std(axis=1).max(axis=-1) < 1e-4)
    assert np.all(best > 1e-3)  # and stalls there: the reference step goes on


# -- bounds, budgets, accounting ------------------------------------------------------
BOUNDED = [  # one setting per module, the reference modes where there are (the
    # defaults on a symmetric box: test_baselines.py)
    (jso, dict(boundary="midpoint")), (ipo, {}),
    (gwca, dict(reference_defects=True, boundary="random")), (oma, oma.REFERENCE),
    (msma, dict(local_period=4, local_max_evals=150, reference_defects=True)),
]
BOUNDED_IDS = ["jso-midpoint", "ipo", "gwca-reference-random", "oma-reference",
               "msma-reference"]
TINY_N = 20
TINY_BUDGET = 25 * TINY_N + 7  # not a multiple of anything the algorithms do


def _tiny_config(module, options):
    return module.Config(pop_size=TINY_N, max_iters=100, max_evals=TINY_BUDGET, **options)


@pytest.mark.parametrize("module, options", BOUNDED, ids=BOUNDED_IDS, scope="module")
def test_in_box_exact_budget_and_phases(module, options):
    """Every evaluated point lies in a tiny asymmetric box (the objective is NaN
    outside it); the run stops exactly at max_evals; the phases sum to the total."""
    config = _tiny_config(module, options)
    res = _batch(module)(KEYS, TINY, config)
    assert int(res.n_nonfinite.sum()) == 0
    for pts in (res.population, res.best_position[:, None, :]):
        assert np.all((np.asarray(pts) >= TINY_LO) & (np.asarray(pts) <= TINY_UP))
    assert np.all(np.asarray(res.n_evals) == TINY_BUDGET)
    assert np.all(np.asarray(res.evals_by_phase).sum(axis=-1) == TINY_BUDGET)
    assert np.all(np.asarray(res.evals_by_phase)[:, 0] == TINY_N)  # the initial population
    evals, curve = np.asarray(res.evals), np.asarray(res.curve)
    assert np.all(evals[:, -1] == TINY_BUDGET) and np.all(np.diff(evals, axis=1) >= 0)
    for e, c in zip(evals, curve):  # flat once the budget is spent
        done = int(np.argmax(e == TINY_BUDGET))
        assert np.all(c[done:] == c[done])
    if module is jso:  # one evaluation per member of each generation of the schedule
        sizes = lshade.population_sizes(config)
        np.testing.assert_array_equal(
            evals, np.broadcast_to(np.minimum(sizes[0] + np.cumsum(sizes[:-1]), TINY_BUDGET),
                                   evals.shape))
        assert np.all(np.isfinite(np.asarray(res.fitness)).sum(axis=-1) == sizes[-1])


@pytest.mark.parametrize("module, options", [BOUNDED[2], BOUNDED[4]],
                         ids=["gwca-reference", "msma-reference"], scope="module")
def test_reference_modes_vmap_equals_single_runs(module, options):
    """The sequential GWCA and MSMA's reference evaluations, batched and one by one
    (the defaults: test_baselines.py)."""
    config = _tiny_config(module, options)
    batch = _batch(module)(KEYS, TINY, config)
    one = fast_compile.jit(module.run)
    for i in range(len(KEYS)):
        single = one(KEYS[i], TINY, config)
        for field in ("best_fitness", "curve", "evals", "n_evals", "evals_by_phase"):
            np.testing.assert_allclose(getattr(batch, field)[i], getattr(single, field),
                                       rtol=1e-9, atol=1e-12, err_msg=field)
    np.testing.assert_array_equal(_batch(module)(KEYS, TINY, config).best_fitness,
                                  batch.best_fitness)


@pytest.mark.parametrize("module, per_iter", [(ipo, 1), (gwca, 1), (oma, 2)], scope="module")
def test_fixed_evaluations_per_iteration(module, per_iter):
    """N (IPO, GWCA) or 2N (OMA, one per lens) evaluations an iteration, exactly."""
    n, t = 30, 200  # the convergence tests' setting: their compiled programs
    config = module.Config(pop_size=n, max_iters=t)
    res = _batch(module)(KEYS, SPHERE, config)
    evals = np.asarray(res.evals)
    assert np.all(np.diff(evals, axis=1) == per_iter * n)
    assert np.all(evals[:, 0] == n + per_iter * n)
    counts = np.asarray(res.evals_by_phase)
    assert np.all(counts[:, 0] == n) and np.all(counts[:, 1:] == n * t)
    assert module.evals_per_run(config, D) == n * (1 + per_iter * t)


@pytest.mark.parametrize("reference", [False, True])
def test_msma_counts_every_evaluation(reference):
    """Per iteration: N moved members, one uniform point per adaptive mutation (two
    and the population's with the reference's defect) and the local search's, which
    `Info` reports; the phases hold exactly these."""
    n = 16
    config = msma.Config(pop_size=n, max_iters=30, local_period=7, local_max_evals=120,
                         reference_defects=reference)

    @fast_compile.jit
    def trace(key):
        k0, k1 = jax.random.split(key)

        def body(s, k):
            s, info = msma.step(s, k, SPHERE, config)
            s = s._replace(tracker=s.tracker._replace(iteration=s.tracker.iteration + 1))
            return s, (info.mutations, info.local_evals, s.tracker.total)
        s, out = jax.lax.scan(body, msma.init(k0, SPHERE, config), jax.random.split(k1, 30))
        return s.tracker.counts, out

    counts, (mut, ls, total) = trace(jax.random.key(3))
    mut, ls, total, counts = (np.asarray(a) for a in (mut, ls, total, counts))
    per = np.diff(np.concatenate([[n], total]))
    assert np.all(per == n + (2 if reference else 1) * mut + ls)
    assert np.all(ls[[6, 13, 20, 27]] > 0) and np.all(np.delete(ls, [6, 13, 20, 27]) == 0)
    assert counts[msma.MOVE] == 30 * n
    assert counts[msma.MUTATION] == (2 if reference else 1) * mut.sum()
    assert counts[msma.LOCAL_SEARCH] == ls.sum() and counts.sum() == total[-1]
    assert mut.sum() > 0


# -- jSO's equations --------------------------------------------------------------------

def test_jso_population_size_and_cec_config():
    assert jso.default_pop_size(10) == 182 and jso.default_pop_size(30) == 466
    c = jso.cec_config(10)
    assert (c.pop_size, c.max_evals, c.boundary, c.memory_size, c.archive_rate, c.p_best) == (
        182, 100000, "midpoint", 5, 1.0, 0.25)
    assert jso.evals_per_run(c, 10) == 100000
    with pytest.raises(ValueError, match="memory_size"):
        jso.Config(memory_size=1)


def test_jso_stage_rules():
    """CR >= 0.7 before 25 % of the budget, >= 0.6 before 50 %; F <= 0.7 before 60 %;
    F_w = 0.7 F, 0.8 F, 1.2 F before 20 %, 40 %, after; mu_CR < 0 gives CR = 0 (then
    raised by the stage floors)."""
    n = 4000
    prog = jnp.linspace(0.0, 0.999, n)
    m_f = jnp.array([0.95, 0.95, 0.95, 0.95, 0.3])
    for m_cr, low in ((jnp.full(5, -0.2), True), (jnp.full(5, 0.05), False)):
        cr, f, f_w = (np.asarray(a) for a in jso.sample_parameters(
            jax.random.key(1), m_f, m_cr, prog))
        p = np.asarray(prog)
        assert np.all(cr[p < 0.25] >= 0.7) and np.all(cr[(p >= 0.25) & (p < 0.5)] >= 0.6)
        assert np.any(cr[(p >= 0.25) & (p < 0.5)] < 0.7)
        late = cr[p >= 0.5]
        assert np.any(late > 0.5)  # the last slot proposes mu_CR = 0.9
        if low:  # every other slot is negative: CR = 0
            assert np.all((late == 0) | (late > 0.5))
        assert np.all(f[p < 0.6] <= 0.7) and np.any(f[p >= 0.6] > 0.7)
        assert np.all((f > 0) & (f <= 1))
        ratio = f_w / f
        np.testing.assert_allclose(ratio[p < 0.2], 0.7)
        np.testing.assert_allclose(ratio[(p >= 0.2) & (p < 0.4)], 0.8)
        np.testing.assert_allclose(ratio[p >= 0.4], 1.2)


def test_jso_memory_update():
    m = jnp.array([0.5, 0.5, 0.9])
    values, delta = jnp.array([0.2, 0.4, 0.9]), jnp.array([1.0, 3.0, 0.0])
    lehmer = (0.25 * 0.04 + 0.75 * 0.16) / (0.25 * 0.2 + 0.75 * 0.4)
    out = jso.update_memory(m, 0, values, delta, terminal=False)
    np.testing.assert_allclose(out, [(lehmer + 0.5) / 2, 0.5, 0.9])
    zero = jso.update_memory(m, 1, jnp.zeros(3), delta, terminal=True)  # max S_CR = 0
    np.testing.assert_allclose(zero, [0.5, (-1 + 0.5) / 2, 0.9])
    none = jso.update_memory(m, 1, values, jnp.zeros(3), terminal=True)  # no success
    np.testing.assert_allclose(none, m)


def test_jso_pbest_schedule():
    """n_p = round(p_max (1 - nfe / 2 MAX) N) with nfe and N of the last reduction."""
    config = jso.Config(pop_size=40, max_iters=1, max_evals=2000)
    sizes = lshade.population_sizes(config)
    p_size, p_frac = jso.pbest_schedule(config)
    assert len(p_size) == len(sizes) - 1 and p_size[0] == 40 and p_frac[0] == 0
    np.testing.assert_array_equal(p_size, sizes[:-1])
    nfe = sizes[0] + np.cumsum(sizes[:-1])
    for g in range(1, len(p_size)):
        if sizes[g] < sizes[g - 1]:
            assert p_frac[g] == pytest.approx(min(nfe[g - 1], 2000) / 2000)
        else:
            assert p_frac[g] == p_frac[g - 1]
    assert np.all(np.diff(p_frac) >= 0) and p_frac[-1] > 0.9


def test_current_to_pbest_weighted_and_not_self():
    """With F = 0 and F_w = 1 the mutant is x_pbest itself: pbest is among the top
    n_p and never i while `pbest_not_self`; lshade's default form may pick i."""
    n, d = 8, 3
    x = jnp.arange(n * d, dtype=float).reshape(n, d)
    archive = jnp.zeros((4, d))
    zeros, ones = jnp.zeros(n), jnp.ones(n)
    picks_self = []
    for s in range(200):
        key = jax.random.key(s)
        v = lshade.current_to_pbest(key, x, zeros, n, archive, 0, 0.25, f_pbest=ones,
                                    n_pbest=3, pbest_not_self=jnp.ones(n, bool))
        idx = np.asarray(v[:, 0]).astype(int) // d
        assert np.all(idx < 3) and np.all(idx != np.arange(n))
        picks_self.append(np.asarray(v[:3, 0] == x[:3, 0]).any())
    assert not any(picks_self)
    v = lshade.current_to_pbest(jax.random.key(0), x, zeros, n, archive, 0, 0.25,
                                f_pbest=ones, n_pbest=3, pbest_not_self=jnp.zeros(n, bool))
    assert np.all(np.asarray(v[:, 0]).astype(int) // d < 3)


# -- IPO --------------------------------------------------------------------------------

def test_ipo_coefficients():
    c = ipo.Config()
    k1, k2 = ipo.coefficients(jnp.asarray([1.0, c.shift1, c.shift2, 500.0]), c)
    np.testing.assert_allclose(k1[1], 0.7184 / 2)
    np.testing.assert_allclose(k2[2], 2.7613 / 2)
    np.testing.assert_allclose(k1[0], 0.7184 / (1 + np.exp((1 - 72.4684) * 0.035)))
    assert k1[3] < 1e-5 and k2[0] < 1e-60 and abs(k2[3] - 2.7613) < 1e-12


def test_ipo_acceleration():
    """Eq. 3 and 6 against a double loop; a shared coordinate counts -1 (atan(-inf))."""
    rng = np.random.default_rng(0)
    x, f = rng.normal(size=(6, 3)), rng.normal(size=6)
    x[2, 1] = x[4, 1]
    want = np.zeros_like(x)
    for i in range(6):
        for j in range(6):
            if f[j] < f[i]:
                dx = x[i] - x[j]
                with np.errstate(divide="ignore"):
                    want[i] += np.sin(np.arctan((f[j] - f[i]) / dx))
    got = np.asarray(ipo.acceleration(jnp.asarray(x), jnp.asarray(f)))
    np.testing.assert_allclose(got, want, rtol=1e-12)
    i, j = (2, 4) if f[4] < f[2] else (4, 2)  # the shared coordinate: j is below i
    rest = np.asarray(ipo.acceleration(jnp.asarray(np.delete(x, j, 0)), jnp.asarray(np.delete(f, j))))
    assert np.isclose(got[i, 1] - rest[i - (i > j), 1], -1.0)
    # two balls: the higher one accelerates towards the lower, sin(atan(1)) = 1/sqrt(2)
    a = ipo.acceleration(jnp.array([[0.0], [1.0]]), jnp.array([1.0, 0.0]))
    np.testing.assert_allclose(a, [[np.sqrt(0.5)], [0.0]])
    # non-finite heights give no NaN
    a = ipo.acceleration(jnp.asarray(x), jnp.asarray(np.r_[f[:5], np.inf]))
    assert np.all(np.isfinite(np.asarray(a)))


# -- GWCA -------------------------------------------------------------------------------

def test_gwca_gamma_pdf():
    t = np.array([1.0, 48.0, 100.0, 0.5])
    np.testing.assert_allclose(gwca.gamma_pdf(jnp.asarray(t), 9.0, 6.0),
                               scipy.stats.gamma.pdf(t, 9.0, scale=6.0), rtol=1e-12)
    from scipy.special import gamma
    ref = t ** 8 * np.exp(-t / 6) / (gamma(t) * 6.0 ** 9)
    np.testing.assert_allclose(gwca.gamma_pdf(jnp.asarray(t), 9.0, 6.0, reference=True), ref,
                               rtol=1e-10)
    assert float(gwca.gamma_pdf(jnp.asarray(200.0), 9.0, 6.0, reference=True)) == 0.0
    assert float(gwca.gamma_pdf(jnp.asarray(48.0), 9.0, 6.0)) == pytest.approx(0.0233, rel=0.01)
    assert float(gwca.gamma_pdf(jnp.asarray(1.0), 9.0, 6.0)) < 3e-12  # tau <= 1


def test_gwca_nearest_neighbour_and_its_off_by_one():
    f = jnp.array([5.0, 1.0, 4.9, 3.0, 5.05])
    assert int(gwca.nearest_fitness(f, 0)) == 4  # |5.05 - 5| < |4.9 - 5|
    assert int(gwca.nearest_fitness(f, 0, reference=True)) == 3  # index into [1, 2, 3, 4]
    assert int(gwca.nearest_fitness(f, 3)) == 2
    assert int(gwca.nearest_fitness(f, 3, reference=True)) == 2  # before i: no shift
    assert int(gwca.nearest_fitness(f, 1, reference=True)) == 2  # 3.0 is index 3, reads 2


def test_gwca_logistic_initialisation():
    key = jax.random.key(5)
    p = _problem(0, -2.0, 3.0)
    u = np.asarray(jax.random.uniform(key, (6, D), p.lower.dtype))
    fixed = (np.asarray(gwca.logistic_population(key, p, 6)) + 2.0) / 5.0
    np.testing.assert_allclose(fixed, 4 * u * (1 - u), rtol=1e-12)
    ref = (np.asarray(gwca.logistic_population(key, p, 6, reference=True)) + 2.0) / 5.0
    mapped = np.zeros((6, D), bool)
    mapped.T.flat[:D] = True  # the first D entries in column-major order
    np.testing.assert_allclose(ref[mapped], (4 * u * (1 - u))[mapped], rtol=1e-12)
    np.testing.assert_allclose(ref[~mapped], u[~mapped], rtol=1e-12)
    assert mapped[:, 0].all() and mapped[:, 1].sum() == D - 6


def test_gwca_leaders():
    x = jnp.arange(5.0)[:, None] * jnp.ones((1, 2))
    wx, wf = gwca.best_distinct(x, jnp.array([3.0, 1.0, 1.0, 2.0, 5.0]))
    np.testing.assert_array_equal(wf, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(wx[:, 0], [1.0, 3.0, 0.0])
    # the code's rule: nothing is demoted
    wx, wf = jnp.zeros((3, 2)), jnp.full(3, jnp.inf)
    for k, fk in enumerate([5.0, 3.0, 4.0, 3.5, 10.0, 1.0]):
        wx, wf = gwca.reference_leaders(wx, wf, jnp.full(2, float(k)), jnp.asarray(fk))
    np.testing.assert_array_equal(wf, [1.0, 3.5, 10.0])
    np.testing.assert_array_equal(wx[:, 0], [5.0, 3.0, 4.0])


@pytest.mark.parametrize("reference", [False, True])
def test_gwca_moves(reference):
    config = gwca.Config(reference_defects=reference)
    rng = np.random.default_rng(1)
    x, x_nb, pb = rng.normal(size=(3, 4))
    lead = rng.normal(size=(3, 4))
    theta, r1, r2 = 80 * rng.random(4), rng.random(4), rng.random(4)
    f, f_nb, t, tau = 2.0, 1.5, 48.0, 0.096
    from scipy.special import gamma as g_fn
    if reference:
        def gpdf(v):
            return v ** 8 * np.exp(-v / 6) / (g_fn(v) * 6.0 ** 9)
    else:
        def gpdf(v):
            return scipy.stats.gamma.pdf(v, 9.0, scale=6.0)
    c = np.log((np.e ** 3 - np.e ** 2) * (1 - tau) + np.e ** 2)
    eps = np.finfo(float).eps
    a = 8.3 * (1 - tau + eps) / 3 - 9.8 * (1 - tau) / np.sin(theta)
    want = {
        gwca.ENGINEER: lead[0] - (lead[0] - x) * r1 + x * (a * c * gpdf(t)) * r2,
        gwca.SOLDIER: x - (x_nb - x) * (3 * 9.8 * ((1 - tau + eps) / np.sin(theta)) * c
                                        * gpdf(tau)) * r1 + (lead[1] - x) * r2,
        gwca.LABOURER: x + 2 * (lead[2] - x) * r1 + (pb - x) * gpdf(tau),
    }
    for role, expect in want.items():
        draw = (jnp.asarray(role), jnp.asarray(-1.0), jnp.asarray(theta), jnp.asarray(r1),
                jnp.asarray(r2))
        got = gwca.move(draw, jnp.asarray(x), f, jnp.asarray(x_nb), f_nb, jnp.asarray(lead),
                        jnp.asarray(pb), t, tau, config)
        np.testing.assert_allclose(got, expect, rtol=1e-10, atol=1e-14)


# -- OMA --------------------------------------------------------------------------------

def test_oma_wrap():
    lo, up = jnp.zeros(6), jnp.full(6, 10.0)
    x = jnp.array([-3.0, 12.0, 25.0, 10.0, jnp.nan, -0.0])
    np.testing.assert_allclose(oma.wrap(x, lo, up), [7.0, 2.0, 5.0, 10.0, 5.0, 0.0])


def test_oma_logistic_initialisation():
    key = jax.random.key(2)
    p = _problem(0, 1.0, 3.0)
    c = np.asarray(jax.random.uniform(key, (D,), p.lower.dtype))
    for reference, gain in ((False, 4.0), (True, 1.0)):
        pop = (np.asarray(oma.logistic_population(key, p, 40, reference)) - 1.0) / 2.0
        want, ck = [], c.copy()
        for _ in range(40):
            want.append(ck)
            ck = gain * ck * (1 - ck)
        np.testing.assert_allclose(pop, np.array(want), rtol=1e-9, atol=1e-12)
    assert np.all(pop[-1] < 0.03)  # without the 4 the objects crowd at the lower bound


@pytest.mark.parametrize("reference", [False, True])
def test_oma_objective_lens(reference):
    config = oma.Config(reference_defects=reference)
    rng = np.random.default_rng(3)
    x, f = jnp.asarray(rng.normal(size=(7, 4))), jnp.asarray(rng.normal(size=7))
    key = jax.random.key(9)
    r = np.asarray(jax.random.uniform(key, x.shape, x.dtype))
    best = np.asarray(x)[int(np.argmin(f))]
    step = best if reference else best - np.asarray(x)
    np.testing.assert_allclose(oma.objective_lens(key, x, f, config), x + r * 1.4 * step)


def test_oma_eyepiece_direction():
    """Two objects: the worse moves towards the better by r 0.55 of the gap, the
    better away from the worse."""
    x, f = jnp.array([[0.0, 1.0], [2.0, -1.0]]), jnp.array([3.0, 1.0])
    for s in range(50):
        cand = np.asarray(oma.eyepiece(jax.random.key(s), x, f, oma.Config()))
        gap = np.asarray(x[1] - x[0])
        toward = (cand[0] - np.asarray(x[0])) / gap
        away = (cand[1] - np.asarray(x[1])) / gap
        assert np.all((toward >= 0) & (toward <= 0.55)) and np.all((away >= 0) & (away <= 0.55))


# -- MSMA -------------------------------------------------------------------------------

def test_msma_schedule_and_weights():
    a, b, p = msma.schedule(jnp.asarray(0.5))
    np.testing.assert_allclose([a, b, p], [np.arctanh(0.5), 0.5, np.exp(0.5) / 3])
    f = jnp.array([1.0, 2.0, 3.0, 5.0, jnp.inf])
    key = jax.random.key(4)
    r = np.asarray(jax.random.uniform(key, (5, 3), f.dtype))
    ratio = np.array([0.0, 0.25, 0.5, 1.0, 1.0])  # (f_1 - f_k) / (f_1 - f_N); inf is worst
    sign = np.array([1, 1, -1, -1, -1])[:, None]  # ranks k < N / 2 = 2.5 (1-based)
    want = 1 + sign * r * np.log10(ratio + 1)[:, None]
    np.testing.assert_allclose(msma.sma_weights(key, f, 3), want, rtol=1e-6)


def test_msma_moves():
    n, d = 6, 3
    x = jnp.tile(jnp.array([[1.0, -2.0, 0.5]]), (n, 1))
    gb, w = jnp.array([0.3, 0.2, -0.1]), jnp.full((n, d), 1.1)
    a, b = 0.8, 0.4
    # f = f_GB: p = 0, every coordinate is vc x, vc in [-b, b]
    new, slime = msma.slime_move(jax.random.key(0), x, jnp.zeros(n), gb, 0.0, w, a, b, 0.0)
    ratio = np.asarray(new / x)
    assert np.all(np.asarray(slime)) and np.all(np.abs(ratio) <= b) and ratio.std() > 0.05
    # f far from f_GB: p = 1, GB + vb (W GB - x_B), vb in [-a, a] (all x_B = x here)
    new, _ = msma.slime_move(jax.random.key(1), x, jnp.full(n, 1e3), gb, 0.0, w, a, b, 0.0)
    vb = np.asarray((new - gb) / (w * gb - x))
    assert np.all(np.abs(vb) <= a) and vb.std() > 0.1
    # z = 1: DE/rand/1 from identical members is that member
    new, slime = msma.slime_move(jax.random.key(2), x, jnp.zeros(n), gb, 0.0, w, a, b, 1.0)
    np.testing.assert_allclose(new, x)
    assert not np.any(np.asarray(slime))


def test_msma_uniform_points():
    p = _problem(0, -1.0, jnp.arange(1.0, D + 1))
    fixed = np.asarray(msma.uniform_points(jax.random.key(0), p, 50, False))
    diag = np.asarray(msma.uniform_points(jax.random.key(0), p, 50, True))
    frac = (diag - np.asarray(p.lower)) / np.asarray(p.upper - p.lower)
    np.testing.assert_allclose(frac, np.repeat(frac[:, :1], D, axis=1))  # on the diagonal
    frac = (fixed - np.asarray(p.lower)) / np.asarray(p.upper - p.lower)
    assert frac.std(axis=1).min() > 0.05
    assert np.all((fixed >= np.asarray(p.lower)) & (fixed <= np.asarray(p.upper)))


def _local_search(problem, x0, f0, **options):
    config = msma.Config(**options)
    tracker = msma.accounting.new_tracker(len(msma.PHASES), D, jnp.float64)

    @jax.jit
    def go(start):
        return msma.local_search(jax.random.key(0), x0, jnp.asarray(f0, jnp.float64), tracker,
                                 problem, config, start)
    return go


def _local_search_loops(problem, x0, f0, epochs, successes, cap):
    """`local_search.m`'s nested loops, in Python, on the same random numbers."""
    fobj = jax.jit(lambda x: problem(x[None])[0])
    lo, up = np.asarray(problem.lower), np.asarray(problem.upper)
    key = jax.random.key(0)
    x_best, f_best, x_cur, f_cur, alpha = x0, f0, x0, f0, x0
    epoch = count = 0
    while epoch < epochs:
        n = 0
        while n < successes:
            key, k_dx, _, _ = jax.random.split(key, 4)
            dx = alpha * (2 * np.asarray(jax.random.uniform(k_dx, (D,), jnp.float64)) - 1)
            epoch += 1
            moved = False
            for sign in (1, -1):
                p = np.clip(x_cur + sign * dx, lo, up)
                f = float(fobj(jnp.asarray(p)))
                count += 1
                if f < f_best:
                    x_best, f_best, moved = p, f, True
                    break
                if f < f_cur:
                    x_cur, f_cur, moved = p, f, True
                    break
            if moved:
                n += 1
                continue
            if count >= cap:
                break
        if count >= cap:
            break
        alpha = alpha * 0.5
    return x_best, f_best, count


@pytest.mark.parametrize("epochs, successes, cap", [(100, 10, 40000), (30, 3, 40000),
                                                    (100, 10, 300), (20, 5, 41)])
def test_msma_local_search_is_the_codes(epochs, successes, cap):
    """The state machine of `msma.local_search` against the code's nested loops; a
    sphere whose optimum is near the start, so successes, rounds and caps all occur."""
    x0 = np.full(D, 0.6)
    f0 = float(SPHERE(jnp.asarray(x0)[None])[0])
    want_x, want_f, want_n = _local_search_loops(SPHERE, x0, f0, epochs, successes, cap)
    xb, fb, count, tr = _local_search(SPHERE, jnp.asarray(x0), f0, local_epochs=epochs,
                                      local_successes=successes, local_max_evals=cap)(True)
    assert int(count) == want_n == int(tr.counts[msma.LOCAL_SEARCH]) == int(tr.total)
    np.testing.assert_allclose(xb, want_x, rtol=1e-12)
    assert float(fb) == pytest.approx(want_f, rel=1e-12)


def test_msma_local_search_without_success():
    """A constant function: 2 evaluations a trial until the cap; nothing when not due."""
    flat = Problem(objective=lambda prm, x: jnp.asarray(1.0), params=(), lower=-jnp.ones(D),
                   upper=jnp.ones(D), dim=D)
    x0 = jnp.full(D, 0.5)
    for cap, want in ((50, 50), (51, 52)):
        xb, fb, count, tr = _local_search(flat, x0, 1.0, local_max_evals=cap)(True)
        assert int(count) == want == int(tr.counts[msma.LOCAL_SEARCH]) == int(tr.total)
        np.testing.assert_array_equal(xb, x0)
    xb, fb, count, tr = _local_search(flat, x0, 1.0)(False)
    assert int(count) == 0 and int(tr.total) == 0


def test_configs_reject_bad_input():
    with pytest.raises(ValueError, match="boundary"):
        oma.Config(boundary="bounce")
    with pytest.raises(ValueError, match="z"):
        msma.Config(z=1.5)
    with pytest.raises(ValueError, match="local_period"):
        msma.Config(local_period=0)
    with pytest.raises(ValueError, match="eliminated"):
        gwca.Config(eliminated=1.0)
    with pytest.raises(ValueError, match="c1"):
        ipo.Config(c1=0.0)

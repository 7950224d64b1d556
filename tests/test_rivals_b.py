"""QANA, SMO, IAO and BDMSAO (edmo_jax.baselines.{qana,smo,iao,bdmsao}): their
closed-form parts by value, bounds, budgets and accounting, determinism, and
convergence on shifted sphere and Rastrigin at D = 10.

Every run of one algorithm shares one compiled program: the test problems are
one objective whose shift, Rastrigin weight and box are data (`params`), and each
algorithm runs under one evaluation budget, vmapped over three keys. The tests of
"every algorithm" are parametrised with scope="module", so pytest runs them grouped
by algorithm (also under xdist, which hands out consecutive tests): one compile each.
"""

import importlib
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fast_compile
from edmo_jax import algorithms
from edmo_jax.baselines import bdmsao, iao, qana, smo
from problems.core import Problem

D = 10
POP = 30
BUDGET = POP + 300 * 3 * POP + 7  # 300 IAO iterations and 7 evaluations more
KEYS = jax.random.split(jax.random.key(2024), 3)


def _objective(prm, x):
    """Shifted sphere plus w times the shifted Rastrigin terms; NaN outside [lo, hi],
    so an evaluated point outside the box shows up as a non-finite value."""
    z = x - prm["shift"]
    f = jnp.sum(z * z) + prm["w"] * jnp.sum(10.0 - 10.0 * jnp.cos(2 * jnp.pi * z))
    inside = jnp.all((x >= prm["lo"]) & (x <= prm["hi"]))
    return jnp.where(inside, f, jnp.nan)


def _problem(w, lo, hi, shift):
    lo, hi = (jnp.broadcast_to(jnp.asarray(v, jnp.float64), (D,)) for v in (lo, hi))
    return Problem(objective=_objective, lower=lo, upper=hi, name="rivals_b", dim=D,
                   params=dict(shift=jnp.asarray(shift, jnp.float64),
                               w=jnp.asarray(w, jnp.float64), lo=lo, hi=hi))


SHIFT = np.linspace(-6.0, 6.0, D)
SPHERE = _problem(0.0, -10.0, 10.0, SHIFT)
RASTRIGIN = _problem(1.0, -10.0, 10.0, SHIFT)
# A tiny box, asymmetric and of widths 1e-3..1, with the optimum outside it beyond
# alternate faces: the search presses against the bounds.
BOX_LO = np.linspace(-3.0, 2.0, D)
BOX_HI = BOX_LO + np.geomspace(1e-3, 1.0, D)
BOX = _problem(0.0, BOX_LO, BOX_HI, np.where(np.arange(D) % 2, BOX_HI + 1.0, BOX_LO - 1.0))

MODULES = {"qana": qana, "smo": smo, "iao": iao, "bdmsao": bdmsao}
# Best error after BUDGET evaluations, every one of the 3 runs: a margin over what
# was measured (docs/rivals.md (part 2) gives the numbers and the command); random search
# with this budget reaches about 25-57 (sphere) and 120-160 (Rastrigin).
THRESHOLDS = {  # (sphere, Rastrigin)
    "qana": (1e-8, 25.0),
    "smo": (20.0, 90.0),
    "iao": (15.0, 110.0),
    "bdmsao": (1e-3, 45.0),
}
_CACHE = {}


def _runs(name, problem, **options):
    """Three vmapped runs under BUDGET; one compiled program per algorithm and options."""
    m = MODULES[name]
    key = (name, tuple(sorted(options.items())))
    if key not in _CACHE:
        config = m.Config(pop_size=POP, max_evals=BUDGET, **options)
        _CACHE[key] = (config, fast_compile.jit(jax.vmap(m.run, in_axes=(0, None, None))))
    config, fn = _CACHE[key]
    return config, fn(KEYS, problem, config)


# -- every algorithm --------------------------------------------------------------

@pytest.mark.parametrize("name", list(MODULES), scope="module")  # grouped by name
def test_converges_on_shifted_sphere_and_rastrigin(name):
    for problem, limit in zip((SPHERE, RASTRIGIN), THRESHOLDS[name]):
        _, res = _runs(name, problem)
        best = np.asarray(res.best_fitness)
        assert np.all(best < limit), (name, problem.params["w"], best)
        np.testing.assert_allclose(jax.vmap(problem)(res.best_position), best)
        assert int(np.sum(res.n_nonfinite)) == 0


@pytest.mark.parametrize("name", list(MODULES), scope="module")  # grouped by name
def test_every_evaluated_point_in_a_tiny_asymmetric_box(name):
    _, res = _runs(name, BOX)
    assert int(np.sum(res.n_nonfinite)) == 0  # the objective is NaN outside the box
    pop = np.asarray(res.population)
    assert np.all((pop >= BOX_LO) & (pop <= BOX_HI))
    assert np.all(np.isfinite(np.asarray(res.best_fitness)))


@pytest.mark.parametrize("name", list(MODULES), scope="module")  # grouped by name
def test_budget_exact_and_counted_by_phase(name):
    m = MODULES[name]
    config, res = _runs(name, SPHERE)
    evals = np.asarray(res.evals)
    assert np.all(np.asarray(res.n_evals) == BUDGET)
    assert np.all(np.asarray(res.evals_by_phase).sum(axis=1) == BUDGET)
    assert evals.shape[1] == m.n_iterations(SPHERE, config)
    n0 = config.n_foragers if name == "bdmsao" else POP
    by_phase = np.asarray(res.evals_by_phase)
    assert np.all(by_phase[:, 0] == n0)
    steps = np.diff(np.concatenate([np.full((3, 1), n0), evals], axis=1), axis=1)
    per = {"qana": POP, "smo": POP, "iao": 3 * POP, "bdmsao": 3 * n0}[name]
    if name == "bdmsao":  # 3n, plus at most bs babysitter exchanges, until the budget
        full = evals < BUDGET
        extra = steps[full] - per
        assert np.all((extra >= 0) & (extra <= config.babysitters))
        done = np.array([int(e[f].sum()) for e, f in zip(steps - per, full)])
        sitter = by_phase[:, bdmsao.PHASES.index("babysitter")]
        assert np.all((sitter >= done) & (sitter <= done + config.babysitters))
    else:  # exactly `per` an iteration, the 7 left over in the last
        assert np.all(steps[:, :-1] == per) and np.all(steps[:, -1] == 7)
    if name == "iao":  # the 7 go to the first phase, information collection
        np.testing.assert_array_equal(by_phase[:, 1:4], [[300 * POP + 7, 300 * POP, 300 * POP]] * 3)
        assert np.all(by_phase[:, 4] == 0)
    if name == "smo":  # Eq. 1, rounded as MATLAB, computed here independently
        horizon = m.n_iterations(SPHERE, config)
        sizes = [min(max(math.floor(POP * math.log(t + D) / (2 * math.log(horizon)) + 0.5),
                         2), POP - config.flocks) for t in range(1, horizon + 1)]
        expected = sum(sizes[:-1]) + min(sizes[-1], 7)
        assert np.all(by_phase[:, smo.PHASES.index("separating")] == expected)


@pytest.mark.parametrize("name", list(MODULES), scope="module")  # grouped by name
def test_deterministic_and_keys_matter(name):
    _, a = _runs(name, RASTRIGIN)
    _, b = _runs(name, RASTRIGIN)
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(x, y)
    pop = np.asarray(a.population)
    assert not np.array_equal(pop[0], pop[1]) and not np.array_equal(pop[1], pop[2])


def test_registered_and_bad_configs_rejected():
    for name, module in (("QANA", qana), ("SMO", smo), ("IAO", iao), ("BDMSAO", bdmsao)):
        algo = algorithms.get(name)
        assert algo.mod is module and algo.phases == module.PHASES
        assert isinstance(algo.config(pop_size=40, max_iters=3), module.Config)
    bad = [lambda: qana.Config(pop_size=55), lambda: qana.Config(pop_size=10),
           lambda: qana.Config(policy_share=1.5), lambda: smo.Config(pop_size=11),
           lambda: smo.Config(separation="gauss"), lambda: smo.Config(dive_mu=0.0),
           lambda: iao.Config(pop_size=1), lambda: bdmsao.Config(cooling=1.5),
           lambda: bdmsao.Config(pop_size=4, babysitters=3), lambda: qana.Config(boundary="x")]
    for make in bad:
        with pytest.raises(ValueError):
            make()


# -- QANA ------------------------------------------------------------------------

def test_qana_qubit_crossover_rate():
    u = jnp.linspace(0.0, 1.0, 11)[:, None]
    theta = jnp.linspace(0.0, jnp.pi / 2, 7)[None, :]
    amp = np.stack([np.asarray(u * jnp.cos(theta / 2)) + 0j,
                    np.exp(1j * np.asarray(theta) / 2) * np.sin(np.asarray(theta) / 2)
                    * np.ones_like(np.asarray(u))])
    np.testing.assert_allclose(qana.qubit_crossover_rate(u, theta),
                               np.sum(np.abs(amp) ** 2, axis=0), rtol=1e-12)
    np.testing.assert_allclose(qana.qubit_crossover_rate(u, 0.0 * theta), u ** 2 + 0 * theta)
    np.testing.assert_allclose(qana.qubit_crossover_rate(0.0, jnp.pi / 2), 0.5)
    np.testing.assert_allclose(qana.qubit_crossover_rate(0.3, jnp.pi), 1.0)


def test_qana_crossover_keeps_parent_where_rand_le_cr():
    x, v = jnp.zeros((2, 4)), jnp.ones((2, 4))
    theta = jnp.zeros((2,))  # CR = u_amp^2
    u = jnp.stack([jnp.full((2, 4), 0.5), jnp.array([[0.2, 0.3, 0.24, 0.26]] * 2)])
    out = qana.qubit_crossover(x, v, theta, u, jnp.array([0, 3]))
    # CR = 0.25: keep x where rand <= 0.25, except at j_rand
    np.testing.assert_array_equal(out, [[1, 1, 0, 1], [0, 1, 0, 1]])


def test_qana_orientation_and_echelon():
    np.testing.assert_allclose(qana.oscillator_phase(0.0), 6 / 16)
    k2, w2 = qana.K_OSC ** 2, qana.W ** 2
    np.testing.assert_allclose(qana.oscillator_phase(jnp.pi / 2),
                               (6 * k2 + 4 * w2) / (16 * (k2 + w2)))
    u = jax.random.uniform(jax.random.key(0), (20000, 4), jnp.float64)
    for memory in (jnp.full((5,), 0.5), jnp.array([0.05, 0.95, 1.0, 0.3, 0.7])):
        s = qana.orientation(u, memory)
        assert np.all((s > 0) & (s <= 1))
    # The reference's one y: Phi - mean(Phi) = 0, so with M_S = 0.5, S = U exactly.
    s = qana.orientation(u, jnp.full((5,), 0.5), matlab_defects=True)
    np.testing.assert_allclose(s, np.clip(u[:, 3], np.finfo(float).tiny, 1.0), atol=1e-15)
    # mu = 0.9: S uniform on [0.4, 1] (rejection of mu + U - 0.5 into (0, 1])
    s = np.asarray(qana.orientation(u, jnp.full((5,), 0.9), matlab_defects=True))
    assert s.min() >= 0.4 and abs(s.mean() - 0.7) < 5e-3
    front, left, right = qana.echelon_front(6)
    assert (front, left, right) == ([0, 0, 0, 1, 2, 3], [1, 3, 5], [2, 4])


def test_qana_long_term_memory():
    k = 3
    ltm_x = jnp.zeros((3, k, 2)).at[0].set([[0.0, 0.0], [5.0, 0.0], [1.0, 0.0]])
    ltm_f = jnp.array([[9.0, 8.0, 7.0], [4.0, jnp.inf, jnp.inf], [1.0, jnp.inf, jnp.inf]])
    size = jnp.array([3, 1, 1])
    x = jnp.array([[0.5, 0.0], [2.0, 2.0], [3.0, 3.0]])
    f = jnp.array([6.0, 3.0, 2.0])  # better, better, worse than the last stored
    nx, nf, ns = qana.update_long_term_memory(ltm_x, ltm_f, size, x, f)
    np.testing.assert_array_equal(ns, [3, 2, 1])
    np.testing.assert_array_equal(nx[0], [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]])  # farthest
    np.testing.assert_array_equal(nf[0], [9.0, 6.0, 7.0])
    np.testing.assert_array_equal(nx[1, 1], [2.0, 2.0])
    np.testing.assert_array_equal(nx[2], ltm_x[2])


def test_qana_success_policy_and_memories():
    flocks = jnp.arange(20).reshape(10, 2)
    policy = jnp.array([0, 1] * 5)
    u = jax.random.uniform(jax.random.key(1), (10,))
    success = jnp.repeat(policy == 0, 2)  # strategy I's flocks all improve
    new = qana.success_policy(u, policy, flocks, success, 0.7)
    assert int(jnp.sum(new == qana.STRATEGY_I)) == 7
    new = qana.success_policy(u, policy, flocks, ~success, 0.7)
    assert int(jnp.sum(new == qana.STRATEGY_I)) == 3
    new = qana.success_policy(u, policy, flocks, jnp.zeros(20, bool), 0.7)
    assert int(jnp.sum(new == qana.STRATEGY_I)) == 5
    # short-term memory: 2 improved of 6 with 4 rows: both, then 2 random old rows
    stm = jnp.arange(8.0).reshape(4, 2) + 100
    parents = jnp.arange(12.0).reshape(6, 2)
    improved = jnp.array([False, True, False, False, True, False])
    un, uo = jnp.linspace(0.1, 0.9, 6), jnp.array([0.4, 0.1, 0.3, 0.2])
    out = np.asarray(qana.update_short_term_memory(un, uo, stm, parents, improved))
    assert {tuple(r) for r in out[:2]} == {(2.0, 3.0), (8.0, 9.0)}
    assert {tuple(r) for r in out[2:]} == {tuple(np.asarray(stm)[1]), tuple(np.asarray(stm)[3])}
    many = jnp.array([True, False, True, True, True, True])  # 5 improved > 4 rows
    rows = lambda a: {tuple(r) for r in np.asarray(a)}  # noqa: E731
    out = qana.update_short_term_memory(un, uo, stm, parents, many)
    assert rows(out) == rows(parents[jnp.array([0, 2, 3, 4])])  # 4 of the improved
    ref = qana.update_short_term_memory(un, uo, stm, parents, many, True)
    assert rows(ref) == rows(parents[:4])  # Pop(randperm(5, 4)): agent 1 did not improve
    # orientation memory: improvement-weighted Lehmer mean of the successful S
    mem, pos = qana.update_orientation(jnp.full((3,), 0.5), jnp.asarray(2),
                                       jnp.array([0.2, 0.6, 0.9]), jnp.array([5.0, 9.0, 1.0]),
                                       jnp.array([4.0, 6.0, 2.0]), jnp.array([True, True, False]))
    np.testing.assert_allclose(mem, [0.5, 0.5, (0.04 + 3 * 0.36) / (0.2 + 3 * 0.6)])
    assert int(pos) == 0


def test_qana_initial_flocks_in_box():
    x = qana.initial_population(jax.random.key(3), BOX, qana.Config(pop_size=POP))
    # (the reference's min/max over the box coordinates leaves a box like this one)
    assert np.all((np.asarray(x) >= BOX_LO) & (np.asarray(x) <= BOX_HI))


# -- SMO -------------------------------------------------------------------------

def test_smo_oscillator_is_psi_1():
    a = smo.QHO_ALPHA
    np.testing.assert_allclose(a, (9.1093826e-31 * 2 * np.pi * 1e6 / 1.05457168e-34) ** 0.25)
    u = np.linspace(0.0, 0.02, 201)
    xi = a * u
    psi = np.sqrt(a / (2 * np.sqrt(np.pi))) * (2 * xi) * np.exp(-xi ** 2 / 2)  # H_1 = 2 xi
    np.testing.assert_allclose(smo.oscillator(jnp.asarray(u)), np.clip(psi, 0, 1), atol=1e-12)
    # At alpha ~ 482, F_sep is nearly 0 but for U below ~1 %: the operator the paper
    # describes hardly moves the separated starlings (docs/rivals.md (part 2)).
    big = np.asarray(smo.oscillator(jax.random.uniform(jax.random.key(0), (100000,))))
    assert 0.005 < np.mean(big > 1e-3) < 0.02


def test_smo_separation_rate_rotation_and_flocks():
    np.testing.assert_allclose(smo.separation_rate(1, 500, 10), np.log(11) / (2 * np.log(500)))
    r = jnp.array([0.3, 0.8, 0.6, 0.1])
    c = np.array([[np.cos(0.3) * np.angle(np.exp(1j * 0.8 / 2)),
                   np.sin(0.5) * np.angle(np.exp(1j * 1.8 / 2))],
                  [-np.sin(0.5) * np.angle(np.exp(-1j * 1.8 / 2)),
                   np.cos(-0.5 * 0.6) * np.angle(np.exp(-1j * (-0.5 * 0.1) / 2))]])
    np.testing.assert_allclose(smo.rotation_gains(r), c.sum(axis=1), rtol=1e-12)
    for m in (10, 11, 19, 25, 37, 40):  # the reference's Result{k}, transcribed
        k = 10
        fps = (m - m % k) // k
        ref = np.empty(m, int)
        ref[:k] = np.arange(k)
        sub = np.arange(k, m)
        for j in range(k):
            lo = j * (fps - 1)
            ref[sub[lo:] if j == k - 1 else sub[lo:(j + 1) * (fps - 1)]] = j
        np.testing.assert_array_equal(smo.flock_of_rank(jnp.arange(m), m, k), ref, str(m))
    q = smo.flock_quality(jnp.array([1.0, 3.0, 2.0, 2.0]), jnp.array([0, 1, 1, 0]), 2)
    np.testing.assert_allclose(q, [4.0 / 1.5, 4.0 / 2.5])


def test_smo_inverse_gaussian_and_group_permutation():
    rng = np.random.default_rng(0)
    for mu, lam in ((0.5, 20.0), (1.0, 20.0)):
        ours = np.asarray(smo.truncated_inverse_gaussian(jax.random.key(5), (200000,), mu, lam,
                                                         jnp.float64))
        ref = rng.wald(mu, lam, 600000)
        ref = ref[ref <= 1][:200000]
        assert ours.max() <= 1.0
        np.testing.assert_allclose([ours.mean(), ours.std()], [ref.mean(), ref.std()],
                                   rtol=1e-2)
    group = jnp.array([0, 1, 0, 2, 1, 0, 2, 2, 0])
    u = jax.random.uniform(jax.random.key(2), (2, 9))
    partner = np.asarray(smo.group_permutation(u, group))
    assert sorted(partner.tolist()) == list(range(9))
    np.testing.assert_array_equal(np.asarray(group)[partner], group)
    np.testing.assert_array_equal(smo.position_in_group(group), [0, 0, 1, 0, 1, 2, 1, 2, 3])


def _exact_objective(prm, x):
    """sum_d floor(1024 |x_d - s_d|): integers, summed exactly in any order, so a
    point's value does not depend on where it sits in a batch."""
    return jnp.sum(jnp.floor(1024.0 * jnp.abs(x - prm)))


def test_smo_vmap_equals_loop():
    """SMO makes exact copies of its best, and the batched and single programs may
    round f at equal points apart by an ulp (tests/test_baselines.py skips SMO
    there); on an exactly evaluated objective a vmapped run equals the loop."""
    lo, hi = -10.0 * jnp.ones(D), 10.0 * jnp.ones(D)
    problem = Problem(objective=_exact_objective, params=jnp.asarray(SHIFT), lower=lo,
                      upper=hi, name="exact", dim=D)
    config = smo.Config(pop_size=POP, max_iters=100)
    batch = jax.jit(jax.vmap(smo.run, in_axes=(0, None, None)))(KEYS, problem, config)
    one = jax.jit(smo.run)
    for i in (0, 2):
        res = one(KEYS[i], problem, config)
        for a, b in zip(jax.tree_util.tree_leaves(res),
                        jax.tree_util.tree_leaves(jax.tree_util.tree_map(lambda v: v[i], batch))):
            np.testing.assert_array_equal(a, b)


# -- IAO -------------------------------------------------------------------------

def test_iao_closed_forms():
    np.testing.assert_allclose(iao.chaotic_xi(0.5, 0.5, 0.5), 2 * ((3.468 * 0.5 * 0.75) % 1))
    np.testing.assert_allclose(iao.chaotic_xi(0.9, 0.3, 7e3), 2 * ((3.468 * 0.9 * (1 - 2100)) % 1))
    phi, gamma, lam = iao.schedule(1.0, 0.4)
    np.testing.assert_allclose([phi, gamma, lam],
                               [0.0, np.sin(np.pi / 4), 2 ** (np.sqrt(np.sin(np.pi / 4)) - 2)])
    phi, gamma, lam = iao.schedule(0.25, 0.0)
    np.testing.assert_allclose(phi, 2 * 0.75)
    np.testing.assert_allclose(gamma, np.sin((np.pi / 4) ** 0.25) + 1.5 + np.log(0.25) / 8)
    np.testing.assert_allclose(iao.filter_step(1.0, 0.5), np.cos(np.pi / 2) / 0.5, atol=1e-15)
    x = jnp.array([[1.0, 2.0], [3.0, -1.0]])
    g = jnp.array([0.5, 1.5])
    u = jnp.array([[0.2, 0.5, 0.4, 0.9]] * 2)
    lam = jnp.array([0.3, 0.3])
    out = iao.organise(x, g, jnp.array([0.7, 0.1]), lam, u)
    head = np.asarray(g) * np.cos(np.pi / 2 * 0.3 ** (1 / 6))
    np.testing.assert_allclose(out[0], head - 0.2 * (1.0 - np.asarray(x[0])))
    np.testing.assert_allclose(out[1], head - 0.8 * (0.5 * 0.4 * np.asarray(g)
                                                     - (2 * 0.9 - 1) * np.asarray(x[1])))


# -- BDMSAO ------------------------------------------------------------------------

def test_bdmsao_metropolis_and_cooling():
    config = bdmsao.Config()
    np.testing.assert_allclose(bdmsao.temperature(jnp.asarray(10), config), 0.1 * 0.99 ** 10)
    f_old = jnp.array([1.0, 1.0, 1.0, 1.0, jnp.inf])
    f_new = jnp.array([0.5, 1.1, 1.1, jnp.inf, 3.0])
    # sm = 0.1 / 1.1 for the worse ones: exp(-sm / T) at T = 0.1 is exp(-10/11) ~ 0.403
    u = jnp.array([0.99, 0.40, 0.41, 0.0, 0.99])
    accept, worse = bdmsao.metropolis(u, f_old, f_new, 0.1)
    np.testing.assert_array_equal(accept, [True, True, False, False, True])
    np.testing.assert_array_equal(worse, [False, True, False, False, False])


# -- the reference behaviours ---------------------------------------------------------

@pytest.mark.parametrize("name", ["qana", "smo", "iao"])
def test_reference_options_run_and_count(name):
    m = MODULES[name]
    config = m.Config(pop_size=POP, max_iters=100, matlab_defects=True)
    res = fast_compile.jit(m.run)(KEYS[0], SPHERE, config)
    assert int(res.n_nonfinite) == 0
    assert float(res.best_fitness) < 0.1 * float(res.initial_best)
    expected = {"qana": POP * 101, "smo": POP * 101, "iao": 4 * POP * 100}[name]
    assert int(res.n_evals) == expected == m.evals_per_run(config, D)
    if name == "smo":
        assert config.dive_mu == 1.0 and config.separation == "uniform"
    if name == "iao":  # the re-evaluations: every agent, every iteration but the first
        assert int(res.evals_by_phase[iao.PHASES.index("reevaluation")]) == 99 * POP


def test_module_names_importable():
    for name in MODULES:
        assert importlib.import_module(f"edmo_jax.baselines.{name}") is MODULES[name]

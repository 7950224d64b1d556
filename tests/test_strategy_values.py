"""Every strategy function and the boundary repair by value (paper Eq. 3-20).

The expected values are computed here with numpy from the paper's equations; where
a function draws random numbers, the draws are reproduced with `jax.random` from the
same key and the same splits the function's docstring describes. The phases of
`edmo.step` that draw their own trigger (DQTOS) or depend on counters (the
babysitter exchange) are checked on populations built here.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import problems
from edmo_jax import edmo
from edmo_jax.core import accounting, bounds
from edmo_jax.strategies import bdfss, dmo, dqtos, olobl

KEY = jax.random.key(11)


def _uniform(key, shape, lo=0.0, hi=1.0):
    return np.asarray(jax.random.uniform(key, shape, jnp.float64, lo, hi))


def _rows(n=5, d=3, seed=0):
    return np.array(jax.random.uniform(jax.random.key(seed), (n, d), jnp.float64, -4.0, 4.0))


# -- DMO, Eq. 3, 7, 8 -------------------------------------------------------------

def test_food_source_eq3():
    x_i, x_k = _rows(seed=1), _rows(seed=2)
    phi = 1.5 / 2.0 * _uniform(KEY, x_i.shape, -1.0, 1.0)  # peep = 1.5
    np.testing.assert_allclose(dmo.food_source(KEY, x_i, x_k, 1.5), x_i + phi * (x_i - x_k),
                               rtol=1e-13)


@pytest.mark.parametrize("t", [0.0, 0.25, 0.5, 0.9, 1.0])
def test_mobility_eq7(t):
    assert float(dmo.mobility(jnp.asarray(t))) == pytest.approx((1.0 - t) ** (2.0 * t), abs=1e-15)


@pytest.mark.parametrize("retreat", [False, True])
def test_scout_move_eq8(retreat):
    x, m, cf = _rows(), np.array([0.5, -1.0, 2.0]), 0.7
    k_phi, k_r = jax.random.split(KEY)
    phi = _uniform(k_phi, x.shape, -1.0, 1.0)
    r = _uniform(k_r, (x.shape[0], 1))  # one rand per individual
    step = cf * phi * r * (x - m)
    expected = x - step if retreat else x + step
    np.testing.assert_allclose(dmo.scout_move(KEY, x, m, cf, jnp.asarray(retreat)), expected,
                               rtol=1e-13)


def test_sleeping_mound_eq4_with_negative_fitness():
    f_new, f_old = jnp.array([-3.0, 1.0, -1.0]), jnp.array([-1.0, -0.5, 2.0])
    # (f_new - f_old) / max(|f_new|, |f_old|)
    np.testing.assert_allclose(dmo.sleeping_mound(f_new, f_old), [-2 / 3, 1.5, -3 / 2])
    # the reference code's max(f_new, f_old), without absolute values
    np.testing.assert_allclose(dmo.sleeping_mound(f_new, f_old, use_abs=False),
                               [-2 / -1, 1.5, -3 / 2])


def test_direction_vector_eq6_with_signed_mounds():
    x = np.array([[1.0, 2.0], [3.0, -1.0], [0.0, 4.0]])
    sm = np.array([0.5, -1.0, 0.25])
    expected = (sm[:, None] * x).sum(axis=0) / np.abs(sm).sum()
    np.testing.assert_allclose(dmo.direction_vector(jnp.asarray(x), jnp.asarray(sm)), expected)


def test_alpha_roulette_eq2_reference_weights():
    f = np.array([2.0, 4.0, 6.0])
    w = np.exp(-f / f.mean())  # DMOA.m's F_i = exp(-f_i / mean f)
    p = np.asarray(jax.nn.softmax(dmo.alpha_logits(jnp.asarray(f))))
    np.testing.assert_allclose(p, w / w.sum(), rtol=1e-13)


# -- OLOBL, Eq. 10-11 ---------------------------------------------------------------

@pytest.mark.parametrize("k", [3.0, 1.7 ** 10])
def test_lens_opposite_eq10_at_k_not_one(k):
    lo, up = np.array([-100.0, 0.0, 2.0]), np.array([100.0, 10.0, 3.0])
    x = np.array([30.0, 2.0, 2.9])
    mid = (lo + up) / 2
    opp = np.asarray(olobl.lens_opposite(jnp.asarray(x), lo, up, k))
    np.testing.assert_allclose(opp, mid + mid / k - x / k, rtol=1e-13)
    # the lens geometry (Eq. 9): x' lies on the other side of the centre, k times nearer
    np.testing.assert_allclose((x - mid) / (mid - opp), k, rtol=1e-12)


@pytest.mark.parametrize("t", [0.0, 0.3, 0.5, 1.0])
def test_lens_factor_eq11(t):
    assert float(olobl.lens_factor(jnp.asarray(t))) == pytest.approx((1 + t * t) ** 10, rel=1e-13)


def test_olobl_phase_finds_the_lens_opposite_of_the_leader():
    """Section 4.1 on a sphere centred at the leader's lens opposite (t/T = 0.5, so
    k = 1.25^10): the factor analysis predicts level 1 in every dimension, the leader
    moves there, and the phase costs M evaluations."""
    lo, up = -np.ones(3), np.ones(3)
    leader = np.array([0.5, -0.25, 0.75])
    k = 1.25**10
    target = -leader / k  # Eq. 10 with mid = 0
    p = problems.from_function(lambda x: jnp.sum((x - jnp.asarray(target)) ** 2), lo, up)
    x = jnp.array([[0.9, -0.9, 0.9], leader, [1.0, -1.0, 1.0]])
    f = p(x)
    cfg = edmo.Config(pop_size=6, max_iters=10)
    tracker = accounting.new_tracker(len(edmo.PHASES), 3, x.dtype)
    x_new, f_new, improved, tracker = jax.jit(edmo._olobl_leader)(x, f, jnp.asarray(0.5), p, cfg,
                                                           tracker)
    assert bool(improved)
    np.testing.assert_allclose(x_new[1], target, rtol=1e-12)
    assert float(f_new[1]) < 1e-20
    np.testing.assert_array_equal(np.asarray(x_new)[[0, 2]], np.asarray(x)[[0, 2]])
    assert int(tracker.counts[edmo.OLOBL]) == olobl.n_rows(3)


# -- DQTOS, Eq. 14-16 ---------------------------------------------------------------

# Potentials 0, .3, .4, .45, .5: mean .33 and min 0 differ, three lie above the mean.
F_DQTOS = np.array([0.0, 6.0, 8.0, 9.0, 10.0])
V0, GAMMA = 0.5, 0.5


def _probability_by_hand(f, v0, gamma, energy="potential"):
    v = np.abs(f - f.min()) / (f.max() - f.min()) * v0  # Eq. 14
    # the energy: the mean potential, or E_k = mean f as printed
    e = v.mean() if energy == "potential" else f.mean()
    return np.where(v <= e, 1.0, np.exp(-2.0 * np.sqrt(np.maximum(v - e, 0.0)) / gamma))


def test_potential_eq14_and_probability_eq15_with_mean_energy():
    v = dqtos.potential(jnp.asarray(F_DQTOS), V0)
    np.testing.assert_allclose(v, [0.0, 0.3, 0.4, 0.45, 0.5], rtol=1e-13)
    p = np.asarray(dqtos.tunnelling_probability(v, GAMMA))
    e = 0.33
    np.testing.assert_allclose(
        p, [1.0, 1.0, np.exp(-4 * np.sqrt(0.4 - e)), np.exp(-4 * np.sqrt(0.45 - e)),
            np.exp(-4 * np.sqrt(0.5 - e))], rtol=1e-12)
    np.testing.assert_allclose(p, _probability_by_hand(F_DQTOS, V0, GAMMA), rtol=1e-12)
    # the energy min(V) = 0 would put every member but the best below 1
    assert p[1] == 1.0


@pytest.mark.parametrize("t", [0.0, 0.3, 0.8])
def test_jump_eq16(t):
    x = _rows()
    lo, up = np.array([-5.0, 0.0, -1.0]), np.array([5.0, 2.0, 3.0])
    beta = np.asarray(jax.random.normal(KEY, x.shape, jnp.float64))
    temperature = 1.0 / (1.0 + np.exp(t / 0.1))  # tau = 0.1 T_max
    delta = (up - lo) / 2.0 * (1.0 - t) ** 2
    np.testing.assert_allclose(dqtos.jump(KEY, x, jnp.asarray(t), lo, up, 0.1),
                               x + beta * temperature * delta, rtol=1e-13)


def _tunnel_setup(n=5, energy="potential"):
    p = problems.from_function(lambda x: jnp.sum(x**2), -jnp.ones(2), jnp.ones(2))
    x = jnp.asarray(np.linspace(-0.9, 0.9, 2 * n).reshape(n, 2))
    cfg = edmo.Config(pop_size=n + 3, max_iters=10, v0=V0, gamma=GAMMA, tunnel_energy=energy)
    return p, x, cfg


@pytest.mark.parametrize("energy", ["potential", "fitness"])
def test_tunnelled_fraction_over_many_keys_is_mean_probability(energy):
    """Eq. 15 as `_tunnel` uses it: member i jumps (and is charged) with probability
    P_t,i; over many keys the tunnelled count per member matches P_t. With the
    printed E_k = mean f (6.6 here, above every V) every member jumps."""
    p, x, cfg = _tunnel_setup(energy=energy)
    f = jnp.asarray(F_DQTOS)
    tracker = accounting.new_tracker(len(edmo.PHASES), 2, x.dtype)

    def once(key):  # evaluations charged to DQTOS: one per jump
        return edmo._tunnel(key, x, f, jnp.asarray(0.2), p, cfg, tracker)[-1].counts[edmo.DQTOS]

    keys = jax.random.split(jax.random.key(5), 4000)
    tunnelled = np.asarray(jax.jit(jax.vmap(once))(keys))
    prob = _probability_by_hand(F_DQTOS, V0, GAMMA, energy)
    expected, sd = prob.sum(), np.sqrt(np.sum(prob * (1 - prob)) / len(keys))
    assert abs(float(np.mean(tunnelled)) - expected) <= 5 * sd, (np.mean(tunnelled), expected)
    if energy == "potential":
        assert expected < len(prob) - 1  # far from "every member jumps"
    else:
        assert np.all(tunnelled == len(prob))


def test_tunnel_keeps_a_jump_only_if_not_worse():
    p, x, cfg = _tunnel_setup()
    f = p(x)
    tracker = accounting.new_tracker(len(edmo.PHASES), 2, x.dtype)
    x_new, f_new, *_ = jax.jit(edmo._tunnel)(jax.random.key(1), x, f, jnp.asarray(0.0), p, cfg,
                                             tracker)
    assert np.all(np.asarray(f_new) <= np.asarray(f))
    np.testing.assert_allclose(p(x_new), f_new)


def test_tunnel_counts_non_finite_jumps_once_and_keeps_none():
    """A NaN objective: every charged jump is a non-finite value, counted once; the
    lanes that do not trigger are neither charged nor counted as non-finite."""
    _, x, cfg = _tunnel_setup()
    nan = problems.from_function(lambda x: jnp.nan * jnp.sum(x), -jnp.ones(2), jnp.ones(2))
    f = jnp.asarray(F_DQTOS)
    tracker = accounting.new_tracker(len(edmo.PHASES), 2, x.dtype)
    x_new, f_new, _, _, tr = jax.jit(edmo._tunnel)(jax.random.key(3), x, f, jnp.asarray(0.2),
                                                   nan, cfg, tracker)
    charged = int(tr.counts[edmo.DQTOS])
    assert 0 < charged < len(F_DQTOS)
    assert int(tr.n_nonfinite) == charged
    np.testing.assert_array_equal(x_new, x)
    np.testing.assert_array_equal(f_new, f)


# -- BDFSS, Eq. 17-20 ---------------------------------------------------------------

def test_sensitivity_eq18_with_i_max():
    light = jnp.array([0.0, 1.0, 2.0])  # I_max = 2
    np.testing.assert_allclose(bdfss.sensitivity(light, 2.0, 0.1, 0.9), [0.1, 0.5, 0.9])
    np.testing.assert_allclose(bdfss.population_light(jnp.array([3.0, 1.0, 2.0]), 2.0),
                               [0.0, 2.0, 1.0])


def test_fd_gradient_eq19_sign_and_scale():
    # f = 2 x0 - x1 around any point: df/dx = (2, -1); I falls as f rises
    delta = jnp.array([0.1, 0.2])
    f_plus = jnp.array([[2 * 0.1, -0.2]]) + 5.0
    f_minus = jnp.array([[-2 * 0.1, 0.2]]) + 5.0
    g = bdfss.fd_gradient(f_plus, f_minus, delta, jnp.asarray(1.0), jnp.asarray(9.0), 1.0)
    np.testing.assert_allclose(g, [[2.0 / (1.0 - 9.0), -1.0 / (1.0 - 9.0)]])


def test_unit_direction():
    g = jnp.array([[2.0, -4.0, 1.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(bdfss.unit_direction(g), [[0.5, -1.0, 0.25], [0.0, 0.0, 0.0]])


@pytest.mark.parametrize("retreat,phi_low", [(False, -1.0), (True, -1.0), (False, 0.0)])
def test_hybrid_update_eq20(retreat, phi_low):
    x = _rows()
    m = np.array([0.5, -1.0, 2.0])
    bright = x[2]
    alpha = np.linspace(0.1, 0.9, x.shape[0])
    grad = _rows(seed=3)
    grad[1] = 0.0  # a member without a gradient
    cf, t, unit = 0.8, 0.3, np.array([0.2, 0.4, 1.0])
    k_phi, k_r = jax.random.split(KEY)
    phi = _uniform(k_phi, x.shape, phi_low, 1.0)
    r = _uniform(k_r, (x.shape[0], 1))
    xi = 0.5 * (1.0 - t)
    norm = np.abs(grad).max(axis=1, keepdims=True)
    direction = np.where(norm > 0, grad / np.where(norm > 0, norm, 1.0), 0.0)
    if retreat:
        expected = x - cf * phi * (r * (x - m) + xi * alpha[:, None] * unit)
    else:
        expected = x + cf * phi * ((bright - x) + xi * direction * unit)
    got = bdfss.hybrid_update(KEY, x, m, bright, alpha, grad, cf, jnp.asarray(t),
                              jnp.asarray(retreat), unit,
                              "symmetric" if phi_low < 0 else "positive",
                              gradient="scaled", sensitivity="scaled")
    np.testing.assert_allclose(got, expected, rtol=1e-13)


# -- the babysitter exchange and its counters (Section 3.3) ---------------------------

def _exchange(counters, f, matlab=False, dim=2):
    lo, up = -jnp.ones(dim), jnp.ones(dim)
    p = problems.from_function(lambda x: jnp.sum(x**2), lo, up)
    n = len(f)
    x = jnp.asarray(np.linspace(-0.5, 0.5, n * dim).reshape(n, dim))
    cfg = edmo.Config(pop_size=n + 3, max_iters=10, matlab_defects=matlab)
    tracker = accounting.new_tracker(len(edmo.PHASES), dim, x.dtype)
    out = jax.jit(edmo._exchange)(jax.random.key(0), x, jnp.asarray(f),
                                  jnp.asarray(counters, jnp.int32), p, cfg, tracker)
    return p, x, out


@pytest.mark.parametrize("counters,restarted", [
    # L = round(0.6 * D * bs) = round(3.6) = 4 at D = 2, bs = 3. The alpha (member 0,
    # the best) is the most stalled and must stay.
    ([10, 4, 6, 3, 7, 0], [1, 2, 4]),  # member 1 is exactly at L: due
    ([10, 5, 6, 4, 7, 0], [1, 2, 4]),  # member 3 at L, but only bs = 3 per iteration
    ([10, 1, 6, 3, 7, 0], [2, 4]),  # member 1 is among the three most stalled, below L
])
def test_exchange_restarts_the_most_stalled_at_the_limit_never_the_alpha(counters, restarted):
    f = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    p, x, (x_new, f_new, c_new, exchanged, tracker) = _exchange(counters, f)
    changed = np.flatnonzero(np.any(np.asarray(x_new) != np.asarray(x), axis=1))
    np.testing.assert_array_equal(changed, restarted)
    assert int(exchanged) == len(restarted)
    assert int(tracker.counts[edmo.BABYSITTER]) == len(restarted)
    np.testing.assert_array_equal(c_new, [0 if i in restarted else c
                                          for i, c in enumerate(counters)])
    np.testing.assert_allclose(f_new[changed], p(x_new[changed]))
    kept = [i for i in range(6) if i not in restarted]
    np.testing.assert_array_equal(np.asarray(f_new)[kept], np.asarray(f)[kept])


def test_exchange_below_the_limit_and_matlab_first_members():
    _, x, (x_new, _, _, exchanged, tracker) = _exchange([0, 3, 3, 3, 2, 0], [0.0] * 6)
    assert int(exchanged) == 0 and int(tracker.counts[edmo.BABYSITTER]) == 0
    np.testing.assert_array_equal(x_new, x)
    # DMOA.m looks at members 1..bs only, the alpha among them
    _, x, (x_new, _, c_new, exchanged, _) = _exchange([9, 0, 9, 9, 9, 9], [0.0] * 6,
                                                      matlab=True)
    assert int(exchanged) == 2
    np.testing.assert_array_equal(c_new, [0, 0, 0, 9, 9, 9])


def test_failure_counters_reset_on_success():
    counters = jnp.array([3, 3, 3], jnp.int32)
    accept = jnp.array([True, False, False])
    fails = jnp.array([2, 2, 0], jnp.int32)
    cfg = edmo.Config(pop_size=6, max_iters=2)
    np.testing.assert_array_equal(edmo._count_failures(counters, accept, fails, cfg), [0, 5, 3])
    matlab = cfg.replace(matlab_defects=True)  # DMOA.m never resets
    np.testing.assert_array_equal(edmo._count_failures(counters, accept, fails, matlab), [3, 5, 3])


# -- boundary repair (edmo_jax.core.bounds) ---------------------------------------------

LO, UP = np.array([0.0, -2.0, 1.0]), np.array([1.0, 2.0, 1.5])


def _reflect_by_hand(v, lo, up):
    """Mirror at the nearer violated face until inside: the definition."""
    while v < lo or v > up:
        v = 2 * lo - v if v < lo else 2 * up - v
    return v


def test_reflect_several_periods_out():
    x = np.array([[3.3, -9.5, 1.2], [-2.6, 13.0, 0.1], [0.25, 2.0, 7.95]])
    expected = [[_reflect_by_hand(v, lo, up) for v, lo, up in zip(row, LO, UP)] for row in x]
    np.testing.assert_allclose(bounds.repair(jnp.asarray(x), LO, UP, "reflect"), expected,
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(expected[0], [0.7, -1.5, 1.2])  # 3.3 -> -1.3 -> 0.7 (not 0.3)


def test_clip_projects_each_coordinate():
    x = jnp.array([[3.3, -9.5, 1.2], [-2.6, 1.0, 0.1]])
    np.testing.assert_array_equal(bounds.repair(x, LO, UP, "clip"),
                                  [[1.0, -2.0, 1.2], [0.0, 1.0, 1.0]])


def test_random_resamples_only_the_coordinates_outside():
    x = jnp.array([[3.3, 0.5, 1.2], [0.5, 1.0, 0.1], [0.2, 0.3, 1.4]])
    key = jax.random.key(4)
    fresh = _uniform(key, x.shape, 0.0, 1.0) * (UP - LO) + LO
    out = np.asarray(bounds.repair(x, LO, UP, "random", key))
    outside = np.array([[1, 0, 0], [0, 0, 1], [0, 0, 0]], bool)
    np.testing.assert_array_equal(out[~outside], np.asarray(x)[~outside])
    np.testing.assert_allclose(out[outside], fresh[outside], rtol=1e-13)
    assert np.all((out >= LO) & (out <= UP))


@pytest.mark.parametrize("method", ["clip", "reflect"])
def test_non_finite_coordinates_go_to_the_centre(method):
    x = jnp.array([[jnp.nan, 0.5, jnp.inf], [-jnp.inf, 3.0, 1.2]])
    out = np.asarray(bounds.repair(x, LO, UP, method))
    centre = (LO + UP) / 2
    np.testing.assert_array_equal(out[[0, 0, 1], [0, 2, 0]], centre[[0, 2, 0]])
    assert np.all(np.isfinite(out))


def test_random_resamples_non_finite_coordinates_as_documented():
    """(A strict xfail until the fifth session: the code put them at the centre.)"""
    x = jnp.array([[jnp.nan, 0.5, 1.2]])
    key = jax.random.key(4)
    out = np.asarray(bounds.repair(x, LO, UP, "random", key))
    fresh = _uniform(key, x.shape, 0.0, 1.0) * (UP - LO) + LO
    assert out[0, 0] == pytest.approx(fresh[0, 0])

"""The separable expansions of problems/cec/axis_forms.py against basic.py's functions
evaluated directly on the perturbed points `z +/- t_k`.

Random points `z` at small and large scales (beyond the ranges the suites reach), random
dense steps `T` with some zero rows (t = 0 must give g(z) itself), several lengths n.
A wrong term in an expansion fails here, not only somewhere inside a CEC function.

The tolerance is 1e-12 relative, plus 1e-13 times `g(|z| + |t|)`: the expansions add
terms of that size (`z^2 + 2 z t + t^2`), so where `z + t ~ 0` cancels a large `z` (the
perturbed point on a minimiser), their error is relative to the terms, not to the tiny
value. In the CEC functions the bias (>= 100) dominates such values.
"""

import jax.numpy as jnp
import numpy as np
import pytest

import fast_compile
from problems.cec import axis_forms as AF
from problems.cec import basic as B

NS = (2, 3, 7, 30)
SCALES = (0.3, 3.0, 100.0)
# Weierstrass multiplies by 2 pi 3^20 ~ 2e10: at |z| ~ 100 an argument's rounding is
# ~1e-4 rad in either evaluation (weighted by 0.5^20); its tolerance is absolute.
WEIERSTRASS_ATOL = 1e-8


def _case(n, scale, seed):
    rng = np.random.default_rng(seed)
    z = rng.normal(0.0, scale, n)
    t = rng.normal(0.0, 1.0, (n + 2, n)) * rng.uniform(1e-3, 1.0, (n + 2, 1)) * scale
    t[0] = 0.0  # t = 0: the point itself
    t[1, 1:] = 0.0  # a step along one coordinate
    return jnp.asarray(z), jnp.asarray(t)


def _points(z, t):
    return jnp.concatenate([z + t, z - t])


def _direct(fn, z, t):
    return fn(_points(z, t))


def _check(got, want, where, mag=None, atol=0.0):
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape, where
    err = np.abs(got - want)
    tol = 1e-12 * np.abs(want) + atol + (0.0 if mag is None else 1e-13 * np.abs(mag))
    assert np.all(err <= tol), (where, (err / np.abs(want)).max(), (err / tol).max())


# checked to 1e-12 relative, not to the last bit: compiled cheaply
_forms = fast_compile.jit(lambda name, z, t: AF.FORMS[name](z, t), static_argnums=0)


@pytest.mark.parametrize("name", sorted(AF.FORMS))
def test_form_equals_direct_evaluation(name):
    for n in NS:
        if name == "ellips" and n == 1:
            continue
        for i, scale in enumerate(SCALES):
            z, t = _case(n, scale, 100 * n + i)
            atol = WEIERSTRASS_ATOL if name == "weierstrass" else 0.0
            got = _forms(name, z, t)
            mag = B.BASIC[name](jnp.abs(z) + jnp.abs(_points(z, t) - z))
            _check(got, _direct(B.BASIC[name], z, t), (name, n, scale), mag, atol)
            k = t.shape[0]
            np.testing.assert_allclose(got[0], B.BASIC[name](z), rtol=1e-12, atol=atol)
            np.testing.assert_allclose(got[k], B.BASIC[name](z), rtol=1e-12, atol=atol)


def test_ellipsoid_of_one_coordinate_is_nan_as_in_c():
    z, t = _case(1, 1.0, 0)
    assert np.all(np.isnan(np.asarray(AF.FORMS["ellips"](z, t))))


@pytest.mark.parametrize("dense", [True, False], ids=["dense", "diagonal"])
def test_bi_rastrigin(dense):
    for n in NS:
        for i, scale in enumerate(SCALES):
            u, tu = _case(n, scale, 7 * n + i)
            v, tv = _case(n, scale, 11 * n + i)
            if dense:
                got = AF.bi_rastrigin(u, tu, v, tv)
                uu = jnp.concatenate([u + tu, u - tu])
            else:  # unrotated u: row k of the steps is steps[k] e_k
                steps = tu[2, :]
                tv = tv[: n]
                got = AF.bi_rastrigin(u, steps, v, tv)
                du = jnp.diag(steps)
                uu = jnp.concatenate([u + du, u - du])
            vv = jnp.concatenate([v + tv, v - tv])
            mag = B.bi_rastrigin(jnp.abs(u) + jnp.abs(uu - u), vv)
            _check(got, B.bi_rastrigin(uu, vv), (dense, n, scale), mag)


def test_schaffer_f7_local_update():
    for n in NS:
        for i, scale in enumerate(SCALES):
            y, t = _case(n, scale, 13 * n + i)
            steps = t[2, :].at[0].set(0.0)
            du = jnp.diag(steps)
            _check(AF.schaffer_f7_diag(y, steps), _direct(B.schaffer_f7, y, du), (n, scale))


def test_statistics_diagonal_and_dense_agree():
    z, t = _case(7, 3.0, 5)
    steps = t[2]
    c = jnp.arange(1.0, 8.0)
    for coef in (None, c):
        a = AF.quad(z, steps, coef).pm()
        b = AF.quad(z, jnp.diag(steps), coef).pm()
        np.testing.assert_allclose(a, b, rtol=1e-13)


def test_functions_without_form_use_the_explicit_points():
    z, t = _case(7, 3.0, 9)
    for name in ("schwefel", "katsuura", "escaffer6", "grie_rosen"):
        assert name not in AF.FORMS
        np.testing.assert_array_equal(
            AF.axis_values(name, z, t), _direct(B.BASIC[name], z, t)
        )

"""Separable expansions of the CEC basic functions for the axis-perturbation fast path.

For a transformed point `z (n,)` and a table of perturbations `T (K, n)` (row k is the
image `t_k` of the step `delta_k e_k` in the basic function's coordinates), an *axis
form* of the basic function `g` returns, in one `(2K,)` vector,

    [g(z + t_1), ..., g(z + t_K), g(z - t_1), ..., g(z - t_K)].

The direct way forms the `2K` points `z +/- t_k` and evaluates `g` on them: `O(K n)`
transcendental functions per point. Most basic functions are instead `F(S_1, ..., S_m)`
of additive statistics `S_j(z) = sum_i c_ji h_j(z_i)` whose `h_j(z + t)` has a finite
expansion `sum_r phi_jr(z) psi_jr(t)`, so that for every k at once

    S_j(z + t_k) = sum_r  psi_jr(T)[k, :] @ phi_jr(z):

a few matrix-vector products of per-point features `phi (n,)` with tables `psi (K, n)`.
The objectives are vmapped over points with `delta` (hence `T`) unbatched, so JAX
computes the tables once per call, shared by all points, and the matrix-vector products
become one GEMM over the batch: per point `O(n)` transcendentals and a few `O(K n)`
multiply-adds instead of `O(K n)` transcendentals. Each statistic is kept as its even
and odd parts in `t` (`S(z +/- t) = even +/- odd`), so the plus and minus points share
the products.

The expansions used (all exact identities, no approximation):

- `(z + t)^2 = z^2 + 2 z t + t^2` (`quad`),
- `z + t` (`linear`),
- `cos(w (z + t)) = cos(w z) cos(w t) - sin(w z) sin(w t)` (`cosine`),
- Rosenbrock's pair polynomial and Levy's products of a quadratic with `sin^2 = (1 - cos
  2 theta) / 2` (`_sq_cos`), see their forms.

`FORMS` maps a basic function's name to its form. The value each form computes is the
one defined in basic.py: the non-additive outer function `F` is basic.py's `*_from`
helper where there is one, and tests/test_cec_axis_forms.py checks every form against
the direct evaluation of basic.py's function on the perturbed points. Functions with no
such expansion (Schwefel, Katsuura, Griewank-Rosenbrock, expanded Schaffer F6, Schaffer
F7 on rotated points, sum of different powers) have no form; callers evaluate them on
the explicit points (`explicit`). Griewank's product of cosines is not additive, but
its factors expand like `cosine`'s, so its form needs no transcendental per perturbed
point either (`griewank`). Unrotated Schaffer F7 (CEC2017 F6) has a local-update form
(`schaffer_f7_diag`): a step along e_k changes only two of its pair terms.
"""

from __future__ import annotations

from typing import Callable, Dict, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from problems.cec import basic as B


class Stat(NamedTuple):
    """A statistic at the points `z +/- t_k`: `even + odd` (plus) and `even - odd` (minus).

    Either part may be a scalar (no dependence on k) or a `(K,)` array."""

    even: jax.Array
    odd: jax.Array

    def pm(self) -> jax.Array:
        """The `(2K,)` vector `[even + odd, even - odd]`."""
        even, odd = jnp.broadcast_arrays(self.even, self.odd)
        return jnp.concatenate([even + odd, even - odd], axis=-1)


def _terms(pairs):
    """`sum_r table_r @ feature_r` over pairs of tables `(K, n)` and features `(n,)`, as
    one contraction (one GEMM over the batch under vmap)."""
    tables = jnp.stack([t for t, _ in pairs])
    feats = jnp.stack([f for _, f in pairs])
    return jnp.einsum("rki,ri->k", tables, feats)


def _computed_once(*features):
    """The features, each computed once into a buffer: `concat(features) @ I`, an exact
    copy through a matrix product, which XLA does not fuse into its consumers.

    A feature used by several terms (`cos(phase) * a^2`, `cos(phase) * a`, ...) would
    otherwise have its `cos` fused into, and recomputed by, each consumer (on CPU also
    unvectorised inside the stacking copies), which makes Levy markedly slower. The barrier XLA offers
    (`lax.optimization_barrier`) is removed before fusion on CPU.
    """
    n = features[0].shape[-1]
    flat = jnp.concatenate(features, axis=-1)
    eye = jnp.eye(flat.shape[-1], dtype=flat.dtype)
    flat = jnp.matmul(flat, eye, precision=jax.lax.Precision.HIGHEST)
    return tuple(flat[j * n : (j + 1) * n] for j in range(len(features)))


def _coef(c, dtype):
    return jnp.asarray(np.asarray(c, dtype=float), dtype)


# ---------------------------------------------------------------------------------
# Additive statistics
# ---------------------------------------------------------------------------------
def quad(y, T, c=None) -> Stat:
    """`sum_i c_i (y_i + t_i)^2 = sum c y^2 + sum c t^2  +/-  2 sum c y t`.

    `T (K, n)` dense, or `T (n,)` for the diagonal steps of an unrotated point (row k is
    `T[k] e_k`: then only `y_k` changes and the cost is `O(n)`). `c` defaults to ones.
    """
    cy = y if c is None else c * y
    base = jnp.sum(cy * y, axis=-1)
    if T.ndim == 1:
        ct = T if c is None else c * T
        return Stat(base + ct * T, 2.0 * ct * y)
    tt = T * T
    table = jnp.sum(tt, axis=-1) if c is None else tt @ c
    return Stat(base + table, 2.0 * (T @ cy))


def linear(y, T, c=None) -> Stat:
    """`sum_i c_i (y_i + t_i) = sum c y  +/-  sum c t` (the odd part is a table)."""
    base = jnp.sum(y if c is None else c * y, axis=-1)
    return Stat(base, jnp.sum(T, axis=-1) if c is None else T @ c)


def cosine(y, T, w) -> Stat:
    """`sum_i cos(w (y_i + t_i)) = cos(w T) @ cos(w y)  -/+  sin(w T) @ sin(w y)`."""
    a = w * y
    return Stat(jnp.cos(w * T) @ jnp.cos(a), -(jnp.sin(w * T) @ jnp.sin(a)))


def explicit(name, z, T) -> jax.Array:
    """The basic function `name` on the explicit points `z +/- t_k`, `(2K,)`."""
    return B.BASIC[name](jnp.concatenate([z + T, z - T]))


# ---------------------------------------------------------------------------------
# Forms: (z (n,), T (K, n)) -> (2K,)
# ---------------------------------------------------------------------------------
def _weighted_sphere(coef: Callable[[int], np.ndarray]):
    """Forms of the weighted sums of squares `sum c_i z_i^2` (bent cigar, discus,
    ellipsoid; basic.py defines the weights)."""

    def form(z, T):
        return quad(z, T, _coef(coef(z.shape[-1]), z.dtype)).pm()

    return form


def _bent_cigar_coef(n):  # expansion of basic.bent_cigar
    return np.array([1.0] + [1.0e6] * (n - 1))


def _discus_coef(n):  # expansion of basic.discus
    return np.array([1.0e6] + [1.0] * (n - 1))


def zakharov(z, T):
    """basic.zakharov: `s1 = sum z^2` (quad) and `s2 = sum 0.5 (i+1) z_i` (linear)."""
    c = _coef(B.zakharov_coef(z.shape[-1]), z.dtype)
    return B.zakharov_from(quad(z, T).pm(), linear(z, T, c).pm())


def rastrigin(z, T):
    """basic.rastrigin: `sum z^2 - 10 sum cos(2 pi z) + 10 n`."""
    n = z.shape[-1]
    return quad(z, T).pm() - 10.0 * cosine(z, T, 2.0 * B.PI).pm() + 10.0 * n


def ackley(z, T):
    """basic.ackley from `sum z^2` and `sum cos(2 pi z)`."""
    return B.ackley_from(z.shape[-1], quad(z, T).pm(), cosine(z, T, 2.0 * B.PI).pm())


def happycat(z, T):
    """basic.happycat from `sum y^2`, `sum y`, `y = z - 1`."""
    y = z - 1.0
    return B.happycat_from(z.shape[-1], quad(y, T).pm(), linear(y, T).pm())


def hgbat(z, T):
    """basic.hgbat from `sum y^2`, `sum y`, `y = z - 1`."""
    y = z - 1.0
    return B.hgbat_from(z.shape[-1], quad(y, T).pm(), linear(y, T).pm())


def weierstrass(z, T):
    """basic.weierstrass: `sum_j a_j sum_i cos(c_j (z_i + 0.5))`, one cosine expansion per
    frequency `c_j = 2 pi 3^j` (j = 0..20), all in one contraction; `a_j` go into the
    (shared) tables."""
    n = z.shape[-1]
    a = jnp.asarray(np.array(B.WEIERSTRASS_A), z.dtype)[:, None, None]
    c = jnp.asarray(np.array(B.WEIERSTRASS_C), z.dtype)
    phase = c[:, None] * (z + 0.5)[None, :]  # (21, n), as basic.py's c * (z + 0.5)
    ct = c[:, None, None] * T[None]  # (21, K, n)
    feats_c, feats_s = jnp.cos(phase), jnp.sin(phase)
    even = jnp.einsum("jki,ji->k", a * jnp.cos(ct), feats_c)
    odd = -jnp.einsum("jki,ji->k", a * jnp.sin(ct), feats_s)
    return Stat(even, odd).pm() - n * B.WEIERSTRASS_SUM2


def rosenbrock(z, T):
    """basic.rosenbrock: `sum_i 100 (a_i^2 - b_i)^2 + (a_i - 1)^2`, `a = z_i + 1`,
    `b = z_{i+1} + 1`, a polynomial in the pair of steps `(s, r) = (t_i, t_{i+1})`.

    With `P = a^2 - b`, `e = a - 1`: `(a + s)^2 - (b + r) = P + 2 a s + s^2 - r`, so

        f(z + t) = sum 100 P^2 + e^2                               (per point)
                 + (400 P a + 2 e) s - 200 P r + 400 a s^3          (odd in t)
                 + (200 P + 400 a^2) s^2 - 400 a s r                (even in t)
                 + 100 (s^4 - 2 s^2 r + r^2) + s^2                  (tables only).
    """
    y = z + 1.0
    a, b = y[:-1], y[1:]
    p = a * a - b
    e = a - 1.0
    s, r = T[:, :-1], T[:, 1:]
    s2 = s * s
    base = jnp.sum(100.0 * p * p + e * e)
    tab_even = jnp.sum(100.0 * (s2 * s2 + r * r) + s2, axis=-1)
    tab_odd = jnp.sum(-200.0 * s2 * r, axis=-1)
    even = base + tab_even + _terms([(s2, 200.0 * p + 400.0 * a * a), (s * r, -400.0 * a)])
    odd = tab_odd + _terms([(s, 400.0 * p * a + 2.0 * e), (r, -200.0 * p),
                            (s2 * s, 400.0 * a)])
    return Stat(even, odd).pm()


def _sq_cos(a, s, amp, bc, phase, freq) -> Stat:
    """`sum_i (a_i + s_i)^2 (amp - bc cos(phase_i + freq s_i))` over the columns of `s`.

    With `C, S = cos, sin(phase)` (features) and `cs, sn = cos, sin(freq s)` (tables),
    `cos(phase + freq s) = C cs - S sn`: the product `(a^2 + 2 a s + s^2) (amp - bc C cs
    + bc S sn)` is nine products of the features `a^2, a, 1` times `1, C, S` with tables.
    """
    cc, ss = _computed_once(jnp.cos(phase), jnp.sin(phase))
    cs, sn = jnp.cos(freq * s), jnp.sin(freq * s)
    s2, a2 = s * s, a * a
    even = (amp * jnp.sum(a2) + amp * jnp.sum(s2, axis=-1)
            + _terms([(-bc * cs, cc * a2), (-bc * s2 * cs, cc), (2.0 * bc * s * sn, ss * a)]))
    odd = _terms([(2.0 * amp * s, a), (-2.0 * bc * s * cs, cc * a), (bc * sn, ss * a2),
                  (bc * s2 * sn, ss)])
    return Stat(even, odd)


def levy(z, T):
    """basic.levy. With `w = 1 + (z - 1)/4` and the step `s = t/4` of w, every term is a
    quadratic times `A - B cos(phase + freq s)` (`sin^2 x = (1 - cos 2x) / 2`), see
    `_sq_cos`:

    - the sum over i < n-1: `(w_i - 1 + s)^2 (1 + 10 sin^2(pi w_i + 1 + pi s))` (the C
      code's `+ 1`): A = 6, B = 5, phase `2 (pi w_i + 1)`, freq `2 pi`;
    - the last term `(w_l - 1 + s)^2 (1 + sin^2(2 pi (w_l + s)))`: A = 3/2, B = 1/2,
      phase `4 pi w_l`, freq `4 pi`;
    - the first term `sin^2(pi (w_0 + s)) = 1/2 - 1/2 cos(2 pi w_0 + 2 pi s)`.
    """
    w = 1.0 + (z - 1.0) / 4.0
    st = T / 4.0
    main = _sq_cos(w[:-1] - 1.0, st[:, :-1], 6.0, 5.0, 2.0 * (B.PI * w[:-1] + 1.0), 2.0 * B.PI)
    wl, sl = w[-1:], st[:, -1:]
    last = _sq_cos(wl - 1.0, sl, 1.5, 0.5, (4.0 * B.PI) * wl, 4.0 * B.PI)
    p0, s0 = (2.0 * B.PI) * w[0], (2.0 * B.PI) * st[:, 0]
    first = Stat(0.5 - 0.5 * jnp.cos(p0) * jnp.cos(s0), 0.5 * jnp.sin(p0) * jnp.sin(s0))
    return main.pm() + last.pm() + first.pm()


def griewank(z, T):
    """basic.griewank: `1 + sum z^2 / 4000 - prod cos(z_i / d_i)`, `d_i = sqrt(i + 1)`.

    The product is not additive, but each factor is `cos(a_i) cos(b_ki) -/+ sin(a_i)
    sin(b_ki)` (`a = z/d`, `b = T/d`): with the tables `cos b, sin b` the `2K` products
    cost `O(K n)` multiply-adds per point and only `O(n)` transcendentals.
    """
    n = z.shape[-1]
    d = jnp.asarray(np.sqrt(1.0 + np.arange(n)), z.dtype)
    a, b = z / d, T / d
    ca, sa = jnp.cos(a), jnp.sin(a)
    cb, sb = jnp.cos(b), jnp.sin(b)
    plus = minus = jnp.ones(T.shape[:-1], z.dtype)
    for i in range(n):  # unrolled: XLA's CPU product reduction is much slower here
        even, odd = ca[i] * cb[:, i], sa[i] * sb[:, i]
        plus, minus = plus * (even - odd), minus * (even + odd)
    return 1.0 + quad(z, T).pm() / 4000.0 - jnp.concatenate([plus, minus])


def bi_rastrigin(u, tu, v, tv):
    """basic.bi_rastrigin at `(u +/- tu_k, v +/- tv_k)`: quadratics on `u` (around mu0
    and mu1, with the code's `t = u + mu0`), cosines on `v`. `tu` is dense `(K, n)` or
    the diagonal steps `(n,)` of an unrotated `u` (see `quad`)."""
    n = u.shape[-1]
    mu0, mu1 = B.bi_rastrigin_mu(n)
    t = u + mu0
    sq0 = quad(t - mu0, tu).pm()
    sq1 = quad(t - mu1, tu).pm()
    return B.bi_rastrigin_from(n, sq0, sq1, cosine(v, tv, 2.0 * B.PI).pm())


def schaffer_f7_diag(y, steps):
    """basic.schaffer_f7 at `y +/- steps_k e_k` (unrotated, CEC2017 F6): the sum of pair
    terms changes only in the pairs (k-1, k) and (k, k+1), O(n) per point."""
    n = y.shape[-1]
    pair = B.schaffer_f7_pair
    old = pair(y[:-1], y[1:])  # (n-1,)
    total = jnp.sum(old)
    zero = jnp.zeros((1,), y.dtype)
    old_left = jnp.concatenate([zero, old])  # pair (k-1, k), 0 for k = 0
    old_right = jnp.concatenate([old, zero])  # pair (k, k+1), 0 for k = n-1
    out = []
    for sgn in (1.0, -1.0):
        yk = y + sgn * steps
        left = jnp.concatenate([zero, pair(y[:-1], yk[1:])])
        right = jnp.concatenate([pair(yk[:-1], y[1:]), zero])
        out.append(total - old_left - old_right + left + right)
    return B.schaffer_f7_from(n, jnp.concatenate(out))


FORMS: Dict[str, Callable[[jax.Array, jax.Array], jax.Array]] = {
    "bent_cigar": _weighted_sphere(_bent_cigar_coef),
    "discus": _weighted_sphere(_discus_coef),
    "ellips": _weighted_sphere(B.ellips_coef),
    "zakharov": zakharov,
    "rastrigin": rastrigin,
    "step_rastrigin": rastrigin,  # basic.step_rastrigin is rastrigin
    "ackley": ackley,
    "happycat": happycat,
    "hgbat": hgbat,
    "weierstrass": weierstrass,
    "rosenbrock": rosenbrock,
    "levy": levy,
    "griewank": griewank,
}


def axis_values(name, z, T) -> jax.Array:
    """`(2K,)` values of the basic function `name` at `z +/- T[k]`: its form, or the
    explicit points when it has none."""
    form = FORMS.get(name)
    return form(z, T) if form is not None else explicit(name, z, T)

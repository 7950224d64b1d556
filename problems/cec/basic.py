"""Basic functions of the CEC2017/CEC2020 suites, as the organisers' C code computes them.

Every function acts on the last axis of its argument: `g(z[..., n]) -> f[...]`, so one
definition evaluates a single transformed point `z (n,)` and the `(2D, n)` batch of
perturbed points of the axis-perturbation fast path alike. `z` is the vector after the
reference code's `sr_func`, that is `M @ ((x - o) * rate)` with the function's own
`rate` (given in `RATES`), and the functions add the same constant offsets the C code
adds (`+1` for Rosenbrock, `+420.97` for Schwefel, `-1` for HappyCat/HGBat...).

Quirks of the reference code reproduced here (and noted per function):
- Levy uses `sin(pi*w_i + 1)` in its sum term.
- Schaffer's F7 reads the code's scratch vector `y` rather than its own input; the
  callers (problems/cec/transforms.py) pass the right vector.
- Ellipsoid's exponent `6 i/(n-1)` is `0/0 = NaN` for a 1-dimensional segment and
  Schaffer's F7 divides by `(n-1)^2`: both give NaN for n = 1, as the C code does
  (CEC2020 F7 at D = 5 is NaN everywhere in the reference code).
- Noncontinuous ("step") Rastrigin modifies a scratch vector that `sr_func` then
  overwrites, so it is plain Rastrigin.
- CEC2017 F2 (withdrawn) is the sum of different powers; see `sum_diff_pow`.

The functions that are `F(S_1, ..., S_m)` of additive statistics `S_j = sum_i h_j(z_i)`
keep `F` in a `*_from` helper (e.g. `ackley_from(n, sum z^2, sum cos(2 pi z))`), shared
with the separable expansions of the axis fast path (axis_forms.py), which compute the
statistics of all the perturbed points at once.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

# The reference code's constants (double-rounded exactly as the C literals).
PI = 3.1415926535897932384626433832795029
E = 2.7182818284590452353602874713526625

# sh_rate argument of sr_func for each basic function.
RATES = {
    "bent_cigar": 1.0,
    "sum_diff_pow": 1.0,
    "zakharov": 1.0,
    "rosenbrock": 2.048 / 100.0,
    "rastrigin": 5.12 / 100.0,
    "step_rastrigin": 5.12 / 100.0,
    "schaffer_f7": 1.0,
    "bi_rastrigin": 10.0 / 100.0,
    "levy": 1.0,
    "schwefel": 1000.0 / 100.0,
    "ellips": 1.0,
    "discus": 1.0,
    "ackley": 1.0,
    "weierstrass": 0.5 / 100.0,
    "griewank": 600.0 / 100.0,
    "katsuura": 5.0 / 100.0,
    "grie_rosen": 5.0 / 100.0,
    "escaffer6": 1.0,
    "happycat": 5.0 / 100.0,
    "hgbat": 5.0 / 100.0,
}


def _n(z):
    return z.shape[-1]


def _index(z):
    return jnp.arange(_n(z), dtype=z.dtype)


def bent_cigar(z):
    """Bent Cigar: z_1^2 + 10^6 sum_{i>1} z_i^2 (CEC2017 F1, CEC2020 F1)."""
    return z[..., 0] ** 2 + jnp.sum(1.0e6 * z[..., 1:] * z[..., 1:], axis=-1)


def sum_diff_pow(z):
    """Sum of Different Power: sum |z_i|^(i+1) (CEC2017 F2, withdrawn by the organisers).

    The reference code comments the function out; its text uses `abs`, which is the
    floating-point absolute value in the C++ build; this is what is computed here.
    """
    return jnp.sum(jnp.abs(z) ** (_index(z) + 1.0), axis=-1)


def zakharov_coef(n: int) -> np.ndarray:
    """The weights 0.5 (i+1) of Zakharov's linear statistic."""
    return 0.5 * (np.arange(n) + 1.0)


def zakharov_from(s1, s2):
    """Zakharov from `s1 = sum z_i^2` and `s2 = sum 0.5 (i+1) z_i`: s1 + s2^2 + s2^4."""
    s2sq = s2 * s2
    return s1 + s2sq + s2sq * s2sq


def zakharov(z):
    """Zakharov: sum z_i^2 + s^2 + s^4 with s = sum 0.5 (i+1) z_i (CEC2017 F3)."""
    s1 = jnp.sum(z * z, axis=-1)
    s2 = jnp.sum(0.5 * (_index(z) + 1.0) * z, axis=-1)
    return zakharov_from(s1, s2)


def rosenbrock(z):
    """Rosenbrock, shifted to the origin by `z + 1` as in the C code (CEC2017 F4)."""
    z = z + 1.0
    a, b = z[..., :-1], z[..., 1:]
    t1 = a * a - b
    t2 = a - 1.0
    return jnp.sum(100.0 * t1 * t1 + t2 * t2, axis=-1)


def rastrigin(z):
    """Rastrigin: sum z_i^2 - 10 cos(2 pi z_i) + 10 (CEC2017 F5)."""
    return jnp.sum(z * z - 10.0 * jnp.cos((2.0 * PI) * z) + 10.0, axis=-1)


# The C code's "noncontinuous" Rastrigin rounds a scratch vector that sr_func then
# overwrites: it computes plain Rastrigin (CEC2017 F8).
step_rastrigin = rastrigin


def schaffer_f7(y):
    """Schaffer's F7 on the pairs (y_i, y_{i+1}) (CEC2017 F6), divided by (n-1)^2.

    The C code reads its scratch vector `y` (the shifted, unrotated point for F6; the
    first n entries of the shuffled vector inside a hybrid), which the callers pass.
    n = 1 gives 0/0 = NaN as in the C code.
    """
    return schaffer_f7_from(_n(y), jnp.sum(schaffer_f7_pair(y[..., :-1], y[..., 1:]), axis=-1))


def schaffer_f7_pair(a, b):
    """The term of Schaffer's F7 sum for the pair (a, b): sqrt(s) (1 + sin^2(50 s^0.2))."""
    s = jnp.sqrt(a * a + b * b)
    t = jnp.sin(50.0 * s**0.2)
    r = jnp.sqrt(s)
    return r + r * t * t


def schaffer_f7_from(n: int, total):
    """Schaffer's F7 from the sum of its pair terms: total^2 / (n-1)^2."""
    den = jnp.asarray(float(n - 1), total.dtype)
    return total * total / den / den


def bi_rastrigin(u, v):
    """Lunacek bi-Rastrigin (CEC2017 F7, CEC2020 F3).

    `u` is the code's `tmpx - mu0`: `2 * 0.1 (x - o)` with the sign flipped where the
    shift is negative (see transforms.py); `v` is `M u` (or `u` when not rotated).
    """
    n = _n(u)
    mu0, mu1 = bi_rastrigin_mu(n)
    t = u + mu0
    sq0 = jnp.sum((t - mu0) ** 2, axis=-1)
    sq1 = jnp.sum((t - mu1) ** 2, axis=-1)
    c = jnp.sum(jnp.cos((2.0 * PI) * v), axis=-1)
    return bi_rastrigin_from(n, sq0, sq1, c)


def _bi_rastrigin_consts(n: int):
    mu0, d = 2.5, 1.0
    s = 1.0 - 1.0 / (2.0 * (n + 20.0) ** 0.5 - 8.2)
    return mu0, -(((mu0 * mu0 - d) / s) ** 0.5), s, d


def bi_rastrigin_mu(n: int):
    """(mu0, mu1) of bi-Rastrigin in dimension n."""
    return _bi_rastrigin_consts(n)[:2]


def bi_rastrigin_from(n: int, sq0, sq1, c):
    """bi-Rastrigin from `sq0 = sum (t - mu0)^2`, `sq1 = sum (t - mu1)^2` (t = u + mu0)
    and `c = sum cos(2 pi v)`: min(sq0, s sq1 + d n) + 10 (n - c)."""
    _, _, s, d = _bi_rastrigin_consts(n)
    return jnp.minimum(sq0, s * sq1 + d * n) + 10.0 * (n - c)


def levy(z):
    """Levy (CEC2017 F9); the C code uses sin(pi w_i + 1) in the sum, reproduced.

    Its minimum is at z = 1, not at the shift: f(shift) != bias for CEC2017 F9.
    """
    w = 1.0 + (z - 1.0) / 4.0
    w0, wl = w[..., 0], w[..., -1]
    term1 = jnp.sin(PI * w0) ** 2
    term3 = (wl - 1.0) ** 2 * (1.0 + jnp.sin((2.0 * PI) * wl) ** 2)
    wi = w[..., :-1]
    s = jnp.sum((wi - 1.0) ** 2 * (1.0 + 10.0 * jnp.sin(PI * wi + 1.0) ** 2), axis=-1)
    return term1 + s + term3


def schwefel(z):
    """Modified Schwefel (CEC2017 F10, CEC2020 F2), with the C code's boundary terms.

    z + 420.9687462275036; beyond +-500 the code folds with fmod and adds a quadratic
    penalty divided by n (the segment's own length inside hybrids).
    """
    n = _n(z)
    z = z + 4.209687462275036e002
    zm = jnp.fmod(z, 500.0)
    za = jnp.fmod(jnp.abs(z), 500.0)
    hi = -(500.0 - zm) * jnp.sin(jnp.sqrt(500.0 - zm)) + ((z - 500.0) / 100.0) ** 2 / n
    lo = -(-500.0 + za) * jnp.sin(jnp.sqrt(500.0 - za)) + ((z + 500.0) / 100.0) ** 2 / n
    mid = -z * jnp.sin(jnp.sqrt(jnp.abs(z)))
    terms = jnp.where(z > 500.0, hi, jnp.where(z < -500.0, lo, mid))
    return jnp.sum(terms, axis=-1) + 4.189828872724338e002 * n


def ellips_coef(n: int) -> np.ndarray:
    if n == 1:  # 6.0*0/(nx-1) is 0/0 in the C code
        return np.array([np.nan])
    return np.array([10.0 ** (6.0 * i / (n - 1)) for i in range(n)])


def ellips(z):
    """High-conditioned elliptic: sum 10^(6 i/(n-1)) z_i^2 (NaN for n = 1, as in C)."""
    c = jnp.asarray(ellips_coef(_n(z)), z.dtype)
    return jnp.sum(c * z * z, axis=-1)


def discus(z):
    """Discus: 10^6 z_1^2 + sum_{i>1} z_i^2."""
    return 1.0e6 * z[..., 0] ** 2 + jnp.sum(z[..., 1:] ** 2, axis=-1)


def ackley(z):
    """Ackley: e - 20 exp(-0.2 sqrt(mean z^2)) - exp(mean cos(2 pi z)) + 20."""
    return ackley_from(_n(z), jnp.sum(z * z, axis=-1), jnp.sum(jnp.cos((2.0 * PI) * z), axis=-1))


def ackley_from(n: int, sq, c):
    """Ackley from `sq = sum z^2` and `c = sum cos(2 pi z)`."""
    s1 = -0.2 * jnp.sqrt(sq / n)
    s2 = c / n
    return E - 20.0 * jnp.exp(s1) - jnp.exp(s2) + 20.0


_W_KMAX = 20
# cos(2 pi b^k (z + 0.5)) with the factor 2.0*PI*pow(b, k) rounded as the C code does.
WEIERSTRASS_C = [2.0 * PI * 3.0**k for k in range(_W_KMAX + 1)]
WEIERSTRASS_A = [0.5**k for k in range(_W_KMAX + 1)]
WEIERSTRASS_SUM2 = 0.0
for _k in range(_W_KMAX + 1):
    WEIERSTRASS_SUM2 += WEIERSTRASS_A[_k] * math.cos(WEIERSTRASS_C[_k] * 0.5)


def weierstrass(z):
    """Weierstrass (a = 0.5, b = 3, k_max = 20) minus n times its value at 0."""
    n = _n(z)
    zz = z + 0.5
    total = 0.0
    for a, c in zip(WEIERSTRASS_A, WEIERSTRASS_C):
        total = total + a * jnp.cos(c * zz)
    return jnp.sum(total, axis=-1) - n * WEIERSTRASS_SUM2


def griewank(z):
    """Griewank: 1 + sum z_i^2/4000 - prod cos(z_i / sqrt(i+1))."""
    n = _n(z)
    d = jnp.asarray(np.sqrt(1.0 + np.arange(n)), z.dtype)
    return 1.0 + jnp.sum(z * z, axis=-1) / 4000.0 - jnp.prod(jnp.cos(z / d), axis=-1)


_K_POW = [2.0**j for j in range(1, 33)]


def katsuura(z):
    """Katsuura: (10/n^2) prod (1 + i sum_j |2^j z - round(2^j z)|/2^j)^(10/n^1.2) - 10/n^2."""
    n = _n(z)
    tmp3 = (1.0 * n) ** 1.2
    temp = 0.0
    for p in _K_POW:
        t = p * z
        temp = temp + jnp.abs(t - jnp.floor(t + 0.5)) / p
    i1 = _index(z) + 1.0
    f = jnp.prod((1.0 + i1 * temp) ** (10.0 / tmp3), axis=-1)
    tmp1 = 10.0 / n / n
    return f * tmp1 - tmp1


def grie_rosen(z):
    """Expanded Griewank plus Rosenbrock (CEC2017 F19 part, CEC2020 F4), z + 1, cyclic."""
    z = z + 1.0
    a, b = z, jnp.roll(z, -1, axis=-1)
    t1 = a * a - b
    t2 = a - 1.0
    temp = 100.0 * t1 * t1 + t2 * t2
    return jnp.sum(temp * temp / 4000.0 - jnp.cos(temp) + 1.0, axis=-1)


def escaffer6(z):
    """Expanded Schaffer's F6 on the cyclic pairs (z_i, z_{i+1 mod n})."""
    a, b = z, jnp.roll(z, -1, axis=-1)
    s = a * a + b * b
    t1 = jnp.sin(jnp.sqrt(s)) ** 2
    t2 = 1.0 + 0.001 * s
    return jnp.sum(0.5 + (t1 - 0.5) / (t2 * t2), axis=-1)


def happycat(z):
    """HappyCat (alpha = 1/8), z - 1 as in the C code."""
    z = z - 1.0
    return happycat_from(_n(z), jnp.sum(z * z, axis=-1), jnp.sum(z, axis=-1))


def happycat_from(n: int, r2, sz):
    """HappyCat from `r2 = sum y^2` and `sz = sum y`, y = z - 1."""
    return jnp.abs(r2 - n) ** 0.25 + (0.5 * r2 + sz) / n + 0.5


def hgbat(z):
    """HGBat (alpha = 1/4), z - 1 as in the C code."""
    z = z - 1.0
    return hgbat_from(_n(z), jnp.sum(z * z, axis=-1), jnp.sum(z, axis=-1))


def hgbat_from(n: int, r2, sz):
    """HGBat from `r2 = sum y^2` and `sz = sum y`, y = z - 1."""
    return jnp.abs(r2 * r2 - sz * sz) ** 0.5 + (0.5 * r2 + sz) / n + 0.5


BASIC = {
    "bent_cigar": bent_cigar,
    "sum_diff_pow": sum_diff_pow,
    "zakharov": zakharov,
    "rosenbrock": rosenbrock,
    "rastrigin": rastrigin,
    "step_rastrigin": step_rastrigin,
    "schaffer_f7": schaffer_f7,
    "bi_rastrigin": bi_rastrigin,
    "levy": levy,
    "schwefel": schwefel,
    "ellips": ellips,
    "discus": discus,
    "ackley": ackley,
    "weierstrass": weierstrass,
    "griewank": griewank,
    "katsuura": katsuura,
    "grie_rosen": grie_rosen,
    "escaffer6": escaffer6,
    "happycat": happycat,
    "hgbat": hgbat,
}

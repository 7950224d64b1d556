"""The 24 noiseless bbob functions in JAX, as COCO's C code evaluates them.

Definitions: Hansen, Finck, Ros and Auger, "Real-parameter black-box optimization
benchmarking 2009: noiseless functions definitions" (INRIA RR-6829, 2009), referred
to below as "the definitions"; the code is COCO's (`f_*.c`, `transform_vars_*.c`,
`transform_obj_*.c` of numbbo/coco), whose deviations from the definitions' text are
reproduced and noted per function.

Every function is written as a first stage of affine maps `u = A (x - s) + b` of the
point (`Affine`: a rotation, a diagonal or the identity, computed once) followed by a
*tail* that acts on the last axis of `x` and of each `u`: `tail(p, x[..., D], u_1[...,
D], ...) -> f[...]`. The objective is `tail(p, x, *maps(x))`. The separable functions
f1-f5 have `Separable` tails, sums of per-coordinate statistics, from which
`Axis` (the Problem's `axis_objective`, the structured path of BDFSS's
finite differences) updates one coordinate's term per perturbed point. The instance's arrays `p` (problems/bbob/instances.py) are pytree leaves,
`fopt` included, so the instances of one (function, dimension) share one compiled
program.

The transformations of the definitions, as COCO computes them:

- `t_osz` (T_osz): `sign(x) exp(xh + 0.49 (sin(c1 xh) + sin(c2 xh)))`, `xh = log|x|`,
  c1, c2 = 1, 0.79 for x > 0 and 0.55, 0.31 for x < 0; COCO writes it as
  `pow(exp(t + 0.49 (...)), 0.1)` with `t = log|x| / 0.1`, computed here as
  `exp(0.1 (t + 0.49 (...)))`, the same to rounding and finite in float32.
- `t_asy` (T_asy^beta): `x_i^(1 + beta i / (D - 1) sqrt(x_i))` where x_i > 0.
- `Lambda^alpha`: the diagonal `alpha^(i / (2 (D - 1)))`, precomputed on the host.
- `f_pen`: `sum max(0, |x_i| - 5)^2`, the boundary penalty of the definitions.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Dict, NamedTuple, Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from problems.bbob.instances import LUNACEK_MU0

TWO_PI = 2.0 * 3.14159265358979323846  # coco.h's coco_two_pi
SCHWEFEL_CONST = 418.9828872724339  # f20's offset in COCO's f_schwefel_raw
WEIERSTRASS_AK = tuple(math.pow(0.5, k) for k in range(12))
WEIERSTRASS_BK = tuple(math.pow(3.0, k) for k in range(12))
WEIERSTRASS_F0 = sum(a * math.cos(TWO_PI * b * 0.5)  # left to right from 0, as C's loop
                     for a, b in zip(WEIERSTRASS_AK, WEIERSTRASS_BK))


# ---------------------------------------------------------------------------------
# Transformations
# ---------------------------------------------------------------------------------
def t_osz(x):
    """T_osz of the definitions, elementwise (0 maps to 0)."""
    pos, neg = x > 0.0, x < 0.0
    t = jnp.log(jnp.where(pos | neg, jnp.abs(x), 1.0)) / 0.1
    c1 = jnp.where(pos, 1.0, 0.55)
    c2 = jnp.where(pos, 0.79, 0.31)
    # COCO's pow(exp(a), 0.1) as exp(0.1 a): equal to rounding, and finite in float32
    # where exp(a) is not (f6 and f21 apply T_osz to f values up to ~1e7)
    y = jnp.exp(0.1 * (t + 0.49 * (jnp.sin(c1 * t) + jnp.sin(c2 * t))))
    return jnp.where(pos, y, jnp.where(neg, -y, 0.0))


def t_asy(x, coef):
    """T_asy of the definitions with `coef_i = beta i / (D - 1)` (the identity where x <= 0)."""
    pos = x > 0.0
    safe = jnp.where(pos, x, 1.0)
    return jnp.where(pos, jnp.power(safe, 1.0 + coef * jnp.sqrt(safe)), x)


def _pen_terms(x):
    excess = jnp.maximum(jnp.abs(x) - 5.0, 0.0)
    return excess * excess


def f_pen(x):
    """The boundary penalty `sum max(0, |x_i| - 5)^2` over the last axis."""
    return jnp.sum(_pen_terms(x), axis=-1)


def _rastrigin_from(n, sum_cos, sum_sq):
    """COCO's f_rastrigin_raw from its sums: `10 (D - sum cos(2 pi z_i)) + sum z_i^2`."""
    return 10.0 * (n - sum_cos) + sum_sq


def _rastrigin(z):
    return _rastrigin_from(z.shape[-1], jnp.sum(jnp.cos(TWO_PI * z), axis=-1),
                           jnp.sum(z * z, axis=-1))


def _weighted_squares(z, w):
    """`sum_i w_i z_i^2`, each term as C's `(w_i z_i) z_i`."""
    return jnp.sum(w * z * z, axis=-1)


def _rosenbrock(z):
    """`100 sum (z_i^2 - z_{i+1})^2 + sum (z_i - 1)^2` (COCO's f_rosenbrock_raw)."""
    a, b = z[..., :-1], z[..., 1:]
    s1 = jnp.sum((a * a - b) ** 2, axis=-1)
    s2 = jnp.sum((a - 1.0) ** 2, axis=-1)
    return 100.0 * s1 + s2


def _matvec(v, m):
    """`m @ v` for every vector of the last axis of `v` (one GEMM under vmap)."""
    return v @ m.T


# ---------------------------------------------------------------------------------
# First stage
# ---------------------------------------------------------------------------------
class Affine(NamedTuple):
    """`u = A (x - s) + b`: `matrix` and `diag` name params entries (A is the dense
    matrix, the diagonal, or the identity when both are None), `shift` names s (or
    None), `offset` is the constant b."""

    matrix: Optional[str] = None
    diag: Optional[str] = None
    shift: Optional[str] = None
    offset: float = 0.0

    def __call__(self, p, x):
        u = x - p[self.shift] if self.shift else x
        if self.diag:
            u = p[self.diag] * u
        if self.matrix:
            u = _matvec(u, p[self.matrix])
        return u + self.offset if self.offset else u

    def steps(self, p, delta):
        """`u(x + delta_k e_k) - u(x) = delta_k A_kk` of a diagonal map (no matrix)."""
        return delta * p[self.diag] if self.diag else delta


SHIFTED = Affine(shift="xopt")
ROTATED = Affine(matrix="R", shift="xopt")
MIXED = Affine(matrix="M", shift="xopt")  # M = R Lambda Q or another product


# ---------------------------------------------------------------------------------
# The tails, one per function: (p, x, u...) -> f over the last axis
# ---------------------------------------------------------------------------------
class Separable(NamedTuple):
    """A tail `combine(p, D, S)` of the sums `S = sum_i stats(p, x_i, u_i)` of
    per-coordinate statistics (`stats -> (..., D, m)`, coordinate i reading only x_i,
    u_i and the i-th entries of p): a step along e_k changes only row k, which the
    structured finite differences use (`Objective.axis`)."""

    stats: Callable
    combine: Callable

    def __call__(self, p, x, u):
        return self.combine(p, x.shape[-1], jnp.sum(self.stats(p, x, u), axis=-2))


def _sum_plus_fopt(p, n, s):
    return s[..., 0] + p["fopt"]


def _rastrigin_plus_fopt(p, n, s):
    return _rastrigin_from(n, s[..., 0], s[..., 1]) + p["fopt"]


def _cos_sq(z):
    return jnp.stack([jnp.cos(TWO_PI * z), z * z], axis=-1)


# f1, sphere: `||z||^2 + fopt`, `z = x - xopt`.
sphere = Separable(lambda p, x, u: (u * u)[..., None], _sum_plus_fopt)

# f2 (u = x - xopt) and f10 (u = R (x - xopt)), ellipsoidal: `sum 10^(6 (i-1)/(D-1))
# z_i^2 + fopt`, `z = T_osz(u)`, each term as C's `(w_i z_i) z_i`.
def _ellipsoid_stats(p, x, u):
    z = t_osz(u)
    return (p["w"] * z * z)[..., None]


ellipsoid = Separable(_ellipsoid_stats, _sum_plus_fopt)

# f3, Rastrigin: `z = Lambda^10 T_asy^0.2(T_osz(x - xopt))`.
rastrigin = Separable(lambda p, x, u: _cos_sq(p["lam"] * t_asy(t_osz(u), p["asy"])),
                      _rastrigin_plus_fopt)


def _bueche_stats(p, x, u):
    t = t_osz(u)
    z = jnp.where(t > 0.0, p["fac_pos"], p["fac"]) * t
    return jnp.concatenate([_cos_sq(z), _pen_terms(x)[..., None]], axis=-1)


# f4, Bueche-Rastrigin: `z_i = s_i T_osz(x_i - xopt_i)`, `s_i = 10^(i/(2(D-1)))`, times
# 10 where z_i > 0 and i is odd (1-based; COCO: even 0-based indices); `+ 100 f_pen(x)
# + fopt`. COCO also takes `xopt_i = |xopt_i|` at those indices (its legacy code; not
# in the definitions' text), done in instances.py.
bueche_rastrigin = Separable(
    _bueche_stats, lambda p, n, s: _rastrigin_plus_fopt(p, n, s) + 100.0 * s[..., 2])

# f5, linear slope: `sum 5 |s_i| - s_i z_i`, `z_i = x_i` where `x_i xopt_i < 25` (COCO's
# xopt: the corner `5 sign`), else `xopt_i`; `s_i = sign 10^((i-1)/(D-1))`.
linear_slope = Separable(
    lambda p, x, u: (p["s5"] - p["s"] * jnp.where(u * p["bp"] < 25.0, u, p["bp"]))[..., None],
    _sum_plus_fopt)


def attractive_sector(p, x, u):
    """f6, attractive sector: `T_osz(sum (s_i z_i)^2)^0.9 + fopt`, `z = Q Lambda^10 R
    (x - xopt)`, `s_i = 100` where `z_i xopt_i > 0` (else 1)."""
    sq = jnp.where(p["xopt"] * u > 0.0, 100.0 * 100.0 * u * u, u * u)
    return jnp.power(t_osz(jnp.sum(sq, axis=-1)), 0.9) + p["fopt"]


def step_ellipsoid(p, x, u):
    """f7, step ellipsoidal: `0.1 max(|zh_1| / 1e4, sum 10^(2(i-1)/(D-1)) z_i^2) +
    f_pen(x) + fopt`, `zh = Lambda^10 R (x - xopt)` (u), `z = Q round(zh)` with
    `round(zh_i) = floor(0.5 + zh_i)` where `|zh_i| > 0.5`, else `floor(0.5 + 10 zh_i)
    / 10` (COCO: R and Q swapped against the text's names, seeds rseed and rseed+1e6)."""
    r = jnp.where(jnp.abs(u) > 0.5, jnp.floor(u + 0.5), jnp.floor(10.0 * u + 0.5) / 10.0)
    z = _matvec(r, p["R"])
    core = jnp.maximum(jnp.abs(u[..., 0]) * 1.0e-4, _weighted_squares(z, p["w"]))
    return 0.1 * core + f_pen(x) + p["fopt"]


def rosenbrock(p, x, u):
    """f8 (`z = max(1, sqrt(D)/8) (x - xopt) + 1`, COCO's xopt scaled by 0.75) and f9
    (`z = max(1, sqrt(D)/8) R x + 1/2`), Rosenbrock: `sum 100 (z_i^2 - z_{i+1})^2 +
    (z_i - 1)^2 + fopt`."""
    return _rosenbrock(u) + p["fopt"]


def discus(p, x, u):
    """f11, discus: `1e6 z_1^2 + sum_{i>1} z_i^2 + fopt`, `z = T_osz(R (x - xopt))`."""
    z = t_osz(u)
    return 1.0e6 * z[..., 0] * z[..., 0] + jnp.sum(z[..., 1:] ** 2, axis=-1) + p["fopt"]


def bent_cigar(p, x, u):
    """f12, bent cigar: `z_1^2 + 1e6 sum_{i>1} z_i^2 + fopt`, `z = R T_asy^0.5(R (x -
    xopt))` (COCO draws this xopt from the seed rseed + 1e6)."""
    z = _matvec(t_asy(u, p["asy"]), p["R"])
    return z[..., 0] * z[..., 0] + jnp.sum(1.0e6 * z[..., 1:] * z[..., 1:], axis=-1) + p["fopt"]


def sharp_ridge(p, x, u):
    """f13, sharp ridge: `z_1^2 + 100 sqrt(sum_{i>1} z_i^2) + fopt`, `z = Q Lambda^10 R
    (x - xopt)`."""
    ridge = 100.0 * jnp.sqrt(jnp.sum(u[..., 1:] * u[..., 1:], axis=-1))
    return ridge + u[..., 0] * u[..., 0] + p["fopt"]


def different_powers(p, x, u):
    """f14, different powers: `sqrt(sum |z_i|^(2 + 4 (i-1)/(D-1))) + fopt`, `z = R (x -
    xopt)`."""
    return jnp.sqrt(jnp.sum(jnp.power(jnp.abs(u), p["e"]), axis=-1)) + p["fopt"]


def rastrigin_rotated(p, x, u):
    """f15, rotated Rastrigin: `z = R Lambda^10 Q T_asy^0.2(T_osz(R (x - xopt)))`."""
    return _rastrigin(_matvec(t_asy(t_osz(u), p["asy"]), p["M"])) + p["fopt"]


def weierstrass(p, x, u):
    """f16, Weierstrass: `10 (1/D sum_i sum_k a_k cos(2 pi b_k (z_i + 1/2)) - f0)^3 +
    10/D f_pen(x) + fopt`, a_k = 2^-k, b_k = 3^k, k = 0..11, `z = R Lambda^(1/100) Q
    T_osz(R (x - xopt))`."""
    n = u.shape[-1]
    z = _matvec(t_osz(u), p["M"])
    ak = jnp.asarray(np.array(WEIERSTRASS_AK), z.dtype)
    bk = jnp.asarray(np.array(WEIERSTRASS_BK), z.dtype)
    total = jnp.sum(jnp.cos(TWO_PI * (z[..., None] + 0.5) * bk) * ak, axis=(-2, -1))
    mean = total / n - WEIERSTRASS_F0
    return 10.0 * (mean * mean * mean) + p["fopt"] + 10.0 / n * f_pen(x)


def schaffers(p, x, u):
    """f17 (condition 10) and f18 (1000, the seeds of f17), Schaffers F7: `(1/(D-1) sum
    sqrt(s_i) + sqrt(s_i) sin^2(50 s_i^0.2))^2 + 10 f_pen(x) + fopt`, `s_i = sqrt(z_i^2
    + z_{i+1}^2)`, `z = Lambda^cond Q T_asy^0.5(R (x - xopt))`; COCO computes
    `pow(t, 0.25) (1 + sin^2(50 pow(t, 0.1)))` with `t = s_i^2`."""
    n = u.shape[-1]
    z = _matvec(t_asy(u, p["asy"]), p["M"])
    t = z[..., :-1] * z[..., :-1] + z[..., 1:] * z[..., 1:]
    sn = jnp.sin(50.0 * jnp.power(t, 0.1))
    mean = jnp.sum(jnp.power(t, 0.25) * (1.0 + sn * sn), axis=-1) / (n - 1.0)
    return mean * mean + p["fopt"] + 10.0 * f_pen(x)


def griewank_rosenbrock(p, x, u):
    """f19, composite Griewank-Rosenbrock F8F2: `10/(D-1) sum (s_i/4000 - cos(s_i)) + 10
    + fopt`, `s_i = 100 (z_i^2 - z_{i+1})^2 + (z_i - 1)^2`, `z = max(1, sqrt(D)/8) R x +
    1/2` (COCO: `10 + 10 sum / (D - 1)`)."""
    n = u.shape[-1]
    a, b = u[..., :-1], u[..., 1:]
    c1, c2 = a * a - b, 1.0 - a
    s = 100.0 * c1 * c1 + c2 * c2
    return 10.0 + 10.0 * jnp.sum(s / 4000.0 - jnp.cos(s), axis=-1) / (n - 1.0) + p["fopt"]


def schwefel(p, x, u):
    """f20, Schwefel x sin(x): `-1/(100 D) sum z_i sin(sqrt|z_i|) + 4.189828872724339 +
    100 f_pen(z / 100) + fopt`, `xh = 2 sign(xopt) x` (u = sign x), `zh_1 = xh_1`, `zh_i
    = xh_i + 0.25 (xh_{i-1} - 2 |xopt_{i-1}|)`, `z = 100 (Lambda^10 (zh - 2|xopt|) +
    2|xopt|)`, `xopt = 4.2096874637 / 2 sign`, the signs from uniforms of rseed;
    COCO: `0.01 (f_pen_500(z) + 418.9828872724339 - sum / D)`."""
    n = u.shape[-1]
    y = 2.0 * u
    prev = y[..., :-1] - p["two_abs"][:-1]
    zh = jnp.concatenate([y[..., :1], y[..., 1:] + 0.25 * prev], axis=-1)
    z = 100.0 * (p["lam"] * (zh - p["two_abs"]) + p["two_abs"])
    excess = jnp.maximum(jnp.abs(z) - 500.0, 0.0)
    pen = jnp.sum(excess * excess, axis=-1)
    s = jnp.sum(z * jnp.sin(jnp.sqrt(jnp.abs(z))), axis=-1)
    return 0.01 * (pen + SCHWEFEL_CONST - s / n) + p["fopt"]


def _max_nonnegative(w):
    """`max(w, axis=-1)` of non-negative floats (NaN propagates), as the largest of their
    bit patterns read as integers, which order as the floats do: XLA:CPU fuses a float
    max with the peaks' sums that produce it into an unvectorised loop, 4x slower."""
    bits = jnp.int64 if w.dtype == jnp.float64 else jnp.int32
    top = jnp.max(jax.lax.bitcast_convert_type(w, bits), axis=-1)
    return jax.lax.bitcast_convert_type(top, w.dtype)


def gallagher(p, x, u):
    """f21 (101 peaks) and f22 (21 peaks), Gallagher's Gaussian peaks: `T_osz(10 -
    max_i w_i exp(-1/(2D) (Rx - y_i)^T C_i (Rx - y_i)))^2 + f_pen(x) + fopt`, u = R x,
    the peaks' `R y_i`, diagonals `C_i` and heights `w_i` from instances.py."""
    n = u.shape[-1]
    # Summed coordinate by coordinate, as C's loop: broadcast to (..., peaks, D) in one
    # expression, XLA recomputed the rotation for every peak (20x slower at D = 20).
    q = 0.0
    for j in range(n):
        d = u[..., j:j + 1] - p["peaks"][:, j]  # (..., peaks)
        q = q + p["scales"][:, j] * d * d
    g = t_osz(10.0 - _max_nonnegative(p["heights"] * jnp.exp(-0.5 / n * q)))
    return g * g + f_pen(x) + p["fopt"]


def katsuura(p, x, u):
    """f23, Katsuura: `10/D^2 prod_i (1 + i sum_j |2^j z_i - round(2^j z_i)| / 2^j)^(10
    / D^1.2) - 10/D^2 + f_pen(x) + fopt`, j = 1..32, `z = Q Lambda^100 R (x - xopt)`,
    `round(v) = floor(v + 0.5)`."""
    n = u.shape[-1]
    two = jnp.asarray(np.array([math.pow(2.0, j) for j in range(1, 33)]), u.dtype)
    v = two * u[..., None]
    frac = jnp.sum(jnp.abs(v - jnp.floor(v + 0.5)) / two, axis=-1)
    index = jnp.arange(1, n + 1, dtype=u.dtype)
    prod = jnp.prod(jnp.power(1.0 + index * frac, 10.0 / math.pow(n, 1.2)), axis=-1)
    return 10.0 / n / n * (-1.0 + prod) + p["fopt"] + f_pen(x)


def lunacek(p, x, xh, z):
    """f24, Lunacek bi-Rastrigin: `min(sum (xh_i - mu0)^2, D + s sum (xh_i - mu1)^2) +
    10 (D - sum cos(2 pi z_i)) + 1e4 f_pen(x) + fopt`, `xh = 2 sign(xopt) x`, `z = R
    Lambda^100 Q (xh - mu0)`, mu0 = 2.5, `s = 1 - 1/(2 sqrt(D + 20) - 8.2)`, `mu1 =
    -sqrt((mu0^2 - 1) / s)`; COCO's xopt is `mu0/2 sign`, the signs of Gaussians of
    rseed."""
    n, mu0 = x.shape[-1], LUNACEK_MU0
    s = 1.0 - 0.5 / (math.sqrt(n + 20.0) - 4.1)
    mu1 = -math.sqrt((mu0 * mu0 - 1.0) / s)
    sum1 = jnp.sum((xh - mu0) ** 2, axis=-1)
    sum2 = jnp.sum((xh - mu1) ** 2, axis=-1)
    sum3 = jnp.sum(jnp.cos(TWO_PI * z), axis=-1)
    return (jnp.minimum(sum1, 1.0 * n + s * sum2) + 10.0 * (n - sum3) + 1e4 * f_pen(x)
            + p["fopt"])


class Spec(NamedTuple):
    title: str
    maps: Tuple[Affine, ...]
    tail: Callable
    differentiable: bool = True


SPECS: Dict[int, Spec] = {
    1: Spec("Sphere", (SHIFTED,), sphere),
    2: Spec("Separable Ellipsoidal", (SHIFTED,), ellipsoid),
    3: Spec("Rastrigin", (SHIFTED,), rastrigin),
    4: Spec("Bueche-Rastrigin", (SHIFTED,), bueche_rastrigin),
    5: Spec("Linear Slope", (Affine(),), linear_slope),
    6: Spec("Attractive Sector", (MIXED,), attractive_sector),
    7: Spec("Step Ellipsoidal", (Affine(matrix="A", shift="xopt"),), step_ellipsoid,
            differentiable=False),
    8: Spec("Rosenbrock, original", (Affine(diag="scale", shift="xopt", offset=1.0),),
            rosenbrock),
    9: Spec("Rosenbrock, rotated", (Affine(matrix="M", offset=0.5),), rosenbrock),
    10: Spec("Ellipsoidal", (ROTATED,), ellipsoid),
    11: Spec("Discus", (ROTATED,), discus),
    12: Spec("Bent Cigar", (ROTATED,), bent_cigar),
    13: Spec("Sharp Ridge", (MIXED,), sharp_ridge),
    14: Spec("Different Powers", (ROTATED,), different_powers),
    15: Spec("Rastrigin, rotated", (ROTATED,), rastrigin_rotated),
    16: Spec("Weierstrass", (ROTATED,), weierstrass),
    17: Spec("Schaffers F7", (ROTATED,), schaffers),
    18: Spec("Schaffers F7, moderately ill-conditioned", (ROTATED,), schaffers),
    19: Spec("Composite Griewank-Rosenbrock F8F2", (Affine(matrix="M", offset=0.5),),
             griewank_rosenbrock),
    20: Spec("Schwefel x*sin(x)", (Affine(diag="sign"),), schwefel),
    21: Spec("Gallagher's Gaussian 101-me Peaks", (Affine(matrix="R"),), gallagher),
    22: Spec("Gallagher's Gaussian 21-hi Peaks", (Affine(matrix="R"),), gallagher),
    23: Spec("Katsuura", (MIXED,), katsuura, differentiable=False),
    24: Spec("Lunacek bi-Rastrigin", (Affine(diag="sign2"), MIXED), lunacek),
}


def local(spec: Spec) -> bool:
    """Whether f(x +/- delta_k e_k) is a local update of f(x): a separable tail on one
    diagonal first stage (f1-f5)."""
    return isinstance(spec.tail, Separable) and len(spec.maps) == 1 and not spec.maps[0].matrix


@dataclasses.dataclass(frozen=True)
class Objective:
    """The static objective of bbob f`function` (its instance data are the params)."""

    function: int

    def __call__(self, p, x):
        spec = SPECS[self.function]
        return spec.tail(p, x, *(m(p, x) for m in spec.maps))


@dataclasses.dataclass(frozen=True)
class Axis:
    """The static axis objective of a separable bbob f`function` (`local`): `(p, x,
    delta) -> f(x + delta_k e_k), f(x - delta_k e_k)` for every k, `(D,)` each.

    A step along e_k changes only row k of the function's statistics, so each
    perturbed value is the sums without row k plus row k at `x_k +/- delta_k`: O(D)
    per point instead of the O(D^2) of the 2D points. (A dataclass rather than a bound
    method: bound methods compare by the identity of their object, so every instance
    would have its own pytree structure and its own compiled program.)"""

    function: int

    def __call__(self, p, x, delta):
        spec = SPECS[self.function]
        tail, first = spec.tail, spec.maps[0]
        t, u = first.steps(p, delta), first(p, x)
        base = tail.stats(p, x, u)  # (D, m)
        rest = jnp.sum(base, axis=0) - base  # the sums without row k
        n = x.shape[-1]
        plus = tail.combine(p, n, rest + tail.stats(p, x + delta, u + t))
        minus = tail.combine(p, n, rest + tail.stats(p, x - delta, u - t))
        return plus, minus

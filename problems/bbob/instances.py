"""COCO's instance parameters of the bbob suite, derived on the host as COCO derives them.

Every (function, dimension, instance) of bbob has its own optimum value `fopt`, shift
`xopt`, rotations and function-specific constants, all drawn from one legacy
generator of the BBOB 2009 code (COCO's `suite_bbob_legacy_code.c`), seeded per
function and instance: `rseed = function + 10000 * instance` (functions 4 and 18 use
the seeds of 3 and 17). This module writes that derivation anew in NumPy and plain
Python floats, with the C code's order of operations, so that the parameters are the
same doubles COCO computes:

- `unif(n, seed)`: a Park-Miller minimal standard generator (Schrage's method,
  multiplier 16807, modulus 2^31 - 1) behind a 32-entry shuffle table (Bays-Durham),
  warmed up with 40 draws, divided by 2.147483647e9;
- `gauss(n, seed)`: Box-Muller on the `2n` uniforms `u` of one seed,
  `sqrt(-2 log u_i) cos(2 pi u_{n+i})`;
- `rotation(seed, dim)`: the Gaussian matrix `B[i, j] = g[j dim + i]`, orthonormalised
  column by column by modified Gram-Schmidt;
- `xopt(seed, dim)`: `8 floor(1e4 u) / 1e4 - 4` (0 replaced by -1e-5);
- `fopt(function, instance)`: `round(100 g1 / g2) / 100`, clipped to [-1000, 1000],
  from two Gaussians of the seeds `rseed` and `rseed + 1`.

The sums of the C code (Gram-Schmidt's dot products, the products of two rotations
and a diagonal) run left to right; `np.cumsum` accumulates in that order, so they are
rounded as in C (NumPy's `sum` and `@` use other orders). Scalars such as the
conditioning coefficients go through Python's `math`, i.e. the C library's `pow`,
`log`, `cos` and `sqrt`, as COCO's do.

`derive(function, dim, instance)` returns the arrays problems/bbob/functions.py reads
(as NumPy float64), and `best_parameter(...)` the minimiser COCO states for the
problem. The definitions are those of Hansen, Finck, Ros and Auger, "Real-parameter
black-box optimization benchmarking 2009: noiseless functions definitions" (INRIA
RR-6829), with the deviations of COCO's code that the docstrings of functions.py note.
"""

from __future__ import annotations

import math
from typing import Dict

import numpy as np

COCO_PI = 3.14159265358979323846  # coco.h's coco_pi
# Every seed the suite draws from stays below 2^31 - 1 up to this instance (the
# largest is rseed + 1000000 with rseed = 24 + 10000 * instance), the range of the
# generator's modulus.
MAX_INSTANCE = (2**31 - 2 - 1_000_000 - 24) // 10_000

# Function-specific constants of COCO's bbob code, named so a test can plant a wrong one.
SCHWEFEL_XOPT = 4.2096874637  # f20: |xopt_i| = 0.5 * this
SCHWEFEL_RAW_BEST = 420.96874633  # f20: the minimiser COCO states for its raw function
LUNACEK_MU0 = 2.5  # f24
GALLAGHER = {101: (10.0, 5.0, math.sqrt(1000.0)), 21: (9.8, 4.9, 1000.0)}  # peaks: b, c, cond_0


# ---------------------------------------------------------------------------------
# The legacy generators
# ---------------------------------------------------------------------------------
def _step(seed: int) -> int:
    """One Park-Miller step by Schrage's method, as the C code writes it."""
    tmp = seed // 127773  # C: (int) floor((double) seed / 127773), exact for these seeds
    seed = 16807 * (seed - tmp * 127773) - 2836 * tmp
    return seed + 2147483647 if seed < 0 else seed


def unif(n: int, seed: int) -> np.ndarray:
    """`n` uniform numbers in (0, 1] of COCO's `bbob2009_unif` for `seed`."""
    seed = max(abs(int(seed)), 1)
    table = [0] * 32
    for i in range(39, -1, -1):  # 40 warm-up draws; the last 32 fill the table
        seed = _step(seed)
        if i < 32:
            table[i] = seed
    current = table[0]
    out = np.empty(n)
    for i in range(n):
        seed = _step(seed)
        j = current // 67108865  # C: (int) floor((double) current / 67108865)
        current = table[j]
        table[j] = seed
        out[i] = current / 2.147483647e9
    out[out == 0.0] = 1e-99
    return out


def gauss(n: int, seed: int) -> np.ndarray:
    """`n` standard normal numbers of COCO's `bbob2009_gauss` (Box-Muller)."""
    u = unif(2 * n, seed)
    g = np.array([math.sqrt(-2 * math.log(u[i])) * math.cos(2 * COCO_PI * u[n + i])
                  for i in range(n)])
    g[g == 0.0] = 1e-99
    return g


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """`sum_k a_k b_k` accumulated left to right from 0, as C's loop."""
    return float(np.cumsum(a * b)[-1])


def rotation(seed: int, dim: int) -> np.ndarray:
    """COCO's `bbob2009_compute_rotation`: an orthogonal `(dim, dim)` matrix, B[row, col]."""
    b = gauss(dim * dim, seed).reshape(dim, dim).T.copy()  # B[i][j] = g[j * dim + i]
    for i in range(dim):
        for j in range(i):
            b[:, i] -= _dot(b[:, i], b[:, j]) * b[:, j]
        b[:, i] /= math.sqrt(_dot(b[:, i], b[:, i]))
    return b


def xopt(seed: int, dim: int) -> np.ndarray:
    """COCO's `bbob2009_compute_xopt`: a point of the grid 8e-4 Z - 4 in [-4, 4)."""
    x = 8 * np.floor(1e4 * unif(dim, seed)) / 1e4 - 4
    x[x == 0.0] = -1e-5
    return x


def rseed(function: int, instance: int) -> int:
    """The seed of a function's parameters (f4 and f18 share those of f3 and f17)."""
    base = {4: 3, 18: 17}.get(function, function)
    return base + 10000 * instance


def fopt(function: int, instance: int) -> float:
    """COCO's `bbob2009_compute_fopt`: the optimal value, a multiple of 0.01."""
    seed = rseed(function, instance)
    ratio = 100.0 * 100.0 * gauss(1, seed)[0] / gauss(1, seed + 1)[0]
    return min(1000.0, max(-1000.0, math.floor(ratio + 0.5) / 100.0))


# ---------------------------------------------------------------------------------
# Coefficients, with the C code's expressions for the exponents
# ---------------------------------------------------------------------------------
def powers(base: float, dim: int, scale: float = 1.0) -> np.ndarray:
    """`pow(base, scale * i / (dim - 1))`, i = 0..dim-1 (the conditioning diagonals)."""
    return np.array([math.pow(base, scale * i / (dim - 1.0)) for i in range(dim)])


def asymmetry(beta: float, dim: int) -> np.ndarray:
    """T_asy's `beta * i / (dim - 1)`: x_i > 0 maps to x_i^(1 + this * sqrt(x_i))."""
    return np.array([beta * i / (dim - 1.0) for i in range(dim)])


def rotated_scaled(r: np.ndarray, diag: np.ndarray, q: np.ndarray) -> np.ndarray:
    """`R diag(d) Q` summed over k left to right as COCO's loops: M[i, j] += R[i, k] d_k Q[k, j]."""
    m = np.zeros_like(r)
    for k in range(r.shape[0]):
        m += (r[:, k] * diag[k])[:, None] * q[k][None, :]
    return m


def _sorted_ranks(values: np.ndarray) -> np.ndarray:
    """The indices of `values` in increasing order (the C code's qsort of (value, index))."""
    return np.argsort(values, kind="stable")


# ---------------------------------------------------------------------------------
# Per-function parameters
# ---------------------------------------------------------------------------------
def derive(function: int, dim: int, instance: int) -> Dict[str, np.ndarray]:
    """The arrays of bbob f`function` at `dim`, `instance`: always `fopt` (0-d) and the
    function's own (see problems/bbob/functions.py for what each one is)."""
    seed = rseed(function, instance)
    p: Dict[str, np.ndarray] = {"fopt": np.asarray(fopt(function, instance))}
    rot = lambda offset=0: rotation(seed + offset, dim)  # noqa: E731
    shift = lambda offset=0: xopt(seed + offset, dim)  # noqa: E731
    f = function
    if f in (1, 2, 3, 4, 6, 7, 10, 11, 13, 14, 15, 16, 17, 18, 23):
        p["xopt"] = shift()
    if f == 2 or f == 10:
        p["w"] = powers(1.0e6, dim)
    if f == 3:
        p["asy"] = asymmetry(0.2, dim)
        p["lam"] = powers(10.0, dim, 0.5)
    if f == 4:
        x = p["xopt"]
        x[::2] = np.abs(x[::2])  # COCO's legacy code, not in the definitions' text
        fac = powers(math.sqrt(10.0), dim)
        p["fac"], p["fac_pos"] = fac, np.where(np.arange(dim) % 2 == 0, fac * 10.0, fac)
    if f == 5:
        bp = np.where(shift() < 0.0, -5.0, 5.0)
        s = np.where(bp > 0.0, 1.0, -1.0) * powers(math.sqrt(100.0), dim)
        p["bp"], p["s"], p["s5"] = bp, s, 5.0 * np.abs(s)
    if f in (6, 13, 15, 16, 23):
        base = {6: math.sqrt(10.0), 13: math.sqrt(10), 15: math.sqrt(10),
                16: 1.0 / math.sqrt(100.0), 23: math.sqrt(100)}[f]
        r = rot(1000000)
        p["M"] = rotated_scaled(r, powers(base, dim), rot())
        if f in (15, 16):
            p["R"] = r
    if f == 7:
        c1 = np.array([math.sqrt(math.pow(100 / 10.0, i / float(dim - 1))) for i in range(dim)])
        p["A"] = c1[:, None] * rot()
        p["R"] = rot(1000000)
        p["w"] = powers(100.0, dim)
    if f == 8:
        p["xopt"] = 0.75 * shift()
        p["scale"] = np.asarray(max(1.0, math.sqrt(dim) / 8.0))
    if f in (9, 19):
        p["M"] = max(1.0, math.sqrt(dim) / 8.0) * rot()
    if f in (10, 11, 14):
        p["R"] = rot(1000000)
    if f == 12:
        p["xopt"] = shift(1000000)
        p["R"] = rot(1000000)
        p["asy"] = asymmetry(0.5, dim)
    if f == 14:
        p["e"] = np.array([2.0 + 4.0 * i / (dim - 1.0) for i in range(dim)])
    if f == 15:
        p["asy"] = asymmetry(0.2, dim)
    if f in (17, 18):
        cond = 10.0 if f == 17 else 1000.0
        lam = np.array([math.pow(math.sqrt(cond), 1.0 * i / (dim - 1.0)) for i in range(dim)])
        p["R"] = rot(1000000)
        p["M"] = rot() * lam[:, None]
        p["asy"] = asymmetry(0.5, dim)
    if f == 20:
        sign = np.where(unif(dim, seed) < 0.5, -1.0, 1.0)
        p["sign"] = sign
        p["xopt"] = sign * 0.5 * SCHWEFEL_XOPT
        p["two_abs"] = 2.0 * np.abs(p["xopt"])
        p["lam"] = powers(10.0, dim, 0.5)
    if f in (21, 22):
        p.update(_gallagher(seed, dim, 101 if f == 21 else 21))
    if f == 24:
        sign = np.where(gauss(dim, seed) < 0.0, -1.0, 1.0)
        p["xopt"] = LUNACEK_MU0 * 0.5 * sign
        p["sign2"] = 2.0 * sign  # x_hat = 2 sign(xopt) x
        c1 = powers(math.sqrt(100.0), dim)
        # z = R diag(c1) Q (x_hat - mu0), one matrix for the first (linear) stage
        p["M"] = rotated_scaled(rot(1000000), c1, rot()) * p["sign2"][None, :]
    return p


def _gallagher(seed: int, dim: int, peaks: int) -> Dict[str, np.ndarray]:
    """f21 (101 peaks) and f22 (21 peaks): COCO's `f_gallagher_bbob_problem_allocate`."""
    b, c, cond0 = GALLAGHER[peaks]
    r = rotation(seed, dim)
    order = _sorted_ranks(unif(peaks - 1, seed))
    cond = np.array([cond0] + [math.pow(1000.0, order[i - 1] / float(peaks - 2))
                               for i in range(1, peaks)])
    heights = np.array([10.0] + [(i - 1) / float(peaks - 2) * (9.1 - 1.1) + 1.1
                                 for i in range(1, peaks)])
    scales = np.empty((peaks, dim))
    for i in range(peaks):
        ranks = _sorted_ranks(unif(dim, seed + 1000 * i))
        scales[i] = [math.pow(cond[i], ranks[j] / float(dim - 1) - 0.5) for j in range(dim)]
    y = (b * unif(dim * peaks, seed) - c).reshape(peaks, dim)  # peak j: y[j]
    local = np.zeros((peaks, dim))  # local[j] = R y_j, summed over k left to right
    for k in range(dim):
        local += r[:, k][None, :] * y[:, k][:, None]
    local[0] *= 0.8
    return {"R": r, "peaks": local, "scales": scales, "heights": heights,
            "xopt": 0.8 * y[0]}


def best_parameter(function: int, dim: int, instance: int) -> np.ndarray:
    """The minimiser COCO states (its `best_parameter`): `xopt` for most functions;
    the corner `5 sign(xopt)` for f5; `R^T 1 / (2 s)` for f9 and f19 (their z is
    `s R x + 1/2`, the optimum `z = 1`); `1.25 sign` for f24; for f20, the raw
    function's 420.96874633 carried back through the shifts and scalings (COCO's
    conditioning and z-hat leave it as it is), `4.2096874633 / 2 sign` up to rounding,
    where xopt is `4.2096874637 / 2 sign`."""
    p = derive(function, dim, instance)
    if function == 5:
        return p["bp"]
    if function == 20:
        return p["sign"] * ((SCHWEFEL_RAW_BEST / 100.0 - p["two_abs"]) + p["two_abs"]) / 2.0
    if function in (9, 19):
        scale = max(1.0, math.sqrt(dim) / 8.0)
        # f9 sums the columns of R, f19 those of s R (it scales R in place first)
        m = p["M"] if function == 19 else rotation(rseed(function, instance), dim)
        return np.array([float(np.cumsum(m[:, j])[-1]) for j in range(dim)]) / (2.0 * scale)
    return p["xopt"].copy()

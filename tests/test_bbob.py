"""problems.make("bbob", ...) against COCO's own C code, through `cocoex`.

Every function 1-24 in every dimension of COCO's suite (2, 3, 5, 10, 20, 40), for
instances 1-15 (all of them up to D = 10, a seeded sample of 5 at D = 20 and 40),
at seeded points: uniform in the box [-5, 5]^D, outside it (the penalty terms), at
COCO's optimum `best_parameter` and near it (1e-8 and 1e-3 away). The agreement is
measured against the size of the terms COCO adds, `|f - fopt| + |fopt|` (where `f` is
close to 0 because `f - fopt` is close to `-fopt`, `|f|` measures the cancellation,
not the evaluation), and must be within `RTOL` of it: 1e-12, except where float64
allows no better (about 4x what was measured over the whole grid, docs/bbob.md):

- f16 (Weierstrass, 1e-11) and f19 (Griewank-Rosenbrock, 2e-11): their cosines of
  arguments up to ~1e6 (f16's `2 pi 3^11 z`, f19's Rosenbrock terms) turn the last
  bit of the rotated point into ~1e-12 of the terms; COCO's own value moves by up to
  2.2e-12 (f16) and 4.6e-12 (f19) of them when x moves by one ulp, and the
  rotation's products are summed in another order here than in C;
- f23 (Katsuura, 5e-12): its 32 binary digits of every coordinate move COCO's own
  value by up to 1e-10 of the terms for one ulp of x.

At `best_parameter` the value is `fopt` exactly (f20, whose stated optimum
4.2096874633 / 2 and xopt 4.2096874637 / 2 both approximate the root, to 1e-14, as
COCO's own), and the stated optima and `fopt` are COCO's. A planted wrong constant must fail the
comparison. docs/bbob.md gives the agreement measured per function.
"""

import math
import os
import subprocess
import sys

import jax
import numpy as np
import pytest

import fast_compile
import problems
from problems.bbob import DIMS, FUNCTIONS, MAX_INSTANCE, best_parameter, instances
from problems.core import generic_axis_perturbations

cocoex = pytest.importorskip("cocoex")

RTOL = {16: 1e-11, 19: 2e-11, 23: 5e-12}
DEFAULT_RTOL = 1e-12
ALL_INSTANCES = tuple(range(1, 16))


def _instances(dim):
    """All of 1-15 up to D = 10; at D = 20 and 40, 1 and 4 more drawn per dimension."""
    if dim <= 10:
        return ALL_INSTANCES
    rng = np.random.default_rng(dim)
    return (1,) + tuple(int(i) for i in rng.choice(np.arange(2, 16), 4, replace=False))


@pytest.fixture(scope="module")
def suite():
    s = cocoex.Suite("bbob", "instances: 1-15", "dimensions: 2,3,5,10,20,40")
    yield s
    s.free()


# One program per (function, dimension), shared by its instances: the name and the
# optimum are the only static fields that change with the instance.
_evaluate = fast_compile.jit(lambda problem, x: problem(x))  # to 1e-12, not the last bit


def _values(problem, x):
    f = _evaluate(problem.replace(name="bbob", optimum=None), x)
    assert f.dtype == np.float64 and f.shape == x.shape[:1]
    return np.asarray(f)


def _points(function, dim, instance):
    rng = np.random.default_rng([function, dim, instance])
    best = best_parameter(function, dim, instance)
    return np.vstack([
        rng.uniform(-5.0, 5.0, (8, dim)),
        rng.uniform(-6.0, 6.0, (2, dim)),  # may leave the box: the penalties
        best,
        best + 1e-8 * rng.normal(size=dim),
        best + 1e-3 * rng.normal(size=dim),
    ])


def worst_ratio(suite, function, dims=DIMS, which=_instances):
    """Over the dimensions and their instances: the largest `|ours - COCO| / (rtol
    (|f - fopt| + |fopt|))` (<= 1 passes) and where it was reached."""
    rtol = RTOL.get(function, DEFAULT_RTOL)
    worst = (0.0, None)
    for dim in dims:
        for instance in which(dim):
            problem = problems.make("bbob", function, dim=dim, instance=instance)
            x = _points(function, dim, instance)
            ours = _values(problem, x)
            coco = suite.get_problem_by_function_dimension_instance(function, dim, instance)
            ref = np.array([coco(xi) for xi in x])
            coco.free()
            scale = np.abs(ref - problem.optimum) + abs(problem.optimum)
            ratio = np.abs(ours - ref) / (rtol * scale)
            k = int(np.argmax(ratio))
            if not ratio[k] <= worst[0]:  # NaN counts as the worst
                worst = (float(ratio[k]), (dim, instance, k, float(ours[k]), float(ref[k])))
    return worst


@pytest.mark.parametrize("function", FUNCTIONS)
def test_matches_cocoex(suite, function):
    ratio, where = worst_ratio(suite, function)
    assert ratio <= 1.0, (function, ratio, where)


@pytest.mark.parametrize("function", FUNCTIONS)
def test_optimum_is_cocos(suite, function, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # cocoex prints its best parameter to a file here
    for dim in (2, 10, 40):
        for instance in (1, 8):
            problem = problems.make("bbob", function, dim=dim, instance=instance)
            best = best_parameter(function, dim, instance)
            coco = suite.get_problem_by_function_dimension_instance(function, dim, instance)
            coco._best_parameter("print")  # "%.16f" each
            stated = np.loadtxt(tmp_path / "._bbob_problem_best_parameter.txt", ndmin=1)
            ref = coco(best)
            coco.free()
            np.testing.assert_allclose(best, stated, rtol=0, atol=1e-15)
            ours = _values(problem, best[None])[0]
            assert problem.optimum == instances.fopt(function, instance)
            assert math.isclose(problem.optimum * 100.0, round(problem.optimum * 100.0),
                                abs_tol=1e-9)  # a multiple of 0.01
            if function == 20:  # the root to 1e-10
                assert abs(ours - problem.optimum) <= 1e-14
                assert abs(ref - problem.optimum) <= 1e-14
            else:
                assert ours == problem.optimum == ref, (dim, instance, ours, ref)


@pytest.mark.parametrize("name, value, function", [
    ("SCHWEFEL_XOPT", 4.2096874633, 20),  # f20's constant written as its other one
    ("LUNACEK_MU0", 2.25, 24),
], ids=["schwefel-xopt", "lunacek-mu0"])
def test_planted_wrong_constant_fails(suite, monkeypatch, name, value, function):
    assert worst_ratio(suite, function, dims=(5,), which=lambda d: (1,))[0] <= 1.0
    monkeypatch.setattr(instances, name, value)
    assert worst_ratio(suite, function, dims=(5,), which=lambda d: (1,))[0] > 1.0


def test_planted_wrong_gallagher_peak_fails(suite, monkeypatch):
    monkeypatch.setitem(instances.GALLAGHER, 101, (9.8, 4.9, math.sqrt(1000.0)))  # f22's
    assert worst_ratio(suite, 21, dims=(3,), which=lambda d: (2,))[0] > 1.0


# checked to 1e-13 of the terms, not to the last bit: compiled cheaply
_axis = fast_compile.jit(lambda p, x, d: p.axis_perturbations(x, d))
_points_axis = fast_compile.jit(lambda p, x, d: generic_axis_perturbations(p, x, d))


@pytest.mark.parametrize("function", FUNCTIONS)
def test_structured_axis_path(function):
    """f1-f5 (separable) update one coordinate's term per perturbed point; their values
    are those of the 2D explicit points. The others have no structured path."""
    p = problems.make("bbob", function, dim=5)
    if function > 5:
        assert p.axis_objective is None
        return
    for dim in (2, 5, 40):
        p = problems.make("bbob", function, dim=dim, instance=dim)
        rng = np.random.default_rng(dim)
        x = rng.uniform(-6.0, 6.0, (4, dim))  # outside the box too: the penalty of f4
        x[0] = best_parameter(function, dim, dim)
        delta = rng.uniform(1e-7, 0.7, dim)
        delta[1] = 0.0  # no step: f(x) itself
        got = np.asarray(_axis(p, x, delta))
        want = np.asarray(_points_axis(p.replace(axis_objective=None), x, delta))
        scale = np.abs(want - p.optimum) + abs(p.optimum)
        assert np.all(np.abs(got - want) <= 1e-13 * scale), (dim, np.abs(got - want) / scale)
        np.testing.assert_allclose(got[:, :, 1], np.asarray(p(x))[None, :].repeat(2, 0),
                                   rtol=1e-13)


def test_seeds_and_generators():
    """The legacy generator's first numbers (Park-Miller from seed 1 behind the shuffle
    table) and the derivations' invariants."""
    u = instances.unif(5, 1)
    assert np.all((u > 0) & (u <= 1)) and len(set(u)) == 5
    np.testing.assert_array_equal(instances.unif(5, -1), u)  # |seed|
    np.testing.assert_array_equal(instances.unif(5, 0), u)  # seed < 1 is 1
    r = instances.rotation(12345, 7)
    np.testing.assert_allclose(r.T @ r, np.eye(7), atol=1e-14)
    x = instances.xopt(10001, 40)
    assert np.all((x >= -4) & (x < 4))
    np.testing.assert_allclose((x + 4) / 8e-4, np.round((x + 4) / 8e-4), atol=1e-6)
    assert instances.rseed(4, 3) == 30003 and instances.rseed(18, 1) == 10017
    assert instances.fopt(18, 5) == instances.fopt(17, 5)  # f18 has f17's seeds


@pytest.mark.parametrize("function", [3, 16])  # with and without an axis objective
def test_batched_jit_and_vmap(function):
    p = problems.make("bbob", function, dim=10, instance=3)
    x = np.random.default_rng(0).uniform(-5, 5, (4, 3, 10))
    f = p(x)
    assert f.shape == (4, 3) and f.dtype == np.float64
    flat = jax.jit(jax.vmap(lambda xi: p(xi)))(x.reshape(12, 10))
    np.testing.assert_allclose(np.asarray(flat).reshape(4, 3), f, rtol=1e-13)
    # the instances differ in their leaves only: one structure, one compiled program
    q = problems.make("bbob", function, dim=10, instance=4)
    strip = lambda prob: prob.replace(name="", optimum=None)  # noqa: E731
    assert (jax.tree_util.tree_structure(strip(p)) == jax.tree_util.tree_structure(strip(q)))
    assert p.optimum != q.optimum and "i3" in p.name and "i4" in q.name


def test_registry_and_instance_validation():
    p = problems.make("bbob", 3, dim=5)
    assert p.suite == "bbob" and p.optimum == instances.fopt(3, 1) and "i1" in p.name
    np.testing.assert_array_equal(p.lower, -5.0)
    np.testing.assert_array_equal(p.upper, 5.0)
    members = list(problems.suite("bbob", dim=2, instance=4))
    assert [m.function for m in members] == list(range(1, 25))
    assert all("i4" in m.name for m in members)
    for bad in (0, -1, MAX_INSTANCE + 1, 1.0, "2", True, None):
        with pytest.raises(ValueError, match=rf"instance must be an int in 1\.\.{MAX_INSTANCE}") as e:
            problems.make("bbob", 1, dim=2, instance=bad)
        assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="bad problem option"):
        problems.make("bbob", 1, dim=2, seed=3)
    with pytest.raises(ValueError, match="unsupported dimension"):
        problems.make("bbob", 1, dim=4)
    with pytest.raises(ValueError, match="unsupported function"):
        problems.make("bbob", 25, dim=2)


_FLOAT32 = """
import numpy as np, problems
x = np.random.default_rng(0).uniform(-5.0, 5.0, (3, 10)).astype(np.float32)
for f in range(1, 25):
    v = np.asarray(problems.make("bbob", f, dim=10)(x))
    assert v.dtype == np.float32 and np.all(np.isfinite(v)), (f, v)
print("ok")
"""


def test_float32_values_are_finite():
    """Without x64 every function evaluates in float32 to finite values (T_osz of f6's
    and f21's f values, up to ~1e7, once overflowed)."""
    done = subprocess.run([sys.executable, "-c", _FLOAT32], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "XLA_FLAGS": fast_compile.xla_flags()})
    assert done.returncode == 0 and "ok" in done.stdout, done.stderr[-2000:]

"""CEC suites: optimum = bias, structured axis perturbations = generic path, NaN in ->
NaN out, for every function and dimension; registry errors; withdrawn F2.

One compiled program per (function, dimension) evaluates all the checks at once,
compiled cheaply (fast_compile.py): the checks hold to 1e-9 and 1e-12 relative, not
to the last bit.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fast_compile
import problems
from problems.cec import cec2020
from problems.core import generic_axis_perturbations

ALL = [("cec2017", f) for f in problems.functions("cec2017")] + [
    ("cec2020", f) for f in problems.functions("cec2020")
]


@fast_compile.jit
def _all_paths(problem, x, delta):
    f = problem(x)
    fp, fm = problem.axis_perturbations(x, delta)
    gp, gm = generic_axis_perturbations(problem, x, delta)
    return f, fp, fm, gp, gm


def _first_shift(p):
    return np.asarray(p.params["o"] if "o" in p.params else p.params["O"][0])


@pytest.mark.parametrize("suite,function", ALL, ids=[f"{s}-F{f}" for s, f in ALL])
def test_optimum_axis_paths_and_nan(suite, function):
    rng = np.random.default_rng(function)
    for dim in problems.dims(suite):
        nan_everywhere = suite == "cec2020" and function == 7 and dim == 5  # as the C code
        # make() refuses F7 at D = 5 (tests/test_bad_input.py); its builder is checked here
        p = cec2020.build(7, 5) if nan_everywhere else problems.make(suite, function, dim=dim)
        x = np.stack(
            [_first_shift(p), np.full(dim, np.nan), *rng.uniform(-100.0, 100.0, (2, dim))]
        )
        x[1, 0] = 3.0  # NaN in (most coordinates) -> NaN out
        delta = jnp.asarray(rng.uniform(0.1, 2.0, dim))
        f, fp, fm, gp, gm = map(np.asarray, _all_paths(p, jnp.asarray(x), delta))
        where = f"{p.name} D={dim}"
        if nan_everywhere:
            assert np.all(np.isnan(f)) and np.all(np.isnan(fp)) and np.all(np.isnan(gp)), where
            continue
        # f(optimum) = bias, except CEC2017 F9 whose minimum is not at the shift
        if suite == "cec2017" and function == 9:
            assert f[0] > p.optimum, where
        else:
            assert abs(f[0] - p.optimum) <= 1e-9 * p.optimum, (where, f[0])
        assert np.isnan(f[1]) and np.all(np.isnan(fp[1])) and np.all(np.isnan(fm[1])), where
        assert np.all(np.isfinite(f[2:])), where
        for a, b in ((fp, gp), (fm, gm)):
            rel = np.abs(a[2:] - b[2:]) / np.abs(b[2:])
            assert np.all(rel <= 1e-12), (where, rel.max())


def test_unsupported_function_and_dimension():
    with pytest.raises(ValueError, match=r"supported: \[1, 2, 3"):
        problems.make("cec2017", 31, dim=10)
    with pytest.raises(ValueError, match=r"supported: \[10, 30, 50, 100\]"):
        problems.make("cec2017", 5, dim=20)
    with pytest.raises(ValueError, match=r"supported: \[5, 10, 15, 20, 30, 50, 100\]"):
        problems.make("cec2020", 3, dim=2)
    with pytest.raises(ValueError, match=r"supported: \[1, 2, .*10\]"):
        problems.make("cec2020", 11, dim=10)


def test_wrong_shape_fails_at_trace_time():
    p = problems.make("cec2017", 5, dim=10)
    with pytest.raises(ValueError, match="D=10"):
        p(jnp.zeros(30))
    with pytest.raises(ValueError, match="D=10"):
        jax.jit(lambda q, x: q(x))(p, jnp.zeros((4, 11)))


def test_withdrawn_f2_and_suite_iteration():
    p = problems.make("cec2017", 2, dim=10)
    assert p.withdrawn and p.optimum == 200.0
    numbers = [q.function for q in problems.suite("cec2017", dim=10)]
    assert numbers == [1] + list(range(3, 31))
    assert not any(q.withdrawn for q in problems.suite("cec2017", dim=10))
    assert [q.function for q in problems.suite("cec2020", dim=5)] == [1, 2, 3, 4, 5, 6, 8, 9, 10]
    q = problems.make("cec2020", 3, dim=10)
    assert (q.suite, q.function, q.dim, q.optimum) == ("cec2020", 3, 10, 700.0)
    assert np.all(np.asarray(q.lower) == -100.0) and np.all(np.asarray(q.upper) == 100.0)

"""Boxes whose width overflows are refused, and the evaluation counters cannot wrap."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fast_compile
import problems
from edmo_jax import edmo
from edmo_jax.core import accounting, loop


@pytest.mark.parametrize("dtype, bound", [(np.float64, 1e308), (np.float32, 3e38)])
def test_a_box_whose_width_overflows_is_refused(dtype, bound):
    lower, upper = np.full(3, -bound, dtype), np.full(3, bound, dtype)
    with pytest.raises(ValueError, match="width upper - lower must be a finite number"):
        problems.Problem(lambda p, x: jnp.sum(x ** 2), (), jnp.asarray(lower),
                         jnp.asarray(upper))
    half = np.full(3, bound / 4, dtype)  # a wide box that fits is accepted
    problems.Problem(lambda p, x: jnp.sum(x ** 2), (), jnp.asarray(-half), jnp.asarray(half))


def test_counters_are_int64_under_x64():
    problem = problems.from_function(lambda x: jnp.sum(x ** 2), -np.ones(2), np.ones(2))
    res = fast_compile.jit(edmo.run)(jax.random.key(0), problem,
                                     edmo.preset("DMO", pop_size=6, max_iters=2))
    for counts in (res.n_evals, res.evals, res.evals_by_phase):
        assert counts.dtype == jnp.int64


def test_a_budget_the_counters_cannot_hold_is_refused(monkeypatch):
    """Without x64 the counters are int32: max_evals above 2^31 - 1 would wrap."""
    config = edmo.Config(pop_size=10, max_evals=2**40)  # made under x64: accepted
    monkeypatch.setattr(loop, "count_dtype", lambda: np.dtype(np.int32))
    problem = problems.make("cec2017", 1, dim=10)
    with pytest.raises(ValueError, match=r"max_evals must be at most 2147483647 .*int32"):
        edmo.run(jax.random.key(0), problem, config)
    with pytest.raises(ValueError, match="max_evals must be at most"):
        edmo.Config(pop_size=10, max_evals=2**40)


def test_int64_counters_leave_the_schedules_as_they_were():
    """The schedules read `t / T` with an int32 iteration counter (float32), and
    `evals / max_evals` as the sum of int32 per-phase counts divided by the budget
    (the default int and float: float64 under x64), as before the counters were
    int64: no result changes."""
    used = np.array([1, 7, 12345, 2 ** 24 + 1, 2 ** 31 - 1])
    fraction = accounting.used_fraction(jnp.asarray(used, jnp.int64), 300000)
    assert fraction.dtype == jnp.float64  # the tests run under x64
    as_before = jnp.sum(jnp.asarray(used, jnp.int32)[:, None], axis=1) / 300000
    np.testing.assert_array_equal(fraction, as_before)
    assert as_before.dtype == fraction.dtype
    tracker = accounting.new_tracker(3, 2, jnp.float64)
    assert tracker.iteration.dtype == jnp.int32
    assert (tracker.iteration / 7).dtype == jnp.float32
    with pytest.raises(ValueError, match=r"max_iters must be an int in \[1, 2\*\*31\)"):
        edmo.Config(max_iters=2 ** 31)

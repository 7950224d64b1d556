"""Ask/tell (`edmo_jax.core.asktell`): a caller's own loop, against `run`.

The mechanism is a replay of the algorithm's own `init` and `step`, so nothing
may differ from `run` but the programs that compute it: the counts, evaluations
and budget stop are equal exactly. With the JAX objective the values are equal
bit for bit to `jax.jit(run)(key, problem, config)` (`accounting.materialised`:
the objective reads the points asked, in `run` too; the sites take the problem and
config as arguments, as that `run` does). With a NumPy objective: 1e-9.
"""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fast_compile
import problems
from edmo_jax import algorithms

D = 3
ALGORITHMS = ["EDMO", "DMO", "CMA-ES", "L-SHADE", "jSO"]
LOWER, UPPER = -5.0 * np.ones(D), 5.0 * np.ones(D)


def _numpy_sphere(x):
    return np.sum((np.asarray(x) - 0.5) ** 2, axis=-1)


SPHERE = problems.from_function(lambda x: jnp.sum((x - 0.5) ** 2), LOWER, UPPER)


def _drive(opt, key, objective, limit=None, population=None):
    """The caller's loop: evaluate the counted rows only; returns (state, rows sent).
    Several keys: the runs' counted rows of every ask, in one call."""
    state, sent = opt.init(key, population), 0
    while not opt.done(state) and (limit is None or sent < limit):
        (x, counted), state = opt.ask(state)
        x, counted = np.asarray(x), np.asarray(counted)
        f = np.full(counted.shape, np.nan)
        if counted.any():
            f[counted] = np.asarray(objective(x[counted]))
        sent += int(counted.sum())
        state = opt.tell(state, x, f)
    return state, sent


@functools.lru_cache(maxsize=None)
def _ask_tell(name, plain=False, **budget):
    """One AskTell per algorithm and budget, its sites compiled once for the tests
    here (a replay reads the box, never the objective: one serves every objective);
    `plain`: compiled as the library compiles (XLA's defaults), for the tests that
    compare it with `run` bit for bit, else with the tests' cheaper options."""
    algorithm = algorithms.get(name)
    config = algorithm.config(pop_size=10, **(budget or dict(max_iters=5)))
    options = None if plain else fast_compile.OPTIONS
    return algorithm.ask_tell(problems.box(LOWER, UPPER), config, compiler_options=options)


def _fields(result):
    return {k: v for k, v in result._asdict().items() if v is not None}


def _assert_equal_to(result, expected, rtol):
    for field, value in _fields(expected).items():
        got = getattr(result, field)
        if jnp.issubdtype(jnp.asarray(value).dtype, jnp.integer):
            np.testing.assert_array_equal(got, value, err_msg=field)  # counts: exact
        elif rtol == 0.0:
            np.testing.assert_array_equal(got, value, err_msg=field)  # bit for bit
        else:
            np.testing.assert_allclose(np.asarray(got, float), np.asarray(value, float),
                                       rtol=rtol, atol=rtol, err_msg=field)


@pytest.mark.parametrize("name", ALGORITHMS)
def test_ask_tell_is_run_with_the_jax_objective(name):
    opt, key = _ask_tell(name, plain=True), jax.random.key(7)
    state, sent = _drive(opt, key, jax.jit(SPHERE.__call__))
    expected = jax.jit(opt.module.run)(key, SPHERE, opt.config)
    _assert_equal_to(opt.result(state), expected, 0.0)
    assert sent == int(expected.n_evals) and int(state.inner.tracker.iteration) == 5


@pytest.mark.parametrize("name", ALGORITHMS)
def test_ask_tell_with_a_numpy_objective_is_run_to_rounding(name):
    opt, key = _ask_tell(name), jax.random.key(11)
    result = opt.result(_drive(opt, key, _numpy_sphere)[0])
    expected = fast_compile.jit(opt.module.run)(key, SPHERE, opt.config)
    _assert_equal_to(result, expected, 1e-9)


@pytest.mark.parametrize("name", ["DMO", "CMA-ES"])
def test_an_evaluation_budget_stops_ask_tell_where_it_stops_run(name):
    """The host is sent exactly the evaluations `run` counts, never past the budget,
    and the result (its final population included) is `run`'s."""
    opt, key = _ask_tell(name, max_evals=97), jax.random.key(5)
    state, sent = _drive(opt, key, _numpy_sphere)
    result = opt.result(state)
    expected = fast_compile.jit(opt.module.run)(key, SPHERE, opt.config)
    assert sent == int(result.n_evals) == int(expected.n_evals) <= 97
    _assert_equal_to(result, expected, 1e-9)


RUN_KEYS = jax.random.split(jax.random.key(13), 3)


@pytest.mark.parametrize("name", ["EDMO", "DMO"])
def test_runs_driven_together_are_the_vmapped_run(name):
    """`init` of several keys drives the runs together: every ask is the runs' points
    `(R, B, D)`, evaluated in one call (DMO: the JAX objective, EDMO: NumPy), and the
    result is `run` vmapped over the keys, to rounding: vmapped programs round
    otherwise than single runs (EDMO's vmapped `run` is not its single runs bit for
    bit, and on this sphere with 4 other keys its runs driven together parted from
    it by up to 2e-10 after five iterations)."""
    opt = _ask_tell(name)
    vmapped = fast_compile.jit(jax.vmap(opt.module.run, in_axes=(0, None, None)))
    objective = jax.jit(jax.vmap(SPHERE.__call__)) if name == "DMO" else _numpy_sphere
    state, sent = _drive(opt, RUN_KEYS, objective)
    result, expected = opt.result(state), vmapped(RUN_KEYS, SPHERE, opt.config)
    _assert_equal_to(result, expected, 1e-9)
    assert result.curve.shape == (len(RUN_KEYS), 5) and sent == int(expected.n_evals.sum())


def test_runs_driven_together_share_or_split_a_warm_start_and_stop_at_the_budget():
    """A population `(n, D)` warm-starts every run, `(R, n, D)` each its own; under an
    evaluation budget each run stops where its `run` stops; wrong shapes are refused."""
    opt = _ask_tell("CMA-ES", max_evals=97)
    vmapped = fast_compile.jit(jax.vmap(opt.module.run, in_axes=(0, None, None, 0)))
    own = np.asarray(jax.random.uniform(jax.random.key(2), (len(RUN_KEYS), 10, D),
                                        minval=-5.0, maxval=5.0))
    for population in (own[0].tolist(), own):  # a nested list too
        state, _ = _drive(opt, RUN_KEYS, _numpy_sphere, population=population)
        expected = vmapped(RUN_KEYS, SPHERE, opt.config,
                           np.broadcast_to(population, own.shape))
        _assert_equal_to(opt.result(state), expected, 1e-9)
        assert np.all(np.asarray(opt.result(state).n_evals) == 97)
    with pytest.raises(ValueError, match=r"\(n, D\), shared, or \(3, n, D\)"):
        opt.init(RUN_KEYS, own[:2])
    with pytest.raises(ValueError, match=r"rows \[13\] lie outside the box"):
        opt.init(RUN_KEYS, np.where(np.arange(30)[:, None] == 13, 9.0, own.reshape(30, D))
                 .reshape(own.shape))  # checked on the host, as run checks it
    with pytest.raises(ValueError, match=r"R >= 1 keys, jax.random.split\(key, R\)"):
        opt.init(jax.random.split(jax.random.key(0), 0))
    (x, _), state = opt.ask(opt.init(RUN_KEYS))
    with pytest.raises(ValueError, match=r"one value per point asked, shape \(3, 10\)"):
        opt.tell(state, x, np.zeros(10))


def test_each_bad_tell_is_one_line():
    opt = _ask_tell("DMO")
    state = opt.init(jax.random.key(0))
    with pytest.raises(ValueError, match="tell before ask"):
        opt.tell(state, np.zeros((1, D)), np.zeros(1))
    (x, _), state = opt.ask(state)
    f = _numpy_sphere(x)
    cases = {
        "one value per point": (x, f[:-1]),
        "points of shape": (np.asarray(x)[:-1], f[:-1]),
        "real values": (x, f.astype(complex)),
        "non-finite points": (np.where(np.eye(len(x), D, dtype=bool), np.nan, x), f),
        "other than those of the last ask": (np.asarray(x) * 0.5, f),
    }
    for words, (points, values) in cases.items():
        with pytest.raises(ValueError, match=words) as err:
            opt.tell(state, points, values)
        assert "\n" not in str(err.value)
    told = opt.tell(state, x, f)
    with pytest.raises(ValueError, match="tell before ask"):
        opt.tell(told, x, f)  # the same tell again: out of order
    (x2, _), asked = opt.ask(told)
    with pytest.raises(ValueError, match="other than those of the last ask"):
        opt.tell(asked, x, f)  # the points of an earlier ask
    with pytest.raises(ValueError, match="not done"):
        opt.result(told)


def test_what_ask_tell_cannot_drive_is_refused_in_one_line():
    gd = algorithms.get("GD-Adam")
    opt = gd.ask_tell(SPHERE, gd.config(pop_size=4, max_iters=2))
    state = opt.init(jax.random.key(0))
    (x, _), state = opt.ask(state)  # init's population is a plain batch
    state = opt.tell(state, x, _numpy_sphere(x))
    with pytest.raises(ValueError, match="differentiates the objective"):
        opt.ask(state)
    with pytest.raises(ValueError, match="box with no objective"):
        jax.jit(problems.box(LOWER, UPPER).__call__)(np.zeros(D))
    gwca = algorithms.get("GWCA")  # moves its agents one by one in a lax.scan
    opt = gwca.ask_tell(SPHERE, gwca.config(pop_size=4, max_iters=2, reference_defects=True),
                        compiler_options=fast_compile.OPTIONS)
    for key in (jax.random.key(0), jax.random.split(jax.random.key(0), 2)):  # one run, two
        state = opt.init(key)
        (x, _), state = opt.ask(state)
        state = opt.tell(state, x, _numpy_sphere(x))
        with pytest.raises(ValueError, match="evaluates inside a loop of its own"):
            opt.ask(state)


def test_ask_and_tell_jit_as_the_caller_writes_them():
    """`jax.jit(opt.ask)` and `jax.jit(opt.tell)` give what the methods give."""
    algorithm = algorithms.get("DE")
    opt = algorithm.ask_tell(SPHERE, algorithm.config(pop_size=6, max_iters=2))
    ask, tell = jax.jit(opt.ask), jax.jit(opt.tell)
    state = plain = opt.init(jax.random.key(1))
    while not opt.done(state):
        (x, _), state = ask(state)
        (x_plain, _), plain = opt.ask(plain)
        np.testing.assert_array_equal(x, x_plain)
        f = jnp.asarray(_numpy_sphere(x))
        state, plain = tell(state, x, f), opt.tell(plain, x, f)
    np.testing.assert_array_equal(opt.result(state).curve, opt.result(plain).curve)


def test_an_ask_tell_made_again_finds_its_sites_compiled():
    """The compiled sites are shared by every AskTell of an algorithm (per compiler
    options; the problem and config are arguments): one made again, with another
    float setting and another box of the same shapes, compiles nothing and runs
    with its own values."""
    def compiled(*opts):  # programs compiled by the sites of these AskTells
        sites = {id(s): s for o in opts for runs in o._compiled.values() for s in runs}
        return sum(s._cache_size() for s in sites.values())

    opt = _ask_tell("DMO")
    first = opt.result(_drive(opt, jax.random.key(3), _numpy_sphere)[0])
    before = compiled(opt)
    again = algorithms.get("DMO").ask_tell(problems.box(2 * LOWER, 2 * UPPER),
                                           dataclasses.replace(opt.config, peep=3.0),
                                           compiler_options=fast_compile.OPTIONS)
    second = again.result(_drive(again, jax.random.key(3), _numpy_sphere)[0])
    assert before > 0 and compiled(opt, again) == before
    assert first.best_fitness != second.best_fitness  # its own values, not the first run's
    wide = problems.from_function(lambda x: jnp.sum((x - 0.5) ** 2), 2 * LOWER, 2 * UPPER)
    expected = fast_compile.jit(again.module.run)(jax.random.key(3), wide, again.config)
    _assert_equal_to(second, expected, 1e-9)

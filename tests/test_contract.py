"""The algorithm contract (edmo_jax/core/contract.py): an algorithm is one module and
one registry line. A planted module, registered by that one line, runs through the
registry, its derived `validate`, `n_iterations` and `evals_per_run`, a budget and
ask/tell; a module missing a declaration fails on import; `configs.register` takes
the float fields as the leaves."""

import dataclasses
import importlib
import sys
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import problems
from edmo_jax import algorithms
from edmo_jax.core import configs, contract

# Random search around each member: the smallest algorithm on the contract.
PLANTED = '''
import dataclasses
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp

from edmo_jax.core import accounting, configs, contract, loop, selection

PHASES = ("init", "sample")
INIT, SAMPLE = range(len(PHASES))


@dataclasses.dataclass(frozen=True)
class Config:
    pop_size: int = 10
    max_iters: int = 5
    max_evals: Optional[int] = None
    boundary: str = "clip"
    scale: float = 0.1

    def __post_init__(self):
        configs.check_config(self, positive=("scale",))


configs.register(Config)


class State(NamedTuple):
    population: jax.Array
    fitness: jax.Array
    tracker: accounting.Tracker


class Info(NamedTuple):
    accepted: jax.Array


def init(key, problem, config, population=None):
    x, f, tracker = loop.initial_population(key, problem, config.pop_size, len(PHASES),
                                            INIT, config.max_evals, population)
    return State(x, f, tracker)


def step(state, key, problem, config):
    width = problem.upper - problem.lower
    x = state.population + config.scale * width * jax.random.normal(
        key, state.population.shape, state.population.dtype)
    x = jnp.clip(x, problem.lower, problem.upper)
    f, tracker = accounting.evaluate(problem, state.tracker, x, SAMPLE, config.max_evals)
    x, f, accept = selection.greedy(state.population, state.fitness, x, f)
    return State(x, f, tracker), Info(jnp.sum(accept))


init_evals = contract.pop_size
evals_per_iteration = contract.pop_size
'''
D = 3
SPHERE = problems.from_function(lambda x: jnp.sum(x**2), -np.ones(D), np.ones(D))


def _plant(tmp_path, monkeypatch, name, source):
    (tmp_path / f"{name}.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, name, raising=False)
    monkeypatch.setitem(algorithms.BASELINES, name.upper(), name)  # the one registry line
    return name.upper()


def test_one_module_and_one_registry_line_make_an_algorithm(tmp_path, monkeypatch):
    name = _plant(tmp_path, monkeypatch, "planted_rs",
                  PLANTED + "\n\ncontract.complete(__name__)\n")
    algo = algorithms.available()[name]
    m = algo.mod
    config = algo.config(pop_size=6, max_iters=4)
    res = jax.jit(algo.run)(jax.random.key(0), SPHERE, config)
    assert int(res.n_evals) == m.evals_per_run(config, D) == 6 + 4 * 6
    assert res.curve.shape == (m.n_iterations(SPHERE, config),) == (4,)
    assert float(res.best_fitness) <= float(res.initial_best)
    # an evaluation budget: the scan is long enough, the budget spent exactly
    budget = algo.config(pop_size=6, max_iters=4, max_evals=6 + 2 * 6 + 1)
    res = jax.jit(algo.run)(jax.random.key(0), SPHERE, budget)
    assert m.n_iterations(SPHERE, budget) == 3
    assert int(res.n_evals) == m.evals_per_run(budget, D) == 19
    # the derived host checks
    with pytest.raises(ValueError, match="planted_rs.Config"):
        m.run(jax.random.key(0), SPHERE, object())
    with pytest.raises(ValueError, match="expected a problems.Problem"):
        m.validate(object(), config)
    assert m.DATA_DEPENDENT_PHASES == ()
    _, info = jax.jit(m.run_traced)(jax.random.key(0), SPHERE, config)
    assert info.accepted.shape == (4,)
    # ask/tell drives it with nothing written for it
    opt = algo.ask_tell(SPHERE, config)
    state = opt.init(jax.random.key(0))
    while not opt.done(state):
        (x, _), state = opt.ask(state)
        state = opt.tell(state, x, jax.vmap(SPHERE)(x))
    np.testing.assert_allclose(opt.result(state).best_fitness,
                               jax.jit(m.run)(jax.random.key(0), SPHERE, config).best_fitness,
                               rtol=1e-12)


def test_a_module_that_misses_a_declaration_fails_on_import(tmp_path, monkeypatch):
    source = PLANTED.replace("evals_per_iteration = contract.pop_size\n", "")
    name = _plant(tmp_path, monkeypatch, "planted_incomplete",
                  source + "\n\ncontract.complete(__name__)\n")
    with pytest.raises(TypeError, match=r"does not declare \['evals_per_iteration'\]"):
        algorithms.available()
    monkeypatch.delitem(algorithms.BASELINES, name)
    source = PLANTED + '\nDATA_DEPENDENT_PHASES = ("restart",)\n\ncontract.complete(__name__)\n'
    _plant(tmp_path, monkeypatch, "planted_phases", source)
    with pytest.raises(TypeError, match="restart"):
        importlib.import_module("planted_phases")


def test_a_module_keeps_what_it_defines_itself(tmp_path, monkeypatch):
    source = PLANTED + '''

def n_iterations(problem, config):
    return 2


contract.complete(__name__)
'''
    name = _plant(tmp_path, monkeypatch, "planted_own", source)
    m = algorithms.get(name).mod
    config = m.Config(pop_size=6, max_iters=4)
    assert m.n_iterations(SPHERE, config) == 2
    assert jax.jit(m.run)(jax.random.key(0), SPHERE, config).curve.shape == (2,)


def test_the_leaves_are_the_float_fields_unless_static():
    @dataclasses.dataclass(frozen=True)
    class Config:
        pop_size: int = 10
        max_iters: int = 5
        max_evals: Optional[int] = None
        rate: float = 0.5
        share: Optional[float] = 0.2
        capacity: float = 1.4
        name: str = "x"

    configs.register(Config, static=("capacity",))
    paths = [jax.tree_util.keystr(p) for p, _ in
             jax.tree_util.tree_flatten_with_path(Config())[0]]
    assert paths == [".rate", ".share"]
    for bad in ("name", "pop_size", "missing"):
        @dataclasses.dataclass(frozen=True)
        class Other:
            rate: float = 0.5
            name: str = "x"
            pop_size: int = 1

        with pytest.raises(TypeError, match="not float fields"):
            configs.register(Other, static=(bad,))


def test_every_registered_algorithm_completes_the_contract():
    for name, algo in algorithms.available().items():
        m = algo.mod
        for part in (*contract.DECLARED, "validate", "n_iterations", "evals_per_run",
                     "DATA_DEPENDENT_PHASES", "run", "run_traced"):
            assert hasattr(m, part), (name, part)
        assert not {"n_evals", "best_fitness"} & set(m.Info._fields), name
        assert not hasattr(m, "Result") and not hasattr(m, "Tracker"), name

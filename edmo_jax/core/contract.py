"""The algorithm contract: what an algorithm module declares, and what core derives.

An algorithm is one module. It declares:

- `PHASES`: the names of its evaluation counts, "init" first (`Result.evals_by_phase`);
- `Config`: a frozen dataclass with the budget fields `pop_size`, `max_iters` and
  `max_evals`, registered with `configs.register` (its float fields are the
  pytree's leaves), whose own checks run when it is made;
- `State`: a NamedTuple with `population`, `fitness` and `tracker`
  (`accounting.Tracker`); `Info`: what `run_traced` stacks per iteration (the
  counts and the best-so-far are `Result.evals` and `Result.curve`);
- `init(key, problem, config, population=None) -> State` and
  `step(state, key, problem, config) -> (State, Info)`, every evaluation through
  `core.accounting`, at their top level (then `core.asktell` drives them too);
- `init_evals(config, dim)`: the evaluations `init` makes, and
  `evals_per_iteration(config, dim)`: the fewest an iteration makes; the phases
  in `DATA_DEPENDENT_PHASES` (default none) spend, besides, what the values
  decide (exchanges, triggered jumps, mutations).

Its last line is `contract.complete(__name__)`, which gives the module every part
of the contract below that it does not define itself:

- `validate(problem, config)`: the host checks run before anything is traced (a
  config of the module's own class, a problem with a box of its dimension,
  `max_evals` not below `init_evals`);
- `n_iterations(problem, config)`: the scan's length, `max_iters` or enough
  iterations to spend `max_evals` at `evals_per_iteration` each;
- `evals_per_run(config, dim)`: the evaluations of a whole run: `max_evals` under
  an evaluation budget, else `init_evals + max_iters * evals_per_iteration`, to
  which a run adds the counts of its `DATA_DEPENDENT_PHASES`;
- `DATA_DEPENDENT_PHASES = ()`;
- `run` and `run_traced` (`loop.entry_points`).

A module with needs of its own defines that part itself, before `complete`, under
the same name (L-SHADE's generations follow its population schedule, GD-Adam
needs a differentiable problem), and a module that calls one of the derived
functions itself binds it first with the `generic_*` function here.
"""

from __future__ import annotations

import sys
from typing import Callable

from edmo_jax.core import loop

DECLARED = ("PHASES", "Config", "State", "Info", "init", "step", "init_evals",
            "evals_per_iteration")


def generic_validate(config_cls, init_evals: Callable) -> Callable:
    """`validate(problem, config)` of a module: a `config_cls` config, a problem with
    a box of its dimension, and `max_evals` not below the evaluations of `init`."""
    def validate(problem, config) -> None:
        """Host-side checks of a (problem, config) pair, before anything is traced."""
        if not isinstance(config, config_cls):
            raise ValueError(f"expected a {config_cls.__module__}.Config, "
                             f"got {type(config).__name__}")
        loop.check_problem(problem)
        n = init_evals(config, problem.dim)
        if config.max_evals is not None and config.max_evals < n:
            raise ValueError(f"max_evals={config.max_evals} is below the initial "
                             f"population ({n} evaluations)")
    return validate


def generic_n_iterations(init_evals: Callable, evals_per_iteration: Callable) -> Callable:
    """`n_iterations(problem, config)` of a module: `max_iters`, or enough iterations
    to spend `max_evals` (`loop.n_iterations`)."""
    def n_iterations(problem, config) -> int:
        """Scan length: max_iters, or enough iterations to spend max_evals."""
        return loop.n_iterations(config, init_evals(config, problem.dim),
                                 evals_per_iteration(config, problem.dim))
    return n_iterations


def generic_evals_per_run(init_evals: Callable, evals_per_iteration: Callable) -> Callable:
    """`evals_per_run(config, dim)` of a module (see the module docstring)."""
    def evals_per_run(config, dim: int) -> int:
        """Evaluations of a whole run: max_evals under an evaluation budget, else
        init_evals + max_iters * evals_per_iteration (and what the phases of
        DATA_DEPENDENT_PHASES spend besides)."""
        if config.max_evals is not None:
            return config.max_evals
        return init_evals(config, dim) + config.max_iters * evals_per_iteration(config, dim)
    return evals_per_run


def complete(module_name: str) -> None:
    """Give the module `module_name` (being imported: call it as
    `contract.complete(__name__)`, last) what it does not define itself of
    `validate`, `n_iterations`, `evals_per_run`, `DATA_DEPENDENT_PHASES`, and its
    `run` and `run_traced`. A declaration it lacks is a TypeError on import."""
    m = sys.modules[module_name]
    missing = [name for name in DECLARED if not hasattr(m, name)]
    if missing:
        raise TypeError(f"{module_name} does not declare {missing}: an algorithm module "
                        "declares what edmo_jax/core/contract.py lists")
    derived = {
        "validate": lambda: generic_validate(m.Config, m.init_evals),
        "n_iterations": lambda: generic_n_iterations(m.init_evals, m.evals_per_iteration),
        "evals_per_run": lambda: generic_evals_per_run(m.init_evals, m.evals_per_iteration),
    }
    for name, make in derived.items():
        if not hasattr(m, name):
            f = make()
            f.__module__, f.__qualname__ = module_name, name
            setattr(m, name, f)
    if not hasattr(m, "DATA_DEPENDENT_PHASES"):
        m.DATA_DEPENDENT_PHASES = ()
    unknown = set(m.DATA_DEPENDENT_PHASES) - set(m.PHASES)
    if unknown:
        raise TypeError(f"{module_name}: DATA_DEPENDENT_PHASES names {sorted(unknown)}, "
                        f"which are not in its PHASES {m.PHASES}")
    m.run, m.run_traced = loop.entry_points(m.init, m.step, m.n_iterations, m.validate,
                                            m.Config(), module_name)


def pop_size(config, dim: int) -> int:
    """`config.pop_size`: the `init_evals` or `evals_per_iteration` of an algorithm
    that evaluates its whole population once at init, or once an iteration."""
    return config.pop_size

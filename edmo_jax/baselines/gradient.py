"""Multi-start projected gradient descent with an optax optimizer (Adam by default).

`pop_size` starts, uniform in the box, each descending independently:

    g = (ub - lb) * grad f(x)            (the gradient in unit-box coordinates)
    u <- P(u + optimizer_update(g))      (u = (x - lb) / (ub - lb), P the box repair)

The optimizer is any optax optimizer taking `learning_rate`, by name
(`optimizer="adam"`, `"sgd"`, `"rmsprop"`, ...); the learning rate is a fraction of
the range (ub - lb), since the update is applied in unit-box coordinates; by default
it follows a cosine decay to `final_lr` times its initial value over the run
(`schedule="constant"` keeps it fixed). The projection P is `boundary` ("clip",
the Euclidean projection onto the box, by default). A move whose value is not
finite is not taken.

Accounting, through `runner`: `jax.grad` runs the objective forward once and then
backward, and each gradient is counted as one evaluation (`accounting.charge`, phase
"gradient"); the value at the new point is one more (`accounting.evaluate`, phase
"value"), which also tracks the best point. The starts cost `pop_size`
evaluations and every iteration `2 pop_size`. Only for differentiable problems
(`problem.differentiable`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp
import optax

from edmo_jax.core import accounting, bounds, configs, contract, loop

PHASES = ("init", "gradient", "value")
INIT, GRADIENT, VALUE = range(len(PHASES))
SCHEDULES = ("cosine", "constant")
OPTIMIZERS = ("adam", "adamw", "adamax", "nadam", "radam", "amsgrad", "adabelief", "yogi",
              "lion", "lamb", "sgd", "rmsprop", "adagrad", "adadelta", "novograd")


@dataclasses.dataclass(frozen=True)
class Config(configs.Base):
    """Projected gradient descent settings.

    Attributes:
      pop_size: number of independent starts.
      boundary: the projection, "clip" (default), "reflect" or "random".
      optimizer: name of an optax optimizer with a `learning_rate` argument.
      learning_rate: initial learning rate, a fraction of (ub - lb) (0.01).
      schedule: "cosine" (decay to final_lr * learning_rate) or "constant".
      final_lr: the cosine schedule's final fraction of the learning rate (1e-3).
    """

    optimizer: str = "adam"
    learning_rate: float = 0.01
    schedule: str = "cosine"
    final_lr: float = 1e-3

    def __post_init__(self):
        configs.check_config(self, positive=("learning_rate",), unit=("final_lr",))
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"unknown optimizer {self.optimizer!r}; "
                             f"valid: {list(OPTIMIZERS)}")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"unknown schedule {self.schedule!r}; valid: {list(SCHEDULES)}")


configs.register(Config)


class State(NamedTuple):
    population: jax.Array  # (n, D) current points
    fitness: jax.Array  # (n,)
    opt_state: Any  # the optimizer's state, batched over the starts
    tracker: accounting.Tracker


class Info(NamedTuple):
    moved: jax.Array  # starts that took their step


def _optimizer(config: Config, n_iters: int) -> optax.GradientTransformation:
    if config.schedule == "cosine":
        lr = optax.cosine_decay_schedule(config.learning_rate, max(n_iters, 1), config.final_lr)
    else:
        lr = config.learning_rate
    return getattr(optax, config.optimizer)(learning_rate=lr)


def _unit(x, problem):
    return (x - problem.lower) / (problem.upper - problem.lower)


def init(key: jax.Array, problem, config: Config,
         population: Optional[jax.Array] = None) -> State:
    """`pop_size` starts uniform in the box, or the warm start `population`
    (pop_size, D), evaluated; each start's optimizer state is fresh either way
    (moments at 0, the learning-rate schedule at its beginning)."""
    x, f, tracker = loop.initial_population(key, problem, config.pop_size, len(PHASES), INIT,
                                              config.max_evals, population)
    opt = _optimizer(config, n_iterations(problem, config))
    return State(x, f, jax.vmap(opt.init)(_unit(x, problem)), tracker)


def step(state: State, key: jax.Array, problem, config: Config):
    x, f = state.population, state.fitness
    n = x.shape[0]
    width = problem.upper - problem.lower
    opt = _optimizer(config, n_iterations(problem, config))
    value_grad = jax.vmap(jax.value_and_grad(problem.objective, argnums=1), in_axes=(None, 0))
    f_fwd, g = value_grad(problem.params, x)  # the forward pass is an evaluation
    allowed, tracker = accounting.charge(state.tracker, GRADIENT, jnp.ones((n,), bool), 1,
                                         config.max_evals, values=f_fwd)
    g = jnp.where(allowed[:, None] & jnp.isfinite(g), g * width, 0.0)
    u = _unit(x, problem)
    updates, opt_state = jax.vmap(opt.update)(g, state.opt_state, u)
    u_new = bounds.repair(u + updates, jnp.zeros_like(width), jnp.ones_like(width),
                          config.boundary, key)
    x_new = problem.lower + width * u_new
    f_new, tracker = accounting.evaluate(problem, tracker, x_new, VALUE, config.max_evals,
                                     active=allowed)
    moved = jnp.isfinite(f_new)
    x = jnp.where(moved[:, None], x_new, x)
    f = jnp.where(moved, f_new, f)
    opt_state = jax.tree_util.tree_map(
        lambda new, old: jnp.where(jnp.reshape(allowed, (-1,) + (1,) * (new.ndim - 1)),
                                   new, old), opt_state, state.opt_state)
    return State(x, f, opt_state, tracker), Info(jnp.sum(moved))


init_evals = contract.pop_size  # N evaluations at init


def evals_per_iteration(config: Config, dim: int) -> int:
    """2N: each start's value with its gradient, and at its step."""
    return 2 * config.pop_size


# the learning-rate schedule's horizon
n_iterations = contract.generic_n_iterations(init_evals, evals_per_iteration)
_generic_validate = contract.generic_validate(Config, init_evals)


def validate(problem, config: Config) -> None:
    """The generic host checks, and a differentiable problem."""
    _generic_validate(problem, config)
    if not problem.differentiable:
        raise ValueError(f"the gradient baseline needs a differentiable problem; "
                         f"{problem.name} is not")


contract.complete(__name__)

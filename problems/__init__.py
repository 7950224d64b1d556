"""Optimisation problems: the `Problem` pytree and a registry of benchmark suites.

    import problems
    p = problems.make("cec2017", 5, dim=30)
    p(x)                      # f(x) for x of shape (D,) or (..., D)
    for p in problems.suite("cec2020", dim=10): ...
    q = problems.from_callback(numpy_f, lower, upper)   # a host objective f(X (B, D))

Float64 results need `jax.config.update("jax_enable_x64", True)` before any array
is created; this package never flips that flag itself.
"""

from problems.core import (CallbackError, Problem, box, from_callback, from_function,
                           generic_axis_perturbations)
from problems.registry import make, suite, suites, functions, dims, register

__all__ = [
    "Problem",
    "from_function",
    "from_callback",
    "box",
    "CallbackError",
    "generic_axis_perturbations",
    "make",
    "suite",
    "suites",
    "functions",
    "dims",
    "register",
]

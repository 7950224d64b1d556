"""COCO's bbob suite: the 24 noiseless functions of BBOB, with COCO's instances.

    problems.make("bbob", 15, dim=10, instance=3)    # rotated Rastrigin, instance 3
    for p in problems.suite("bbob", dim=5, instance=2): ...

Functions 1-24 of Hansen, Finck, Ros and Auger, "Real-parameter black-box
optimization benchmarking 2009: noiseless functions definitions" (INRIA RR-6829),
evaluated as COCO's C code (numbbo/coco, the `cocoex` module of `coco-experiment`)
evaluates them, in float64 under `jax_enable_x64`. D in {2, 3, 5, 10, 20, 40} (COCO's
dimensions), box [-5, 5]^D, `instance` any int in 1..MAX_INSTANCE (default 1; COCO's
bbob campaigns use 1-15 and, since 2009, other sets such as 1-5 and 101-110).

An instance's parameters (the optimum value `fopt`, which is the Problem's `optimum`,
the shift `xopt`, the rotations and the function-specific constants) are derived on
the host exactly as COCO derives them (problems/bbob/instances.py) and are the
Problem's params, so the instances of one function and dimension share one compiled
program; `best_parameter(function, dim, instance)` is the minimiser COCO states.
The Problem's `targets` are COCO's target levels from 1e8 down to 1e-8 above fopt
(problems/bbob/targets.py): a run records the evaluation that first reached each,
which is what COCO's data format needs (edmo_jax/experiments/coco.py).
The separable f1-f5 have a structured path for the finite differences of BDFSS
(`Problem.axis_perturbations`): an O(D) update of one coordinate's term per perturbed
point instead of O(D^2) (`functions.Axis`). The others take the generic 2D
points: their first stage (one matrix) is cheap next to their nonlinear tails, so
evaluating that stage once per point was measured no faster (docs/bbob.md).
tests/test_bbob.py compares every function in every dimension with `cocoex`;
docs/bbob.md gives the agreement reached per function.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from problems.bbob import instances, targets
from problems.bbob.functions import SPECS, Axis, Objective, local
from problems.bbob.instances import MAX_INSTANCE, best_parameter
from problems.core import Problem
from problems.registry import register

DIMS = (2, 3, 5, 10, 20, 40)
FUNCTIONS = tuple(range(1, 25))


def check_instance(instance) -> int:
    """`instance` as an int, or a one-line ValueError naming the valid instances."""
    if (isinstance(instance, (int, np.integer)) and not isinstance(instance, (bool, np.bool_))
            and 1 <= instance <= MAX_INSTANCE):
        return int(instance)
    raise ValueError(f"bbob: the instance must be an int in 1..{MAX_INSTANCE} (COCO's "
                     f"instances, e.g. 1-15), got {instance!r}")


def build(function: int, dim: int, instance: int = 1) -> Problem:
    """bbob f`function` at dimension `dim`, COCO's instance `instance`."""
    instance = check_instance(instance)
    spec = SPECS[function]
    params = {k: jnp.asarray(v) for k, v in instances.derive(function, dim, instance).items()}
    return Problem(
        objective=Objective(function),
        params=params,
        lower=jnp.full((dim,), -5.0),
        upper=jnp.full((dim,), 5.0),
        name=f"bbob f{function} i{instance} D{dim}: {spec.title}",
        suite="bbob",
        function=function,
        dim=dim,
        optimum=float(params["fopt"]),
        axis_objective=Axis(function) if local(spec) else None,
        differentiable=spec.differentiable,
        targets=jnp.asarray(targets.values(float(params["fopt"]))),
    )


register("bbob", build, FUNCTIONS, DIMS)

__all__ = ["DIMS", "FUNCTIONS", "MAX_INSTANCE", "build", "best_parameter", "check_instance"]

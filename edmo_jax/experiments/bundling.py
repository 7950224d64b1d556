"""Shared programs: the problems of one dimension bundled into one pytree structure.

A `Problem` is a pytree whose objective is static metadata, so jax.jit compiles
every CEC function apart, and for these optimizers compiling the algorithm (not the
objective) is most of the time. With `Sweep(share_compiled=True)` (the default)
the problems of one dimension (one shape) are presented to the algorithm as members
of one "bundle" problem whose objective is `lax.switch(index, [f_1, ..., f_K])` on
a traced index: all members have one pytree structure, so each algorithm compiles
once per dimension and the switch runs only the member's own branch. The bundle
holds the sweep's functions (recorded in the spec), so results are reproducible
from the spec. A bundled program is another XLA program, though: on the tiny test
suite its results equal separate programs' bit for bit (tests/test_experiment.py),
but for DMO on the engineering designs (pressure vessel and welded beam, both
D = 4) they differed in the last bits, so the studies compile every problem apart
(`share_compiled=False`).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, List, Sequence, Tuple

import jax
import jax.numpy as jnp
import numpy as np

import problems as problems_pkg


@dataclasses.dataclass(frozen=True)
class _Switch:
    objectives: Tuple[Any, ...]

    @functools.cached_property
    def branches(self) -> Tuple[Callable, ...]:
        # The same callables at every evaluation site, so JAX's trace cache
        # (keyed on the function) traces each member once per program.
        return tuple(functools.partial(_call_member, o, i) for i, o in enumerate(self.objectives))

    def __call__(self, params, x):
        return jax.lax.switch(params["index"], self.branches, params["members"], x)


def _call_member(objective, i, members, x):
    return objective(members[i], x)


@dataclasses.dataclass(frozen=True)
class _SwitchAxis:
    objectives: Tuple[Any, ...]
    axes: Tuple[Any, ...]  # a member's axis_objective, or None (2D evaluations)

    @functools.cached_property
    def branches(self) -> Tuple[Callable, ...]:
        return tuple(functools.partial(_axis_member, o, a, i)
                     for i, (o, a) in enumerate(zip(self.objectives, self.axes)))

    def __call__(self, params, x, delta):
        return jax.lax.switch(params["index"], self.branches, params["members"], x, delta)


def _axis_member(objective, axis, i, members, x, delta):
    if axis is not None:
        return axis(members[i], x, delta)
    steps = jnp.diag(delta)
    f = jax.vmap(objective, in_axes=(None, 0))(members[i],
                                               jnp.concatenate([x + steps, x - steps]))
    return f[: x.shape[0]], f[x.shape[0]:]


def bundle(members: Sequence) -> List:
    """Problems of one dimension as members of one pytree structure (see the module
    docstring). Member i is a Problem with `params = {"index": i, "members": all}`
    and its own bounds and targets; it evaluates exactly as the original problem."""
    members = list(members)
    dims = {p.dim for p in members}
    if len(dims) != 1:
        raise ValueError(f"a bundle needs one dimension, got {sorted(dims)}")
    objs = tuple(p.objective for p in members)
    axes = tuple(p.axis_objective for p in members)
    switch = _Switch(objs)
    axis = None if all(a is None for a in axes) else _SwitchAxis(objs, axes)
    all_params = tuple(p.params for p in members)
    differentiable = all(p.differentiable for p in members)
    suite = members[0].suite
    out = []
    for i, p in enumerate(members):
        out.append(problems_pkg.Problem(
            objective=switch, params={"index": np.asarray(i, np.int32), "members": all_params},
            lower=p.lower, upper=p.upper, name=f"bundle of {len(members)} ({suite})",
            suite=suite, function=0, dim=p.dim, optimum=None, axis_objective=axis,
            differentiable=differentiable, targets=p.targets))
    return out

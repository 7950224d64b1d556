"""The `Problem` pytree that every optimizer of the project consumes.

A problem is a pure objective `objective(params, x) -> f` for one point `x` of shape
`(D,)`, together with its array data `params` (shifts, rotations, permutations...),
its box `[lower, upper]` and a static description. Arrays are pytree leaves and
the description is static metadata, so a `Problem` passes through `jax.jit`,
`jax.vmap` and `lax.scan` as an ordinary argument, and two problems with the same
structure share one compiled program.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np

Objective = Callable[[Any, jax.Array], jax.Array]
AxisObjective = Callable[[Any, jax.Array, jax.Array], Tuple[jax.Array, jax.Array]]


@dataclasses.dataclass(frozen=True)
class Problem:
    """A minimisation problem on the box `[lower, upper]`.

    Attributes:
      objective: static pure function `(params, x[D]) -> f`, minimised.
      params: pytree of arrays the objective reads (leaves).
      lower, upper: `(D,)` arrays, the search box (leaves).
      name, suite, function, dim, optimum: static description. `optimum` is the
        known optimal value f* (the CEC bias), or None when unknown.
      axis_objective: optional static `(params, x[D], delta[D]) -> (f_plus[D],
        f_minus[D])` giving `f(x + delta_k e_k)` and `f(x - delta_k e_k)` for every
        k faster than evaluating the 2D points one by one.
      constraints: optional static `(params, x[D]) -> g[m]`, feasible where every
        `g <= 0`. The objective of a constrained problem is the fitness that the
        optimizers minimise (see `problems.constraints`); `raw_objective` keeps f.
      raw_objective: optional static `(params, x[D]) -> f`, the objective before
        constraint handling (None: same as `objective`).
      differentiable: whether `jax.grad` of the objective is meaningful.
      withdrawn: the organisers withdrew this function (CEC2017 F2).
      targets: optional `(K,)` values of the objective (a leaf): for each, the
        optimizers' accounting records the first evaluation with f <= it and f
        there (`Result.target_evals`, `Result.target_values`). bbob's are COCO's
        target levels above fopt (`problems.bbob.targets`).
    """

    objective: Objective
    params: Any
    lower: jax.Array
    upper: jax.Array
    name: str = "problem"
    suite: str = "custom"
    function: int = 0
    dim: int = 0
    optimum: Optional[float] = None
    axis_objective: Optional[AxisObjective] = None
    differentiable: bool = True
    withdrawn: bool = False
    constraints: Optional[Callable[[Any, jax.Array], jax.Array]] = None
    raw_objective: Optional[Objective] = None
    targets: Optional[jax.Array] = None

    def __post_init__(self):
        # Unflattening (jit, vmap, tree_map) rebuilds a Problem from whatever the
        # leaves are then; only concrete arrays are checked.
        if _is_concrete(self.lower) and _is_concrete(self.upper):
            lo, up = np.asarray(self.lower), np.asarray(self.upper)
            if lo.ndim != 1 or up.shape != lo.shape:
                raise ValueError(
                    f"Problem {self.name!r}: lower and upper must be 1-D arrays of one "
                    f"shape (D,), got {lo.shape} and {up.shape}."
                )
            if self.dim and lo.shape[0] != self.dim:
                raise ValueError(
                    f"Problem {self.name!r}: dim={self.dim} but the bounds have "
                    f"{lo.shape[0]} entries; give bounds of shape ({self.dim},)."
                )
            if lo.size == 0:
                raise ValueError(
                    f"Problem {self.name!r}: the bounds are empty; give lower and upper "
                    "of shape (D,) with D >= 1."
                )
            if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(up))):
                bad = np.flatnonzero(~(np.isfinite(lo) & np.isfinite(up)))[:5].tolist()
                raise ValueError(
                    f"Problem {self.name!r}: the bounds must be finite (the optimizers "
                    f"sample the box uniformly); not finite at indices {bad}."
                )
            if not np.all(lo < up):
                bad = np.flatnonzero(~(lo < up))[:5].tolist()
                raise ValueError(
                    f"Problem {self.name!r}: need lower < upper in every dimension; "
                    f"violated at indices {bad}."
                )
            with np.errstate(over="ignore"):
                wide = ~np.isfinite(up - lo)  # in the bounds' own dtype (float32 too)
            if wide.any():
                raise ValueError(
                    f"Problem {self.name!r}: the box's width upper - lower must be a finite "
                    f"number of dtype {up.dtype} (moves scale with it); it overflows at "
                    f"indices {np.flatnonzero(wide)[:5].tolist()}: narrow the box."
                )
            if not self.dim:
                object.__setattr__(self, "dim", int(lo.shape[0]))

    # -- evaluation -----------------------------------------------------------
    def _check_shape(self, x: jax.Array) -> None:
        if x.ndim < 1 or x.shape[-1] != self.dim:
            raise ValueError(
                f"{self.name}: expected x of shape (D,) or (..., D) with D={self.dim}, "
                f"got shape {tuple(x.shape)}."
            )

    def __call__(self, x: jax.Array) -> jax.Array:
        """f(x) for `x` of shape `(D,)`, or a batch `(..., D)` -> `(...)`."""
        x = jnp.asarray(x)
        self._check_shape(x)
        batch = x.shape[:-1]
        flat = x.reshape((-1, self.dim))
        f = jax.vmap(self.objective, in_axes=(None, 0))(self.params, flat)
        _check_scalar(self, f)
        return f.reshape(batch)

    def evaluate(self, x: jax.Array, counts: jax.Array) -> jax.Array:
        """`self(x)` where only the rows `counts` (a bool per point) matter: a host
        objective (`from_callback`) is sent only those rows and gives NaN for the
        others; a JAX objective evaluates every row, exactly as `self(x)`."""
        masked = getattr(self.objective, "masked", None)
        if masked is None:
            return self(x)
        x = jnp.asarray(x)
        self._check_shape(x)
        flat = x.reshape((-1, self.dim))
        rows = jnp.broadcast_to(counts, x.shape[:-1]).reshape(-1)
        f = jax.vmap(masked, in_axes=(None, 0, 0))(self.params, flat, rows)
        return f.reshape(x.shape[:-1])

    def axis_perturbations(
        self, x: jax.Array, delta: jax.Array, counts: Optional[jax.Array] = None
    ) -> Tuple[jax.Array, jax.Array]:
        """`f(x + delta_k e_k)` and `f(x - delta_k e_k)` for every dimension k.

        `x` is `(D,)` or `(..., D)`; `delta` is a scalar or `(D,)`. Returns two
        arrays of shape `x.shape`. Used by BDFSS (paper Eq. 19). Problems with
        structure (the CEC functions) supply `axis_objective`, which costs O(D^2)
        per point instead of the O(D^3) of evaluating the 2D points; otherwise
        the 2D points go through one batched evaluation. `counts` (a bool per
        point of `x`, or None: all): the points whose stencils matter, the only
        ones a host objective is sent (as `evaluate`).
        """
        x = jnp.asarray(x)
        self._check_shape(x)
        delta = jnp.broadcast_to(jnp.asarray(delta, x.dtype), (self.dim,))
        batch = x.shape[:-1]
        flat = x.reshape((-1, self.dim))
        if self.axis_objective is not None:
            fp, fm = jax.vmap(self.axis_objective, in_axes=(None, 0, None))(
                self.params, flat, delta
            )
        else:
            rows = None if counts is None else jnp.broadcast_to(counts, batch).reshape(-1)
            fp, fm = generic_axis_perturbations(self, flat, delta, rows)
        return fp.reshape(batch + (self.dim,)), fm.reshape(batch + (self.dim,))

    def _batched(self, fn, x):
        x = jnp.asarray(x)
        self._check_shape(x)
        flat = x.reshape((-1, self.dim))
        out = jax.vmap(fn, in_axes=(None, 0))(self.params, flat)
        return out.reshape(x.shape[:-1] + out.shape[1:])

    def value(self, x: jax.Array) -> jax.Array:
        """The objective f(x) before any constraint handling, batched like `__call__`."""
        return self._batched(self.raw_objective or self.objective, x)

    def violation(self, x: jax.Array) -> jax.Array:
        """Largest constraint violation `max(0, max_j g_j(x))` (0 when unconstrained)."""
        if self.constraints is None:
            x = jnp.asarray(x)
            self._check_shape(x)
            return jnp.zeros(x.shape[:-1], x.dtype)
        g = self._batched(self.constraints, x)
        return jnp.maximum(jnp.max(g, axis=-1), 0.0)

    def replace(self, **changes) -> "Problem":
        return dataclasses.replace(self, **changes)

    def __repr__(self) -> str:  # arrays would drown the description
        return (
            f"Problem(name={self.name!r}, suite={self.suite!r}, function={self.function}, "
            f"dim={self.dim}, optimum={self.optimum})"
        )


def _check_scalar(problem: Problem, f: jax.Array, batch_dims: int = 1) -> None:
    """The objective returns one real number per point (shapes and dtypes are static:
    raised on the host, while tracing)."""
    if jnp.issubdtype(f.dtype, jnp.complexfloating):
        raise ValueError(
            f"{problem.name}: the objective must return a real number; it returned "
            f"{f.dtype}. Minimise a real quantity of it (e.g. jnp.abs or .real).")
    if f.ndim != batch_dims:
        raise ValueError(
            f"{problem.name}: the objective must return one number for a point x of "
            f"shape ({problem.dim},); it returned shape {tuple(f.shape[batch_dims:])}. "
            "Reduce it to a scalar (e.g. jnp.sum)."
        )


def _is_concrete(a) -> bool:
    return isinstance(a, (np.ndarray, jax.Array)) and not isinstance(a, jax.core.Tracer)


def generic_axis_perturbations(
    problem: Problem, x: jax.Array, delta: jax.Array, counts: Optional[jax.Array] = None
) -> Tuple[jax.Array, jax.Array]:
    """The 2D points `x +/- delta_k e_k` of a batch `x (B, D)` in one evaluation
    (a host objective is sent only the points of the rows `counts (B,)`)."""
    steps = jnp.diag(delta)  # (D, D): row k is delta_k e_k
    points = jnp.concatenate(
        [x[:, None, :] + steps[None], x[:, None, :] - steps[None]], axis=1
    )  # (B, 2D, D)
    if counts is not None and hasattr(problem.objective, "masked"):
        rows = jnp.broadcast_to(counts[:, None], points.shape[:2])
        f = problem.evaluate(points, rows)
    else:
        f = jax.vmap(jax.vmap(problem.objective, in_axes=(None, 0)), in_axes=(None, 0))(
            problem.params, points
        )
    _check_scalar(problem, f, batch_dims=2)
    return f[:, : problem.dim], f[:, problem.dim :]


jax.tree_util.register_dataclass(
    Problem,
    data_fields=["params", "lower", "upper", "targets"],
    meta_fields=[
        "objective",
        "name",
        "suite",
        "function",
        "dim",
        "optimum",
        "axis_objective",
        "differentiable",
        "withdrawn",
        "constraints",
        "raw_objective",
    ],
)


def from_function(
    fn: Callable[[jax.Array], jax.Array],
    lower,
    upper,
    *,
    name: str = "custom",
    optimum: Optional[float] = None,
    differentiable: bool = True,
) -> Problem:
    """Wrap a user's JAX function `fn(x[D]) -> f` as a `Problem`.

    `lower` and `upper` are arrays (or scalars together with a `dim` implied by
    the other bound). The function must be pure and jit-able.
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    lower, upper = np.broadcast_arrays(np.atleast_1d(lower), np.atleast_1d(upper))
    return Problem(
        objective=_CallUser(fn),
        params=(),
        lower=jnp.asarray(lower),
        upper=jnp.asarray(upper),
        name=name,
        dim=int(lower.shape[0]),
        optimum=optimum,
        differentiable=differentiable,
    )


def box(lower, upper, *, name: str = "box") -> Problem:
    """A box with no objective, for a caller who evaluates the points itself
    (`edmo_jax.core.asktell`): evaluating it is a one-line ValueError."""
    return from_function(_no_objective, lower, upper, name=name, differentiable=False)


def _no_objective(x):
    raise ValueError("this problem is a box with no objective (problems.box): evaluate "
                     "the points yourself, with ask/tell")


@dataclasses.dataclass(frozen=True)
class _CallUser:
    """Adapts `fn(x)` to the `(params, x)` objective signature (hashable, static)."""

    fn: Callable[[jax.Array], jax.Array]

    def __call__(self, params, x):
        del params
        return self.fn(x)


def from_callback(
    fn: Callable[[np.ndarray], np.ndarray],
    lower,
    upper,
    *,
    name: str = "callback",
    optimum: Optional[float] = None,
) -> Problem:
    """Wrap a host objective `fn(X: np.ndarray (B, D)) -> (B,)` (NumPy, a simulator,
    any Python) as a `Problem` that every optimizer runs under `jax.jit` and `jax.vmap`.

    The objective goes through `jax.pure_callback` with `vmap_method="expand_dims"`:
    however the points are batched (a population, the BDFSS finite-difference
    stencils of `axis_perturbations`, a vmap over runs on top), the batch reaches
    `fn` in ONE host call, flattened to `(B, D)`; the values come back in the dtype
    of the points. `fn` must be pure (JAX may call it again or drop an unused call)
    and vectorised over rows. The problem is not differentiable (`jax.grad` cannot
    see through a host call): EDMO with `gradient="autodiff"` and GD-Adam refuse it.

    Speed: one host call per evaluation site and iteration, and the structured BDFSS
    stencils of the CEC problems (`axis_objective`) have no host counterpart, so a
    run is slower than on a JAX objective; docs/benchmarks.md, "Host objectives",
    gives the measured ratios.
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    lower, upper = np.broadcast_arrays(np.atleast_1d(lower), np.atleast_1d(upper))
    return Problem(
        objective=_HostObjective(fn, name),
        params=(),
        lower=jnp.asarray(lower),
        upper=jnp.asarray(upper),
        name=name,
        dim=int(lower.shape[0]),
        optimum=optimum,
        differentiable=False,
    )


class CallbackError(RuntimeError):
    """A `from_callback` objective raised: the message names the objective and the
    original exception's type and message (chained as its cause)."""


@dataclasses.dataclass(frozen=True)
class _HostObjective:
    """`(params, x[D]) -> f` through one `jax.pure_callback`; under vmap the callback
    receives the whole batch (leading axes added by `expand_dims`). `masked` sends
    the host only the rows that count."""

    fn: Callable[[np.ndarray], np.ndarray]
    name: str = "callback"

    def __call__(self, params, x):
        del params
        out = jax.ShapeDtypeStruct(x.shape[:-1], x.dtype)
        return jax.pure_callback(self._host, out, x, vmap_method="expand_dims")

    def masked(self, params, x, counts):
        """f(x) if `counts` (a bool per point), else NaN without calling the host."""
        del params
        out = jax.ShapeDtypeStruct(x.shape[:-1], x.dtype)
        return jax.pure_callback(self._host, out, x, counts, vmap_method="expand_dims")

    def _host(self, x, counts=None):
        x = np.asarray(x)
        flat = x.reshape((-1, x.shape[-1]))
        if counts is None:
            return self._values(flat).astype(x.dtype).reshape(x.shape[:-1])
        rows = np.broadcast_to(np.asarray(counts, bool), x.shape[:-1]).reshape(-1)
        out = np.full(flat.shape[0], np.nan, x.dtype)
        if rows.any():
            out[rows] = self._values(flat[rows])
        return out.reshape(x.shape[:-1])

    def _values(self, flat: np.ndarray) -> np.ndarray:
        try:
            f = np.asarray(self.fn(flat))
        except Exception as e:  # noqa: BLE001  (any error of the user's code, named)
            raise CallbackError(f"the host objective {self.name!r} raised "
                                f"{type(e).__name__}: {e}") from e
        if f.shape not in ((flat.shape[0],), (flat.shape[0], 1)):
            raise ValueError(f"the callback objective must return shape ({flat.shape[0]},) "
                             f"for X of shape {flat.shape}, got {f.shape}")
        if np.iscomplexobj(f):
            raise ValueError(f"the host objective {self.name!r} returned complex values "
                             f"({f.dtype}); it must return real numbers")
        return f.reshape(-1)

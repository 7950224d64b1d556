"""Named problem suites: `make(suite, function, dim)` and iteration over a suite.

A suite registers a builder `build(function, dim, **options) -> Problem` with the
function numbers and dimensions it supports, and the combinations it cannot evaluate
(`make` refuses them with the reason, `suite` leaves them out); `options` are the
suite's own problem options (the engineering suite's constraint `handling`, the UAV
scenarios' `encoding`, `n_waypoints`, weights..., bbob's COCO `instance`), none for
the CEC suites. Suites register themselves lazily on first use so importing
`problems` stays cheap.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Callable, Dict, Iterator, Optional, Sequence, Tuple

import numpy as np

from problems.core import Problem


@dataclasses.dataclass(frozen=True)
class SuiteSpec:
    build: Callable[[int, int], Problem]
    functions: Tuple[int, ...]
    dims: Tuple[int, ...]  # empty: the dimension is fixed by each function
    default_functions: Tuple[int, ...]  # iterated by `suite(...)` (e.g. without F2)
    # (function, dim) -> why it cannot be built there: `make` refuses it, `suite` skips it
    undefined: Dict[Tuple[int, int], str] = dataclasses.field(default_factory=dict)


_REGISTRY: Dict[str, SuiteSpec] = {}
# Suites defined in modules of this package, imported on first use.
_LAZY = {
    "cec2017": "problems.cec.cec2017",
    "cec2020": "problems.cec.cec2020",
    "bbob": "problems.bbob",
    "engineering": "problems.engineering",
    "uav": "problems.uav",
}


def register(
    name: str,
    build: Callable[[int, int], Problem],
    functions: Sequence[int],
    dims: Sequence[int],
    default_functions: Optional[Sequence[int]] = None,
    undefined: Optional[Dict[Tuple[int, int], str]] = None,
) -> None:
    """Make `make(name, function, dim)` call `build(function, dim)`. `undefined`:
    `{(function, dim): reason}` for combinations that cannot be evaluated."""
    _REGISTRY[name] = SuiteSpec(
        build,
        tuple(functions),
        tuple(dims),
        tuple(functions if default_functions is None else default_functions),
        dict(undefined or {}),
    )


def _spec(name: str) -> SuiteSpec:
    if name not in _REGISTRY and name in _LAZY:
        importlib.import_module(_LAZY[name])
    if name not in _REGISTRY:
        raise ValueError(f"unknown suite {name!r}; valid suites: {sorted(suites())}")
    return _REGISTRY[name]


def suites() -> Tuple[str, ...]:
    return tuple(sorted(set(_REGISTRY) | set(_LAZY)))


def functions(name: str) -> Tuple[int, ...]:
    """The function numbers `make(name, ...)` accepts."""
    return _spec(name).functions


def dims(name: str) -> Tuple[int, ...]:
    """The dimensions `make(name, ...)` accepts."""
    return _spec(name).dims


def make(name: str, function: int, dim: Optional[int] = None, **options) -> Problem:
    """Build function `function` of suite `name` at dimension `dim` (None for a
    suite whose dimension is fixed by each function), with the suite's `options`."""
    spec = _spec(name)
    function = _integer(name, "function", function, spec.functions)
    if dim is not None:
        dim = _integer(name, "dimension", dim, spec.dims)
    if function not in spec.functions:
        raise ValueError(
            f"{name}: unsupported function {function!r}; supported: {list(spec.functions)}"
        )
    if spec.dims:
        if dim is None or dim not in spec.dims:
            raise ValueError(
                f"{name}: unsupported dimension {dim!r}; supported: {list(spec.dims)}"
            )
    if (function, dim) in spec.undefined:
        raise ValueError(f"{name}: F{function} is not defined at D = {dim}: "
                         f"{spec.undefined[function, dim]}")
    if not options:
        return spec.build(function, dim)
    try:
        return spec.build(function, dim, **options)
    except TypeError as e:  # an option the builder does not take
        raise ValueError(f"{name}: bad problem option(s) {sorted(options)}: {e}") from None


def _integer(name: str, what: str, value, valid) -> int:
    """An int argument (NumPy integers too); 1.0 or "1" is refused, not truncated."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        return int(value)
    raise ValueError(f"{name}: the {what} must be an int, got {value!r}"
                     + (f"; supported: {list(valid)}" if valid else ""))


def suite(name: str, dim: Optional[int] = None, include_withdrawn: bool = False,
          **options) -> Iterator[Problem]:
    """Iterate over the functions of a suite at one dimension (CEC2017 F2 skipped),
    each built with the suite's `options` (e.g. bbob's `instance`)."""
    spec = _spec(name)
    chosen = spec.functions if include_withdrawn else spec.default_functions
    for f in chosen:
        if (f, dim) not in spec.undefined:  # e.g. CEC2020 F7 at D = 5 (NaN everywhere)
            yield make(name, f, dim, **options)

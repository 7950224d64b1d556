"""What a sweep is: algorithms x problems x dimensions x runs, its budget and its seeds.

`Sweep` is the specification; its JSON form (`Sweep.spec`) is the identity of a
results directory: two sweeps with equal specs give equal arrays. `AlgoSpec` is an
algorithm of the registry under a label with fixed options (`NAME[key=value,...]`),
`Budget` the budget of every run, `Cell` one (algorithm, function, dimension).

Seeds. Run `r` of every cell on problem (suite, F, D) uses the key
``fold_in(fold_in(key(seed), crc32("suite/F<F>/D<D>")), r)`` (`run_keys`): it
depends on the master seed, the problem and the run index only, never on the
algorithm, so all algorithms on a problem see the same keys (paired runs: for
DMO-family algorithms that is the same initial population), and a run does not
depend on how many runs or devices the sweep has. The key data of every run is
saved with its results. The master seed is an int in [0, 2**32) (checked when a
`Sweep` is made): `key(seed)` is built from it as a uint32, so the key data is
the same whether x64 is on or off (a report process rebuilds the keys of a
sweep that ran in float64, and compares them with the saved ones).
"""

from __future__ import annotations

import dataclasses
import functools
import re
import zlib
from typing import Any, List, Optional, Sequence, Tuple

import jax
import jax.numpy as jnp
import numpy as np

import problems as problems_pkg
from edmo_jax import algorithms as algorithms_mod
from edmo_jax.core import configs as config_types
from edmo_jax.experiments import schema

FORMAT = 1


@dataclasses.dataclass(frozen=True)
class AlgoSpec:
    """An algorithm of the registry under a label, with fixed config options."""

    label: str
    algorithm: str
    options: Tuple[Tuple[str, Any], ...] = ()

    @classmethod
    def parse(cls, text: str) -> "AlgoSpec":
        """`NAME`, `NAME[key=value,...]` or `LABEL=NAME[key=value,...]`.

        Values are read by the type of the config field they set
        (`edmo_jax.core.configs.parse_option`): a bool from true/false/yes/no/1/0
        in any case, numbers from numbers, strings as written. A quoted number or
        bool (`peep="2"`) is refused, not guessed. Unknown algorithms and options
        are refused with the valid ones listed.
        """
        m = re.fullmatch(r"\s*(?:([^=\[\]]+)=)?([^\[\]=]+?)\s*(?:\[(.*)\])?\s*", text)
        if not m:
            raise ValueError(f"cannot read algorithm {text!r}; expected NAME, "
                             "NAME[key=value,...] or LABEL=NAME[key=value,...]")
        label, name, opts = m.group(1), m.group(2).strip(), m.group(3)
        options = []
        for item in (opts or "").split(","):
            if not item.strip():
                continue
            if "=" not in item:
                raise ValueError(f"algorithm {text!r}: option {item!r} is not key=value")
            k, v = (s.strip() for s in item.split("=", 1))
            options.append((k, _option_value(text, name, k, v)))
        return cls(label=(label or text).strip(), algorithm=name, options=tuple(options))

    def to_json(self) -> dict:
        return {"label": self.label, "algorithm": self.algorithm,
                "options": dict(self.options)}

    @classmethod
    def from_json(cls, d: dict) -> "AlgoSpec":
        return cls(d["label"], d["algorithm"], tuple(sorted(d.get("options", {}).items())))


def _option_value(text: str, algorithm: str, key: str, value: str):
    """An option's text read by the type of its config field."""
    config_cls = algorithms_mod.get(algorithm).mod.Config  # unknown names: ValueError
    if key in config_types.BUDGET_FIELDS:
        raise ValueError(f"algorithm {text!r}: {key} is set by the sweep's budget "
                         "(--pop, --iters, --evals), not per algorithm")
    try:
        return config_types.parse_option(config_cls, key, value)
    except ValueError as e:
        raise ValueError(f"algorithm {text!r}: bad option: {e}") from None


def _unique_ints(what: str, values) -> Tuple[int, ...]:
    """Ints in their first order, repeats merged; 10.0 or "10" is refused."""
    out = []
    for v in values:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
            raise ValueError(f"{what} must be ints, got {v!r}")
        if int(v) not in out:
            out.append(int(v))
    return tuple(out)


def algorithms_from(items: Sequence) -> Tuple[AlgoSpec, ...]:
    """AlgoSpecs from names / `NAME[k=v]` strings / AlgoSpecs; labels must be unique."""
    specs = tuple(a if isinstance(a, AlgoSpec) else AlgoSpec.parse(a) for a in items)
    labels = [a.label for a in specs]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise ValueError(f"algorithm labels must be unique; repeated: {dup}")
    if not specs:
        raise ValueError("a sweep needs at least one algorithm")
    return specs


@dataclasses.dataclass(frozen=True)
class Budget:
    """The budget of every run: `max_iters` iterations (the paper) or an evaluation
    budget, `max_evals` or `evals_per_dim * D` (the CEC protocol: 10000 * D)."""

    pop_size: int = 50
    max_iters: int = 500
    max_evals: Optional[int] = None
    evals_per_dim: Optional[int] = None

    def __post_init__(self):
        if self.max_evals is not None and self.evals_per_dim is not None:
            raise ValueError("give max_evals or evals_per_dim, not both")

    def override(self, pop_size: Optional[int] = None, max_iters: Optional[int] = None,
                 max_evals: Optional[int] = None,
                 evals_per_dim: Optional[int] = None) -> "Budget":
        """This budget with the given (not None) fields replaced; a new kind of budget
        (iterations, evaluations, evaluations per dimension) replaces the old one."""
        b = dataclasses.asdict(self)
        if pop_size is not None:
            b["pop_size"] = pop_size
        if max_iters is not None:
            b.update(max_iters=max_iters, max_evals=None, evals_per_dim=None)
        if max_evals is not None:
            b.update(max_evals=max_evals, evals_per_dim=None)
        if evals_per_dim is not None:
            b.update(evals_per_dim=evals_per_dim, max_evals=None)
        return Budget(**b)

    def max_evals_at(self, dim: int) -> Optional[int]:
        if self.evals_per_dim is not None:
            return int(self.evals_per_dim) * int(dim)
        return self.max_evals

    def describe(self) -> str:
        if self.evals_per_dim is not None:
            return f"N = {self.pop_size}, {self.evals_per_dim} x D evaluations"
        if self.max_evals is not None:
            return f"N = {self.pop_size}, {self.max_evals} evaluations"
        return f"N = {self.pop_size}, T = {self.max_iters} iterations"


def _frozen_option(name: str, value):
    """A problem option as a hashable JSON value (lists become tuples)."""
    if isinstance(value, (list, tuple)):
        return tuple(_frozen_option(name, v) for v in value)
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    raise ValueError(f"problem option {name!r}: {value!r} is not a number, string, bool, "
                     "None or a (nested) list of them")


def frozen_options(options) -> Tuple[Tuple[str, Any], ...]:
    items = options.items() if isinstance(options, dict) else options
    return tuple(sorted((str(k), _frozen_option(str(k), v)) for k, v in items))


@functools.lru_cache(maxsize=None)
def _fixed_dim(suite: str, function: int, options: Tuple[Tuple[str, Any], ...]) -> int:
    return problems_pkg.make(suite, function, None, **dict(options)).dim


@dataclasses.dataclass(frozen=True)
class Sweep:
    """What to run. `functions=None` takes the suite's default list (CEC2017: no F2).
    `dims` must be empty for a suite whose dimension is fixed per function.
    `problem_options` (a dict or key-value pairs) go to every `problems.make`."""

    suite: str
    algorithms: Tuple[AlgoSpec, ...]
    dims: Tuple[int, ...] = ()
    functions: Optional[Tuple[int, ...]] = None
    runs: int = 30
    budget: Budget = Budget()
    seed: int = 0
    share_compiled: bool = True
    reference: Optional[str] = None  # for reports: default EDMO if present, else first
    name: str = ""  # a preset's name, for reports
    problem_options: Tuple[Tuple[str, Any], ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "algorithms", algorithms_from(self.algorithms))
        object.__setattr__(self, "dims", _unique_ints("dims", self.dims))  # 5 5 -> 5
        if self.functions is not None:
            object.__setattr__(self, "functions", _unique_ints("functions", self.functions))
        object.__setattr__(self, "problem_options", frozen_options(self.problem_options))
        if not isinstance(self.runs, int) or isinstance(self.runs, bool) or self.runs < 1:
            raise ValueError(f"runs must be a positive int, got {self.runs!r}")
        object.__setattr__(self, "seed", schema.seed(self.seed))
        labels = [a.label for a in self.algorithms]
        if self.reference is not None and self.reference not in labels:
            raise ValueError(f"reference {self.reference!r} is not among the algorithms "
                             f"{labels}")

    @property
    def fixed_dims(self) -> bool:
        """Whether the suite fixes the dimension of each function (no `dims`)."""
        return not problems_pkg.dims(self.suite)  # raises for an unknown suite

    def problems(self) -> Tuple[Tuple[int, int], ...]:
        """(function, dimension) of every problem in execution order: by dimension,
        then function (a fixed-dimension suite: by function)."""
        if self.fixed_dims:
            if self.dims:
                raise ValueError(f"{self.suite}: each function fixes its dimension; give no "
                                 f"dims (got {list(self.dims)})")
            return tuple((f, _fixed_dim(self.suite, f, self.problem_options))
                         for f in self.resolved_functions())
        if not self.dims:
            raise ValueError(f"a sweep needs at least one dimension; {self.suite} supports "
                             f"{list(problems_pkg.dims(self.suite))}")
        if self.functions is None:  # each dimension's own defaults (CEC2020 F7: not at D = 5)
            return tuple((p.function, d) for d in self.dims
                         for p in problems_pkg.suite(self.suite, d))
        return tuple((f, d) for d in self.dims for f in self.resolved_functions())

    def build(self, function: int, dim: int):
        """The problem (function, dim) with the sweep's problem options."""
        return problems_pkg.make(self.suite, function, None if self.fixed_dims else dim,
                                 **dict(self.problem_options))

    @property
    def reference_label(self) -> str:
        labels = [a.label for a in self.algorithms]
        if self.reference is not None:
            if self.reference not in labels:
                raise ValueError(f"reference {self.reference!r} is not among the "
                                 f"algorithms {labels}")
            return self.reference
        return "EDMO" if "EDMO" in labels else labels[0]

    def resolved_functions(self) -> Tuple[int, ...]:
        """The function numbers, checked against the suite (raises listing valid ones)."""
        valid = problems_pkg.functions(self.suite)  # raises for an unknown suite
        if self.functions is None:  # the union of every dimension's defaults
            dims = self.dims or (None,)
            have = {p.function for d in dims for p in problems_pkg.suite(self.suite, d)}
            return tuple(f for f in valid if f in have)
        bad = [f for f in self.functions if f not in valid]
        if bad:
            raise ValueError(f"{self.suite}: unknown function(s) {bad}; valid: {list(valid)}")
        return self.functions

    def spec(self) -> dict:
        """The JSON identity of the sweep: two sweeps with equal specs give equal arrays."""
        out = {
            "format": FORMAT,
            "suite": self.suite,
            "functions": list(self.resolved_functions()),
            "dims": list(self.dims),
            "algorithms": [a.to_json() for a in self.algorithms],
            "runs": self.runs,
            "budget": dataclasses.asdict(self.budget),
            "seed": self.seed,
            "share_compiled": self.share_compiled,
            "x64": bool(jax.config.jax_enable_x64),
            "prng_impl": str(jax.config.jax_default_prng_impl),
            "seeding": "fold_in(fold_in(key(seed), crc32('suite/F<f>/D<d>')), run)",
        }
        # Only where used, so that the spec of a plain CEC sweep (and the results
        # directories it accepts) stays what it was.
        if self.fixed_dims or self.problems() != tuple(
                (f, d) for d in self.dims for f in self.resolved_functions()):
            out["problem_dims"] = [list(p) for p in self.problems()]
        if self.problem_options:
            out["problem_options"] = dict(self.problem_options)
        return out

    def cells(self) -> List["Cell"]:
        """Cells in execution order: by dimension, function, algorithm, so that a
        sweep stopped midway has whole functions (every algorithm) to report (while
        `run` is still compiling programs ahead, cells whose program is ready go
        first). The compiled programs of a dimension stay in memory, one per algorithm."""
        return [Cell(a.label, self.suite, f, d) for f, d in self.problems()
                for a in self.algorithms]


@dataclasses.dataclass(frozen=True)
class Cell:
    label: str
    suite: str
    function: int
    dim: int

    @property
    def id(self) -> str:
        safe = re.sub(r"[^A-Za-z0-9._-]+", "_", self.label)
        if safe != self.label:
            safe += "-" + format(zlib.crc32(self.label.encode()), "08x")[:6]
        return f"{safe}__{self.suite}-F{self.function:02d}-D{self.dim}"


def problem_tag(suite: str, function: int, dim: int) -> int:
    return zlib.crc32(f"{suite}/F{function}/D{dim}".encode()) & 0x7FFFFFFF


def run_keys(seed: int, suite: str, function: int, dim: int, n: int,
             impl: Optional[str] = None) -> np.ndarray:
    """Key data `(n, 2)` uint32 of runs 0..n-1 on a problem (see the module docstring);
    `impl`: the PRNG implementation (default: JAX's default). `seed` in [0, 2**32),
    given to `key` as a uint32: the same bits with x64 on or off."""
    seed = np.uint32(schema.seed(seed))
    base = jax.random.fold_in(jax.random.key(seed, impl=impl),
                              problem_tag(suite, function, dim))
    keys = jax.vmap(lambda r: jax.random.fold_in(base, r))(jnp.arange(n, dtype=jnp.uint32))
    return np.asarray(jax.random.key_data(keys))


def config_json(cfg) -> dict:
    """The JSON of a config that a cell records (its scalar fields)."""
    if dataclasses.is_dataclass(cfg):
        return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)
                if isinstance(getattr(cfg, f.name), (int, float, str, bool, type(None)))}
    return {"repr": repr(cfg)}


def spec_config(spec: dict, label: str, dim: int) -> Tuple[str, dict]:
    """(the registry name, `config_json`) of the algorithm `label` of a saved spec
    at `dim`: what a cell of that spec records."""
    a = next(x for x in spec["algorithms"] if x["label"] == label)
    algo = algorithms_mod.get(a["algorithm"])
    b = spec["budget"]
    cfg = algo.config(pop_size=b["pop_size"], max_iters=b["max_iters"],
                      max_evals=Budget(**b).max_evals_at(dim), **a.get("options", {}))
    return algo.name, config_json(cfg)


def spec_problem(spec: dict, function: int, dim: int):
    """The problem (function, dim) of a saved spec, with its problem options."""
    fixed = not problems_pkg.dims(spec["suite"])
    return problems_pkg.make(spec["suite"], function, None if fixed else dim,
                             **dict(frozen_options(spec.get("problem_options", {}))))


def spec_diff(a: dict, b: dict) -> List[str]:
    """The keys in which two saved specs differ."""
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def spec_problems(spec: dict) -> Tuple[tuple, tuple, Tuple[Tuple[int, int], ...]]:
    """(functions, dims, (function, dim) problems) of a saved spec (`Sweep.spec`)."""
    functions = tuple(spec["functions"])
    if "problem_dims" in spec:  # a fixed dimension per function, or per-dimension defaults
        problems = tuple((int(f), int(d)) for f, d in spec["problem_dims"])
        return functions, tuple(sorted({d for _, d in problems})), problems
    dims = tuple(spec["dims"])
    return functions, dims, tuple((f, d) for d in dims for f in functions)

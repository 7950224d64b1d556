"""Sweeps: algorithms x problems x dimensions x runs, written cell by cell, resumable.

    from edmo_jax.experiments import sweep as ex
    sweep = ex.Sweep(suite="cec2020", dims=(10,), runs=30,
                     algorithms=ex.algorithms_from(["EDMO", "DMO", "EDMO[peep=1]"]),
                     budget=ex.Budget(pop_size=50, max_iters=500), seed=0)
    store = ex.run(sweep, "out/")          # resumes if out/ holds part of this sweep
    res = ex.load("out/")                  # arrays and metadata of every cell

Suites whose dimension is fixed by each function (the engineering designs, the UAV
scenarios: `problems.dims(suite) == ()`) take no `dims`; each problem runs at its
own dimension. `problem_options` are the suite's options, passed to every
`problems.make(suite, function, dim, **options)` and recorded in the spec:

    sweep = ex.Sweep(suite="engineering", algorithms=ex.algorithms_from(["EDMO", "DMO"]),
                     problem_options={"handling": "penalty"}, runs=30)

A cell is one (algorithm, function, dimension): all its runs are one compiled call,
`jax.jit(jax.vmap(algo.run, in_axes=(0, None, None)))`, with the runs axis laid out
over the devices of `edmo_jax.experiments.distributed`.

Seeds. Run `r` of every cell on problem (suite, F, D) uses the key
``fold_in(fold_in(key(seed), crc32("suite/F<F>/D<D>")), r)``: it depends on the
master seed, the problem and the run index only, never on the algorithm, so all
algorithms on a problem see the same keys (paired runs: for DMO-family algorithms
that is the same initial population), and a run does not depend on how many runs
or devices the sweep has. The key data of every run is saved with its results.

Results directory (open formats, every file written to a temporary name and then
renamed, so a killed sweep leaves only whole files):

    manifest.json              the sweep's spec, package versions, devices, and per
                               cell: seeds tag, evaluation counts, compile and wall
                               times (and how long the cell waited for a program
                               compiled ahead), the sha256 of its npz and of its
                               run keys
    cells/<cell>.npz           best_fitness (R,), best_position (R, D), curve (R, T),
                               evals (R, T), n_evals (R,), evals_by_phase (R, P),
                               initial_best (R,), n_nonfinite (R,), key_data (R, 2)
    cells/<cell>.json          that cell's metadata with the npz's sha256 (written
                               after the npz: the cell is done)
    cells/damaged/             cells that failed verification, set aside

Running a sweep on a directory resumes it: cells that verify (`Store.status`: the
checksum, every array, the run keys the spec gives) are skipped, damaged ones are
named, set aside and computed again with the missing ones, and the arrays are the
same as those of an uninterrupted sweep. A cell killed between its files and the
manifest's save gets its manifest entry back from its json. A directory made by a
different spec (other algorithms, budget, seed, runs, problems, problem options,
precision...) is
refused with the differences listed; nothing is overwritten or mixed. Bad input
is refused before anything is written (`check`).

Shared programs. A `Problem` is a pytree whose objective is static metadata, so
jax.jit compiles every CEC function apart, and for these optimizers compiling the
algorithm (not the objective) is most of the time. With `share_compiled=True` (the
default) the problems of one dimension (one shape) are presented to the algorithm
as members of one "bundle" problem whose objective is `lax.switch(index, [f_1, ...,
f_K])` on a traced index: all members have one pytree structure, so each algorithm
compiles once per dimension and the switch runs only the member's own branch. The
bundle holds the sweep's functions (recorded in the spec), so results are
reproducible from the spec. A bundled program is another XLA program, though: on
the tiny test suite its results equal separate programs' bit for bit
(tests/test_experiment.py), but for DMO on the engineering designs (pressure
vessel and welded beam, both D = 4) they differed in the last bits, so the studies
compile every problem apart (`share_compiled=False`).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import datetime
import functools
import hashlib
import io
import json
import os
import platform
import re
import subprocess
import sys
import time
import zlib
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import jax
import jax.numpy as jnp
import numpy as np

import problems as problems_pkg
from edmo_jax import algorithms as algorithms_mod
from edmo_jax.core import configs as config_types
from edmo_jax.experiments import claims, distributed
from edmo_jax.experiments.programs import (ARRAYS, Programs, cell_program, compile_cache,
                                           compile_cell, leaf_signature)
from edmo_jax.experiments.programs import COMPILE_CACHE_ENV, DEFAULT_COMPILE_CACHE  # noqa: F401

FORMAT = 1
MANIFEST = "manifest.json"
CELLS = "cells"
DAMAGED = "damaged"  # cells/damaged/: cells that failed verification, set aside


class SpecMismatch(ValueError):
    """The results directory was made by another sweep specification."""


# ----------------------------------------------------------------------------- spec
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


def _frozen_options(options) -> Tuple[Tuple[str, Any], ...]:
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
        object.__setattr__(self, "problem_options", _frozen_options(self.problem_options))
        if not isinstance(self.runs, int) or self.runs < 1:
            raise ValueError(f"runs must be a positive int, got {self.runs!r}")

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
    `impl`: the PRNG implementation (default: JAX's default)."""
    base = jax.random.fold_in(jax.random.key(seed, impl=impl),
                              problem_tag(suite, function, dim))
    keys = jax.vmap(lambda r: jax.random.fold_in(base, r))(jnp.arange(n, dtype=jnp.uint32))
    return np.asarray(jax.random.key_data(keys))


# ------------------------------------------------------------------ shared programs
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
    and its own bounds; it evaluates exactly as the original problem."""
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
            differentiable=differentiable))
    return out


# ---------------------------------------------------------------------------- store
def _atomic_write(path: str, write: Callable) -> None:
    tmp = f"{path}.tmp-{os.getpid()}@{claims.HOST}"  # the host: a shared directory
    with open(tmp, "wb") as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _write_json(path: str, obj) -> None:
    _atomic_write(path, lambda fh: fh.write(
        (json.dumps(obj, indent=1, sort_keys=False, default=_json_default) + "\n").encode()))


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _git(*args: str) -> Optional[str]:
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        done = subprocess.run(["git", *args], cwd=here, capture_output=True, text=True,
                              timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout if done.returncode == 0 else None


def versions() -> dict:
    """Python, platform and package versions, and the code's git state:
    `git_commit` (None outside a checkout) and `git_dirty`, the changed paths under
    edmo_jax/ and problems/ (the code that makes the numbers).

    Read once per process, when this module is imported (`_LOADED`): a commit made
    while a long sweep runs changes the checkout, not the code the process loaded,
    so every cell it writes records the code that computed it."""
    return copy.deepcopy(_LOADED)


def _read_versions() -> dict:
    import importlib.metadata as md
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("edmo-jax", "jax", "jaxlib", "numpy", "scipy", "matplotlib"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    out["git_commit"] = (_git("rev-parse", "HEAD") or "").strip() or None
    top = (_git("rev-parse", "--show-toplevel") or "").strip()
    status = _git("-C", top, "status", "--porcelain", "--", "edmo_jax", "problems") if top \
        else None
    out["git_dirty"] = None if status is None else sorted(
        {line[3:].strip() for line in status.splitlines() if line.strip()})
    return out


_LOADED = _read_versions()


def git_state(record: dict) -> str:
    """`<short commit>`, `+dirty(<paths>)` when edmo_jax/ or problems/ differed from it,
    of a `versions()` record ("unknown" outside a git checkout)."""
    commit = record.get("git_commit")
    if not commit:
        return "unknown"
    dirty = record.get("git_dirty") or []
    return commit[:7] + (f"+dirty({', '.join(dirty)})" if dirty else "")


def _diff(old: dict, new: dict) -> List[str]:
    keys = sorted(set(old) | set(new))
    return [f"{k}: directory has {old.get(k)!r}, this sweep has {new.get(k)!r}"
            for k in keys if old.get(k) != new.get(k)]


def _read_json(path: str, what: str):
    """A JSON file; a damaged one is a one-line ValueError naming it."""
    try:
        with open(path) as fh:
            return json.load(fh)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: {what} is not valid JSON ({e.msg}, line {e.lineno}); "
                         "the file is damaged") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: {what} is not a text file; the file is damaged") from None


def _check_manifest(path: str, manifest) -> dict:
    """The fields a report and a resume read, present and of the right kinds."""
    def bad(what):
        return ValueError(f"{path}: not an edmo manifest ({what}); restore it, or rerun "
                          "the sweep into a new directory")

    if not isinstance(manifest, dict):
        raise bad("not a JSON object")
    spec = manifest.get("spec")
    if not isinstance(spec, dict):
        raise bad("no 'spec' object")
    kinds = {"suite": str, "functions": list, "dims": list, "algorithms": list, "runs": int,
             "budget": dict, "seed": int}
    for k, kind in kinds.items():
        if not isinstance(spec.get(k), kind) or isinstance(spec.get(k), bool):
            raise bad(f"spec.{k} is missing or not a {kind.__name__}")
    for a in spec["algorithms"]:
        if not (isinstance(a, dict) and isinstance(a.get("label"), str)
                and isinstance(a.get("algorithm"), str)):
            raise bad("spec.algorithms holds an entry without a label and an algorithm")
    if not all(isinstance(x, int) for x in spec["functions"] + spec["dims"]):
        raise bad("spec.functions and spec.dims must hold ints")
    for k in ("pop_size", "max_iters", "max_evals", "evals_per_dim"):
        if k not in spec["budget"]:
            raise bad(f"spec.budget.{k} is missing")
    if not isinstance(manifest.get("cells", {}), dict):
        raise bad("'cells' is not an object")
    if not isinstance(manifest.get("versions", {}), dict):
        raise bad("'versions' is not an object")
    manifest.setdefault("cells", {})
    manifest.setdefault("versions", {})
    return manifest


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


class Store:
    """A results directory (see the module docstring).

    A cell is done only when it verifies (`status`): its json names it, its npz
    has the checksum the json records (and the manifest, when it has the cell),
    loads, holds every array with one row per run, and its run keys are the
    cell's own. A cell that fails is damaged: `set_aside` moves its files to
    cells/damaged/ and the sweep computes it again.
    """

    def __init__(self, root: str, manifest: dict, shared: bool = False):
        self.root = root
        self.manifest = manifest
        self._keys: Dict[Tuple[str, int, int], np.ndarray] = {}
        self.shared = shared  # other workers write into this directory (save_manifest)
        self._synced = dict(manifest["cells"])  # the entries as last read or written
        self.merged_before: Optional[set] = None  # shared: cells listed before the last save
        self.completed_here = False  # shared: this worker's save completed the sweep

    @property
    def spec(self) -> dict:
        return self.manifest["spec"]

    @classmethod
    def open(cls, root: str, sweep: Optional[Sweep] = None, write: bool = True,
             shared: bool = False) -> "Store":
        """Open `root` for `sweep`: create it, or check that it holds this sweep.
        `shared`: other workers may open and write it at the same time (the
        manifest is created and merged under the directory lock, `claims`)."""
        if shared and not os.path.exists(os.path.join(root, MANIFEST)):
            # Workers starting together: one creates the manifest, under the lock.
            if os.path.exists(root) and os.path.isdir(root) and os.listdir(root) and \
                    not os.path.isdir(os.path.join(root, CELLS)):
                cls.open(root, sweep, write)  # refuses a foreign directory, as below
            os.makedirs(os.path.join(root, CELLS), exist_ok=True)  # before .lock: not foreign
            with claims.lock(root):
                store = cls.open(root, sweep, write)
            store.shared = True
            return store
        if os.path.exists(root) and not os.path.isdir(root):
            raise ValueError(f"{root} is a file, not a results directory; give a directory "
                             "path (a new one, or one holding this sweep)")
        path = os.path.join(root, MANIFEST)
        if os.path.exists(path):
            manifest = _check_manifest(path, _read_json(path, "the manifest"))
            if sweep is not None:
                diff = _diff(manifest["spec"], sweep.spec())
                if diff:
                    raise SpecMismatch(
                        f"{root} holds results of a different sweep ({'; '.join(diff)}); "
                        "refusing to mix or overwrite them: use another output directory "
                        "(or delete this one)")
            return cls(root, manifest, shared)
        if sweep is None:
            raise ValueError(f"{root} is not a results directory (no {MANIFEST})")
        if os.path.isdir(root) and os.listdir(root) and not os.path.isdir(
                os.path.join(root, CELLS)):
            raise SpecMismatch(f"{root} exists, is not empty and is not an edmo results "
                               "directory; refusing to write into it")
        if os.path.isdir(os.path.join(root, CELLS)) and os.listdir(os.path.join(root, CELLS)):
            raise SpecMismatch(f"{root}/{CELLS} holds files but there is no {MANIFEST}; "
                               "refusing to mix results")
        manifest = {
            "format": FORMAT,
            "spec": sweep.spec(),
            "name": sweep.name,
            "reference": sweep.reference_label,
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(),
            "versions": versions(),
            "cells": {},
        }
        store = cls(root, manifest)
        if write and distributed.is_main():
            os.makedirs(os.path.join(root, CELLS), exist_ok=True)
            store.save_manifest()
        return store

    def save_manifest(self) -> None:
        """Write the manifest. A shared store merges the entries it added, changed or
        dropped since it last read the file into the file's current entries, under
        the directory lock, so that no other worker's entry is lost; it then holds
        the merged manifest (`merged_before`: the cells listed before the merge)."""
        path = os.path.join(self.root, MANIFEST)
        if not self.shared:
            _write_json(path, self.manifest)
            return
        mine = self.manifest["cells"]
        put = {k: v for k, v in mine.items() if self._synced.get(k) is not v}
        drop = [k for k in self._synced if k not in mine]
        with claims.lock(self.root):
            on_disk = _check_manifest(path, _read_json(path, "the manifest"))
            self.merged_before = set(on_disk["cells"])
            on_disk["cells"].update(put)
            for k in drop:
                on_disk["cells"].pop(k, None)
            _write_json(path, on_disk)
        self.manifest = on_disk
        self._synced = dict(on_disk["cells"])

    def refresh(self) -> None:
        """Read the manifest again (a shared store: other workers' entries)."""
        path = os.path.join(self.root, MANIFEST)
        self.manifest = _check_manifest(path, _read_json(path, "the manifest"))
        self._synced = dict(self.manifest["cells"])

    def cell_path(self, cell: Cell, ext: str) -> str:
        return os.path.join(self.root, CELLS, f"{cell.id}.{ext}")

    def expected_keys(self, cell: Cell) -> np.ndarray:
        """The key data of the cell's runs, from the spec (never from its files)."""
        k = (cell.suite, cell.function, cell.dim)
        if k not in self._keys:
            self._keys[k] = run_keys(self.spec["seed"], *k, self.spec["runs"],
                                     impl=self.spec.get("prng_impl"))
        return self._keys[k]

    def status(self, cell: Cell) -> Tuple[str, str]:
        """`("done", "")`, `("missing", "")` (never finished: no json) or
        `("damaged", why)`."""
        jpath, npath = self.cell_path(cell, "json"), self.cell_path(cell, "npz")
        if not os.path.exists(jpath):
            return "missing", ""
        try:
            meta = _read_json(jpath, "the cell's metadata")
            data = open(npath, "rb").read()
        except (ValueError, OSError) as e:
            return "damaged", str(e)
        if not isinstance(meta, dict) or meta.get("cell") != cell.id:
            other = meta.get("cell") if isinstance(meta, dict) else None
            return "damaged", f"{jpath} is the metadata of another cell ({other!r})"
        if "sha256" in meta and _sha256(data) != meta["sha256"]:
            return "damaged", (f"{npath} does not match the checksum in its json "
                               "(truncated or replaced)")
        listed = self.manifest["cells"].get(cell.id, {}).get("sha256")
        if listed is not None and listed != meta.get("sha256"):
            return "damaged", (f"{npath} is not the file {MANIFEST} recorded "
                               "(copied from another sweep?)")
        try:
            with np.load(io.BytesIO(data)) as z:
                arrays = {k: z[k] for k in z.files}
        except Exception as e:  # noqa: BLE001  (np.load raises many kinds on bad bytes)
            return "damaged", f"{npath} cannot be read ({type(e).__name__}: {e})"
        runs = self.spec["runs"]
        for name in ARRAYS + ("key_data",):
            if name not in arrays or np.shape(arrays[name])[:1] != (runs,):
                return "damaged", f"{npath} lacks {name} with one row per run ({runs})"
        if not np.array_equal(arrays["key_data"], self.expected_keys(cell)):
            return "damaged", f"{npath} holds the runs of another cell (its run keys differ)"
        return "done", ""

    def is_done(self, cell: Cell) -> bool:
        return self.status(cell)[0] == "done"

    def set_aside(self, cell: Cell) -> str:
        """Move a damaged cell's files to cells/damaged/ (never deleted); returns
        that directory. The manifest forgets the cell."""
        target = os.path.join(self.root, CELLS, DAMAGED)
        os.makedirs(target, exist_ok=True)
        for ext in ("npz", "json"):
            src = self.cell_path(cell, ext)
            if os.path.exists(src):
                dst, n = os.path.join(target, f"{cell.id}.{ext}"), 0
                while os.path.exists(dst):
                    n += 1
                    dst = os.path.join(target, f"{cell.id}.{ext}.{n}")
                with contextlib.suppress(FileNotFoundError):  # another worker moved it
                    os.replace(src, dst)
        if self.manifest["cells"].pop(cell.id, None) is not None:
            self.save_manifest()
        return target

    def reconcile(self, cells: Sequence[Cell], stream=None) -> List[bool]:
        """Which of `cells` are done. Damaged cells are named on `stream` and set
        aside; a done cell missing from the manifest (killed between its files and
        the manifest's save) gets its entry back from its own json."""
        self.remove_stale_temporaries()
        done, changed = [], False
        for cell in cells:
            state, why = self.status(cell)
            if state == "damaged":
                where = self.set_aside(cell)
                (stream or sys.stderr).write(f"damaged cell {cell.id}: {why}; moved to "
                                             f"{where}, computing it again\n")
            elif state == "done" and cell.id not in self.manifest["cells"]:
                self.manifest["cells"][cell.id] = self.read_cell(cell)[1]
                changed = True
            elif state == "missing" and self.manifest["cells"].pop(cell.id, None) is not None:
                changed = True
            done.append(state == "done")
        if changed:
            self.save_manifest()
        return done

    def remove_stale_temporaries(self) -> None:
        """Delete the temporary files (`<name>.tmp-<pid>`) of writers that no longer
        run: a kill during a write leaves one; the file it was for is untouched."""
        for d in (self.root, os.path.join(self.root, CELLS)):
            for name in os.listdir(d) if os.path.isdir(d) else ():
                m = re.fullmatch(r".+\.tmp-(\d+)(?:@(.+))?", name)
                if m and m.group(2) in (None, claims.HOST) and int(m.group(1)) != os.getpid() \
                        and not claims.alive(int(m.group(1))):  # another host's pid: not ours to judge
                    os.remove(os.path.join(d, name))

    def write_cell(self, cell: Cell, arrays: Dict[str, np.ndarray], meta: dict) -> None:
        """npz, then its json with the npz's sha256 (the json marks the cell done),
        then the manifest; each written to a temporary name and renamed."""
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        data = buf.getvalue()
        meta = {**meta, "sha256": _sha256(data),
                "keys_sha256": _sha256(np.ascontiguousarray(arrays["key_data"]).tobytes())}
        _atomic_write(self.cell_path(cell, "npz"), lambda fh: fh.write(data))
        _write_json(self.cell_path(cell, "json"), meta)  # last: marks the cell done
        self.manifest["cells"][cell.id] = meta
        self.save_manifest()

    def read_cell(self, cell: Cell) -> Tuple[Dict[str, np.ndarray], dict]:
        with np.load(self.cell_path(cell, "npz")) as z:
            arrays = {k: z[k] for k in z.files}
        meta = _read_json(self.cell_path(cell, "json"), "the cell's metadata")
        return arrays, meta


# --------------------------------------------------------------------------- runner
class Progress:
    """A plain-text progress bar with an ETA on stderr (one line per cell when
    stderr is not a terminal)."""

    def __init__(self, total: int, skipped: int = 0, stream=None, enabled: bool = True,
                 width: int = 24):
        self.total, self.done, self.width = total, skipped, width
        self.stream = stream or sys.stderr
        self.enabled = enabled and distributed.is_main()
        self.start = time.perf_counter()
        self.session = 0
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        if skipped and self.enabled:
            self.stream.write(f"resuming: {skipped}/{total} cells already done\n")

    @staticmethod
    def _fmt(s: float) -> str:
        s = int(round(s))
        return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"

    def update(self, what: str) -> None:
        self.done += 1
        self.session += 1
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        left = self.total - self.done
        eta = elapsed / self.session * left
        fill = int(self.width * self.done / max(self.total, 1))
        line = (f"[{'#' * fill}{'.' * (self.width - fill)}] {self.done}/{self.total} cells  "
                f"elapsed {self._fmt(elapsed)}  ETA {self._fmt(eta)}  {what}")
        if self.tty:
            self.stream.write("\r" + line.ljust(110) + ("\n" if left == 0 else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def configs(sweep: Sweep, dim: int) -> Dict[str, Tuple[Any, Any]]:
    """label -> (Algorithm, Config) at `dim`; raises for unknown names or options."""
    out = {}
    b = sweep.budget
    for a in sweep.algorithms:
        algo = algorithms_mod.get(a.algorithm)
        try:
            cfg = algo.config(pop_size=b.pop_size, max_iters=b.max_iters,
                              max_evals=b.max_evals_at(dim), **dict(a.options))
        except TypeError as e:
            raise ValueError(f"{a.label}: bad option for {a.algorithm}: {e}") from None
        except ValueError as e:
            raise ValueError(f"{a.label} at D = {dim}: {e}") from None
        out[a.label] = (algo, cfg)
    return out


def run(sweep: Sweep, out_dir: str, *, n_devices: Optional[int] = None,
        progress: bool = True, callback: Optional[Callable[[Cell, dict], None]] = None,
        stream=None, shared: bool = False,
        claim_timeout_s: float = claims.TIMEOUT_S, cache=None,
        labels: Optional[Sequence[str]] = None, functions: Optional[Sequence[int]] = None,
        compile_ahead: bool = True) -> Store:
    """Run (or resume) `sweep` into `out_dir`; returns the store.

    `labels`, `functions`: compute only the cells of these algorithm labels and/or
    function numbers in this call (the others stay missing, for a later call or
    another directory whose archive `archive.merge` joins to this one's; the spec,
    and so every shared program and result, is the whole sweep's). Each
    cell's json records the code (`git_state`) that computed it, so a directory
    filled by calls at several commits says which cell came from which.

    `cache`: JAX's persistent compilation cache during the sweep (`compile_cache`:
    default on, in `$EDMO_COMPILE_CACHE` or ~/.cache/edmo-jax; False turns it off;
    a cache the user configured is used as it is).

    `compile_ahead` (default True): one background thread compiles the sweep's
    programs while the cells of those already compiled run, and those cells go
    first (`programs.Programs`); the results are the same, only the order of the
    cells' computation changes. Off for shared workers and jax.distributed.

    `n_devices`: how many local devices carry the runs axis (default all).
    `callback(cell, meta)` is called after each cell this process writes.

    `shared=True`: this process is one of several independent workers on `out_dir`
    (SLURM array tasks, shells; see `claims`). Each cell is claimed before it is
    computed, so no cell is computed twice; cells claimed by live workers are left
    to them; the worker waits, polling, until every cell is done, and takes over a
    claim that expires (`claim_timeout_s` without a heartbeat, or a dead pid of
    this host). The manifest is merged, never overwritten. The returned store's
    `completed_here` is true in exactly one worker: the one whose manifest update
    completed the sweep (the CLI writes the report there). Opt-in: it leaves
    claim files while running, trusts the hosts' clocks to `claim_timeout_s`, and
    cannot be combined with `jax.distributed` (whose processes share each cell).

    Everything is checked before anything is written (`check`): a sweep that fails
    on bad input leaves `out_dir` as it was. On resume, damaged cells are named on
    `stream` (default stderr), set aside in cells/damaged/ and computed again.
    """
    if shared and jax.process_count() > 1:
        raise ValueError("shared=True is for independent processes; with jax.distributed "
                         "all processes compute every cell together (use one or the other)")
    with compile_cache(cache):
        return _run(sweep, out_dir, n_devices, progress, callback, stream, shared,
                    claim_timeout_s, labels, functions, compile_ahead)


def _run(sweep, out_dir, n_devices, progress, callback, stream, shared,
         claim_timeout_s, labels=None, functions=None, compile_ahead=True) -> Store:
    pairs = sweep.problems()
    for what, chosen, valid in (("labels", labels, [a.label for a in sweep.algorithms]),
                                ("functions", functions, sorted({f for f, _ in pairs}))):
        unknown = sorted(set(chosen) - set(valid)) if chosen is not None else []
        if unknown:
            raise ValueError(f"{what} {unknown} are not in the sweep; valid {what}: {valid}")
    dims = sorted({d for _, d in pairs})
    all_configs = {d: configs(sweep, d) for d in dims}  # fail early, write nothing
    built = {p: sweep.build(*p) for p in pairs}
    # Shared programs only among problems of one shape (one dimension).
    shared_programs = dict(built)
    for d in dims:
        group = [p for p in pairs if p[1] == d]
        if sweep.share_compiled and len(group) > 1:
            shared_programs.update(zip(group, bundle([built[p] for p in group])))
    mesh = distributed.run_mesh(n_devices)
    check(all_configs, built)
    store = Store.open(out_dir, sweep, shared=shared)
    cells = sweep.cells()
    if labels is not None:
        cells = [c for c in cells if c.label in set(labels)]
    if functions is not None:
        cells = [c for c in cells if c.function in set(functions)]
    code = git_state(versions())
    done = distributed.broadcast_from_main(np.array(
        store.reconcile(cells, stream) if distributed.is_main() else [0] * len(cells),
        dtype=np.int32)).astype(bool)
    n_pad = distributed.padded(sweep.runs, mesh)
    bar = Progress(len(cells), int(done.sum()), stream=stream, enabled=progress)
    todo = [c for c, d in zip(cells, done) if not d]

    def signature(cell: Cell) -> tuple:
        problem = shared_programs[cell.function, cell.dim]
        return cell.label, cell.dim, mesh.devices.size, leaf_signature(problem)

    def compile_for(cell: Cell):
        algo, cfg = all_configs[cell.dim][cell.label]
        return compile_cell(algo, cfg, mesh, run_keys(sweep.seed, cell.suite, cell.function,
                                                      cell.dim, n_pad),
                            shared_programs[cell.function, cell.dim])

    # Compiled ahead only where this process alone picks the order of its cells:
    # not across jax.distributed's processes (they compute each cell together, in
    # one order), nor among shared workers (each claims cells as it goes).
    programs = Programs(todo, signature, compile_for,
                        ahead=compile_ahead and not shared and jax.process_count() == 1)

    def compute(cell: Cell) -> Tuple[Dict[str, np.ndarray], dict]:
        original = built[cell.function, cell.dim]
        problem = shared_programs[cell.function, cell.dim]
        algo, cfg = all_configs[cell.dim][cell.label]
        key_data = run_keys(sweep.seed, cell.suite, cell.function, cell.dim, n_pad)
        exe, compile_s, compiled_by, waited_s = programs.get(cell)
        t1 = time.perf_counter()
        out = exe(key_data, problem)
        run_s = time.perf_counter() - t1
        arrays = {name: np.asarray(v)[: sweep.runs] for name, v in out.items()}
        arrays["key_data"] = key_data[: sweep.runs]
        phases = list(getattr(algo, "phases", ()))
        meta = {
            "cell": cell.id, "label": cell.label, "algorithm": algo.name,
            "suite": cell.suite, "function": cell.function, "dim": cell.dim,
            "problem": original.name, "optimum": original.optimum, "runs": sweep.runs,
            "seed_tag": problem_tag(cell.suite, cell.function, cell.dim),
            "config": _config_json(cfg), "phases": phases,
            "n_evals": {"min": int(arrays["n_evals"].min()), "max": int(arrays["n_evals"].max()),
                        "mean": float(arrays["n_evals"].mean())},
            "evals_by_phase": dict(zip(phases, arrays["evals_by_phase"].sum(0).tolist())),
            "iterations": int(arrays["curve"].shape[1]),
            "compile_s": round(compile_s, 3), "run_s": round(run_s, 3),
            "compiled_by": compiled_by, "compile_wait_s": round(waited_s, 3),
            "shared_program": problem is not original,
            "devices": int(mesh.devices.size), "processes": jax.process_count(),
            "device_kind": mesh.devices.flat[0].device_kind,
            "padded_runs": n_pad, "code": code,
        }
        if shared:
            meta["worker"] = f"{claims.HOST}:{os.getpid()}"
        return arrays, meta

    def finish(cell: Cell, meta: dict) -> None:
        bar.update(f"{cell.label} {cell.suite} F{cell.function} D{cell.dim}")
        if callback is not None:
            callback(cell, meta)

    with programs:
        if shared:
            _work_shared(store, todo, cells, compute, finish, claim_timeout_s, stream)
            return store
        for cell in programs.ready_first(todo):
            arrays, meta = compute(cell)
            if distributed.is_main():
                store.write_cell(cell, arrays, meta)
            finish(cell, meta)
    return store


def _work_shared(store: Store, pending: List[Cell], cells: List[Cell], compute, finish,
                 timeout_s: float, stream) -> None:
    """The loop of one worker on a shared directory (see `run`): claim a pending
    cell, check it is still not done, compute it with a heartbeat, write it;
    skip cells that live workers hold; poll until every cell is done."""
    ids = {c.id for c in cells}

    def completes(save) -> bool:  # whether this save turned the manifest complete
        store.merged_before = None
        save()
        before = store.merged_before
        return before is not None and not ids <= before and ids <= set(store.manifest["cells"])

    poll_s = min(2.0, timeout_s / 20)
    while pending:
        held_by_others = []
        for cell in pending:
            if store.is_done(cell):  # another worker wrote it
                continue
            claim = claims.try_claim(store.cell_path(cell, "claim"), store.root, timeout_s)
            if claim is None:
                held_by_others.append(cell)
                continue
            try:
                store.refresh()  # its last writer's manifest entry, before judging it
                if store.is_done(cell):  # written between the check and the claim
                    continue
                with claim.heartbeat(timeout_s / 10):
                    arrays, meta = compute(cell)
                if not claim.held():  # taken over: this worker was presumed dead
                    (stream or sys.stderr).write(f"cell {cell.id}: claim taken over by "
                                                 "another worker; not writing it\n")
                    continue
                store.completed_here |= completes(
                    functools.partial(store.write_cell, cell, arrays, meta))
                finish(cell, meta)
            finally:
                claim.release()
        pending = held_by_others
        if pending:
            time.sleep(poll_s)
    # Every cell is done; entries lost with a worker killed between its cell and
    # its manifest update come back from the cells' own json.
    store.refresh()
    store.completed_here |= completes(lambda: store.reconcile(cells, stream))


def check(all_configs: Dict[int, Dict[str, Tuple[Any, Any]]],
          built: Dict[Tuple[int, int], Any]) -> None:
    """Trace (not compile) every algorithm's program once per dimension, and every
    objective once, so that bad input raises here, before a file is written.
    `built` maps (function, dim) to its problem."""
    kd = jax.ShapeDtypeStruct((1, 2), jnp.uint32)
    for dim in sorted({d for _, d in built}):
        problems_at = [p for (_, d), p in built.items() if d == dim]
        x = jax.ShapeDtypeStruct((dim,), jnp.asarray(problems_at[0].lower).dtype)
        for p in problems_at:
            jax.eval_shape(p, x)  # e.g. a vector-valued objective
        for label, (algo, cfg) in all_configs[dim].items():
            try:
                jax.eval_shape(cell_program(algo, cfg), kd, problems_at[0])
            except ValueError as e:
                raise ValueError(f"{label} at D = {dim}: {e}") from None


def _config_json(cfg) -> dict:
    if dataclasses.is_dataclass(cfg):
        return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)
                if isinstance(getattr(cfg, f.name), (int, float, str, bool, type(None)))}
    return {"repr": repr(cfg)}


# -------------------------------------------------------------------------- results
def spec_problems(spec: dict) -> Tuple[tuple, tuple, Tuple[Tuple[int, int], ...]]:
    """(functions, dims, (function, dim) problems) of a saved spec (`Sweep.spec`)."""
    functions = tuple(spec["functions"])
    if "problem_dims" in spec:  # a fixed dimension per function, or per-dimension defaults
        problems = tuple((int(f), int(d)) for f, d in spec["problem_dims"])
        return functions, tuple(sorted({d for _, d in problems})), problems
    dims = tuple(spec["dims"])
    return functions, dims, tuple((f, d) for d in dims for f in functions)


class Results:
    """The cells of a results directory, for statistics, tables and plots.

    Only cells that verify (`Store.status`) count; `missing()` lists the others
    with the reason. `reference` overrides the manifest's reference algorithm."""

    def __init__(self, root: str, reference: Optional[str] = None):
        self.store = Store.open(root, None)
        self.root = root
        spec = self.store.spec
        self.spec = spec
        self.suite = spec["suite"]
        self.functions, self.dims, self.problems = spec_problems(spec)
        self.problem_options = _frozen_options(spec.get("problem_options", {}))
        self.labels = tuple(a["label"] for a in spec["algorithms"])
        self.runs = spec["runs"]
        if reference is not None and reference not in self.labels:
            raise ValueError(f"reference {reference!r} is not among the algorithms of "
                             f"{root}: {list(self.labels)}")
        self.reference = reference or self.store.manifest.get("reference") or self.labels[0]
        self.name = self.store.manifest.get("name", "")
        self._cache: Dict[Tuple[str, int, int], Tuple[dict, dict]] = {}
        self._status: Dict[Tuple[str, int, int], Tuple[str, str]] = {}

    @property
    def manifest(self) -> dict:
        return self.store.manifest

    def dim_of(self, function: int) -> int:
        """The dimension of `function` in a sweep of a fixed-dimension suite."""
        dims = [d for f, d in self.problems if f == function]
        if len(dims) != 1:
            raise ValueError(f"function {function} has dimensions {dims} in this sweep")
        return dims[0]

    def problem(self, function: int, dim: Optional[int] = None):
        """The problem of a cell, rebuilt from the spec (suite and problem options)."""
        dim = self.dim_of(function) if dim is None else dim
        fixed = "problem_dims" in self.spec
        return problems_pkg.make(self.suite, function, None if fixed else dim,
                                 **dict(self.problem_options))

    def status(self, label: str, function: int, dim: int) -> Tuple[str, str]:
        key = (label, function, dim)
        if key not in self._status:
            self._status[key] = self.store.status(Cell(label, self.suite, function, dim))
        return self._status[key]

    def has(self, label: str, function: int, dim: int) -> bool:
        return self.status(label, function, dim)[0] == "done"

    def missing(self, dim: Optional[int] = None) -> List[Tuple[Cell, str, str]]:
        """`(cell, "missing" or "damaged", why)` of every cell that does not verify."""
        out = []
        for f, d in self.problems:
            if dim is not None and d != dim:
                continue
            for a in self.labels:
                state, why = self.status(a, f, d)
                if state != "done":
                    out.append((Cell(a, self.suite, f, d), state, why))
        return out

    def cell(self, label: str, function: int, dim: int) -> Tuple[dict, dict]:
        key = (label, function, dim)
        if key not in self._cache:
            state, why = self.status(label, function, dim)
            if state != "done":
                raise ValueError(f"cell {Cell(label, self.suite, function, dim).id} of "
                                 f"{self.root} is {state}" + (f": {why}" if why else "") +
                                 "; run the sweep again to compute it")
            self._cache[key] = self.store.read_cell(Cell(label, self.suite, function, dim))
        return self._cache[key]

    def optimum(self, label: str, function: int, dim: int) -> float:
        opt = self.cell(label, function, dim)[1].get("optimum")
        return 0.0 if opt is None else float(opt)

    def fitness(self, label: str, function: int, dim: int) -> np.ndarray:
        return self.cell(label, function, dim)[0]["best_fitness"]

    def errors(self, label: str, function: int, dim: int) -> np.ndarray:
        """Final error f - f* per run (f itself where f* is unknown)."""
        return self.fitness(label, function, dim) - self.optimum(label, function, dim)

    def complete(self, dim: int) -> Tuple[Tuple[str, ...], Tuple[int, ...]]:
        """Every label, and the functions of which every algorithm's cell at `dim`
        verifies (only those can be ranked)."""
        fns = tuple(f for f in self.functions if all(self.has(a, f, dim) for a in self.labels))
        return self.labels, fns


def load(root: str, reference: Optional[str] = None) -> Results:
    return Results(root, reference)

"""The results reader: the cells of a results directory that verify, by label,
function and dimension, for statistics, tables and plots.

    from edmo_jax.experiments import results
    res = results.load("out/")                    # every cell that verifies
    res.errors("EDMO", 1, 10)                     # final error f - f* per run
"""

from __future__ import annotations

from typing import Dict, List, Optional, Tuple

import numpy as np

from edmo_jax.experiments.spec import Cell, frozen_options, spec_problem, spec_problems
from edmo_jax.experiments.store import Store


def read_spec(view, spec: dict, reference: Optional[str], where: str) -> None:
    """Set on `view` (a `Results` or an `archive.Archive`) what both read of a saved
    spec: `suite`, `functions`, `dims`, `problems`, `problem_options`, `labels`, `runs`;
    a `reference` not among the labels is a ValueError naming `where`."""
    view.suite = spec["suite"]
    view.functions, view.dims, view.problems = spec_problems(spec)
    view.problem_options = frozen_options(spec.get("problem_options", {}))
    view.labels = tuple(a["label"] for a in spec["algorithms"])
    view.runs = spec["runs"]
    if reference is not None and reference not in view.labels:
        raise ValueError(f"reference {reference!r} is not among the algorithms of "
                         f"{where}: {list(view.labels)}")


class Results:
    """The cells of a results directory, for statistics, tables and plots.

    Only cells that verify (`Store.status`) count; `missing()` lists the others
    with the reason. `reference` overrides the manifest's reference algorithm."""

    def __init__(self, root: str, reference: Optional[str] = None):
        self.store = Store.open(root, None)
        self.root = root
        self.spec = self.store.spec
        read_spec(self, self.spec, reference, root)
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
        return spec_problem(self.spec, function, dim)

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

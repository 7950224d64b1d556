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

This module is the front door; each idea lives in a module of its own, and every
name below is re-exported here:

    spec          `Sweep`, `AlgoSpec`, `Budget`, `Cell`, and the seeds (`run_keys`)
    bundling      the problems of one dimension sharing one compiled program
    store         the results directory (`Store`): cells that verify, resume
    provenance    the versions and git state recorded with every cell
    execute       `run`: the cells computed into the store
    results       `load` / `Results`: the cells that verify, for reports
"""

from edmo_jax.experiments.bundling import bundle
from edmo_jax.experiments.execute import Progress, check, configs, run
from edmo_jax.experiments.programs import (ARRAYS, COMPILE_CACHE_ENV, DEFAULT_COMPILE_CACHE,
                                           Programs, cell_program, compile_cache, compile_cell,
                                           leaf_signature)
from edmo_jax.experiments.provenance import git_state, versions
from edmo_jax.experiments.results import Results, load
from edmo_jax.experiments.spec import (FORMAT, AlgoSpec, Budget, Cell, Sweep, algorithms_from,
                                       problem_tag, run_keys, spec_problems)
from edmo_jax.experiments.store import CELLS, DAMAGED, MANIFEST, SpecMismatch, Store

__all__ = [
    "ARRAYS", "AlgoSpec", "Budget", "CELLS", "COMPILE_CACHE_ENV", "Cell", "DAMAGED",
    "DEFAULT_COMPILE_CACHE", "FORMAT", "MANIFEST", "Programs", "Progress", "Results",
    "SpecMismatch", "Store", "Sweep", "algorithms_from", "bundle", "cell_program", "check",
    "compile_cache", "compile_cell", "configs", "git_state", "leaf_signature", "load",
    "problem_tag", "run", "run_keys", "spec_problems", "versions",
]

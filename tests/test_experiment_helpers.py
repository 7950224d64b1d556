"""A tiny problem suite ("tiny": shifted sphere, Rastrigin, Rosenbrock with biases
100, 200, 300) and a fabricated results directory, shared by the experiment, CLI,
plot and sharding tests. Importing this module registers the suite."""

import os

import jax.numpy as jnp
import numpy as np

import problems
from edmo_jax.experiments import sweep as ex


def _sphere(x):
    return jnp.sum((x - 0.5) ** 2) + 100.0


def _rastrigin(x):
    return jnp.sum(x ** 2 - 10.0 * jnp.cos(2 * jnp.pi * x) + 10.0) + 200.0


def _rosenbrock(x):
    return jnp.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2) + 300.0


FUNCTIONS = {1: _sphere, 2: _rastrigin, 3: _rosenbrock}


def build(function, dim):
    p = problems.from_function(FUNCTIONS[function], -5.0 * np.ones(dim), 5.0 * np.ones(dim),
                               name=f"tiny F{function}", optimum=100.0 * function)
    return p.replace(suite="tiny", function=function)


problems.register("tiny", build, (1, 2, 3), (2, 3, 4))


def cell_arrays(root):
    """{npz file name: {array name: array}} of every cell of a results directory."""
    out = {}
    for name in sorted(os.listdir(os.path.join(root, "cells"))):
        if name.endswith(".npz"):
            with np.load(os.path.join(root, "cells", name)) as z:
                out[name] = {k: z[k] for k in z.files}
    return out


def tiny_sweep(**kw):
    base = dict(suite="tiny", algorithms=("PSO",), dims=(3,), runs=3,
                budget=ex.Budget(pop_size=6, max_iters=4), seed=7)
    base.update(kw)
    return ex.Sweep(**base)


def fake_results(root, labels=("EDMO", "DMO", "PSO"), functions=(1, 2), dim=3, runs=6,
                 iters=6, seed=0):
    """A results directory written through the store without running anything:
    algorithm k has errors about 10**k, EDMO the smallest."""
    sweep = ex.Sweep(suite="tiny", algorithms=labels, dims=(dim,), functions=functions,
                     runs=runs, budget=ex.Budget(pop_size=6, max_iters=iters), seed=seed)
    store = ex.Store.open(str(root), sweep)
    rng = np.random.default_rng(seed)
    for cell in sweep.cells():
        k = labels.index(cell.label)
        opt = 100.0 * cell.function
        final = 10.0 ** k * (1 + rng.random(runs))
        curve = final[:, None] * np.linspace(10, 1, iters)[None, :] + opt
        arrays = {"best_fitness": curve[:, -1], "best_position": rng.random((runs, dim)),
                  "curve": curve, "evals": np.tile(np.arange(1, iters + 1) * 10, (runs, 1)),
                  "n_evals": np.full(runs, iters * 10), "evals_by_phase": np.ones((runs, 2)),
                  "initial_best": curve[:, 0], "n_nonfinite": np.zeros(runs, int),
                  "key_data": ex.run_keys(seed, "tiny", cell.function, dim, runs)}
        meta = {"cell": cell.id, "label": cell.label, "algorithm": cell.label,
                "suite": "tiny", "function": cell.function, "dim": dim, "optimum": opt,
                "runs": runs, "n_evals": {"min": iters * 10, "max": iters * 10,
                                          "mean": iters * 10.0},
                "compile_s": 1.0, "run_s": 0.5, "devices": 1, "processes": 1}
        store.write_cell(cell, arrays, meta)
    return os.fspath(root)


def write_cells(root, sweep, positions, iters=5):
    """A results directory of `sweep` written through the store without running:
    cell (label, f, d) holds the final designs `positions(label, problem) -> (runs, D)`,
    their fitness as best_fitness, and a made-up convergence curve ending there."""
    store = ex.Store.open(str(root), sweep)
    for cell in sweep.cells():
        problem = sweep.build(cell.function, cell.dim)
        x = np.asarray(positions(cell.label, problem), dtype=float)
        f = np.asarray(problem(x), dtype=float)
        curve = f[:, None] * np.linspace(3.0, 1.0, iters)[None, :]
        arrays = {"best_fitness": f, "best_position": x, "curve": curve,
                  "evals": np.tile(np.arange(1, iters + 1) * 10, (len(f), 1)),
                  "n_evals": np.full(len(f), iters * 10), "evals_by_phase": np.ones((len(f), 1)),
                  "initial_best": curve[:, 0], "n_nonfinite": np.zeros(len(f), int),
                  "key_data": ex.run_keys(sweep.seed, cell.suite, cell.function, cell.dim,
                                          len(f))}
        meta = {"cell": cell.id, "label": cell.label, "suite": cell.suite,
                "function": cell.function, "dim": cell.dim, "optimum": problem.optimum,
                "runs": len(f), "compile_s": 1.0, "run_s": 0.5, "device_kind": "cpu"}
        store.write_cell(cell, arrays, meta)
    return ex.load(str(root))

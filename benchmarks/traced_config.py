"""One program for the variants of a sweep: is it bit for bit?

A sweep compiles one program per (algorithm, configuration, dimension): the
configuration is a constant of the program (`programs.cell_program`). Variants that
differ only in float hyper-parameters (the config's pytree leaves, e.g. the four
EDMO columns of `paper-peep`, `EDMO[peep=1..4]`) have the same shapes, so one
program with the leaves as arguments could serve them all, compiled once instead
of once per variant. That is only a speed change if it gives the same numbers.

For each algorithm and function this compiles the cell program both ways (leaves
as constants; leaves as weakly typed arguments, so the dtypes are the same), runs
both on the same keys and compares every output array bit for bit; where they
differ it prints the first iteration at which the convergence curves part and the
largest relative difference of the final best fitness.

    python benchmarks/traced_config.py                    # EDMO, DMO, PSO; F5, F10
    python benchmarks/traced_config.py --algorithms CMA-ES L-SHADE --functions 1 5
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import numpy as np  # noqa: E402

jax.config.update("jax_enable_x64", True)

import problems  # noqa: E402
from edmo_jax import algorithms  # noqa: E402
from edmo_jax.experiments import distributed, programs, sweep as ex  # noqa: E402


def leaves_as_arguments(algo, treedef):
    """The cell program (`programs.cell_program`) with the config rebuilt from
    argument leaves instead of closed over as constants."""
    def program(key_data, problem, leaves):
        config = jax.tree_util.tree_unflatten(treedef, leaves)
        return programs.cell_program(algo, config)(key_data, problem)

    return program


def compare(name: str, function: int, dim: int, runs: int, pop: int, iters: int) -> dict:
    opts = distributed.compiler_options(distributed.run_mesh(1))
    prob = problems.make("cec2017", function, dim)
    kd = ex.run_keys(0, "cec2017", function, dim, runs)
    algo = algorithms.get(name)
    cfg = algo.config(pop_size=pop, max_iters=iters)
    const = distributed.compile_batch_invariant(programs.cell_program(algo, cfg), opts, kd, prob)
    leaves, treedef = jax.tree_util.tree_flatten(cfg)
    leaves = [jax.numpy.asarray(v) for v in leaves]  # weakly typed, as the constants
    traced = distributed.compile_batch_invariant(leaves_as_arguments(algo, treedef), opts,
                                                 kd, prob, leaves)
    a, b = const(kd, prob), traced(kd, prob, leaves)
    same = all(np.array_equal(np.asarray(a[k]), np.asarray(b[k]), equal_nan=True) for k in a)
    ca, cb = np.asarray(a["curve"]), np.asarray(b["curve"])
    parted = (ca != cb).any(axis=0)
    fa, fb = np.asarray(a["best_fitness"]), np.asarray(b["best_fitness"])
    rel = float(np.max(np.abs(fa - fb) / np.maximum(np.abs(fa), np.finfo(float).tiny)))
    return {"algorithm": name, "function": function, "leaves": len(leaves), "same": same,
            "first_iteration_apart": int(np.argmax(parted)) if parted.any() else None,
            "max_rel_best": rel}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--algorithms", nargs="+", default=["EDMO", "DMO", "PSO"])
    ap.add_argument("--functions", nargs="+", type=int, default=[5, 10])
    ap.add_argument("--dim", type=int, default=10)
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--pop", type=int, default=20)
    ap.add_argument("--iters", type=int, default=30)
    args = ap.parse_args(argv)
    print(f"CEC2017, D = {args.dim}, {args.runs} runs, N = {args.pop}, T = {args.iters}, "
          f"jax {jax.__version__}, {jax.default_backend()}")
    print("| algorithm | function | leaves | bit for bit | first iteration apart "
          "| largest relative difference of the best |")
    print("|---|---|---:|---|---:|---:|")
    for function in args.functions:
        for name in args.algorithms:
            r = compare(name, function, args.dim, args.runs, args.pop, args.iters)
            print(f"| {name} | F{function} | {r['leaves']} | {'yes' if r['same'] else 'no'} | "
                  f"{'-' if r['first_iteration_apart'] is None else r['first_iteration_apart']} | "
                  f"{r['max_rel_best']:.1e} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

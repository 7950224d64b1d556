"""The candidates handed to the objective as an array, against today's program where
XLA fuses their computation into the objective's kernels (measured, not adopted).

    python benchmarks/materialised_ab.py                      # DMO, EDMO on F5, F10, F21
    python benchmarks/materialised_ab.py --algorithms DMO --functions 21 --repeats 9

XLA's CPU fusion copies a cheap producer into each of its consumers, so the
candidates of a move (the draws' hash, the move, the bound repair) are computed
again inside every objective kernel that reads them; a composition function reads
its point in several. `lax.optimization_barrier` does not stop that on CPU (the
compiler drops it before fusion, docs/benchmarks.md), but a `lax.cond` does: its
branches are computations of their own, so its operand is materialised. Here every
`accounting.evaluate` passes its rows through a cond on a predicate that is always
true but that XLA cannot fold (`lower <= upper` of the problem's first coordinate,
an argument of the program), which leaves the candidates' values as they are.

Per algorithm and CEC2017 function (D = 30, N = 50, 30 vmapped runs of T' = `--iters`
iterations, `jax.jit(jax.vmap(edmo.run))` as in benchmarks/dmo_floor.py): both
programs called in turn (`timing.alternating`, medians of `--repeats`), the DMO
floor of dmo_floor.py (the runs' evaluations at the objective's rate on a batch of
15000 points, same process), whether the two programs' outputs are bit for bit the
same, and whether they are in a sweep's cell program too (`programs.cell_program`
compiled with `distributed.CPU_COMPILER_OPTIONS`, the program of every published
result), with the first iteration at which its curves part. Then, for each
function, a probe of where that difference comes from: an initial population's
objective values computed in the program that draws the points, against the same
problem evaluated on those points in a program of its own, under XLA's defaults and
under the sweep's options. Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import contextlib

import jax
import numpy as np
from jax import lax

jax.config.update("jax_enable_x64", True)

import problems  # noqa: E402
from edmo_jax import algorithms, edmo  # noqa: E402
from edmo_jax.core import accounting  # noqa: E402
from edmo_jax.experiments import distributed, programs, sweep  # noqa: E402
from timing import alternating  # noqa: E402  (benchmarks/)

RUNS, FLOOR_BATCH = 30, 15000
_EVALUATE = accounting.evaluate


def _materialised(problem, x):
    """x, as the operand of a cond XLA cannot fold (so not fused into its readers)."""
    always = problem.lower.reshape(-1)[0] <= problem.upper.reshape(-1)[0]
    return lax.cond(always, lambda v: v, lambda v: -v, x)


def _evaluate_materialised(problem, tracker, x, *args, **kwargs):
    return _EVALUATE(problem, tracker, _materialised(problem, x), *args, **kwargs)


@contextlib.contextmanager
def candidates_materialised():
    """Trace with every `accounting.evaluate` reading materialised rows."""
    accounting.evaluate = _evaluate_materialised
    try:
        yield
    finally:
        accounting.evaluate = _EVALUATE


def _same(a, b) -> bool:
    return all(np.array_equal(u, v, equal_nan=True)
               for u, v in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def _first_apart(a, b) -> str:
    apart = np.argwhere(np.asarray(a) != np.asarray(b))
    return str(apart[:, -1].min()) if len(apart) else "-"


def sweep_program_outputs(label: str, function: int, iters: int) -> tuple:
    """The cell program's outputs (30 runs) today and materialised."""
    algo = algorithms.get(label)
    cfg = algo.config(pop_size=50, max_iters=iters)
    p = problems.make("cec2017", function, 30)
    kd = sweep.run_keys(0, "cec2017", function, 30, RUNS)
    outs = []
    for form in (contextlib.nullcontext, candidates_materialised):
        with form():
            lowered = jax.jit(programs.cell_program(algo, cfg)).lower(kd, p)
        exe = lowered.compile(compiler_options=distributed.CPU_COMPILER_OPTIONS)
        outs.append(jax.device_get(exe(kd, p)))
    return tuple(outs)


def row(label: str, function: int, iters: int, repeats: int) -> str:
    p = problems.make("cec2017", function, 30)
    cfg = edmo.preset(label, pop_size=50, max_iters=iters)
    keys = jax.random.split(jax.random.key(0), RUNS)
    fns, outs = [], []
    for form in (contextlib.nullcontext, candidates_materialised):
        fn = jax.jit(lambda k, prob, c: jax.vmap(edmo.run, in_axes=(0, None, None))(k, prob, c))
        with form():  # a new function per form: one jit would reuse the first trace
            outs.append(jax.device_get(fn(keys, p, cfg)))
        fns.append(fn)
    evaluate = jax.jit(lambda prob, x: prob(x))
    x = jax.random.uniform(jax.random.key(1), (FLOOR_BATCH, p.dim), p.lower.dtype, p.lower, p.upper)
    t_a, t_b, t_floor = alternating([lambda: fns[0](keys, p, cfg), lambda: fns[1](keys, p, cfg),
                                     lambda: evaluate(p, x)], repeats)
    floor = int(outs[0].n_evals.sum()) * t_floor / FLOOR_BATCH
    ratios = (f"{t_a / floor:.2f}x | {t_b / floor:.2f}x" if label == "DMO" else "- | -")
    a, b = sweep_program_outputs(label, function, iters)
    swept = "yes" if _same(a, b) else f"no (iteration {_first_apart(a['curve'], b['curve'])})"
    return (f"| {label} | F{function} | {t_a:.3f} | {t_b:.3f} | {t_a / t_b:.2f}x | {ratios} | "
            f"{'yes' if _same(*outs) else 'no'} | {swept} |")


def probe(function: int) -> str:
    """How many of 30 x 47 objective values of points drawn in the same program equal
    the problem's values at those points, each evaluated in a program of its own."""
    p = problems.make("cec2017", function, 30)
    keys = jax.random.split(jax.random.key(3), RUNS)

    def points(ks):
        u = jax.vmap(lambda k: jax.random.uniform(k, (47, p.dim), p.lower.dtype))(ks)
        return p.lower + (p.upper - p.lower) * u

    def drawn_and_evaluated(ks, prob, materialise):
        x = points(ks)
        return x, prob(_materialised(prob, x) if materialise else x)

    cells = []
    for options in ({}, distributed.CPU_COMPILER_OPTIONS):
        def run(f, *args):
            return jax.device_get(jax.jit(f).lower(*args).compile(compiler_options=options)(*args))
        x, fused = run(lambda ks, prob: drawn_and_evaluated(ks, prob, False), keys, p)
        _, mat = run(lambda ks, prob: drawn_and_evaluated(ks, prob, True), keys, p)
        alone = run(lambda prob, pts: prob(pts), p, x)
        cells += [f"{int(np.sum(fused == alone))} of {alone.size}",
                  f"{int(np.sum(mat == alone))} of {alone.size}"]
    return f"| F{function} | " + " | ".join(cells) + " |"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algorithms", nargs="+", default=["DMO", "EDMO"])
    ap.add_argument("--functions", type=int, nargs="+", default=[5, 10, 21])
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    print("| algorithm | function | 30 runs, today (s) | materialised (s) | speed-up | "
          "today / floor | materialised / floor | bit for bit | bit for bit in a sweep's program |")
    print("|---|---|---:|---:|---:|---:|---:|---|---|")
    for label in args.algorithms:
        for function in args.functions:
            print(row(label, function, args.iters, args.repeats), flush=True)
    print(f"\nCEC2017, D = 30, N = 50, {RUNS} vmapped runs, T' = {args.iters}, float64, cpu, "
          f"jax {jax.__version__}; medians of {args.repeats} alternating calls in one process. "
          "`python benchmarks/materialised_ab.py"
          + (f" --algorithms {' '.join(args.algorithms)}" if args.algorithms != ["DMO", "EDMO"]
             else "")
          + (f" --functions {' '.join(map(str, args.functions))}"
             if args.functions != [5, 10, 21] else "")
          + (f" --iters {args.iters}" if args.iters != 100 else "")
          + (f" --repeats {args.repeats}" if args.repeats != 7 else "") + "`")
    print("\n| function | drawn and evaluated in one program, XLA's defaults | materialised, "
          "defaults | drawn and evaluated, the sweep's options | materialised, the sweep's "
          "options |\n|---|---:|---:|---:|---:|")
    for function in args.functions:
        print(probe(function), flush=True)
    print("\nValues equal to the same problem's at the same points, evaluated in a program of "
          "its own with the same options: 30 x 47 uniform points of CEC2017 at D = 30 (one "
          "initial population of the 30 runs).")


if __name__ == "__main__":
    main()

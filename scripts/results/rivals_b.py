"""Measurements behind docs/rivals.md (part 2) (QANA, SMO, IAO, BDMSAO).

    python scripts/results/rivals_b.py toy   [--seeds 5] [--budget 27037]
    python scripts/results/rivals_b.py evals [--seeds 5] [--functions 1 5] [--dim 30]

toy:   best error on the shifted sphere and shifted Rastrigin at D = 10 on [-10, 10]^D
       (shift linspace(-6, 6)), N = 30, equal evaluation budgets, for each algorithm
       with our fixes, with `matlab_defects=True`, and SMO with F_sep = U alone; beside
       random search with the same number of evaluations (tests/test_rivals_b.py
       chose its thresholds from these numbers).
evals: the EDMO paper's protocol (N = 50, 500 iterations) on CEC2017 functions:
       evaluations a run spends, by phase, and the mean error f - f*, so the
       paper's "25000 evaluations" is checked per algorithm.

Markdown on stdout; JSON in scripts/results/data/rivals_b_<cmd>.json.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import problems  # noqa: E402
from problems.core import Problem  # noqa: E402

NAMES = ("qana", "smo", "iao", "bdmsao")
D_TOY = 10


def _toy_objective(prm, x):
    z = x - prm["shift"]
    return jnp.sum(z * z) + prm["w"] * jnp.sum(10.0 - 10.0 * jnp.cos(2 * jnp.pi * z))


def toy_problem(w: float) -> Problem:
    lo, hi = -10.0 * jnp.ones(D_TOY), 10.0 * jnp.ones(D_TOY)
    return Problem(objective=_toy_objective, lower=lo, upper=hi, name="toy", dim=D_TOY,
                   params=dict(shift=jnp.linspace(-6.0, 6.0, D_TOY), w=jnp.asarray(w)))


VARIANTS = {  # label -> (module, Config options)
    "QANA": ("qana", {}), "QANA (reference)": ("qana", {"matlab_defects": True}),
    "SMO": ("smo", {}), "SMO, F_sep = U": ("smo", {"separation": "uniform"}),
    "SMO (reference)": ("smo", {"matlab_defects": True}),
    "IAO": ("iao", {}), "IAO (reference)": ("iao", {"matlab_defects": True}),
    "BDMSAO": ("bdmsao", {}),
}


def _runs(module, options, problem, keys, **budget):
    m = importlib.import_module(f"edmo_jax.baselines.{module}")
    config = m.Config(**budget, **options)
    return config, jax.jit(jax.vmap(m.run, in_axes=(0, None, None)))(keys, problem, config)


def toy(args):
    keys = jax.random.split(jax.random.key(42), args.seeds)
    rng = np.random.default_rng(0)
    out = {}
    for budget in args.budget:
        print(f"\n### {budget} evaluations, N = 30, D = {D_TOY}, {args.seeds} seeds "
              "(best error: median [min, max])\n")
        print("| algorithm | shifted sphere | shifted Rastrigin |\n|---|---|---|")
        rows = {}
        for label, (module, options) in VARIANTS.items():
            cells = []
            for w in (0.0, 1.0):
                _, res = _runs(module, options, toy_problem(w), keys, pop_size=30,
                               max_evals=budget)
                assert np.all(np.asarray(res.n_evals) == budget)
                cells.append(np.asarray(res.best_fitness).tolist())
            rows[label] = cells
        cells = []
        for w in (0.0, 1.0):
            best = []
            for _ in range(args.seeds):
                z = rng.uniform(-10, 10, (budget, D_TOY)) - np.linspace(-6, 6, D_TOY)
                best.append(float(np.min(np.sum(z * z + w * (10 - 10 * np.cos(2 * np.pi * z)),
                                                axis=1))))
            cells.append(best)
        rows["random search"] = cells
        for label, cells in rows.items():
            print(f"| {label} | " + " | ".join(
                f"{np.median(c):.3g} [{np.min(c):.3g}, {np.max(c):.3g}]" for c in cells) + " |")
        out[str(budget)] = rows
    return out


def evals(args):
    keys = jax.random.split(jax.random.key(7), args.seeds)
    out = {}
    print(f"\n### N = 50, 500 iterations, CEC2017 D = {args.dim}, {args.seeds} seeds\n")
    print("| algorithm | F | evaluations a run (min-max) | by phase (mean) | mean error |")
    print("|---|---|---|---|---|")
    for label, (module, options) in VARIANTS.items():
        if label == "SMO, F_sep = U":
            continue
        for fn in args.functions:
            problem = problems.make("cec2017", fn, dim=args.dim)
            t0 = time.perf_counter()
            _, res = _runs(module, options, problem, keys, pop_size=50, max_iters=500)
            n = np.asarray(res.n_evals)
            m = importlib.import_module(f"edmo_jax.baselines.{module}")
            phases = dict(zip(m.PHASES, np.asarray(res.evals_by_phase).mean(axis=0).tolist()))
            err = float(np.mean(np.asarray(res.best_fitness) - problem.optimum))
            print(f"| {label} | F{fn} | {n.min()}-{n.max()} | "
                  + ", ".join(f"{k} {v:.0f}" for k, v in phases.items() if v) + f" | {err:.4g} |",
                  flush=True)
            out[f"{label} F{fn}"] = dict(n_evals=n.tolist(), phases=phases, mean_error=err,
                                         seconds=time.perf_counter() - t0)
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("toy")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--budget", type=int, nargs="+", default=[27037])
    p = sub.add_parser("evals")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--functions", type=int, nargs="+", default=[1, 5])
    p.add_argument("--dim", type=int, default=30)
    args = parser.parse_args(argv)
    result = {"toy": toy, "evals": evals}[args.cmd](args)
    path = Path(__file__).resolve().parent / "data" / f"rivals_b_{args.cmd}.json"
    path.write_text(json.dumps(dict(args=vars(args), result=result), indent=1))


if __name__ == "__main__":
    main()

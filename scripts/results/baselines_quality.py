"""Quality checks of the baselines (docs/results/baselines.md).

    python scripts/results/baselines_quality.py cma    [--seeds 30] [--dim 10]
    python scripts/results/baselines_quality.py paper  [--seeds 30] [--dim 30]
    python scripts/results/baselines_quality.py cec    [--seeds 30] [--dim 10] [--functions 1 3 4 ...]

cma:   our CMA-ES against pycma (`pip install cma`, the "compare" extra) with the same
       population (lambda = 50), the same number of generations (501: our `init` is a
       generation, then max_iters = 500), the same initial mean (uniform in the box,
       one per seed) and sigma0 = 0.3 (ub - lb) = 60, on shifted-rotated CEC2017
       functions. pycma runs with its default bound handling (BoundTransform) and
       its termination criteria switched off, so both spend exactly 25050 evaluations.
paper: the EDMO paper's protocol (N = 50, 25000 evaluations, Table 3 parameters) for
       CMA-ES, L-SHADE, LSHADE-cnEpSin and GSA against the paper's Table 5 (CEC2017,
       d = 30, mean of 30 runs).
cec:   L-SHADE (Tanabe & Fukunaga settings: N_init = 18 D, r_arc = 2.6, H = 6, midpoint
       bounds) and LSHADE-cnEpSin (the authors' settings) under the CEC budget
       (10000 D evaluations), mean and median error f - f* over the seeds, beside the
       CEC2017 entrants jSO and LSHADE-cnEpSin (their own result files,
       scripts/results/data/cec2017_entrants.json from scripts/results/cec2017_entrants.py).

Results are printed as markdown and written to scripts/results/data/baselines_<cmd>.json.
"""

from __future__ import annotations

import argparse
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
from edmo_jax.baselines import cmaes, gsa, lshade, lshade_cnepsin  # noqa: E402
from edmo_jax.experiments.paper_tables import CEC2017_D30  # noqa: E402  (Table 5: Ave, Std)

OUT = Path(__file__).resolve().parent / "data"

ALL = [1] + list(range(3, 31))


def _keys(seeds):
    return jax.random.split(jax.random.key(2024), seeds)


def _vmapped(module, problem, config, seeds):
    fn = jax.jit(jax.vmap(module.run, in_axes=(0, None, None)))
    res = fn(_keys(seeds), problem, config)
    return np.asarray(res.best_fitness), np.asarray(res.n_evals)


def cmd_cma(args):
    import cma  # the optional "compare" extra

    lam, iters = 50, 500
    rows = []
    for fnum in args.functions or [1, 4, 5, 7, 10]:
        p = problems.make("cec2017", fnum, dim=args.dim)
        config = cmaes.Config(pop_size=lam, max_iters=iters)
        t0 = time.perf_counter()
        ours, n_ours = _vmapped(cmaes, p, config, args.seeds)
        t_ours = time.perf_counter() - t0
        batch = jax.jit(p.__call__)
        lo, up = np.asarray(p.lower), np.asarray(p.upper)
        rng = np.random.default_rng(fnum)
        theirs, n_theirs, t_theirs = [], [], 0.0
        for s in range(args.seeds):
            x0 = rng.uniform(lo, up)
            opts = dict(popsize=lam, bounds=[lo.tolist(), up.tolist()], seed=s + 1,
                        verbose=-9, tolfun=0, tolfunhist=0, tolx=0, tolflatfitness=10**9,
                        tolstagnation=10**9, tolconditioncov=np.inf, maxiter=np.inf,
                        maxfevals=np.inf)
            t0 = time.perf_counter()
            es = cma.CMAEvolutionStrategy(x0, 0.3 * float(up[0] - lo[0]), opts)
            best = np.inf
            for _ in range(iters + 1):
                xs = es.ask()
                f = np.asarray(batch(jnp.asarray(np.array(xs))))
                es.tell(xs, f.tolist())
                best = min(best, float(f.min()))
            t_theirs += time.perf_counter() - t0
            theirs.append(best)
            n_theirs.append(es.countevals)
        e_ours, e_theirs = ours - p.optimum, np.asarray(theirs) - p.optimum
        rows.append(dict(function=fnum, ours_mean=float(e_ours.mean()),
                         ours_std=float(e_ours.std(ddof=1)),
                         pycma_mean=float(e_theirs.mean()), pycma_std=float(e_theirs.std(ddof=1)),
                         ours_median=float(np.median(e_ours)),
                         pycma_median=float(np.median(e_theirs)),
                         evals=(int(n_ours[0]), int(n_theirs[0])),
                         seconds=(t_ours, t_theirs)))
        print(rows[-1], flush=True)
    print(f"\nCMA-ES vs pycma {cma.__version__}, CEC2017 D = {args.dim}, lambda = {lam}, "
          f"{iters + 1} generations, {args.seeds} seeds: mean (std) / median error f - f*\n")
    print("| F | edmo_jax CMA-ES mean (std) | pycma mean (std) | medians (ours / pycma) |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| F{r['function']} | {r['ours_mean']:.3e} ({r['ours_std']:.2e}) | "
              f"{r['pycma_mean']:.3e} ({r['pycma_std']:.2e}) | "
              f"{r['ours_median']:.3e} / {r['pycma_median']:.3e} |")
    return rows


def cmd_paper(args):
    algos = {
        "CMA-ES": (cmaes, cmaes.Config(pop_size=50, max_iters=1, max_evals=25000)),
        "L-SHADE": (lshade, lshade.Config(pop_size=50, max_iters=1, max_evals=25000)),
        "LSHADE-cnEpSin": (lshade_cnepsin,
                           lshade_cnepsin.Config(pop_size=50, max_iters=1, max_evals=25000)),
        "GSA": (gsa, gsa.Config(pop_size=50, max_iters=500)),
    }
    names = args.algorithms or list(algos)
    rows = []
    for fnum in args.functions or ALL:
        p = problems.make("cec2017", fnum, dim=args.dim)
        row = dict(function=fnum)
        row["optimum"] = float(p.optimum)
        for name in names:
            m, c = algos[name]
            best, n = _vmapped(m, p, c, args.seeds)
            row[name] = float(best.mean()) - row["optimum"]  # errors, never biased f
            row[name + "_evals"] = int(n[0])
        rows.append(row)
        print(row, flush=True)
    print(f"\nEDMO paper protocol (N = 50, 25000 evaluations), CEC2017 d = {args.dim}, "
          f"{args.seeds} seeds: mean error f - f* (ours / paper Table 5's Ave - f*)\n")
    print("| F | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for r in rows:
        cells = [f"{r[n]:.4e} / {CEC2017_D30[n][r['function']][0] - r['optimum']:.4e}"
                 for n in names]
        print(f"| F{r['function']} | " + " | ".join(cells) + " |")
    return rows


ENTRANTS = Path(__file__).resolve().parent / "data" / "cec2017_entrants.json"


def cmd_cec(args):
    d = args.dim
    algos = {"L-SHADE": (lshade, lshade.cec_config(d)),
             "LSHADE-cnEpSin": (lshade_cnepsin, lshade_cnepsin.cec_config(d))}
    names = args.algorithms or list(algos)
    ref = json.loads(ENTRANTS.read_text()).get(f"D{d}", {})  # scripts/results/cec2017_entrants.py
    rows = []
    for fnum in args.functions or ALL:
        p = problems.make("cec2017", fnum, dim=d)
        row = dict(function=fnum)
        for name in names:
            m, c = algos[name]
            t0 = time.perf_counter()
            best, n = _vmapped(m, p, c, args.seeds)
            err = best - p.optimum
            err = np.where(err < 1e-8, 0.0, err)  # the CEC convention
            row[name] = (float(err.mean()), float(err.std(ddof=1)), int(n[0]),
                         time.perf_counter() - t0, float(np.median(err)))
        rows.append(row)
        print(row, flush=True)
        _write(args, rows)  # a long run never loses finished rows
    print(f"\nCEC budget (10000 D = {10000 * d} evaluations), CEC2017 D = {d}, {args.seeds} "
          "seeds: mean (median) error f - f* (< 1e-8 counted as 0); competition entrants' "
          "own results (51 runs) beside them\n")
    refs = [r for r in ("jSO", "LSHADE-cnEpSin") if r in ref]
    print("| F | " + " | ".join(names) + " | " + " | ".join(f"{r} (entrant)" for r in refs) + " |")
    print("|---|" + "---|" * (len(names) + len(refs)))
    for r in rows:
        f = str(r["function"])
        print(f"| F{f} | " + " | ".join(f"{r[n][0]:.3g} ({r[n][4]:.3g})" for n in names) + " | "
              + " | ".join(f"{ref[e][f]['mean']:.3g} ({ref[e][f]['median']:.3g})" for e in refs)
              + " |")
    return rows


def _write(args, rows):
    OUT.mkdir(exist_ok=True)
    name = args.out or f"baselines_{args.cmd}_D{args.dim}.json"
    (OUT / name).write_text(json.dumps(dict(args=vars(args), rows=rows), indent=1))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("cmd", choices=("cma", "paper", "cec"))
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--dim", type=int)
    ap.add_argument("--functions", type=int, nargs="*")
    ap.add_argument("--algorithms", nargs="*")
    ap.add_argument("--out", help="file name in scripts/results/data/ "
                                  "(default baselines_<cmd>_D<dim>.json)")
    args = ap.parse_args(argv)
    if args.dim is None:
        args.dim = 30 if args.cmd == "paper" else 10
    rows = {"cma": cmd_cma, "paper": cmd_paper, "cec": cmd_cec}[args.cmd](args)
    _write(args, rows)


if __name__ == "__main__":
    main()

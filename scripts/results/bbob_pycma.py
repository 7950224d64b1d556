"""pycma's CMA-ES on COCO's bbob, through cocoex and its observer: the external
reference of docs/results/bbob beside our CMA-ES.

    python scripts/results/bbob_pycma.py --dims 2 3 5 10 20 --instances 1-15 \
        --evals-per-dim 1000 --out exdata          # writes exdata/pycma (COCO's data)

The settings of our CMA-ES (edmo_jax/baselines/cmaes.py) on the same problems and
budget: lambda = 4 + floor(3 ln D) (`cmaes.default_pop_size`), the initial mean
uniform in the box [-5, 5]^D (one draw per problem, seeded), sigma0 = 0.3 (ub - lb) =
3; pycma's own bound handling for a box (BoundTransform); pycma's termination
criteria switched off, so every run spends its whole budget, as ours does (no
restarts in either). A generation that would pass the budget evaluates only the
points that fit; cocoex's observer (`cocoex.Observer("bbob", ...)`) logs every
evaluation, so the data are COCO's own. Needs the "compare" extra
(`pip install -e .[compare]`: pycma) and coco-experiment (the test extra).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from edmo_jax.experiments.coco import parse_instances  # noqa: E402

ALGORITHM = "pycma"


def default_pop_size(dim: int) -> int:
    """pycma's and our default lambda (`edmo_jax.baselines.cmaes.default_pop_size`)."""
    return 4 + int(math.floor(3 * math.log(dim)))


def run_problem(cma, problem, budget: int, seed: int) -> int:
    """One run of pycma on an observed cocoex problem; returns the evaluations made."""
    dim = problem.dimension
    lo, up = np.asarray(problem.lower_bounds), np.asarray(problem.upper_bounds)
    x0 = np.random.default_rng(seed).uniform(lo, up)
    opts = dict(popsize=default_pop_size(dim), bounds=[lo.tolist(), up.tolist()],
                seed=seed, verbose=-9, tolfun=0, tolfunhist=0, tolx=0,
                tolflatfitness=10**9, tolstagnation=10**9, tolconditioncov=np.inf,
                tolupsigma=np.inf, maxiter=np.inf, maxfevals=np.inf)
    es = cma.CMAEvolutionStrategy(x0, 0.3 * float(up[0] - lo[0]), opts)
    while problem.evaluations < budget:
        xs = es.ask()
        left = budget - problem.evaluations
        f = [problem(x) for x in xs[:left]]
        if len(f) < len(xs):
            break  # the budget ends inside this generation
        es.tell(xs, f)
    return problem.evaluations


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dims", type=int, nargs="+", default=[2, 3, 5, 10, 20])
    ap.add_argument("--instances", default="1-15")
    ap.add_argument("--functions", type=int, nargs="+", default=list(range(1, 25)))
    ap.add_argument("--evals-per-dim", type=int, default=1000)
    ap.add_argument("--out", default="exdata", help="folder for <out>/pycma")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    try:  # after parsing, so that --help answers without the optional extras
        import cma  # the "compare" extra
        import cocoex
    except ImportError as e:
        raise SystemExit(f"{e.name} is missing: pip install -e \".[compare]\" cocoex") from None
    instances = parse_instances(args.instances)
    suite = cocoex.Suite("bbob", "instances: " + ",".join(map(str, instances)),
                         "dimensions: " + ",".join(map(str, args.dims)) +
                         " function_indices: " + ",".join(map(str, args.functions)))
    out = Path(args.out).resolve()
    folder = out / ALGORITHM
    if folder.exists() or (out / "exdata").exists():
        raise SystemExit(f"{folder} or {out / 'exdata'} exists: give another --out")
    out.mkdir(parents=True, exist_ok=True)
    os.chdir(out)  # cocoex's observer writes exdata/<result_folder> in the working directory
    observer = cocoex.Observer("bbob", f"result_folder: {ALGORITHM} "
                               f"algorithm_name: {ALGORITHM}")
    t0, n = time.perf_counter(), 0
    for problem in suite:
        problem.observe_with(observer)
        f, d, i = problem.id_function, problem.dimension, problem.id_instance
        seed = args.seed * 1_000_000 + 10_000 * f + 100 * d + i + 1
        run_problem(cma, problem, args.evals_per_dim * d, seed)
        problem.free()
        n += 1
        if n % 50 == 0:
            print(f"{n} problems, {time.perf_counter() - t0:.0f} s", flush=True)
    suite.free()
    del observer  # its files are finished
    os.replace(out / "exdata" / ALGORITHM, folder)
    os.rmdir(out / "exdata")
    print(f"pycma {cma.__version__}: {n} runs in {time.perf_counter() - t0:.0f} s; "
          f"COCO data in {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

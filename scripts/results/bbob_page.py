"""docs/results/bbob: COCO's bbob experiment for our algorithms, their COCO data, the
page's archive and tables, and cocopp's figures.

    python scripts/results/bbob_page.py run --out results/bbob [--algorithms ...] [--dims ...]
    python scripts/results/bbob_page.py coco --out results/bbob --coco exdata
    python scripts/results/bbob_pycma.py --out exdata            # pycma through cocoex
    python scripts/results/bbob_page.py pack --coco exdata --page docs/results/bbob \
        --machine "..."
    python scripts/results/bbob_page.py figures --coco exdata --page docs/results/bbob

`run`: for each algorithm and dimension, COCO's experiment (`coco.bench`'s: one sweep
per instance, one run each, seeds `seed * (MAX_INSTANCE + 1) + instance`), instances
1-15, 1000 x D evaluations, each algorithm at its authors' population (one sweep per
algorithm and dimension, since a sweep has one N): CMA-ES lambda = 4 + floor(3 ln D)
(Hansen), L-SHADE N_init = 18 D with Tanabe and Fukunaga's settings, jSO N_init =
round(25 ln(D) sqrt(D)) with midpoint bound handling (Brest et al.), EDMO, its guided
readings and DMO N = 50 (the paper's). It resumes like any sweep.
`coco`: COCO's data of each algorithm, all dimensions, in `<coco>/<label>`.
`pack`: the page's archive (`coco_results.pack`: every run's runtimes to cocopp's
targets, evaluations and final error) from the COCO folders of the algorithms and
pycma, with each label's settings and the commit its cells record, and the tables
(`coco_results.write_report`, what `edmo report <page>` rebuilds).
`figures`: `python -m cocopp` over the folders (PNG), and its aggregated ECDFs over
all functions, one per dimension, copied into `<page>/figures/`.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

DIMS = (2, 3, 5, 10, 20)
INSTANCES = "1-15"
EVALS_PER_DIM = 1000
TF = dict(archive_rate=2.6, memory_size=6, p_best=0.11, min_pop_size=4, boundary="midpoint")
# label -> (algorithm, options, population at D, what the page says of the settings)
ALGORITHMS = {
    "EDMO": ("EDMO", {}, lambda d: 50, "EDMO as printed (the paper's readings), N = 50"),
    "EDMO-guided": ("EDMO-guided", {}, lambda d: 50, "EDMO, the guided readings, N = 50"),
    "DMO": ("DMO", {}, lambda d: 50, "DMO, N = 50"),
    "CMA-ES": ("CMA-ES", {}, lambda d: 4 + int(math.floor(3 * math.log(d))),
               "our CMA-ES, lambda = 4 + floor(3 ln D), sigma0 = 0.3 (ub - lb), initial "
               "mean uniform in the box, no restarts"),
    "L-SHADE": ("L-SHADE", TF, lambda d: 18 * d,
                "N_init = 18 D, r_arc = 2.6, H = 6, p = 0.11, midpoint bounds (Tanabe and "
                "Fukunaga)"),
    "jSO": ("jSO", dict(boundary="midpoint"),
            lambda d: int(math.floor(25 * math.log(d) * math.sqrt(d) + 0.5)),
            "N_init = round(25 ln(D) sqrt(D)), midpoint bounds (Brest et al.)"),
}
PYCMA = ("pycma", "pycma's CMA-ES through cocoex and its observer, the settings of ours "
                  "(scripts/results/bbob_pycma.py)")


def sweep_of(label: str, dim: int, seed: int = 0):
    from edmo_jax.experiments.spec import AlgoSpec
    from edmo_jax.experiments.sweep import Budget, Sweep
    name, options, pop, _ = ALGORITHMS[label]
    spec = AlgoSpec(label=label, algorithm=name, options=tuple(sorted(options.items())))
    return Sweep(suite="bbob", dims=(dim,), algorithms=(spec,), runs=1,
                 budget=Budget(pop_size=pop(dim), evals_per_dim=EVALS_PER_DIM), seed=seed)


def roots(out: str, label: str, dim: int):
    """(instance, sweep, results directory) of one algorithm and dimension."""
    from edmo_jax.experiments import coco
    instances = coco.parse_instances(INSTANCES)
    return [(i, one, os.path.join(out, label, f"D{dim}", f"instance-{i}"))
            for i, one in coco.instance_sweeps(sweep_of(label, dim), instances)]


def cmd_run(args) -> int:
    from edmo_jax.experiments import execute
    for label in args.algorithms:
        for d in args.dims:
            for i, one, root in roots(args.out, label, d):
                execute.run(one, root, progress=False)
            print(f"{label} D = {d}: done", flush=True)
    return 0


def cmd_coco(args) -> int:
    from edmo_jax.experiments import coco
    for label in args.algorithms:
        dirs = [root for d in args.dims for _, _, root in roots(args.out, label, d)]
        folders = coco.write_results(dirs, args.coco,
                                     comment=f"{ALGORITHMS[label][3]}, {EVALS_PER_DIM} x D "
                                             "evaluations")
        print(f"COCO data: {folders}")
    return 0


def _code(out: str, label: str, dims) -> str:
    """The code state every cell of a label records (one, or the list)."""
    from edmo_jax.experiments import results
    codes = set()
    for d in dims:
        for _, _, root in roots(out, label, d):
            res = results.load(root)
            for f, dim in res.problems:
                codes.add(res.cell(label, f, dim)[1].get("code", "unknown"))
    return ", ".join(sorted(codes))


def cmd_pack(args) -> int:
    from edmo_jax.experiments import coco, coco_results
    folders = {label: os.path.join(args.coco, label) for label in args.algorithms}
    folders[PYCMA[0]] = os.path.join(args.coco, PYCMA[0])
    about = {label: ALGORITHMS[label][3] for label in args.algorithms}
    about[PYCMA[0]] = PYCMA[1]
    code = {label: _code(args.out, label, args.dims) for label in args.algorithms}
    import cma
    code[PYCMA[0]] = f"pycma {cma.__version__}"
    extra = dict(algorithms=about, code=code, pair=["CMA-ES", PYCMA[0]],
                 machine=args.machine, commands=[
                     "python scripts/results/bbob_page.py run --out results/bbob",
                     "python scripts/results/bbob_page.py coco --out results/bbob --coco exdata",
                     f"python scripts/results/bbob_pycma.py --out exdata --evals-per-dim "
                     f"{EVALS_PER_DIM}",
                     "python scripts/results/bbob_page.py pack --coco exdata --page "
                     "docs/results/bbob"])
    arc = coco_results.pack(folders, EVALS_PER_DIM, dims=args.dims,
                            instances=coco.parse_instances(INSTANCES), extra=extra)
    path = coco_results.save(arc, os.path.join(args.page, coco_results.FILE))
    written = coco_results.write_report(coco_results.load(path), args.page)
    print(f"archive {path} ({os.path.getsize(path)} bytes); {', '.join(written)}")
    return 0


FIGURE = "pprldmany_{d:02d}D_noiselessall.png"


def cmd_figures(args) -> int:
    labels = list(args.algorithms) + [PYCMA[0]]
    folders = [os.path.join(args.coco, label) for label in labels]
    out = os.path.join(args.coco, "ppdata")
    code = ("import sys, matplotlib; matplotlib.use('Agg'); import cocopp; "
            "cocopp.genericsettings.figure_file_formats = ['png']; "
            "cocopp.main(sys.argv[1:])")
    subprocess.run([sys.executable, "-c", code, "-o", out, *folders], check=True,
                   env={**os.environ, "MPLBACKEND": "Agg"})
    target = os.path.join(args.page, "figures")
    os.makedirs(target, exist_ok=True)
    found = {}
    for r, _, names in os.walk(out):
        for n in names:
            found.setdefault(n, os.path.join(r, n))
    for d in args.dims:
        name = FIGURE.format(d=d)
        if name not in found:
            raise SystemExit(f"cocopp wrote no {name} under {out}")
        shutil.copyfile(found[name], os.path.join(target, name))
        print(os.path.join(target, name), os.path.getsize(found[name]))
    return 0


def main(argv=None) -> int:
    import jax
    jax.config.update("jax_enable_x64", True)
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cmd", choices=("run", "coco", "pack", "figures"))
    ap.add_argument("--out", default="results/bbob", help="the sweeps' directories")
    ap.add_argument("--coco", default="exdata", help="COCO data folders, one per algorithm")
    ap.add_argument("--page", default=str(ROOT / "docs" / "results" / "bbob"))
    ap.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS),
                    choices=list(ALGORITHMS))
    ap.add_argument("--dims", type=int, nargs="+", default=list(DIMS))
    ap.add_argument("--machine", default="", help="the machine, for the page")
    args = ap.parse_args(argv)
    return {"run": cmd_run, "coco": cmd_coco, "pack": cmd_pack,
            "figures": cmd_figures}[args.cmd](args)


if __name__ == "__main__":
    sys.exit(main())

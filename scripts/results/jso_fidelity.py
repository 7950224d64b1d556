"""jSO against its authors' own CEC2017 results (docs/results/jso_cec2017_d<D>.md).

    nice -n 10 python scripts/results/jso_fidelity.py --dim 10 --runs 30

Our `edmo_jax.baselines.jso` under the CEC protocol (`jso.cec_config(D)`: N_init =
round(25 ln(D) sqrt(D)), 10000 D evaluations, midpoint bound handling), run through
the sweep engine (one compiled program for all functions of a dimension, resumable
store under results/jso_fidelity_d<D>/, git-ignored). For each CEC2017 function
(F2 excluded, as the competition) the mean error f - f* of our runs, errors below
1e-8 counted as 0 (the CEC convention), is compared with the mean of jSO's 51 runs
in its competition result files (scripts/results/data/cec2017_entrants.json, from
scripts/results/cec2017_entrants.py). A function passes when the two means are within a
factor of 3 of each other, or both are below 1e-8.

Writes scripts/results/data/jso_fidelity_D<D>.json (per function: our mean, median,
std, evaluations per run, the published mean and median, the verdict) and the
markdown table to docs/results/jso_cec2017_d<D>.md (the prose around the table,
the investigation of failures, is written by hand below the marker line).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from edmo_jax.baselines import _common, jso  # noqa: E402
from edmo_jax.experiments import sweep as ex  # noqa: E402

ENTRANTS = ROOT / "scripts" / "results" / "data" / "cec2017_entrants.json"
ZERO = 1e-8  # the CEC convention: errors below count as 0
FACTOR = 3.0
MARKER = "<!-- generated above this line by scripts/results/jso_fidelity.py -->"


def verdict(ours: float, theirs: float) -> bool:
    """Within a factor of 3, or both below 1e-8."""
    if ours < ZERO and theirs < ZERO:
        return True
    if ours < ZERO or theirs < ZERO:
        return False
    return max(ours, theirs) / min(ours, theirs) <= FACTOR


def make_sweep(dim: int, runs: int, functions=None) -> ex.Sweep:
    return ex.Sweep(suite="cec2017", dims=(dim,), runs=runs, seed=0,
                    functions=tuple(functions) if functions else None,
                    algorithms=ex.algorithms_from([f"jSO=jSO[boundary={_common.MIDPOINT}]"]),
                    budget=ex.Budget(pop_size=jso.default_pop_size(dim), evals_per_dim=10000),
                    name=f"jso-fidelity-d{dim}")


def rows_of(results: ex.Results, sweep: ex.Sweep, dim: int) -> list:
    published = json.loads(ENTRANTS.read_text())[f"D{dim}"]["jSO"]
    rows = []
    for f in sweep.resolved_functions():
        if not results.has("jSO", f, dim):
            continue
        err = results.errors("jSO", f, dim)
        err = np.where(err < ZERO, 0.0, err)
        arrays, meta = results.cell("jSO", f, dim)
        ref = published[str(f)]
        rows.append(dict(function=f, mean=float(err.mean()), median=float(np.median(err)),
                         std=float(err.std(ddof=1)) if err.size > 1 else 0.0,
                         runs=int(err.size), evals=int(np.asarray(arrays["n_evals"])[0]),
                         published_mean=ref["mean"], published_median=ref["median"],
                         published_runs=ref["runs"], ok=verdict(float(err.mean()), ref["mean"])))
    return rows


def table(rows: list, dim: int, runs: int, wall: float) -> str:
    n_ok = sum(r["ok"] for r in rows)
    lines = [
        f"# jSO on CEC2017, D = {dim}: ours beside the authors' published results", "",
        f"`edmo_jax.baselines.jso`, `jso.cec_config({dim})`: N_init = "
        f"{jso.default_pop_size(dim)}, N_min = 4, H = 5, |A| = N, p from 0.25 to 0.125, "
        f"10000 D = {10000 * dim} evaluations, midpoint bound handling; {runs} runs (the "
        "authors made 51). Errors f - f* below 1e-8 count as 0. Published: the mean and "
        "median of jSO's 51 runs in its CEC2017 competition result files "
        "(`scripts/results/data/cec2017_entrants.json`). Verdict: the means within a factor "
        "of 3, or both below 1e-8.", "",
        "```", f"nice -n 10 python scripts/results/jso_fidelity.py --dim {dim} --runs {runs}", "```",
        "", f"{n_ok} of {len(rows)} functions pass. Wall time of the run: {wall:.0f} s "
        "(2-core machine shared with other jobs, `nice -n 10`, compilation included).", "",
        "| F | ours mean | ours median | ours std | published mean | published median "
        "| ratio | verdict |",
        "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        a, b = r["mean"], r["published_mean"]
        ratio = "-" if a < ZERO and b < ZERO else (f"{a / b:.2f}" if b >= ZERO else "inf")
        lines.append(f"| F{r['function']} | {a:.3e} | {r['median']:.3e} | {r['std']:.2e} | "
                     f"{b:.3e} | {r['published_median']:.3e} | {ratio} | "
                     f"{'pass' if r['ok'] else 'FAIL'} |")
    lines += ["", f"Evaluations per run: {sorted({r['evals'] for r in rows})}.", "", MARKER]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dim", type=int, default=10)
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--functions", type=int, nargs="*")
    ap.add_argument("--store", default=None, help="sweep directory (default results/...)")
    ap.add_argument("--no-docs", action="store_true", help="do not write the markdown")
    args = ap.parse_args(argv)
    d = args.dim
    sweep = make_sweep(d, args.runs, args.functions)
    store = args.store or str(ROOT / "results" / f"jso_fidelity_d{d}")
    t0 = time.perf_counter()
    ex.run(sweep, store)
    wall = time.perf_counter() - t0
    rows = rows_of(ex.load(store), sweep, d)
    out = ROOT / "scripts" / "results" / "data" / f"jso_fidelity_D{d}.json"
    out.write_text(json.dumps(dict(dim=d, runs=args.runs, wall_s=wall, rows=rows), indent=1))
    text = table(rows, d, args.runs, wall)
    print(text)
    if not args.no_docs:
        md = ROOT / "docs" / "results" / f"jso_cec2017_d{d}.md"
        tail = md.read_text().split(MARKER, 1)[1] if md.exists() and MARKER in md.read_text() \
            else "\n"
        md.write_text(text + tail.lstrip("\n"))


if __name__ == "__main__":
    main()

"""The numbers behind the README's headlines that no results page prints, measured.

    python scripts/results/headline_checks.py               # all of them
    python scripts/results/headline_checks.py --part shares # one part

Parts:
- `spread`: on how many functions of the paper's Tables 5 and 7 all of the paper's
  columns we have (protocols.PAPER_ALGORITHMS) lie within 10x of one another, in
  error Ave - f* (so that "within 10x of the paper" can be read against it);
- `shares`: the share of EDMO's evaluations that BDFSS's central differences take
  (`evals_by_phase`), in every committed archive's cells of the DMO family with
  BDFSS on, and in fresh runs of EDMO as printed and EDMO-guided (CEC2017 F1, 5
  runs, N = 50: T = 500 and 10000 D evaluations, D = 10 and 30);
- `readings-evals`: how far each readings-study variant's mean evaluations per run
  are from those of the study's `EDMO` (docs/results/readings);
- `truncation`: where a sweep report's "equal evaluations" verdict cuts the longer
  run short (each pair at the last grid count below the smaller of the two median
  evaluation counts, report_tables._equal_evaluations), the share of its own run
  (evaluations at the cut / its median evaluations per run, about the share of its
  T) each side had run, medians over the functions.
Errors are f - f*. Reads only the committed archives and the paper's tables, and
runs only the fresh runs of `shares`.
"""

from __future__ import annotations

import argparse
import glob
import os
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def spread() -> str:
    import problems
    from edmo_jax.experiments import paper_tables, protocols
    out = []
    for (suite, dim), (name, table) in paper_tables.TABLES.items():
        if dim == 100:
            continue  # Table 6 is not compared (its rows are shifted)
        suspect = set(paper_tables.SUSPECT.get(name, ()))
        functions = sorted(set.intersection(*(set(table[a]) for a in protocols.PAPER_ALGORITHMS)))
        functions = [f for f in functions if f not in suspect]
        within = []
        for f in functions:
            opt = float(problems.make(suite, f, dim).optimum)
            err = np.array([table[a][f][0] - opt for a in protocols.PAPER_ALGORITHMS])
            err = np.maximum(err, 1e-8)  # an error printed as 0 (or below f*) is "at f*"
            if err.max() / err.min() <= 10:
                within.append(f)
        out.append(f"{name} ({suite}, D = {dim}): all {len(protocols.PAPER_ALGORITHMS)} "
                   f"columns within 10x of one another on {len(within)} of {len(functions)} "
                   f"usable functions: {within}")
    return "\n".join(out)


def _archive_meta(path: str) -> dict:
    import json
    z = np.load(path, allow_pickle=False)
    return json.loads(bytes(z["meta"]).decode())


def shares() -> str:
    out = ["Committed archives: BDFSS evaluations / all, over the cells of each label "
           "with BDFSS on (mean evaluations per run)"]
    for path in sorted(glob.glob(str(ROOT / "docs" / "results" / "**" / "archive.npz"),
                             recursive=True)):
        cells = _archive_meta(path)["manifest"]["cells"]
        by_label: dict = {}
        for meta in cells.values():
            phases = meta.get("evals_by_phase", {})
            if "bdfss" in phases and meta.get("config", {}).get("bdfss"):
                t = by_label.setdefault((meta["label"], meta["dim"]), [0, 0, 0.0, 0])
                t[0] += phases["bdfss"]
                t[1] += sum(phases.values())
                t[2] += meta["n_evals"]["mean"]
                t[3] += 1
        for (label, dim), (b, total, evals, n) in sorted(by_label.items()):
            out.append(f"  {os.path.relpath(path, ROOT)}: {label}, D = {dim}: "
                       f"{b / total:.1%} of {evals / n:,.0f}")
    out.append("Fresh runs (CEC2017 F1, 5 runs, N = 50, seed 0): BDFSS evaluations / all; "
               "DQTOS evaluations / all")
    import jax
    import problems
    from edmo_jax import edmo
    for dim in (10, 30):
        problem = problems.make("cec2017", 1, dim)
        keys = jax.random.split(jax.random.key(0), 5)
        for budget in ({"max_iters": 500}, {"max_evals": 10000 * dim}):
            for name in ("EDMO", "EDMO-guided"):
                cfg = edmo.preset(name, pop_size=50, **budget)
                res = jax.jit(jax.vmap(edmo.run, in_axes=(0, None, None)))(keys, problem, cfg)
                by_phase = np.asarray(res.evals_by_phase).sum(axis=0)
                b = by_phase[edmo.PHASES.index("bdfss")] / by_phase.sum()
                d = by_phase[edmo.PHASES.index("dqtos")] / by_phase.sum()
                what = "T = 500" if "max_iters" in budget else f"{10000 * dim} evaluations"
                out.append(f"  {name}, D = {dim}, {what}: {b:.1%}; {d:.1%} "
                           f"({by_phase.sum() / len(keys):,.0f} per run)")
                print(out[-1], flush=True)
    return "\n".join(out)


def readings_evals() -> str:
    out = ["Readings study: mean evaluations per run of each variant / EDMO's - 1, "
           "over the 29 functions; the largest |.|"]
    for path in sorted(glob.glob(str(ROOT / "docs" / "results" / "readings" / "*" /
                                     "archive.npz"))):
        cells = _archive_meta(path)["manifest"]["cells"]
        evals: dict = {}
        for meta in cells.values():
            evals.setdefault(meta["label"], []).append(meta["n_evals"]["mean"])
        ref = np.mean(evals["EDMO"])
        rel = {a: np.mean(v) / ref - 1 for a, v in evals.items() if a != "EDMO"}
        worst = max(rel, key=lambda a: abs(rel[a]))
        out.append(f"  {os.path.basename(os.path.dirname(path))}: " + ", ".join(
            f"{a} {r:+.2%}" for a, r in rel.items()) + f"; largest {worst} {rel[worst]:+.2%}")
    return "\n".join(out)


TRUNCATED = ("cec2017_d30", "cec2020_d10", "cec2017_d100", "ablation_cec2017_d30",
             "edmo_vs_dmo_cec2017_d10")


def truncation() -> str:
    from edmo_jax.experiments import archive
    out = ["Equal-evaluations verdicts of the iteration-budget sweeps: the reference "
           "(EDMO; in the ablation DMO too) against each label, cut at the grid count g; "
           "share of each side's run at g, medians over the functions"]
    for page in TRUNCATED:
        arc = archive.load(str(ROOT / "docs" / "results" / page / archive.FILE))
        for dim in arc.dims:
            labels, fns = arc.complete(dim)
            med = {a: {f: float(np.median(arc.n_evals(a, f, dim))) for f in fns}
                   for a in labels}
            refs = [arc.reference] + (["DMO"] if page.startswith("ablation") else [])
            for ref, a in [(r, a) for r in refs for a in labels if a not in refs[:refs.index(r) + 1]]:
                rows = []
                for f in fns:
                    g, _ = arc.at_evaluations(ref, f, dim, min(med[ref][f], med[a][f]))
                    if g is not None:
                        rows.append((g, g / med[ref][f], g / med[a][f]))
                g, s_ref, s_a = np.median(np.array(rows), axis=0)
                out.append(f"  {page}, D = {dim}: {ref} vs {a}: g = {g:,.0f}; {ref} at "
                           f"{s_ref:.1%}, {a} at {s_a:.1%}")
    return "\n".join(out)


PARTS = {"spread": spread, "shares": shares, "readings-evals": readings_evals,
         "truncation": truncation}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", nargs="+", choices=list(PARTS), default=list(PARTS))
    args = ap.parse_args(argv)
    import jax
    jax.config.update("jax_enable_x64", True)  # as `edmo` runs
    for part in args.part:
        print(PARTS[part]())


if __name__ == "__main__":
    main()

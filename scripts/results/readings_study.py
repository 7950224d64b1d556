"""EDMO under each reading of Sections 3-4, one command.

Every variant runs on CEC2017 F1, F3-F30 with 30 paired runs (the sweep's seeds
depend on the problem and the run only), at the paper's iteration budget (N = 50,
T = 500) and at the CEC evaluation budget (N = 50, 10000 D evaluations), D = 10
and D = 30. Verdicts: Wilcoxon signed-rank of the reference EDMO-v0.1 (every
reading as first chosen) against each variant, paired, alpha = 0.05
(`experiments.stats.compare`); Friedman mean ranks over mean errors; the
evaluations each variant spends. Errors are f - f*.

    python scripts/results/readings_study.py --budget cec --dims 10     # one part
    python scripts/results/readings_study.py                            # all four parts
    python scripts/results/readings_study.py --from-archive docs/results/readings/cec-d10
    python scripts/results/readings_study.py --mechanism-runs    # rule 2 (c) over its T
    python scripts/results/readings_study.py --mechanism-tests   # rule 2 (a), (b), ...

Each part writes docs/results/readings/<budget>-d<D>/ (archive.npz, the sweep's
archive with the wall time and command in its `extra`; report.md, runs.csv with
every run's final error, details.csv, all three made from that archive) and keeps
the sweep's cells (resumable) in --store (default /tmp/edmo-readings), outside the
repository. `--from-archive PART...` rebuilds the three files of each part from
its archive.npz alone, byte for byte, into --out/<part> (default: in place). `--variants` runs a
subset (labels of VARIANTS). The choice of the defaults does not depend on this
study (docs/algorithm.md, "How defaults are chosen").

`--mechanism-runs` runs no sweep: it prints rule 2 (c) of docs/algorithm.md (30
paired whole runs with the true and the reversed light gradient,
`tests/test_readings.py: _true_vs_reversed`, the function the test calls) for every
(phi, gradient term) pair, at every run length T of `test_readings.RUN_T_RANGE`,
with EDMO-guided's other readings, and for EDMO as printed. `--mechanism-tests`
prints the numbers of the other mechanism tests the same way (the functions and keys
of tests/test_readings.py).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import time

import numpy as np

from edmo_jax import cli
from edmo_jax.experiments import archive, report, stats, sweep as ex

ROOT = pathlib.Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "results" / "readings"
REFERENCE = "EDMO-v0.1"
# The label of EDMO-guided's readings (the defaults when the study was run: its
# archives call them "EDMO"); each single-reading variant changes one of them.
DEFAULTS = "EDMO"

# label -> algorithm spec; each variant changes one reading of EDMO-guided
# (docs/algorithm.md, "The choice and its evidence"), plus the combinations that
# matter: the old readings with the U(0, 1) factor, and the first choice of the
# rule before its test (c) (gradient:literal, the literal gradient term).
VARIANTS = {
    "EDMO-v0.1": "EDMO-v0.1",
    "EDMO": "EDMO-guided",
    "gradient:literal": "EDMO-guided[gradient_term=literal]",
    "phi:positive": "EDMO-guided[phototaxis_phi=positive]",
    "phi:symmetric": "EDMO-guided[phototaxis_phi=symmetric]",
    "v0.1+phi:positive": "EDMO-v0.1[phototaxis_phi=positive]",
    "olobl_init:off": "EDMO-guided[olobl_init=false]",
    "energy:fitness": "EDMO-guided[tunnel_energy=fitness]",
    "alpha:scaled": "EDMO-guided[alpha_term=scaled]",
    "direction:convex": "EDMO-guided[direction=convex]",
}
BUDGETS = {"iterations": ex.Budget(pop_size=50, max_iters=500),
           "cec": ex.Budget(pop_size=50, evals_per_dim=10000)}


def study(budget: str, dim: int, labels, runs: int = 30, functions=None) -> ex.Sweep:
    algos = [f"{label}={VARIANTS[label]}" for label in labels]
    return ex.Sweep(suite="cec2017", dims=(dim,), algorithms=algos, runs=runs,
                    budget=BUDGETS[budget], seed=0, reference=REFERENCE,
                    functions=functions, name=f"readings-{budget}-d{dim}")


def _options(label: str) -> str:
    spec = ex.AlgoSpec.parse(VARIANTS[label])
    opts = ", ".join(f"{k}={v}" for k, v in spec.options)
    return f"{spec.algorithm}" + (f" [{opts}]" if opts else "")


def _against(res, ref: str, label: str, fns, dim: int) -> str:
    """+/=/- of `ref` against `label` over `fns` (paired Wilcoxon on the errors)."""
    if label == ref:
        return "—"
    return stats.tally([stats.compare(res.errors(ref, f, dim), res.errors(label, f, dim),
                                      paired=True).sign for f in fns])


def _codes(res, labels, fns, dim: int) -> str:
    """The commits that computed the cells (each cell's `code`), with their labels."""
    by_code: dict = {}
    for a in labels:
        for c in sorted({res.cell(a, f, dim)[1].get("code", "unknown") for f in fns}):
            by_code.setdefault(c, []).append(a)
    if len(by_code) == 1:
        return next(iter(by_code))
    return "; ".join(f"{c} ({', '.join(v)})" for c, v in by_code.items())


def write_report(res, dim: int, out: pathlib.Path, wall_s: float, command: str) -> str:
    s = report.summaries(res, dim)
    labels, fns, ref = s["labels"], s["functions"], s["reference"]
    fr = s["friedman"]
    budget = ex.Budget(**res.spec["budget"])
    lines = [f"# EDMO's readings: CEC2017, D = {dim}, {budget.describe()}", "",
             f"Command: `{command}` (sweep: {len(labels)} variants x {len(fns)} functions x "
             f"{res.runs} paired runs, seed 0; wall time {wall_s / 60:.1f} min on this "
             f"machine, compilation included; cells already in the store are not "
             f"recomputed). Code of the cells: {_codes(res, labels, fns, dim)}.", "",
             f"Errors f - f*. Verdicts: Wilcoxon signed-rank test of the reference "
             f"{ref} against each variant on paired runs, alpha = 0.05, counted +/=/- "
             f"over the {len(fns)} functions (\"+\": {ref} significantly lower error, "
             "\"-\": the variant significantly lower). Friedman ranks over the mean "
             "errors of all variants (1 = best). Evaluations: mean per run, over the "
             "functions; BDFSS share: finite-difference evaluations / all. "
             f"+/=/- vs {DEFAULTS}: the same test of {DEFAULTS} (EDMO-guided's readings, "
             f"the defaults when the study was run) against each variant (\"+\": "
             f"{DEFAULTS} significantly lower error).", "",
             f"Friedman test p = {fr.p_value:.3g}." if fr.p_value is not None else "", "",
             "| Variant | Readings | +/=/- vs " + ref + " | +/=/- vs " + DEFAULTS +
             " | Friedman mean rank | Overall | Evaluations / run | BDFSS share |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for i, a in enumerate(labels):
        metas = [res.cell(a, f, dim)[1] for f in fns]
        evals = np.mean([m["n_evals"]["mean"] for m in metas])
        phases = metas[0]["phases"]
        total = sum(sum(m["evals_by_phase"].values()) for m in metas)
        bdfss = sum(m["evals_by_phase"].get("bdfss", 0) for m in metas)
        lines.append(f"| {a} | {_options(a)} | {s['tally'].get(a, '—')} | "
                     f"{_against(res, DEFAULTS, a, fns, dim) if DEFAULTS in labels else '—'} | "
                     f"{fr.mean_ranks[i]:.2f} | {int(fr.overall[i])} | {evals:,.0f} | "
                     f"{bdfss / total:.1%} |")
        assert "bdfss" in phases
    lines += ["", "Per function: mean and std of the final error (best of each row in bold).",
              "", report.main_table(res, dim, s).markdown()]
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text("\n".join(lines) + "\n")
    (out / "runs.csv").write_text(report.runs_csv(res, dim))
    (out / "details.csv").write_text(report.details_csv(res, dim, s))
    return "\n".join(lines[:20])


def write_part(arc: archive.Archive, out: pathlib.Path) -> str:
    """report.md, runs.csv and details.csv of one part in `out`, from `arc` kept as
    `out`/archive.npz and read back (the wall time and command are its `extra`)."""
    if arc.kind != "readings":
        raise ValueError(f"{arc.root} is not a readings study's archive (kind {arc.kind!r})")
    arc = archive.keep(arc, str(out))
    return write_report(arc, arc.dims[0], out, arc.extra["wall_s"], arc.extra["command"])


def _test_readings():
    import sys
    sys.path.insert(0, str(ROOT / "tests"))
    import test_readings
    return test_readings


def mechanism_runs() -> str:
    """Rule 2 (c) over its stated range of T: a markdown table of (true run lower,
    reversed run lower) of 30 pairs, the sign test's z and the verdict (z >= 3)."""
    t = _test_readings()
    rows = [(f"{phi}-{g}", phi, g, "EDMO-guided") for phi, g in t.PAIRS]
    rows.append(("EDMO as printed (mound-literal, E_k = mean f)", "mound", "literal", "EDMO"))
    lines = ["| readings | " + " | ".join(f"T = {T}" for T in t.RUN_T_RANGE) + " |",
             "|---|" + "---:|" * len(t.RUN_T_RANGE)]
    for name, phi, g, base in rows:
        cells = []
        for T in t.RUN_T_RANGE:
            up, down = t._true_vs_reversed(phi, g, max_iters=T, base=base)
            z = t._sign_test_z(up, down)
            cells.append(f"{up} / {down}, z = {z:.2f} {'pass' if z >= 3 else 'fail'}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    return "\n".join(lines)


def mechanism_tests() -> str:
    """The numbers of rule 2 (a), (b), the sensitivity and the DQTOS tests, from the
    functions the tests of tests/test_readings.py call, with their keys."""
    import jax.numpy as jnp
    from edmo_jax.strategies import dqtos
    t = _test_readings()
    states = t.run_states()
    out = ["Rule 2 (a): the brightest member's photo step on CEC2017 F1, D = 10, 4000 keys; "
           f"at t/T = {', '.join(str(i / t.T) for i in t.PROJECTION_STATES)}: mean projection on "
           "+dI/dx / its standard error; share of keys > 0; mean projection"]
    for pair, vs in t.brightest_projections(states).items():
        out.append(f"  {pair[0]}-{pair[1]}: " + "; ".join(
            f"{v.mean() / (v.std(ddof=1) / np.sqrt(v.size)):+.1f} SE, {np.mean(v > 0):.1%}, "
            f"{v.mean():.2g}" for v in vs))
    out.append("Rule 2 (b): members improved by the +dI/dx move only / the -dI/dx move only, z")
    for (objective, pair), (up, down) in t.discordant_moves(states).items():
        out.append(f"  {objective}, {pair[0]}-{pair[1]}: {up} / {down}, "
                   f"z = {t._sign_test_z(up, down):.1f}")
    out.append("Sensitivity: mean retreat-step length, every alpha_i = alpha_max / alpha_min")
    for (phi, term), (fine, coarse) in t.retreat_step_lengths(states).items():
        out.append(f"  {phi}, {term}: {float(fine):.3g} / {float(coarse):.3g}")
    f0 = states["CEC2017 F1"][2][t.T // 2]
    out.append(f"DQTOS: a mid-run CEC2017 F1 population (f from {float(jnp.min(f0)):.2g} to "
               f"{float(jnp.max(f0)):.2g}): members with P_t = 1 of {f0.size}; mean P_t in the "
               "better half / the worse half")
    for energy in ("potential", "fitness"):
        for offset, shift in t.OFFSETS.items():
            f = shift(f0)
            v = dqtos.potential(f, 0.5)
            prob = np.asarray(dqtos.tunnelling_probability(
                v, 0.1, dqtos.kinetic_energy(v, f, energy)))
            worse = np.asarray(v > jnp.median(v))
            out.append(f"  {energy}, f {offset}: {int(np.sum(prob == 1.0))}, "
                       f"{prob[~worse].mean():.3f} / {prob[worse].mean():.3f}")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", nargs="+", choices=list(BUDGETS), default=list(BUDGETS))
    ap.add_argument("--dims", nargs="+", type=int, default=[10, 30])
    ap.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--functions", nargs="+", type=int, default=None,
                    help="a subset of CEC2017 functions (default all 29)")
    ap.add_argument("--store", default=os.path.join("/tmp", "edmo-readings"))
    ap.add_argument("--shared", action="store_true",
                    help="one of several worker processes on --store (sweep.run's shared "
                         "mode: each cell claimed first); the worker that completes a part "
                         "writes its report")
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--from-archive", nargs="+", default=None, metavar="PART",
                    help="rebuild each part's report from its archive.npz alone (a file, or "
                         "a folder holding one) into --out/<part>; runs nothing")
    ap.add_argument("--mechanism-runs", action="store_true",
                    help="print rule 2 (c) over its range of T (docs/algorithm.md); runs no sweep")
    ap.add_argument("--mechanism-tests", action="store_true",
                    help="print the numbers of rule 2 (a), (b), the sensitivity and the DQTOS "
                         "tests (docs/algorithm.md); runs no sweep")
    args = ap.parse_args(argv)
    if args.mechanism_runs or args.mechanism_tests:
        import jax
        jax.config.update("jax_enable_x64", True)  # as tests/conftest.py
        if args.mechanism_tests:
            print(mechanism_tests(), flush=True)
        if args.mechanism_runs:
            print(mechanism_runs())
        return
    if args.from_archive:
        for part in args.from_archive:
            path = part if os.path.isfile(part) else os.path.join(part, archive.FILE)
            arc = archive.load(path)
            print(write_part(arc, pathlib.Path(args.out) / arc.extra.get("part", "")))
        return
    if REFERENCE not in args.variants:
        raise SystemExit(f"--variants must include the reference {REFERENCE}")
    labels = [v for v in VARIANTS if v in args.variants]
    cli.setup_jax(args)  # x64 and the persistent compilation cache, as `edmo` runs
    for budget in args.budget:
        for dim in args.dims:
            sweep = study(budget, dim, labels, args.runs, args.functions)
            store = os.path.join(args.store, f"{budget}-d{dim}")
            t0 = time.perf_counter()
            done = ex.run(sweep, store, shared=args.shared)
            wall = time.perf_counter() - t0
            if args.shared and not done.completed_here:
                continue  # another worker completed this part and writes its report
            command = ("python scripts/results/readings_study.py --budget " + budget +
                       f" --dims {dim}" + ("" if labels == list(VARIANTS) else
                                           " --variants " + " ".join(labels)) +
                       ("" if args.runs == 30 else f" --runs {args.runs}") +
                       ("" if args.functions is None else
                        " --functions " + " ".join(map(str, args.functions))))
            part = f"{budget}-d{dim}"
            arc = archive.pack(ex.load(store), extra=dict(kind="readings", part=part,
                                                          wall_s=wall, command=command))
            print(write_part(arc, pathlib.Path(args.out) / part))


if __name__ == "__main__":
    main()

"""The engineering design study (EDMO paper Section 6.1, Tables 8-10), on the sweep engine.

    import jax; jax.config.update("jax_enable_x64", True)
    from edmo_jax.studies import engineering
    study = engineering.run_study("results/engineering", runs=30, pop_size=30, max_iters=500)
    print(engineering.markdown(study))

The study is a sweep (`edmo_jax.experiments.sweep`) of the suite "engineering",
whose dimension is fixed per problem, with the constraint `handling` as a problem
option: run r of every algorithm on a problem uses the key `sweep.run_keys(seed,
"engineering", k, D, n)[r]` (paired runs: DMO-family algorithms start from the same
population), each (algorithm, problem) cell is one `jax.jit(jax.vmap(run))` call
compiled with the batch-invariant options of `experiments.distributed`, written to
the results directory, and a rerun of a killed study resumes it. Problems are
compiled apart (`share_compiled=False`): bundled into one program, the pressure
vessel and the welded beam (both D = 4) gave DMO results that differ in the last
bits from separate programs.

The report reads the results through the study's archive (`experiments.archive`,
`pack(results, positions=True)`: every run's final design, fitness, evaluations
and key, each cell's mean curve and times), written as `<out>/archive.npz`
beside engineering.md and engineering.json, and re-evaluates each run's final
design (`best_position`) on the host: objective, constraint values, largest
violation and feasibility. A run's score is the objective of its final design when
that design is feasible (largest scaled violation <= `FEASIBILITY_TOL`), else its
fitness under the constraint handling, which exceeds every feasible value (Deb's
rules); with all designs feasible the scores are the objectives. Per problem, the
rows of the paper's Tables 8-10 from `edmo_jax.experiments.stats`: `describe`
(mean, std, best, worst), the rank of the mean (`stats.friedman` on that problem:
ties share the lower rank) and `compare` against the reference (the Wilcoxon
signed-rank test on the paired runs, alpha = 0.05: "+" the reference is
significantly better), plus the feasible final designs, the largest violation and
the evaluations per run (EDMO spends far more evaluations per iteration than DMO;
an evaluation budget equalises them).

CLI: `edmo engineering --problems 1 2 3 --runs 30 --out results/engineering`, with
the flags every `edmo` subcommand shares (`edmo engineering --help`); the hook is
`add_subparser(subparsers)`. `edmo report results/engineering` (or its
archive.npz) rebuilds engineering.md and engineering.json from the archive alone,
byte for byte (`write_report`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from typing import List, Optional, Sequence, Tuple

import jax
import numpy as np

from edmo_jax import algorithms as registry
from edmo_jax.experiments import archive, files, protocols, stats
from edmo_jax.experiments import sweep as ex
from problems import constraints as _ch
from problems import engineering as _eng

SUITE = "engineering"
FUNCTIONS = (1, 2, 3, 4, 5)
BUDGET = ex.Budget(pop_size=30, max_iters=500)
RUNS = 30
REFERENCE = "EDMO"
DEFAULT_OUT = "edmo-engineering"
#: A final design counts as feasible when its largest scaled violation is at most
#: this. The optimizers' fitness uses no tolerance (Deb's rules, V == 0), but a
#: design that converged onto an active constraint can evaluate to V = 0 inside the
#: compiled run and to V ~ 1e-16 when re-evaluated by another compiled program
#: (different fusion, different rounding); 1e-9 absorbs that and nothing more.
FEASIBILITY_TOL = 1e-9
#: Registered algorithms left out of the default study: plain gradient descent
#: cannot use a fitness with Deb's feasibility cliff.
EXCLUDED_BY_DEFAULT = ("GD-Adam",)


def default_algorithms(excluded: Sequence[str] = EXCLUDED_BY_DEFAULT) -> Tuple[str, ...]:
    """EDMO, DMO and the general-purpose baselines (`protocols.RUN_BASELINES`) but
    `excluded`; any registered algorithm can be named instead."""
    registry.available()  # a broken module fails here, loudly
    return ("EDMO", "DMO") + tuple(n for n in protocols.RUN_BASELINES if n not in excluded)


def sweep(functions: Sequence = FUNCTIONS, algorithms: Optional[Sequence] = None,
          runs: int = RUNS, budget: ex.Budget = BUDGET, seed: int = 0,
          handling: str = "feasibility", **handling_options) -> ex.Sweep:
    """The study as a Sweep: `functions` are numbers or names of
    `problems.engineering`; `algorithms` names or `NAME[key=value]` strings of
    `edmo_jax.algorithms` (default `default_algorithms()`); `handling` and its
    options go to `problems.engineering.make`."""
    algos = ex.algorithms_from(algorithms or default_algorithms())
    labels = [a.label for a in algos]
    return ex.Sweep(suite=SUITE, algorithms=algos,
                    functions=tuple(_eng.function_number(f) for f in functions),
                    runs=runs, budget=budget, seed=seed, share_compiled=False,
                    reference=REFERENCE if REFERENCE in labels else None, name="engineering",
                    problem_options={"handling": handling, **handling_options})


def run(study_sweep: ex.Sweep, out: str, progress: bool = True,
        n_devices: Optional[int] = None) -> ex.Results:
    """Run (or resume) the study's sweep into `out`; its results."""
    if not jax.config.jax_enable_x64:
        warnings.warn("engineering study in float32 (--float32, or jax_enable_x64 off): it "
                      "is meant for float64", stacklevel=2)
    ex.run(study_sweep, out, n_devices=n_devices, progress=progress)
    return ex.load(out)


def run_study(out: str, functions: Sequence = FUNCTIONS,
              algorithms: Optional[Sequence] = None, runs: int = RUNS,
              pop_size: int = BUDGET.pop_size, max_iters: int = BUDGET.max_iters,
              max_evals: Optional[int] = None, seed: int = 0, handling: str = "feasibility",
              progress: bool = False, **handling_options) -> dict:
    """The whole study into the results directory `out` (resumed if it holds part
    of it), then its report data (`study`)."""
    budget = ex.Budget(pop_size=pop_size, max_iters=max_iters, max_evals=max_evals)
    s = sweep(functions, algorithms, runs, budget, seed, handling, **handling_options)
    return study(run(s, out, progress=progress))


# -- the report data, from a results directory -------------------------------------


def reevaluate(problem, label: str, arrays: dict, meta: dict) -> dict:
    """One cell's final designs described on the host (see the module docstring);
    `arrays` as a study's archive gives them (`archive.Archive.cell`)."""
    x = np.asarray(arrays["best_position"])
    d = _ch.describe(problem, x, tol=FEASIBILITY_TOL)
    score = np.where(d["feasible"], d["objective"], d["fitness"])
    reported = np.asarray(arrays["best_fitness"])
    # The optimizer's best fitness must be the score of its best position.
    mismatch = float(np.max(np.abs(reported - score) / np.maximum(1.0, np.abs(score))))
    return dict(algorithm=label, fitness=score, objective=np.asarray(d["objective"]),
                max_violation=np.asarray(d["max_violation"]),
                feasible=np.asarray(d["feasible"]), positions=x,
                constraints=np.asarray(d["constraints"]), n_evals=np.asarray(arrays["n_evals"]),
                curve_mean=np.asarray(arrays["curve_mean"]),
                key_data=np.asarray(arrays["key_data"]),
                compile_s=float(meta.get("compile_s", 0.0)), run_s=float(meta.get("run_s", 0.0)),
                fitness_mismatch=mismatch)


def statistics(results: List[dict], reference: str) -> List[dict]:
    """Per algorithm: `stats.describe` of the scores, the rank of the mean
    (`stats.friedman` on this problem), `stats.compare` with the reference on the
    paired runs, feasibility, violation, evaluations and seconds."""
    desc = [stats.describe(r["fitness"]) for r in results]
    ranks = stats.friedman(np.array([[d.mean for d in desc]])).overall
    ref = next((r for r in results if r["algorithm"] == reference), None)
    rows = []
    for r, d, rank in zip(results, desc, ranks):
        row = dict(algorithm=r["algorithm"], mean=d.mean, std=d.std, best=d.best,
                   worst=d.worst, median=d.median, rank=int(rank),
                   feasible=int(r["feasible"].sum()), runs=int(r["fitness"].size),
                   max_violation=float(r["max_violation"].max()),
                   mean_evals=float(r["n_evals"].mean()),
                   seconds=r["compile_s"] + r["run_s"])
        if ref is None or r is ref:
            row.update(wilcoxon="=", p_value=None)
        else:
            c = stats.compare(ref["fitness"], r["fitness"], paired=True)
            row.update(wilcoxon=c.sign, p_value=c.p_value)
        rows.append(row)
    return rows


def settings(results: archive.Archive) -> dict:
    spec, man = results.spec, results.manifest
    cells = list(man.get("cells", {}).values())
    return dict(runs=spec["runs"], **spec["budget"], seed=spec["seed"],
                problem_options=spec.get("problem_options", {}),
                handling=spec.get("problem_options", {}).get("handling", "feasibility"),
                algorithms=list(results.labels), reference=results.reference,
                x64=spec["x64"], jax=man["versions"].get("jax"),
                device=cells[0].get("device_kind", "?") if cells else "?",
                platform=man["versions"].get("platform"),
                git=ex.git_state(man["versions"]),
                results=results.extra.get("results", results.root),
                cells_done=sum(results.has(a, f, d) for f, d in results.problems
                               for a in results.labels),
                cells=len(results.problems) * len(results.labels))


def study(results) -> dict:
    """The report data of a results directory (`sweep.Results`) or of a study's
    archive: settings, and per problem whose cells are all done its raw results
    (`reevaluate`) and statistics. Cells are read through their archive
    (`archive.of(results, positions=True)`), so both give the same report."""
    results = archive.of(results, positions=True)
    if results.suite != SUITE:
        raise ValueError(f"{results.root} holds a {results.suite!r} sweep, not {SUITE!r}")
    out = dict(settings=settings(results), problems=[])
    for f, d in results.problems:
        if not all(results.has(a, f, d) for a in results.labels):
            continue
        problem = results.problem(f)
        rows = [reevaluate(problem, a, *results.cell(a, f, d)) for a in results.labels]
        out["problems"].append(dict(function=f, name=problem.name, spec=_eng.SPECS[f],
                                    problem=problem, results=rows,
                                    stats=statistics(rows, results.reference)))
    return out


def load_study(out: str) -> dict:
    """`study` of the results directory `out`."""
    return study(ex.load(out))


# -- report ---------------------------------------------------------------------


def _e(v: float) -> str:
    return f"{v:.4E}"


def _best_design(r: dict, problem) -> int:
    return _ch.best_index(problem, r["positions"], tol=FEASIBILITY_TOL)


def _budget_text(s: dict) -> str:
    if s.get("evals_per_dim"):
        return f"{s['evals_per_dim']} x D evaluations per run"
    if s.get("max_evals"):
        return f"max_evals = {s['max_evals']} evaluations per run"
    return f"T = {s['max_iters']} iterations"


def markdown(study: dict, command: Optional[str] = None) -> str:
    """The study as Markdown: settings, and per problem a table like the paper's
    Tables 8-10 and the best design vector of each algorithm with its constraints."""
    s = study["settings"]
    ref_label = s["reference"]
    lines = ["# Engineering design problems (paper Section 6.1, Tables 8-10)", ""]
    if command:
        lines += ["Reproduce with:", "", "```", command, "```", ""]
    opts = ", ".join(f"{k} = {v}" for k, v in s["problem_options"].items()
                     if k != "handling")
    lines += [
        f"Settings: {s['runs']} runs per algorithm and problem, N = {s['pop_size']}, "
        f"{_budget_text(s)}, seed {s['seed']} (runs paired across algorithms: "
        f"`sweep.run_keys`), constraint handling `{s['handling']}`"
        + (f" ({opts})" if opts else "") + f" (`problems.constraints`), float64 = {s['x64']}, "
        f"JAX {s['jax']} on `{s['device']}`, code at git `{s['git']}`; results in "
        f"`{s['results']}` ({s['cells_done']}/{s['cells']} cells done). Seconds = compile "
        "+ run of the cell's one call.",
        "",
        "Rows: statistics of the final score over the runs (= the objective for a feasible "
        "design; every infeasible design ranks above every feasible one); Rank = rank of "
        "the mean (ties share the lower rank); Wilcoxon = signed-rank test on the paired "
        f"runs (`edmo_jax.experiments.stats.compare`) against {ref_label} at alpha = "
        f"{stats.ALPHA}: (+) {ref_label} significantly better, (-) worse, (=) no "
        f"significant difference; Feasible = final designs with every scaled g <= "
        f"{FEASIBILITY_TOL:g} (the optimizers' fitness uses g <= 0; the tolerance only absorbs "
        "re-evaluation rounding at active constraints); Max viol. = largest violation of "
        "the scaled constraints over the runs; Evals = mean objective evaluations per run.",
        "",
    ]
    for prob in study["problems"]:
        spec, rows, results, problem = prob["spec"], prob["stats"], prob["results"], prob["problem"]
        names = [r["algorithm"] for r in rows]
        lines += [f"## {spec.title}: `{spec.name}` (D = {len(spec.lower)})", "",
                  f"Best known: {spec.best_f} ({spec.source}).", ""]
        lines.append("| | " + " | ".join(names) + " |")
        lines.append("|---|" + "---|" * len(names))
        ref = next((r for r in rows if r["algorithm"] == ref_label), None)

        def row(label, fmt):
            return f"| {label} | " + " | ".join(fmt(r) for r in rows) + " |"

        lines += [
            row("Ave", lambda r: _e(r["mean"])),
            row("Std", lambda r: _e(r["std"])),
            row("Best", lambda r: _e(r["best"])),
            row("Worst", lambda r: _e(r["worst"])),
            row("Rank", lambda r: str(r["rank"])),
            row("Wilcoxon", lambda r: f"({r['wilcoxon']})"),
            row("p-value", lambda r: "" if r["p_value"] is None else f"{r['p_value']:.2E}"),
            row("Feasible", lambda r: f"{r['feasible']}/{r['runs']}"),
            row("Max viol.", lambda r: f"{r['max_violation']:.1E}"),
            row("Gap of Ave", lambda r: f"{100 * (r['mean'] - spec.best_f) / abs(spec.best_f):+.3f}%"),
            row("Evals", lambda r: f"{r['mean_evals']:.0f}"),
            row("Seconds", lambda r: f"{r['seconds']:.1f}"),
            "",
        ]
        var = list(spec.variables)
        m = len(spec.scale)
        lines += ["Best design of each algorithm (its best feasible run), objective and "
                  "the constraint values in their standard (unscaled) form:", ""]
        lines.append("| Algorithm | " + " | ".join(var) + " | f | "
                     + " | ".join(f"g{j + 1}" for j in range(m)) + " |")
        lines.append("|---|" + "---|" * (len(var) + 1 + m))
        for r in results:
            i = _best_design(r, problem)
            x = r["positions"][i]
            g = np.asarray(_eng.standard_constraints(problem, x))
            lines.append(
                f"| {r['algorithm']} | " + " | ".join(f"{v:.6f}" for v in x)
                + f" | {r['objective'][i]:.7g} | " + " | ".join(f"{v:.3E}" for v in g) + " |")
        lines.append("")
        if ref is not None:
            gap = 100 * (ref["mean"] - spec.best_f) / abs(spec.best_f)
            ok = abs(gap) <= 0.5 and ref["feasible"] == ref["runs"]
            lines += [f"{ref_label}: mean {ref['mean']:.7g}, {gap:+.4f}% from the best known, "
                      f"{ref['feasible']}/{ref['runs']} feasible: "
                      + ("within 0.5% with all designs feasible." if ok else
                         "**not** within 0.5% with all designs feasible."), ""]
        bad = [r["algorithm"] for r in results if r["fitness_mismatch"] > 1e-9]
        if bad:
            lines += [f"Warning: reported best fitness differs from the re-evaluated one "
                      f"for {bad}.", ""]
    return "\n".join(lines)


def to_json(study: dict) -> dict:
    """JSON-friendly summary (statistics and best designs)."""
    probs = []
    for prob in study["problems"]:
        designs = {}
        for r in prob["results"]:
            i = _best_design(r, prob["problem"])
            designs[r["algorithm"]] = dict(x=r["positions"][i].tolist(),
                                           objective=float(r["objective"][i]))
        probs.append(dict(function=prob["function"], name=prob["name"],
                          best_known=prob["spec"].best_f, stats=prob["stats"],
                          best_designs=designs,
                          final_fitness={r["algorithm"]: r["fitness"].tolist()
                                         for r in prob["results"]}))
    return dict(settings=study["settings"], problems=probs)


# -- CLI ----------------------------------------------------------------------------
# `edmo engineering`: the flags every subcommand shares (--pop, --iters | --evals |
# --evals-per-dim, --runs, --algorithms, --seed, --out, --float32, ...) are added by
# `edmo_jax.cli`; the study's own are here.


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("--problems", nargs="+", default=None,
                        help="numbers or names (default: all five: "
                             + " ".join(s.name for s in _eng.SPECS.values()) + ")")
    parser.add_argument("--handling", default="feasibility",
                        choices=("feasibility", "penalty"),
                        help="constraint handling (problems.constraints)")
    return parser


def sweep_from_args(args) -> ex.Sweep:
    """The Sweep of `edmo engineering` arguments (defaults: this module's)."""
    return sweep(functions=args.problems or FUNCTIONS, algorithms=args.algorithms,
                 runs=RUNS if args.runs is None else args.runs,
                 budget=BUDGET.override(args.pop, args.iters, args.evals, args.evals_per_dim),
                 seed=0 if args.seed is None else args.seed, handling=args.handling)


def command_line(args) -> str:
    """The `edmo engineering` command that reproduces `args`' results."""
    s = sweep_from_args(args)
    b = s.budget
    parts = ["edmo engineering", "--problems " + " ".join(map(str, s.functions)),
             f"--runs {s.runs}", f"--pop {b.pop_size}"]
    if b.evals_per_dim is not None:
        parts.append(f"--evals-per-dim {b.evals_per_dim}")
    elif b.max_evals is not None:
        parts.append(f"--evals {b.max_evals}")
    else:
        parts.append(f"--iters {b.max_iters}")
    parts += [f"--seed {s.seed}", f"--handling {args.handling}"]
    if args.algorithms:
        parts.append("--algorithms " + " ".join(f'"{a}"' if "[" in a else a
                                                for a in args.algorithms))
    if args.float32:
        parts.append("--float32")
    parts.append(f"--out {args.out}")
    return " ".join(parts)


def write_report(arc: archive.Archive, out: str) -> List[str]:
    """engineering.md and engineering.json in `out`, from `arc` kept as
    `out`/archive.npz and read back (`archive.keep`): the files a rebuild from that
    archive alone writes, byte for byte (the command line is its `extra`)."""
    arc = archive.keep(arc, out)
    data = study(arc)
    paths = [os.path.join(out, "engineering.md"), os.path.join(out, "engineering.json")]
    files.write(paths[0], markdown(data, command=arc.extra.get("command")) + "\n", out)
    files.write(paths[1], json.dumps(to_json(data), indent=1, default=float), out)
    return paths


def run_from_args(args) -> int:
    """`edmo engineering`: run (or resume) into `--out`, then write archive.npz,
    engineering.md and engineering.json there."""
    results = run(sweep_from_args(args), args.out, progress=not args.quiet,
                  n_devices=args.devices)
    if args.no_report:
        return 0
    arc = archive.pack(results, positions=True,
                       extra=dict(kind=SUITE, command=command_line(args), results=args.out))
    print(f"report: {write_report(arc, args.out)[0]}", file=sys.stderr)
    return 0


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Wire `edmo engineering` into the `edmo` CLI (`edmo_jax.cli` adds the shared
    flags); the parser's `func` default runs it (`args.func(args)`)."""
    p = subparsers.add_parser("engineering", help="engineering design study (Tables 8-10)",
                              description=__doc__.split("\n\n")[0])
    add_arguments(p)
    p.set_defaults(func=run_from_args, make_sweep=sweep_from_args)
    return p

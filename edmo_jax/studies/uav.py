"""The UAV 3-D path planning study (EDMO paper Section 6.3, Tables 12-13, Figures
10-13), on the sweep engine.

    import jax; jax.config.update("jax_enable_x64", True)
    from edmo_jax.studies import uav
    study = uav.run_study("results/uav", "paper", runs=30, pop_size=30, max_iters=200)
    print(uav.markdown([study]))

The study is a sweep (`edmo_jax.experiments.sweep`) of the suite "uav" (function 1
= the paper scenario, 2 = SPSO's), with the encoding, the number of waypoints and
any other keyword of `problems.uav.make` as problem options recorded in the spec:
run r of every algorithm on a scenario uses the key `sweep.run_keys(seed, "uav",
k, D, n)[r]` (paired runs), each (algorithm, scenario) cell is one
`jax.jit(jax.vmap(run))` call compiled with the batch-invariant options of
`experiments.distributed`, written to the results directory, and a rerun of a
killed study resumes it. Scenarios are compiled apart (`share_compiled=False`), so
that Table 13's compile and run times are each scenario's own.

The report reads the results through the study's archive (`experiments.archive`,
`pack(results, positions=True)`: every run's final path, cost, initial best,
evaluations and key, each cell's mean curve and times), written as
`<out>/archive.npz` beside uav.md, and re-evaluates the final best path of every
run on the host (all cost terms, feasibility). Table 12's columns:
best, worst, mean and standard deviation of the final cost over the runs
(`stats.describe`) and the initial best fitness (best cost after the initial
population, mean over runs); we add the number of feasible final paths, the mean
path length, the Wilcoxon signed-rank test on the paired runs against the reference
(`stats.compare`, alpha = 0.05; "+": the reference significantly better, "-":
worse) and the evaluations per run. Table 13 (run times): a cell's runs share one
call, so there are no per-run times; we give the compile time, the time of the call
and that time divided by the number of runs.

CLI: `edmo uav --scenario paper --runs 30 --out results/uav`, with the flags every
`edmo` subcommand shares (`edmo uav --help`); the hook is `add_subparser(subparsers)`.
`edmo report results/uav` (or its archive.npz) rebuilds uav.md and the
uav_<scenario>.json from the archive alone, byte for byte, and redraws the
figures (`write_report`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from typing import Dict, List, Optional, Sequence

import jax
import numpy as np

import problems.uav as _uav
from edmo_jax.experiments import archive, files, stats
from edmo_jax.experiments import sweep as ex
from edmo_jax.studies.engineering import default_algorithms

SUITE = "uav"
BUDGET = ex.Budget(pop_size=30, max_iters=200)
RUNS = 30
REFERENCE = "EDMO"
DEFAULT_OUT = "edmo-uav"
FIGURES = ("2d", "3d", "convergence")  # uav_<scenario>_<name>.png (`figures`)

__all__ = ["default_algorithms", "sweep", "run", "run_study", "study", "studies",
           "best_paths", "figures", "markdown", "to_json", "write_report", "add_subparser"]


def function_of(scenario: str) -> int:
    """The suite's function number of a scenario (paper = 1, spso = 2)."""
    if scenario not in _uav.SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; valid: {list(_uav.SCENARIOS)}")
    return _uav.SCENARIOS.index(scenario) + 1


def sweep(scenarios: Sequence[str] = ("paper",), algorithms: Optional[Sequence] = None,
          runs: int = RUNS, budget: ex.Budget = BUDGET, seed: int = 0,
          encoding: str = "cartesian", n_waypoints: int = 10, **problem_kw) -> ex.Sweep:
    """The study as a Sweep; `problem_kw` are keywords of `problems.uav.make` (for
    every scenario of the sweep)."""
    if isinstance(scenarios, str):
        scenarios = (scenarios,)
    algos = ex.algorithms_from(algorithms or default_algorithms())
    labels = [a.label for a in algos]
    return ex.Sweep(suite=SUITE, algorithms=algos,
                    functions=tuple(function_of(s) for s in scenarios), runs=runs,
                    budget=budget, seed=seed, share_compiled=False,
                    reference=REFERENCE if REFERENCE in labels else None, name="uav",
                    problem_options={"encoding": encoding, "n_waypoints": n_waypoints,
                                     **problem_kw})


def run(study_sweep: ex.Sweep, out: str, progress: bool = True,
        n_devices: Optional[int] = None) -> ex.Results:
    """Run (or resume) the study's sweep into `out`; its results."""
    if not jax.config.jax_enable_x64:
        warnings.warn("UAV study in float32 (--float32, or jax_enable_x64 off): it "
                      "is meant for float64", stacklevel=2)
    ex.run(study_sweep, out, n_devices=n_devices, progress=progress)
    return ex.load(out)


def run_study(out: str, scenario: str = "paper", algorithms: Optional[Sequence] = None,
              runs: int = RUNS, pop_size: int = BUDGET.pop_size,
              max_iters: int = BUDGET.max_iters, seed: int = 0, encoding: str = "cartesian",
              n_waypoints: int = 10, progress: bool = False, **problem_kw) -> dict:
    """One scenario into the results directory `out` (resumed if it holds part of
    it), then its report data (`study`)."""
    s = sweep((scenario,), algorithms, runs, ex.Budget(pop_size=pop_size, max_iters=max_iters),
              seed, encoding, n_waypoints, **problem_kw)
    return study(run(s, out, progress=progress), scenario)


# -- the report data, from a results directory -------------------------------------


def reevaluate(problem, label: str, arrays: dict, meta: dict) -> dict:
    """One cell's final paths: every cost term re-evaluated on the host; `arrays`
    as a study's archive gives them (`archive.Archive.cell`)."""
    x = np.asarray(arrays["best_position"])
    terms = {k: np.asarray(v) for k, v in _uav.terms(problem, x).items()}
    reported = np.asarray(arrays["best_fitness"])
    mismatch = float(np.max(np.abs(reported - terms["cost"])
                            / np.maximum(1.0, np.abs(terms["cost"]))))
    return dict(algorithm=label, cost=terms["cost"], terms=terms, positions=x,
                initial_best=np.asarray(arrays["initial_best"]),
                curve_mean=np.asarray(arrays["curve_mean"]),
                n_evals=np.asarray(arrays["n_evals"]),
                key_data=np.asarray(arrays["key_data"]),
                compile_s=float(meta.get("compile_s", 0.0)), run_s=float(meta.get("run_s", 0.0)),
                fitness_mismatch=mismatch)


def statistics(results: List[dict], reference: str) -> List[dict]:
    """Table 12/13 rows: `stats.describe` of the final costs, `stats.compare` with
    the reference on the paired runs, feasibility, length, evaluations, times."""
    ref = next((r for r in results if r["algorithm"] == reference), None)
    rows = []
    for r in results:
        d = stats.describe(r["cost"])
        runs = int(r["cost"].size)
        row = dict(algorithm=r["algorithm"], best=d.best, worst=d.worst, mean=d.mean,
                   std=d.std, median=d.median, initial_best=float(r["initial_best"].mean()),
                   feasible=int(r["terms"]["feasible"].sum()), runs=runs,
                   mean_length=float(r["terms"]["length"].mean()),
                   mean_evals=float(r["n_evals"].mean()), compile_s=r["compile_s"],
                   run_s=r["run_s"], per_run_s=r["run_s"] / max(1, runs))
        if ref is None or r is ref:
            row.update(wilcoxon="=", p_value=None)
        else:
            c = stats.compare(ref["cost"], r["cost"], paired=True)
            row.update(wilcoxon=c.sign, p_value=c.p_value)
        rows.append(row)
    return rows


def study(results, scenario: str = "paper") -> dict:
    """The report data of one scenario of a results directory (`sweep.Results`) or
    of a study's archive (its cells must be done). Cells are read through their
    archive (`archive.of(results, positions=True)`), so both give the same report."""
    results = archive.of(results, positions=True)
    if results.suite != SUITE:
        raise ValueError(f"{results.root} holds a {results.suite!r} sweep, not {SUITE!r}")
    f = function_of(scenario)
    if f not in results.functions:
        raise ValueError(f"{results.root} has no scenario {scenario!r}; it has "
                         f"{[_uav.SCENARIOS[k - 1] for k in results.functions]}")
    d = results.dim_of(f)
    missing = [a for a in results.labels if not results.has(a, f, d)]
    if missing:
        raise ValueError(f"{results.root}: scenario {scenario!r} is not done for {missing}; "
                         "run the study again to resume it")
    problem = results.problem(f)
    rows = [reevaluate(problem, a, *results.cell(a, f, d)) for a in results.labels]
    spec, man = results.spec, results.manifest
    opts = dict(spec.get("problem_options", {}))
    cells = [man["cells"].get(ex.Cell(a, SUITE, f, d).id, {}) for a in results.labels]
    settings = dict(scenario=scenario, encoding=opts.pop("encoding", "cartesian"),
                    n_waypoints=opts.pop("n_waypoints", problem.dim // 3),
                    problem_kw=opts, runs=spec["runs"], **spec["budget"], seed=spec["seed"],
                    algorithms=list(results.labels), reference=results.reference,
                    x64=spec["x64"], jax=man["versions"].get("jax"),
                    device=cells[0].get("device_kind", "?"),
                    platform=man["versions"].get("platform"),
                    git=ex.git_state(man["versions"]),
                    results=results.extra.get("results", results.root))
    return dict(settings=settings, problem=problem, results=rows,
                stats=statistics(rows, results.reference))


def studies(results) -> List[dict]:
    """`study` of every scenario of a results directory (or a study's archive)
    whose cells are all done."""
    results = archive.of(results, positions=True)
    out = []
    for f, d in results.problems:
        if all(results.has(a, f, d) for a in results.labels):
            out.append(study(results, _uav.SCENARIOS[f - 1]))
    return out


def best_paths(study: dict) -> Dict[str, np.ndarray]:
    """The best final path of every algorithm, `(n + 2, 3)` with absolute z."""
    out = {}
    for r in study["results"]:
        out[r["algorithm"]] = _uav.path(study["problem"], r["positions"][int(np.argmin(r["cost"]))])
    return out


def figures(study: dict, out_dir: str, prefix: Optional[str] = None) -> List[str]:
    """Figures 11-13 for one scenario as PNGs in `out_dir`; returns the paths."""
    from edmo_jax.experiments import plots
    from edmo_jax.studies import uav_plots

    s = study["settings"]
    prefix = prefix or f"uav_{s['scenario']}"
    problem = study["problem"]
    paths = best_paths(study)
    curves = {r["algorithm"]: r["curve_mean"] for r in study["results"]}
    title = f"{s['scenario']}: best of {s['runs']} runs, N = {s['pop_size']}, T = {s['max_iters']}"
    figs = {  # the keys of FIGURES
        "2d": uav_plots.track_2d(problem, paths, title="2-D tracks, " + title),
        "3d": uav_plots.track_3d(problem, paths, title="3-D tracks, " + title),
        "convergence": uav_plots.convergence(
            curves, title=f"{s['scenario']}: convergence (mean of {s['runs']} runs)"),
    }
    return [plots.save(fig, os.path.join(out_dir, f"{prefix}_{name}"), ("png",), dpi=90)[0]
            for name, fig in figs.items()]


def _g(v: float) -> str:
    return f"{v:.6g}" if abs(v) < 1e6 else f"{v:.4e}"


def markdown(studies: List[dict], command: Optional[str] = None,
             figures_by_scenario: Optional[Dict[str, List[str]]] = None) -> str:
    lines = ["# UAV 3-D path planning (paper Section 6.3, Tables 12-13, Figures 11-13)", ""]
    if command:
        lines += ["Reproduce with:", "", "```", command, "```", ""]
    for study in studies:
        s, rows, problem = study["settings"], study["stats"], study["problem"]
        ref = s["reference"]
        extra = "".join(f", {k} = {v}" for k, v in s["problem_kw"].items())
        lines += [
            f"## Scenario `{s['scenario']}` (`{problem.name}`, D = {problem.dim})", "",
            f"{s['runs']} runs per algorithm, N = {s['pop_size']}, T = {s['max_iters']} "
            f"iterations, seed {s['seed']} (runs paired across algorithms: "
            f"`sweep.run_keys`), encoding `{s['encoding']}`, {s['n_waypoints']} waypoints"
            f"{extra}, float64 = {s['x64']}, JAX {s['jax']} on `{s['device']}`, code at git "
            f"`{s['git']}`; results in `{s['results']}`. "
            f"Penalty base (every infeasible path costs more): "
            f"{float(problem.params['penalty_base']):.6g}.", "",
            "Table 12 analogue: final cost over the runs. Initial best = best cost of the "
            "initial population (mean over runs). Wilcoxon: signed-rank test on the paired "
            f"runs (`edmo_jax.experiments.stats.compare`) against {ref}, alpha = "
            f"{stats.ALPHA}: (+) {ref} significantly better, (-) worse, (=) no significant "
            "difference.", "",
            "| Algorithm | Best | Worst | Mean | Std | Initial best | Feasible | Mean length | "
            "Wilcoxon | p | Evals/run |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            p = "" if r["p_value"] is None else f"{r['p_value']:.2E}"
            lines.append(
                f"| {r['algorithm']} | {_g(r['best'])} | {_g(r['worst'])} | {_g(r['mean'])} | "
                f"{_g(r['std'])} | {_g(r['initial_best'])} | {r['feasible']}/{r['runs']} | "
                f"{r['mean_length']:.2f} | ({r['wilcoxon']}) | {p} | {r['mean_evals']:.0f} |")
        lines += [
            "", f"Table 13 analogue: time of the {s['runs']} runs, one compiled call per "
            "algorithm (compile = lowering + XLA compilation, or a load from the persistent "
            "cache, 0 when this process had compiled it already; the per-run time is the "
            "call's time divided by the runs).", "",
            "| Algorithm | Compile (s) | All runs (s) | Per run (s) |", "|---|---|---|---|",
        ]
        for r in rows:
            lines.append(f"| {r['algorithm']} | {r['compile_s']:.1f} | {r['run_s']:.2f} | "
                         f"{r['per_run_s']:.3f} |")
        lines.append("")
        bad = [r["algorithm"] for r in study["results"] if r["fitness_mismatch"] > 1e-9]
        if bad:
            lines += [f"Warning: reported best fitness differs from the re-evaluated one for {bad}.", ""]
        # Cost terms of the best path of each algorithm.
        tkeys = [k for k in study["results"][0]["terms"]
                 if k not in ("cost", "soft", "feasible", "violation")]
        lines += ["Cost terms of each algorithm's best path:", "",
                  "| Algorithm | cost | " + " | ".join(tkeys) + " |",
                  "|---|---|" + "---|" * len(tkeys)]
        for r in study["results"]:
            i = int(np.argmin(r["cost"]))
            lines.append(f"| {r['algorithm']} | {_g(float(r['cost'][i]))} | "
                         + " | ".join(_g(float(r["terms"][k][i])) for k in tkeys) + " |")
        lines.append("")
        for f in (figures_by_scenario or {}).get(s["scenario"], []):
            lines += [f"![{os.path.basename(f)}]({os.path.basename(f)})", ""]
    return "\n".join(lines)


def to_json(study: dict) -> dict:
    return dict(settings=study["settings"], stats=study["stats"],
                final_cost={r["algorithm"]: r["cost"].tolist() for r in study["results"]},
                best_position={r["algorithm"]: r["positions"][int(np.argmin(r["cost"]))].tolist()
                               for r in study["results"]},
                mean_curve={r["algorithm"]: r["curve_mean"].tolist() for r in study["results"]})


# -- CLI ----------------------------------------------------------------------------
# `edmo uav`: the flags every subcommand shares (--pop, --iters | --evals |
# --evals-per-dim, --runs, --algorithms, --seed, --out, --float32, ...) are added by
# `edmo_jax.cli`; the study's own are here.


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("--scenario", default="paper", choices=_uav.SCENARIOS + ("both",))
    parser.add_argument("--encoding", default="cartesian", choices=_uav.ENCODINGS)
    parser.add_argument("--n-waypoints", type=int, default=10,
                        help="waypoints per path (D = 3 n; default 10)")
    return parser


def _scenarios(args) -> tuple:
    return _uav.SCENARIOS if args.scenario == "both" else (args.scenario,)


def sweep_from_args(args) -> ex.Sweep:
    """The Sweep of `edmo uav` arguments (defaults: this module's)."""
    return sweep(_scenarios(args), algorithms=args.algorithms,
                 runs=RUNS if args.runs is None else args.runs,
                 budget=BUDGET.override(args.pop, args.iters, args.evals, args.evals_per_dim),
                 seed=0 if args.seed is None else args.seed, encoding=args.encoding,
                 n_waypoints=args.n_waypoints)


def command_line(args) -> str:
    """The `edmo uav` command that reproduces `args`' results."""
    s = sweep_from_args(args)
    b = s.budget
    parts = ["edmo uav", f"--scenario {args.scenario}", f"--runs {s.runs}", f"--pop {b.pop_size}"]
    if b.evals_per_dim is not None:
        parts.append(f"--evals-per-dim {b.evals_per_dim}")
    elif b.max_evals is not None:
        parts.append(f"--evals {b.max_evals}")
    else:
        parts.append(f"--iters {b.max_iters}")
    parts.append(f"--seed {s.seed}")
    if args.encoding != "cartesian":
        parts.append(f"--encoding {args.encoding}")
    if args.n_waypoints != 10:
        parts.append(f"--n-waypoints {args.n_waypoints}")
    if args.algorithms:
        parts.append("--algorithms " + " ".join(f'"{a}"' if "[" in a else a
                                                for a in args.algorithms))
    if args.float32:
        parts.append("--float32")
    parts.append(f"--out {args.out}")
    return " ".join(parts)


def write_report(arc: archive.Archive, out: str, plots: bool = True) -> List[str]:
    """uav.md and uav_<scenario>.json of every scenario of the sweep in `out`, from
    `arc` kept as `out`/archive.npz and read back (`archive.keep`): the files a
    rebuild from that archive alone writes, byte for byte (the command line, and
    whether the report shows figures, are its `extra`). The figures are drawn
    unless `plots` is false (uav.md names them either way)."""
    arc = archive.keep(arc, out)
    all_studies, figs, paths = [], {}, []
    for f in arc.functions:
        sc = _uav.SCENARIOS[f - 1]
        data = study(arc, sc)
        all_studies.append(data)
        if arc.extra.get("plots", False):
            figs[sc] = (figures(data, out) if plots else
                        [f"uav_{sc}_{name}.png" for name in FIGURES])
        paths.append(files.write(os.path.join(out, f"uav_{sc}.json"),
                                 json.dumps(to_json(data), indent=1, default=float), out))
    paths.insert(0, files.write(os.path.join(out, "uav.md"), markdown(
        all_studies, command=arc.extra.get("command"), figures_by_scenario=figs) + "\n", out))
    return paths


def run_from_args(args) -> int:
    """`edmo uav`: run (or resume) into `--out`, then write archive.npz, uav.md,
    uav_<scenario>.json and the figures there."""
    results = run(sweep_from_args(args), args.out, progress=not args.quiet,
                  n_devices=args.devices)
    if args.no_report:
        return 0
    arc = archive.pack(results, positions=True,
                       extra=dict(kind=SUITE, command=command_line(args), results=args.out,
                                  plots=not args.no_plots))
    print(f"report: {write_report(arc, args.out)[0]}", file=sys.stderr)
    return 0


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Wire `edmo uav` into the `edmo` CLI (`edmo_jax.cli` adds the shared flags);
    the parser's `func` default runs it (`args.func(args)`)."""
    p = subparsers.add_parser("uav", help="UAV 3-D path planning study (Tables 12-13)",
                              description=__doc__.split("\n\n")[0])
    add_arguments(p)
    p.set_defaults(func=run_from_args, make_sweep=sweep_from_args)
    return p

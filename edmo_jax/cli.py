"""The `edmo` command line.

    edmo run                          # the default study: CEC2020 D=10, report in ./edmo-report
    edmo bench --preset paper-cec2020-d10 --out results/cec2020
    edmo bench --suite cec2017 --dims 10 30 --algorithms EDMO DMO "EDMO[peep=3]" \\
               --runs 10 --evals-per-dim 10000 --out results/mine
    edmo bench --suite bbob --dims 2 3 5 10 20 --instances 1-15 --evals-per-dim 1000 \\
               --algorithms EDMO CMA-ES --out results/bbob --coco exdata   # COCO's data
    edmo ablation --out results/ablation
    edmo engineering --problems 1 2 3 --runs 30 --out results/engineering
    edmo uav --scenario both --algorithms EDMO DMO PSO --out results/uav
    edmo report results/cec2020       # rebuild tables and plots from saved results
    edmo report docs/results/cec2017_d30/archive.npz --out /tmp/r   # from the archive alone
    edmo report results/part --partial   # an unfinished sweep: what is missing, and
                                         # the ranks of the complete functions only
    edmo report docs/results/engineering # a study's archive: its own report, rebuilt
    edmo report docs/results/bbob        # a bbob page: its tables from runtimes.npz
    edmo merge results/part1 results/part2 --out results/all   # parts of one sweep
    edmo --version

Bad input or a bad path is one `edmo: error: ...` line naming the fix, exit code 2.

One vocabulary: every sweep subcommand (run, bench, ablation, engineering, uav)
takes the same flags for the budget (--pop, and --iters | --evals |
--evals-per-dim), the runs (--runs), the algorithms (--algorithms A B ..., space
separated, NAME or "NAME[key=value,...]"), the seed (--seed), the output directory
(--out) and the precision (--float32); each subcommand's defaults are its own.
x64 is on unless --float32 (set here, not in the library). JAX's persistent
compilation cache is on, in ~/.cache/edmo-jax (--cache-dir, --no-compile-cache).
A sweep pointed at a directory holding part of the same sweep resumes it.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from typing import Optional, Sequence

DEFAULT_OUT = "edmo-report"

def _common(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("JAX")
    g.add_argument("--float32", action="store_true",
                   help="compute in float32 (default: float64, jax_enable_x64)")
    g.add_argument("--cache-dir", default=None,
                   help="persistent compilation cache directory (default "
                        "$EDMO_COMPILE_CACHE, else ~/.cache/edmo-jax; 'off' for none)")
    g.add_argument("--no-compile-cache", action="store_true",
                   help="do not use JAX's persistent compilation cache")


def _sweep_options(p: argparse.ArgumentParser, out_default: Optional[str]) -> None:
    """The flags every sweep subcommand shares (defaults None: the subcommand's own)."""
    g = p.add_argument_group("sweep (shared by run, bench, ablation, engineering, uav)")
    g.add_argument("--out", "-o", default=out_default,
                   help="results and report directory" +
                        (f" (default ./{out_default})" if out_default else ""))
    g.add_argument("--algorithms", nargs="+", default=None,
                   help='algorithms: NAME or "NAME[key=value,...]" (e.g. "EDMO[peep=3]")')
    g.add_argument("--runs", type=int, default=None, help="independent runs per cell")
    g.add_argument("--pop", type=int, default=None, help="population size N")
    b = g.add_mutually_exclusive_group()
    b.add_argument("--iters", type=int, default=None, help="iterations T (the paper's budget)")
    b.add_argument("--evals", type=int, default=None, help="evaluations per run")
    b.add_argument("--evals-per-dim", type=int, default=None,
                   help="evaluations per run per dimension (CEC protocol: 10000)")
    g.add_argument("--seed", type=int, default=None, help="master seed")
    g.add_argument("--devices", type=int, default=None,
                   help="local devices for the runs axis (default: all)")
    g.add_argument("--no-share", action="store_true",
                   help="compile every problem apart (default: one program per algorithm "
                        "and dimension, see edmo_jax.experiments.sweep; the studies always "
                        "compile every problem apart)")
    g.add_argument("--no-report", action="store_true", help="run only, write no report")
    g.add_argument("--no-plots", action="store_true", help="report tables only")
    g.add_argument("--quiet", "-q", action="store_true", help="no progress bar")


def _distributed_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("several hosts (jax.distributed)")
    g.add_argument("--coordinator", default=None, help="coordinator address host:port")
    g.add_argument("--num-processes", type=int, default=None)
    g.add_argument("--process-id", type=int, default=None)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="edmo", description="Batched metaheuristic optimisation in JAX: EDMO, its "
        "baselines and CEC benchmarks.", formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Run `edmo COMMAND --help` for the options of a command.")
    from edmo_jax import __version__
    parser.add_argument("--version", action="version", version=f"edmo {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("run", help="the default study (CEC2020 D=10, report folder)",
                       description="EDMO, DMO and the baselines that exist on CEC2020 at "
                       "D = 10, 30 runs, N = 30, T = 200; tables and plots in ./edmo-report. "
                       "Needs no arguments.")
    _sweep_options(p, DEFAULT_OUT)
    _common(p)
    p.set_defaults(func=cmd_run, make_sweep=run_sweep)

    from edmo_jax.experiments import protocols
    p = sub.add_parser("bench", help="a sweep: suite x dims x algorithms x runs",
                       description="Run a sweep (or a --preset) and write its report.",
                       epilog="presets:\n" + protocols.describe(),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", default=None, help=f"one of {list(protocols.names())}")
    p.add_argument("--list-presets", action="store_true", help="list the presets and exit")
    p.add_argument("--suite", default=None, help="problem suite (e.g. cec2017, cec2020)")
    p.add_argument("--dims", type=int, nargs="+", default=None, help="dimensions")
    p.add_argument("--functions", type=int, nargs="+", default=None,
                   help="function numbers (default: the suite's list)")
    p.add_argument("--reference", default=None, help="reference algorithm of the tests")
    p.add_argument("--instances", default=None,
                   help="bbob: COCO's instances, e.g. 1-15 or 1-5,101-110, one run each "
                        "(with --coco and --evals-per-dim)")
    p.add_argument("--coco", default=None, metavar="DIR",
                   help="bbob: write COCO's data format, a folder per algorithm in DIR, for "
                        "`python -m cocopp DIR/*` (see edmo_jax.experiments.coco)")
    _sweep_options(p, None)
    p.add_argument("--shared-dir", action="store_true",
                   help="this process is one of several independent workers (SLURM array "
                        "tasks, shells) on --out: each claims a cell before computing it, "
                        "none is computed twice, an abandoned claim expires after 5 min; "
                        "the worker that completes the sweep writes the report; one worker "
                        "per machine (several on one machine's cores are slower than one; "
                        "see edmo_jax.experiments.claims)")
    _distributed_options(p)
    _common(p)
    p.set_defaults(func=cmd_bench, make_sweep=bench_sweep)

    p = sub.add_parser("ablation", help="EDMO against its single-strategy variants",
                       description="The paper's ablation (Table 4): EDMO, DMO, LDMO, DDMO, "
                       "BDMO and the pairs LDDMO, LBDMO, DBDMO on CEC2017 D = 30 (preset paper-ablation), with the ablation "
                       "factor gamma of Eq. 21. --algorithms replaces the variants; EDMO, "
                       "the reference, is added first when missing.")
    p.add_argument("--suite", default=None)
    p.add_argument("--dims", type=int, nargs="+", default=None)
    p.add_argument("--functions", type=int, nargs="+", default=None)
    _sweep_options(p, "edmo-ablation")
    _common(p)
    p.set_defaults(func=cmd_ablation, make_sweep=ablation_sweep)

    p = sub.add_parser("report", help="rebuild tables and plots from saved results",
                       description="Rebuild archive.npz, report.md, tables/ and plots/ of a "
                       "results directory, or rebuild report.md, tables/ and plots/ from an "
                       "archive alone (the compact file a report writes, small enough to "
                       "commit). Every table and plot is made from the archive. A study's "
                       "archive (written by `edmo engineering` / `edmo uav`) rebuilds that "
                       "study's report (engineering.md and .json; uav.md, .json, figures).")
    p.add_argument("dir", help="results directory (with manifest.json and cells/), or an "
                               "archive.npz, or a folder holding one and no cells")
    p.add_argument("--out", default=None,
                   help="write the report here (default: DIR, or the archive's folder)")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--formats", nargs="+", default=["png", "pdf"])
    p.add_argument("--dpi", type=int, default=110, help="resolution of the PNGs")
    p.add_argument("--note", default=None,
                   help="a Markdown file whose text goes at the top of report.md")
    p.add_argument("--per-function", action="store_true",
                   help="also one convergence plot per function")
    p.add_argument("--partial", action="store_true",
                   help="report an incomplete sweep: list the missing cells and rank only "
                        "the functions every algorithm finished (default: refuse)")
    p.add_argument("--reference", default=None,
                   help="reference algorithm of the tests (default: the sweep's)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the archive and report of another sweep in --out "
                        "(default: refuse)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("merge", help="join parts of one sweep into one archive",
                       description="Write OUT/archive.npz holding the cells of several parts "
                       "of the same sweep (results directories or archives: the tasks of a "
                       "job array, a partial report's archive and the rest computed later), "
                       "the archive one directory holding all of them would give; then "
                       "`edmo report OUT` writes its report.")
    p.add_argument("parts", nargs="+", help="results directories or archives of one sweep")
    p.add_argument("--out", required=True, help="folder for the merged archive.npz")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the archive (and report) of another sweep in --out "
                        "(default: refuse)")
    p.set_defaults(func=cmd_merge)

    # The studies' subcommands: `edmo engineering` and `edmo uav`. Each study module
    # adds its parser with its own flags (add_subparser) and these shared ones; a
    # module that fails to import fails here, loudly, instead of vanishing from
    # `edmo --help`.
    from edmo_jax.studies import engineering, uav
    for mod in (engineering, uav):
        sp = mod.add_subparser(sub)
        _sweep_options(sp, mod.DEFAULT_OUT)
        _common(sp)
        sp.set_defaults(func=_after_setup(sp.get_default("func")))
    return parser


def _after_setup(func):
    @functools.wraps(func)
    def run(args):
        _check_counts(args)
        setup_jax(args)
        return func(args)
    return run


def _check_counts(args) -> None:
    """The count options are positive (refused here, before any work)."""
    for name in ("runs", "pop", "iters", "evals", "evals_per_dim"):
        v = getattr(args, name, None)
        if v is not None and v < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {v}")


# ------------------------------------------------------------------------ commands
def setup_jax(args) -> None:
    """x64 and the persistent compilation cache (the CLI's choices, not the library's)."""
    import jax
    jax.config.update("jax_enable_x64", not getattr(args, "float32", False))
    from edmo_jax.experiments.programs import compile_cache_dir
    cache = None if getattr(args, "no_compile_cache", False) else \
        compile_cache_dir(getattr(args, "cache_dir", None))
    if cache is not None:
        os.makedirs(cache, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def _overrides(args) -> dict:
    out = {}
    if args.runs is not None:
        out["runs"] = args.runs
    if args.seed is not None:
        out["seed"] = args.seed
    if args.no_share:
        out["share_compiled"] = False
    return out


def _replace(base, args, names=()):
    """`base` with the fields `names` given on the command line, and the shared flags."""
    import dataclasses
    from edmo_jax.experiments.sweep import algorithms_from
    fields = {}
    for name in names:
        v = getattr(args, name)
        if v is not None:
            fields[name] = tuple(v) if isinstance(v, list) else v
    if args.algorithms is not None and "algorithms" not in fields:
        fields["algorithms"] = tuple(args.algorithms)
        labels = [a.label for a in algorithms_from(args.algorithms)]
        if "reference" not in fields and base.reference not in labels + [None]:
            fields["reference"] = None  # the base's reference is not among them
        # a --reference given that is not among them: refused by Sweep, before any work
    fields.update(_overrides(args))
    fields["budget"] = base.budget.override(args.pop, args.iters, args.evals, args.evals_per_dim)
    return dataclasses.replace(base, **fields)


def run_sweep(args):
    """The Sweep of `edmo run` arguments: the embedded default with the overrides."""
    from edmo_jax.experiments import protocols
    return _replace(protocols.get("run"), args)


def bench_sweep(args):
    """The Sweep of `edmo bench` arguments: a --preset, or --suite, --dims, --algorithms."""
    from edmo_jax.experiments import protocols
    from edmo_jax.experiments.sweep import Budget, Sweep
    if args.preset:
        base = protocols.get(args.preset)
    else:
        if not args.suite or not args.dims or not args.algorithms:
            raise ValueError("give --preset, or --suite, --dims and --algorithms "
                             f"(presets: {list(protocols.names())})")
        base = Sweep(suite=args.suite, dims=tuple(args.dims), algorithms=tuple(args.algorithms),
                     runs=30, budget=Budget(), seed=0)
    return _replace(base, args, ("suite", "dims", "functions", "reference"))


def ablation_sweep(args):
    """The Sweep of `edmo ablation` arguments: the paper-ablation preset, overridden;
    EDMO (the reference) first."""
    import dataclasses
    from edmo_jax.experiments import protocols
    sweep = _replace(protocols.get("paper-ablation"), args, ("suite", "dims", "functions"))
    if "EDMO" not in [a.label for a in sweep.algorithms]:
        sweep = dataclasses.replace(sweep, algorithms=("EDMO",) + sweep.algorithms)
    return sweep


def _execute(sweep, args) -> int:
    from edmo_jax.experiments import distributed, files, report, sweep as experiment
    if not args.no_report:  # what the report would refuse, refused before any cell
        if not getattr(args, "shared_dir", False):  # (workers create it together)
            experiment.Store.open(args.out, sweep, write=False)  # another sweep's directory
        files.refuse_links(args.out, ("report.md", "archive.npz", "tables", "plots"))
        report.check_target(args.out, sweep.spec(), [c.id for c in sweep.cells()],
                            results=False)
    t0 = time.perf_counter()
    shared = getattr(args, "shared_dir", False)
    store = experiment.run(sweep, args.out, n_devices=args.devices, progress=not args.quiet,
                           shared=shared, cache=False if args.no_compile_cache else None)
    wall = time.perf_counter() - t0
    if not distributed.is_main():
        return 0
    if shared and not store.completed_here:  # another worker completed it and reports
        print(f"sweep complete in {args.out}; the worker that completed it writes the "
              f"report (or: edmo report {args.out})", file=sys.stderr)
    elif not args.no_report:
        reference = getattr(args, "reference", None)  # --reference applies to the report
        report.build(args.out, plots=not args.no_plots, reference=reference)
        print(f"report: {os.path.join(args.out, 'report.md')}"
              + (f" (reference {reference})" if reference else ""))
    print(f"sweep wall time {wall:.1f} s ({len(sweep.cells())} cells)", file=sys.stderr)
    return 0


def cmd_run(args) -> int:
    setup_jax(args)
    return _execute(run_sweep(args), args)


def cmd_bench(args) -> int:
    from edmo_jax.experiments import protocols
    if args.list_presets:
        print(protocols.describe())
        return 0
    instances = None
    if args.instances or args.coco:  # COCO's experiment, checked before any work
        from edmo_jax.experiments import coco
        if args.shared_dir:
            raise ValueError("--shared-dir is not supported with --coco")
        instances = coco.check_bench(args.suite, args.instances, args.coco, args.evals_per_dim,
                                     args.iters is not None or args.evals is not None,
                                     args.runs, args.preset)
    if args.coordinator:
        from edmo_jax.experiments import distributed
        if args.num_processes is None or args.process_id is None:
            raise ValueError("--coordinator needs --num-processes and --process-id")
        distributed.initialize(args.coordinator, args.num_processes, args.process_id)
    setup_jax(args)
    sweep = bench_sweep(args)
    if args.out is None:
        args.out = f"edmo-{args.preset or 'bench'}"
    if instances is not None:
        return _execute_coco(sweep, instances, args)
    return _execute(sweep, args)


def _execute_coco(sweep, instances, args) -> int:
    """COCO's experiment: one sweep per instance in --out, COCO's data in --coco."""
    from edmo_jax.experiments import coco
    folders = coco.bench(sweep, instances, args.out, args.coco, n_devices=args.devices,
                         progress=not args.quiet,
                         cache=False if args.no_compile_cache else None)
    if folders:
        print(f"COCO data: {', '.join(folders)}; figures: python -m cocopp "
              f"{' '.join(folders)}")
    return 0


def cmd_ablation(args) -> int:
    setup_jax(args)
    return _execute(ablation_sweep(args), args)


def _study_archive(path: str):
    """The archive `path` names (the file, or a folder's archive.npz) when a study
    wrote it, else None (a sweep's, or none; a damaged one beside cells is
    rewritten from them by `report.build`)."""
    from edmo_jax.experiments import archive
    candidate = path if os.path.isfile(path) else os.path.join(path, archive.FILE)
    if not os.path.isfile(candidate):
        return None
    try:
        arc = archive.load(candidate)
    except ValueError:
        if archive.locate(path) is None:  # a results directory: report.build repacks it
            return None
        raise
    return None if arc.kind == "sweep" else arc


def _study_report(arc, args) -> int:
    """`edmo report` of a study's archive: the study's own report, from it alone."""
    from edmo_jax.studies import engineering, uav
    if arc.kind not in ("engineering", "uav"):
        raise ValueError(f"{arc.root} is the archive of the {arc.kind!r} study; rebuild its "
                         "report with the study's own command (for the readings study: "
                         "python scripts/results/readings_study.py --from-archive "
                         f"{os.path.dirname(arc.root) or '.'})")
    given = _sweep_report_options(args)
    if given:
        raise ValueError(f"{' '.join(given)}: options of a sweep's report; {arc.root} is the "
                         f"{arc.kind} study's archive (edmo report {arc.root} rebuilds it)")
    import jax
    from edmo_jax.experiments import report
    jax.config.update("jax_enable_x64", bool(arc.spec["x64"]))  # re-evaluated as it ran
    out = args.out or os.path.dirname(arc.root) or "."
    report.check_target(out, arc.spec, arc.meta["cells"], args.overwrite, kind=arc.kind)
    if arc.kind == "uav":
        written = uav.write_report(arc, out, plots=not args.no_plots)
    else:
        written = engineering.write_report(arc, out)
    print(f"report: {written[0]} (the {arc.kind} study, from {arc.root})")
    return 0


def _sweep_report_options(args) -> list:
    """The options given that only a sweep's report reads."""
    return [f for f, v in (("--reference", args.reference), ("--note", args.note),
                           ("--partial", args.partial), ("--per-function",
                                                         args.per_function)) if v]


def cmd_report(args) -> int:
    from edmo_jax.experiments import coco_results, report
    page = coco_results.locate(args.dir)
    if page is not None:  # a bbob page's archive: its tables, rebuilt from it alone
        given = _sweep_report_options(args)
        if given:
            raise ValueError(f"{' '.join(given)}: options of a sweep's report; {page} is a "
                             "bbob page's archive, whose report takes DIR and --out only")
        out = args.out or os.path.dirname(os.path.abspath(page))
        written = coco_results.write_report(coco_results.load(page), out)
        print(f"report: {written[0]} (bbob tables from {page})")
        return 0
    study = _study_archive(args.dir)
    if study is not None:
        return _study_report(study, args)
    if args.note and not os.path.isfile(args.note):
        raise ValueError(f"--note {args.note}: no such file; give a Markdown file to put "
                         "at the top of report.md")
    written = report.build(args.dir, out=args.out, plots=not args.no_plots,
                           formats=tuple(args.formats), per_function_plots=args.per_function,
                           dpi=args.dpi,
                           extra_text=open(args.note).read() if args.note else "",
                           partial=args.partial, reference=args.reference,
                           overwrite=args.overwrite)
    print(f"report: {written['report'][0]} ({len(written['tables'])} tables, "
          f"{len(written['plots'])} plots)")
    return 0


def cmd_merge(args) -> int:
    from edmo_jax.experiments import archive, files, report
    parts = []
    for path in args.parts:
        arc, cells = report.source(path)
        parts.append(arc if arc is not None else archive.part(cells))
    merged = archive.merge(parts)
    files.refuse_links(args.out, (archive.FILE,))
    if report.check_target(args.out, merged.spec, merged.meta["cells"], args.overwrite):
        report.remove_report(args.out)  # the replaced sweep's report: no longer its archive's
    path = archive.save(merged, os.path.join(args.out, archive.FILE), root=args.out)
    missing = len(merged.missing())
    print(f"archive: {path} ({len(merged.meta['cells'])} cells from {len(parts)} parts"
          + (f"; {missing} still missing: `edmo report {args.out} --partial`)" if missing
             else f"); `edmo report {args.out}` writes its report"))
    return 0


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _os_error(e: OSError) -> str:
    """`path: reason` of a filesystem error, and what to check."""
    path = e.filename if e.filename is not None else ""
    if e.filename2 is not None:
        path = f"{path} -> {e.filename2}"
    what = e.strerror or type(e).__name__
    return (f"{path}: {what}" if path else f"{what}: {e}") + \
        "; check the path and its permissions (--out, --note, the results directory)"


def main(argv: Optional[Sequence[str]] = None) -> int:
    """`edmo ...`: 0 on success; 2 with one `edmo: error: ...` line on bad input or
    a bad path (no traceback); bare `edmo` prints the help and returns 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    empty = [f"--{k.replace('_', '-')}" if k != "dir" else k.upper()
             for k in ("out", "dir", "note", "cache_dir") if getattr(args, k, None) == ""]
    empty += ["PARTS"] if "" in (getattr(args, "parts", None) or ()) else []
    if empty:  # "" is no path: never the current directory or a default
        print(f"edmo: error: {', '.join(empty)}: an empty path; give a directory or file",
              file=sys.stderr)
        return 2
    import matplotlib
    matplotlib.use("Agg")  # the CLI only saves figures; a program may set its backend
    try:
        return int(args.func(args) or 0)
    except ValueError as e:  # bad input (json errors included): the message names the fix
        print(f"edmo: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except OSError as e:  # a file that cannot be read or written
        print(f"edmo: error: {_one_line(_os_error(e))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\nedmo: interrupted; run the same command again to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

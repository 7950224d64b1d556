"""Where compilation goes: the sweep engine's cell program at D = 30.

For each algorithm, the program a sweep cell compiles (`jax.jit(jax.vmap(run))`
over 30 runs, `edmo_jax.experiments.programs.cell_program`) on CEC2017 F5 alone, and
for EDMO and DMO also on the bundle of the 29 CEC2017 functions (what a sweep with
`share_compiled=True` compiles: the objective is a `lax.switch` of 29 branches at
every evaluation site). Reported per program: lowering time
(`jax.jit(f).lower(...)`), HLO size (lines and ops of `lowered.as_text()`),
compile time (`lowered.compile()`), with XLA's defaults and with the
per-compilation options of `edmo_jax.experiments.distributed` (the ones every
sweep cell is compiled with on CPU), and the run time of 30 runs under each
(median of alternating calls). The persistent compilation cache is off here.

    python benchmarks/compile_time.py --iters 100          # writes its section of docs/benchmarks.md
    python benchmarks/compile_time.py --algorithms EDMO --no-write
    python benchmarks/compile_time.py --option-study --iters 50   # docs/not-adopted.md's section
    python benchmarks/compile_time.py --objective-share           # its own section

`--option-study` compiles the F5 cell program of each algorithm (and, for those of
`--run-bundle`, `edmo run`'s 10-function cell program) with the sweep options and
with each candidate of `OPTION_CANDIDATES` added, in turn, with JAX's
in-memory caches cleared before each compilation (lowering not timed); reports the
median compile time, the run time (alternating calls) and whether the outputs are
bit for bit those of the sweep options, and, for each candidate, whether the small
programs of `SMALL_CHECK` (the DMO family and PSO at D = 10) are bit for bit too.

`--objective-share` bounds what fewer objective call sites could save: the F5 cell
program of each algorithm compiled as it is, with the objective made almost free
(`sum(x)`, and the sphere `sum(x^2)`, over the same box), and on the 29-function
bundle (sweep options, caches cleared before each, median of --compile-repeats).
A program that compiles as long on `sum(x)` as on F5 spends its compile time on the
algorithm, which no arrangement of the call sites shortens; the bundle's excess over
F5 is the objective bodies inlined at every site.

`--kernels` counts where the compiled F5 program's kernels come from: XLA:CPU
compiles each kernel (a fusion, a sort, a copy) as its own LLVM module, so compile
time grows with their number. Each kernel of the optimized HLO is credited to the
innermost library function in its stack frame (`compiled.as_text()` records it),
and the table gives the largest groups and the compile time per kernel.

Timings on a loaded machine are noisy; compare rows of one run of the script.
"""

from __future__ import annotations

import argparse
import collections
import re
import statistics
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import problems  # noqa: E402
from edmo_jax import algorithms  # noqa: E402
from edmo_jax.experiments import distributed, programs, sweep  # noqa: E402
from doc_sections import BENCHMARKS_MD, write_section  # noqa: E402  (benchmarks/)
from timing import alternating  # noqa: E402

D, RUNS, POP = 30, 30, 50
NOT_ADOPTED_MD = BENCHMARKS_MD.with_name("not-adopted.md")  # the option study's page


def hlo_size(text: str) -> tuple:
    """Lines of the StableHLO text and its operations (`= op` and bare op lines)."""
    lines = text.splitlines()
    ops = sum(1 for line in lines if re.search(r"\b(stablehlo|mhlo|func|chlo)\.\w+", line))
    return len(lines), ops


def measure(label: str, problem, iters: int, repeats: int) -> list:
    algo = algorithms.get(label)
    cfg = algo.config(pop_size=POP, max_iters=iters)
    program = programs.cell_program(algo, cfg)
    kd = sweep.run_keys(0, "cec2017", 5, D, RUNS)
    t0 = time.perf_counter()
    lowered = jax.jit(program).lower(kd, problem)
    lower_s = time.perf_counter() - t0
    lines, ops = hlo_size(lowered.as_text())
    options = distributed.CPU_COMPILER_OPTIONS
    rows, exes = [], []
    for name, opts in (("defaults", {}), ("sweep options", options)):
        t0 = time.perf_counter()
        exe = lowered.compile(compiler_options=opts) if opts else lowered.compile()
        rows.append([name, time.perf_counter() - t0])
        exes.append(exe)
    runs = alternating([lambda e=e: e(kd, problem) for e in exes], repeats)
    return [[label, lower_s, lines, ops, name, c, r] for (name, c), r in zip(rows, runs)]


OPTION_CANDIDATES = {
    "sweep options": {},
    "+ xla_llvm_disable_expensive_passes": {"xla_llvm_disable_expensive_passes": True},
    "+ xla_cpu_use_fusion_emitters=False": {"xla_cpu_use_fusion_emitters": False},
    "+ xla_backend_optimization_level=1": {"xla_backend_optimization_level": 1},
    "+ xla_cpu_opt_preset=FAST_COMPILE": {"xla_cpu_opt_preset": "CPU_OPT_PRESET_FAST_COMPILE"},
    "+ xla_cpu_parallel_codegen_split_count=2": {"xla_cpu_parallel_codegen_split_count": 2},
    "+ xla_cpu_parallel_codegen_split_count=8": {"xla_cpu_parallel_codegen_split_count": 8},
    "+ xla_cpu_enable_concurrency_optimized_scheduler=False": {
        "xla_cpu_enable_concurrency_optimized_scheduler": False},
    "+ xla_backend_optimization_level=1, xla_cpu_use_fusion_emitters=False": {
        "xla_backend_optimization_level": 1, "xla_cpu_use_fusion_emitters": False},
    "+ xla_backend_optimization_level=0, xla_cpu_use_fusion_emitters=False (the tests')": {
        "xla_backend_optimization_level": 0, "xla_cpu_use_fusion_emitters": False},
}

# `edmo run`'s cell program for --run-bundle: CEC2020 at D = 10, its 10 functions
# bundled (at F1), N = 30, T = 200, 30 runs.
RUN_BUNDLE = dict(suite="cec2020", functions=range(1, 11), dim=10, pop=30, iters=200)

# The small programs on which a candidate's results must also be bit for bit those of
# the sweep options (D = 10, 4 runs, N = 20, T = 30): XLA's older emitters agreed on the
# D = 30 runs above and not on these.
SMALL_CHECK = (("EDMO", 5), ("EDMO-v0.1", 5), ("DMO", 5), ("DMO-MATLAB", 5), ("LDMO", 5),
               ("DDMO", 5), ("DMO", 1), ("PSO", 1), ("PSO", 5))


def small_check(extra: dict) -> bool:
    """Whether every program of SMALL_CHECK gives bit for bit the same outputs with
    the sweep options and with `extra` added."""
    base = distributed.CPU_COMPILER_OPTIONS
    for label, function in SMALL_CHECK:
        algo = algorithms.get(label)
        program = jax.jit(programs.cell_program(algo, algo.config(pop_size=20, max_iters=30)))
        problem = problems.make("cec2017", function, 10)
        kd = sweep.run_keys(0, "cec2017", function, 10, 4)
        lowered = program.lower(kd, problem)
        a, b = (jax.tree.map(np.asarray, lowered.compile(compiler_options=o)(kd, problem))
                for o in (base, {**base, **extra}))
        if not jax.tree.all(jax.tree.map(lambda x, y: np.array_equal(x, y, equal_nan=True),
                                         a, b)):
            return False
    return True


def option_study(label: str, problem, iters: int, repeats: int, compile_repeats: int,
                 kd=None, pop: int = POP) -> list:
    algo = algorithms.get(label)
    cfg = algo.config(pop_size=pop, max_iters=iters)
    program = programs.cell_program(algo, cfg)
    kd = sweep.run_keys(0, "cec2017", 5, D, RUNS) if kd is None else kd
    base = distributed.CPU_COMPILER_OPTIONS
    compiles = {name: [] for name in OPTION_CANDIDATES}
    exes = {}
    for _ in range(compile_repeats):
        for name, extra in OPTION_CANDIDATES.items():
            jax.clear_caches()  # else the second compilation of a program is a cache hit
            lowered = jax.jit(program).lower(kd, problem)
            t0 = time.perf_counter()
            exes[name] = lowered.compile(compiler_options={**base, **extra})
            compiles[name].append(time.perf_counter() - t0)
    outs = {name: jax.tree.map(np.asarray, exe(kd, problem)) for name, exe in exes.items()}
    ref = outs["sweep options"]
    runs = alternating([lambda e=e: e(kd, problem) for e in exes.values()], repeats)
    rows = []
    for name, run in zip(exes, runs):
        same = jax.tree.all(jax.tree.map(lambda a, b: np.array_equal(a, b, equal_nan=True),
                                         ref, outs[name]))
        rows.append([label, name, statistics.median(compiles[name]), run, same])
    return rows


def small_checks() -> dict:
    """name -> whether the candidate is bit for bit on SMALL_CHECK too."""
    return {name: small_check(extra) for name, extra in OPTION_CANDIDATES.items() if extra}


def main_option_study(args) -> None:
    f5 = problems.make("cec2017", 5, D)
    rb = RUN_BUNDLE
    bundled = sweep.bundle([problems.make(rb["suite"], f, rb["dim"]) for f in rb["functions"]])
    studies = [(label, "F5", dict(problem=f5, iters=args.iters)) for label in args.algorithms]
    studies += [(label, "`edmo run`'s bundle", dict(
        problem=bundled[0], iters=rb["iters"], pop=rb["pop"],
        kd=sweep.run_keys(0, rb["suite"], 1, rb["dim"], RUNS))) for label in args.run_bundle]
    rows = []
    for label, program, spec in studies:
        spec = dict(spec)
        problem, iters = spec.pop("problem"), spec.pop("iters")
        for r in option_study(label, problem, iters, args.repeats, args.compile_repeats, **spec):
            rows.append([r[0], program] + r[1:])
            print("{:8s} {:20s} {:40s} compile {:6.2f} s  run {:6.3f} s  bit for bit {}".format(
                *rows[-1]), flush=True)
    small = small_checks()
    print(small, flush=True)
    body = ("| algorithm | program | options | compile (s) | run, 30 runs (s) | outputs bit "
            "for bit | bit for bit at D = 10 (SMALL_CHECK) |\n"
            "|---|---|---|---:|---:|---|---|\n" + "".join(
                f"| {a} | {p} | {n} | {c:.2f} | {r:.3f} | {'yes' if same else 'no'} | "
                f"{'-' if n not in small else 'yes' if small[n] else 'no'} |\n"
                for a, p, n, c, r, same in rows))
    body += (f"\nF5: CEC2017 F5, D = {D}, N = {POP}, T = {args.iters}; `edmo run`'s bundle: "
             f"{rb['suite'].upper()}'s {len(rb['functions'])} functions bundled, D = {rb['dim']}, "
             f"N = {rb['pop']}, T = {rb['iters']}; {RUNS} vmapped runs, float64, "
             f"{jax.devices()[0].device_kind}, jax {jax.__version__}; compile: median of "
             f"{args.compile_repeats}, in-memory caches cleared before each; run: median of "
             f"{args.repeats} alternating calls. `python benchmarks/compile_time.py --option-study "
             f"--algorithms {' '.join(args.algorithms)} --run-bundle {' '.join(args.run_bundle)} "
             f"--iters {args.iters} --repeats {args.repeats} --compile-repeats "
             f"{args.compile_repeats}`\n")
    if not args.no_write:
        write_section("compile-options-study", "## Per-compilation options", body,
                      path=NOT_ADOPTED_MD)
    print(body)


def objective_share(labels, iters: int, compile_repeats: int) -> str:
    f5 = problems.make("cec2017", 5, D)
    box = (np.asarray(f5.lower), np.asarray(f5.upper))
    fns = [p.function for p in problems.suite("cec2017", D)]
    variants = (("sum(x)", problems.from_function(lambda x: x.sum(), *box)),
                ("sphere", problems.from_function(lambda x: (x * x).sum(), *box)),
                ("F5", f5),
                (f"bundle of {len(fns)}, at F5",
                 sweep.bundle([problems.make("cec2017", f, D) for f in fns])[fns.index(5)]))
    lines = ["| algorithm | " + " | ".join(f"compile on {n} (s)" for n, _ in variants)
             + " | bundle / F5 |", "|---|" + "---:|" * (len(variants) + 1)]
    for label in labels:
        algo = algorithms.get(label)
        program = programs.cell_program(algo, algo.config(pop_size=POP, max_iters=iters))
        kd = sweep.run_keys(0, "cec2017", 5, D, RUNS)
        times = []
        for name, problem in variants:
            took = []
            for _ in range(compile_repeats):
                jax.clear_caches()
                lowered = jax.jit(program).lower(kd, problem)
                t0 = time.perf_counter()
                lowered.compile(compiler_options=distributed.CPU_COMPILER_OPTIONS)
                took.append(time.perf_counter() - t0)
            times.append(statistics.median(took))
            print(f"{label:8s} {name:22s} compile {times[-1]:6.2f} s", flush=True)
        lines.append(f"| {label} | " + " | ".join(f"{t:.2f}" for t in times)
                     + f" | {times[3] / times[2]:.1f}x |")
    return "\n".join(lines) + (
        f"\n\nD = {D}, N = {POP}, T = {iters}, {RUNS} vmapped runs, float64, sweep options, "
        f"{jax.devices()[0].device_kind}, jax {jax.__version__}; median of {compile_repeats} "
        f"compilations, in-memory caches cleared before each. `python benchmarks/compile_time.py "
        f"--objective-share --algorithms {' '.join(labels)} --iters {iters} --compile-repeats "
        f"{compile_repeats}`\n")


NO_FRAME = "(no frame)"  # a kernel of XLA's own (copies, rewrites)
KERNEL = re.compile(r"= \S+ (fusion|sort|copy|custom-call|dot|gather|scatter|reduce)\(")


def _frames(text: str):
    """stack frame id -> its (file, function) chain, innermost first, from the
    tables at the head of an HLO module's text."""
    tables = {"FileNames": {}, "FunctionNames": {}, "FileLocations": {}, "StackFrames": {}}
    table = None
    for line in text.splitlines():
        if line in tables:
            table = tables[line]
            continue
        if not line[:1].isdigit():  # a table's rows start with their id
            table = None
            continue
        if table is None:
            continue
        key, rest = line.split(" ", 1)
        table[int(key)] = [int(v) for v in re.findall(r"_id=(\d+)", rest)] or rest.strip('"')
    names, funcs = tables["FileNames"], tables["FunctionNames"]
    where = {k: (names[v[0]], funcs[v[1]]) for k, v in tables["FileLocations"].items()}

    def chain(frame: int) -> list:
        out, seen = [], set()
        while frame in tables["StackFrames"] and frame not in seen:
            seen.add(frame)
            loc, parent = tables["StackFrames"][frame]
            out.append(where[loc])
            frame = parent
        return out
    return chain


def _module(file: str) -> str:
    """`core/accounting` for .../edmo_jax/core/accounting.py, `problems/cec/...` for the
    problems package; "" for a file of neither."""
    for package, keep in (("/edmo_jax/", ""), ("/problems/", "problems/")):
        if package in file:
            return keep + file.rsplit(package, 1)[1].removesuffix(".py")
    return ""


def kernel_groups(text: str) -> collections.Counter:
    """Kernels of an optimized HLO module (the instructions of its unfused
    computations that become kernels), per innermost library function."""
    chain = _frames(text)
    groups = collections.Counter()
    for comp in re.split(r"\n(?=\S)", text):
        head = comp.split("\n", 1)[0]
        if "fused" in head or "wrapped" in head or not ("{" in head):
            continue
        for line in comp.split("\n")[1:]:
            if not KERNEL.search(line):
                continue
            frame = re.search(r"stack_frame_id=(\d+)", line)
            fns = [f"{_module(file)}.{fn}" for file, fn in
                   (chain(int(frame.group(1))) if frame else []) if _module(file)]
            groups[fns[0] if fns else NO_FRAME] += 1
    return groups


def kernel_census(labels, iters: int, top: int = 3) -> str:
    f5 = problems.make("cec2017", 5, D)
    kd = sweep.run_keys(0, "cec2017", 5, D, RUNS)
    lines = ["| algorithm | kernels | compile (s) | ms per kernel | accounting | objective | "
             "no frame (XLA's copies) | the algorithm's own, largest |",
             "|---|---:|---:|---:|---:|---:|---:|---|"]
    for label in labels:
        algo = algorithms.get(label)
        program = programs.cell_program(algo, algo.config(pop_size=POP, max_iters=iters))
        jax.clear_caches()
        lowered = jax.jit(program).lower(kd, f5)
        t0 = time.perf_counter()
        exe = lowered.compile(compiler_options=distributed.CPU_COMPILER_OPTIONS)
        took = time.perf_counter() - t0
        groups = kernel_groups(exe.as_text())
        n = sum(groups.values())
        shares = [sum(c for g, c in groups.items() if test(g)) for test in (
            lambda g: g.startswith("core/accounting"), lambda g: g.startswith("problems/"),
            lambda g: g == NO_FRAME)]
        own = [(g, c) for g, c in groups.most_common()
               if not (g.startswith(("core/accounting", "problems/")) or g == NO_FRAME)]
        largest = ", ".join(f"{g.split('/')[-1]} {c}" for g, c in own[:top])
        print(f"{label:8s} kernels {n:4d} compile {took:5.2f} s  {shares}  {largest}", flush=True)
        lines.append(f"| {label} | {n} | {took:.2f} | {1000 * took / max(n, 1):.0f} | "
                     + " | ".join(str(c) for c in shares) + f" | {n - sum(shares)}: {largest} |")
    return "\n".join(lines) + (
        f"\n\nCEC2017 F5, D = {D}, N = {POP}, T = {iters}, {RUNS} vmapped runs, float64, sweep "
        f"options, {jax.devices()[0].device_kind}, jax {jax.__version__}; one compilation each; "
        "kernels credited to the innermost library function of their stack frame. "
        f"`python benchmarks/compile_time.py --kernels --algorithms {' '.join(labels)}`\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algorithms", nargs="+", default=["EDMO", "DMO", "PSO", "CMA-ES"])
    ap.add_argument("--bundle", nargs="*", default=["EDMO", "DMO"],
                    help="algorithms also measured on the 29-function bundle")
    ap.add_argument("--iters", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--option-study", action="store_true",
                    help="compile and run time of OPTION_CANDIDATES (see the docstring)")
    ap.add_argument("--compile-repeats", type=int, default=2)
    ap.add_argument("--run-bundle", nargs="*", default=["EDMO"],
                    help="--option-study: algorithms also studied on `edmo run`'s bundle")
    ap.add_argument("--objective-share", action="store_true",
                    help="compile time on an almost free objective, F5 and the bundle")
    ap.add_argument("--kernels", action="store_true",
                    help="the compiled program's kernels per library function")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    if args.kernels:
        labels = (["EDMO", "DMO", "CMA-ES"]
                  if args.algorithms == ap.get_default("algorithms") else args.algorithms)
        body = kernel_census(labels, args.iters)
        if not args.no_write:
            write_section("compile-kernels", "#### Where the kernels come from", body)
        return print(body)
    if args.objective_share:
        labels = (["EDMO", "DMO", "CMA-ES", "L-SHADE"]
                  if args.algorithms == ap.get_default("algorithms") else args.algorithms)
        body = objective_share(labels, args.iters, args.compile_repeats)
        if not args.no_write:
            write_section("compile-objective-share", "#### The objective's share of "
                          "compile time", body)
        return print(body)
    if args.option_study:
        if args.algorithms == ap.get_default("algorithms"):
            args.algorithms = ["EDMO", "DMO"]
        return main_option_study(args)
    f5 = problems.make("cec2017", 5, D)
    fns = [p.function for p in problems.suite("cec2017", D)]
    bundled = sweep.bundle([problems.make("cec2017", f, D) for f in fns])
    bundled_f5 = bundled[fns.index(5)]
    rows = []
    for label in args.algorithms:
        for where, prob in [("F5", f5)] + ([(f"bundle of {len(fns)}", bundled_f5)]
                                            if label in args.bundle else []):
            for r in measure(label, prob, args.iters, args.repeats):
                rows.append([r[0], where] + r[1:])
                print("{:8s} {:14s} lower {:6.2f} s  HLO {:6d} lines {:6d} ops  {:14s} "
                      "compile {:6.2f} s  run {:6.3f} s".format(*rows[-1]), flush=True)
    head = ("| algorithm | problem | lowering (s) | HLO lines | HLO ops | options | "
            "compile (s) | run, 30 runs (s) |\n|---|---|---:|---:|---:|---|---:|---:|\n")
    body = head + "".join(
        f"| {a} | {w} | {lo:.2f} | {li} | {op} | {n} | {c:.2f} | {r:.3f} |\n"
        for a, w, lo, li, op, n, c, r in rows)
    cmd = "python benchmarks/compile_time.py" + (f" --iters {args.iters}"
                                                 if args.iters != 500 else "")
    body += (f"\nD = {D}, N = {POP}, T = {args.iters}, {RUNS} vmapped runs, float64, "
             f"{jax.devices()[0].device_kind}, jax {jax.__version__}; run time: median of "
             f"{args.repeats} alternating calls. `{cmd}`\n")
    if not args.no_write:
        write_section("compile-time-table", "#### Measured", body)
    print(body)


if __name__ == "__main__":
    main()

"""The D = 30 cell programs' compile time, this checkout against another commit's,
side by side (issue 16: "the EDMO program at D = 30 compiles at least 2x faster").

    python benchmarks/compile_since.py --before a85f9a8             # EDMO and DMO
    python benchmarks/compile_since.py --before a85f9a8 --algorithms EDMO --repeats 5

The program is a sweep cell's computation, `jax.jit(jax.vmap(algo.run))` over 30
runs (N = 50, T = 500), returning two of a cell's outputs (the bests and the curves:
`programs.cell_program`, which returns them all, is newer than issue 16), on
CEC2017 F5 alone and on the bundle of the 29 CEC2017 functions that
`paper-cec2017-d30` compiles, built here from names every commit since issue 16 was
filed has (`algorithms.get`, `sweep.run_keys`, `sweep.bundle`), so both checkouts
compile the same computation. Each (checkout, repeat) is its own process, the two
checkouts in turn: lowering (`jax.jit(f).lower`) and compilation with the sweep's
CPU options (`distributed.CPU_COMPILER_OPTIONS`), wall and CPU time (the process's,
XLA's threads included), and the optimised program's size: its kernels (fusions
and other top-level instructions that run code, in the entry computation and the
loop and branch bodies) and lines. Medians over repeats. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

from cold_run import ROOT, git, here_label  # noqa: E402  (benchmarks/)

D, RUNS, POP, ITERS = 30, 30, 50, 500
CEC2017 = (1, *range(3, 31))
FREE = ("parameter", "constant", "get-tuple-element", "tuple", "bitcast")  # no code of their own


def kernels(hlo: str) -> int:
    """Instructions that run code in the computations the program executes (the
    entry and, from it, the loop, branch and call bodies): the fusions and the
    unfused ops, not parameters, constants, tuples or bitcasts."""
    comps, entry, name = {}, None, None
    for line in hlo.splitlines():
        head = re.match(r"^(ENTRY )?%?([\w.\-]+) \(.*\{$", line)
        if head:
            name = head.group(2)
            comps[name] = []
            entry = name if head.group(1) else entry
        elif name and line.strip() and line != "}":
            comps[name].append(line)
    n, todo, seen = 0, [entry], set()
    while todo:
        comp = todo.pop()
        if comp in seen:
            continue
        seen.add(comp)
        for line in comps[comp]:
            op = re.search(r"= .*? ([a-z][\w\-]*)\(", line)
            if op and op.group(1) not in FREE:
                n += 1
            if op and op.group(1) in ("while", "conditional", "call"):
                todo += re.findall(r"(?:body|condition|to_apply|true_computation|"
                                   r"false_computation)=%([\w.\-]+)", line)
                for group in re.findall(r"branch_computations=\{([^}]*)\}", line):
                    todo += re.findall(r"%([\w.\-]+)", group)
    return n


def emit(label: str, problem: str) -> dict:
    """Lower and compile one program in this process (the checkout on PYTHONPATH)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import problems
    from edmo_jax import algorithms
    from edmo_jax.experiments import distributed, sweep

    algo = algorithms.get(label)
    cfg = algo.config(pop_size=POP, max_iters=ITERS)
    batched = jax.vmap(algo.run, in_axes=(0, None, None))

    def program(key_data, prob):
        res = batched(jax.random.wrap_key_data(key_data), prob, cfg)
        return res.best_fitness, res.curve

    if problem == "F5":
        prob = problems.make("cec2017", 5, D)
    else:
        prob = sweep.bundle([problems.make("cec2017", f, D) for f in CEC2017])[CEC2017.index(5)]
    kd = sweep.run_keys(0, "cec2017", 5, D, RUNS)
    t0 = time.perf_counter()
    lowered = jax.jit(program).lower(kd, prob)
    t1, c1 = time.perf_counter(), time.process_time()
    exe = lowered.compile(compiler_options=distributed.CPU_COMPILER_OPTIONS)
    t2, c2 = time.perf_counter(), time.process_time()
    text = exe.as_text()
    return {"lower": t1 - t0, "compile": t2 - t1, "compile_cpu": c2 - c1,
            "kernels": kernels(text), "lines": len(text.splitlines())}


def run_checkout(checkout: str, label: str, problem: str) -> dict:
    env = dict(os.environ, PYTHONPATH=checkout, JAX_PLATFORMS="cpu")
    cmd = [sys.executable, os.path.abspath(__file__), "--emit", label, problem]
    res = subprocess.run(cmd, env=env, cwd=checkout, check=True, capture_output=True, text=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", help="the commit to compare with")
    ap.add_argument("--algorithms", nargs="*", default=["EDMO", "DMO"])
    ap.add_argument("--problems", nargs="*", default=["F5", "bundle"], choices=["F5", "bundle"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--emit", nargs=2, metavar=("LABEL", "PROBLEM"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.emit:
        print(json.dumps(emit(*args.emit)))
        return
    if not args.before:
        ap.error("--before COMMIT is required")
    scratch = tempfile.mkdtemp(prefix="edmo-compile-")
    old = os.path.join(scratch, "before")
    before, here = git("rev-parse", "--short", args.before), here_label()
    git("worktree", "add", "--detach", old, before)
    rows = []
    try:
        for label in args.algorithms:
            for problem in args.problems:
                got = {before: [], here: []}
                for _ in range(args.repeats):
                    for name, checkout in ((before, old), (here, ROOT)):
                        got[name].append(run_checkout(checkout, label, problem))
                        print(label, problem, name, got[name][-1], file=sys.stderr, flush=True)
                rows.append((label, problem, got))
    finally:
        git("worktree", "remove", "--force", old)
        shutil.rmtree(scratch, ignore_errors=True)
    print(f"| algorithm | problem | checkout | lowering (s) | compile (s) | compile, CPU (s) "
          f"| kernels | optimised HLO lines | compile, {before} / {here} |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for label, problem, got in rows:
        med = {name: {k: statistics.median(r[k] for r in rs)
                      for k in ("lower", "compile", "compile_cpu", "kernels", "lines")}
               for name, rs in got.items()}
        for name in (before, here):
            m = med[name]
            ratio = f"{med[before]['compile'] / med[here]['compile']:.2f}x" if name == here else ""
            print(f"| {label} | {problem} | {name} | {m['lower']:.2f} | {m['compile']:.2f} | "
                  f"{m['compile_cpu']:.2f} | {m['kernels']:.0f} | {m['lines']:.0f} | {ratio} |")
    print(f"\nCEC2017, D = {D}, {RUNS} vmapped runs, N = {POP}, T = {ITERS}, float64, the sweep's "
          f"CPU options; each program lowered and compiled in its own process, the two "
          f"checkouts in turn, medians of {args.repeats}; load average {os.getloadavg()[0]:.1f} "
          f"at the end. `python benchmarks/compile_since.py --before {args.before}"
          + (f" --algorithms {' '.join(args.algorithms)}" if args.algorithms != ["EDMO", "DMO"]
             else "")
          + (f" --problems {' '.join(args.problems)}" if args.problems != ["F5", "bundle"] else "")
          + (f" --repeats {args.repeats}" if args.repeats != 3 else "") + "`")


if __name__ == "__main__":
    main()

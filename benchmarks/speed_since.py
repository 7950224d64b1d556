"""Compile and run time of this checkout against another commit's, algorithm by
algorithm: the sweep cell program (`programs.cell_program`, 30 vmapped runs, N = 50)
on CEC2017 F5, F10 and F21 at D = 30, compiled with the sweep's options.

    python benchmarks/speed_since.py --before 3f622df

Each (commit, algorithm) is measured in a fresh process on its own checkout (the
other commit in a `git worktree`), the commits alternating, `--repeats` times; per
function, the compile time and the median of 3 calls of the compiled program. The
EDMO family is asked at the other commit as `results_old_vs_new.spelled_out` asks
it (the same readings). Reported: medians over the repeats, and the ratios
this / other of the run time summed over the three functions. Then the compile
targets (`--target-repeats` times, 0: none): EDMO's CEC2017 F5 program at D = 30
(N = 50, T = 500) and `edmo run`'s 10-function EDMO bundle, each lowered and
compiled in a fresh process at each commit, alternating. Writes the
`speed-since` section of docs/benchmarks.md unless --no-write.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from checkouts import here_label, other_commit  # noqa: E402
from results_old_vs_new import preset_configs, spelled_out  # noqa: E402

FUNCTIONS, D, RUNS, POP = (5, 10, 21), 30, 30, 50

# The head of both workers: the algorithm asked as NAME[k=v,...] (argv[1]).
ASKED = r"""
import json, sys, time
import jax, numpy as np
jax.config.update("jax_enable_x64", True)
import problems
from edmo_jax import algorithms
from edmo_jax.experiments import distributed, programs, sweep
name, _, opts = sys.argv[1].partition("[")
options = {}
for item in filter(None, opts.rstrip("]").split(",")):
    k, v = item.split("=", 1)
    options[k] = {"True": True, "False": False}.get(v, v)
    try:
        options[k] = float(v) if "." in v else int(v)
    except ValueError:
        pass
algo = algorithms.get(name)
"""

# Runs in the measured checkout: NAME[k=v,...] -> {function: [compile s, run s]}.
WORKER = ASKED + r"""
iters, functions = int(sys.argv[2]), json.loads(sys.argv[3])
program = programs.cell_program(algo, algo.config(pop_size=%d, max_iters=iters, **options))
out = {}
for f in functions:
    p = problems.make("cec2017", f, %d)
    kd = sweep.run_keys(0, "cec2017", f, %d, %d)
    lowered = jax.jit(program).lower(kd, p)
    t0 = time.perf_counter()
    exe = lowered.compile(compiler_options=distributed.CPU_COMPILER_OPTIONS)
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(exe(kd, p))
    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        jax.block_until_ready(exe(kd, p))
        runs.append(time.perf_counter() - t0)
    out[f] = [compile_s, float(np.median(runs))]
print(json.dumps(out))
""" % (POP, D, D, RUNS)


# Runs in the measured checkout: NAME[k=v,...] PROGRAM -> lowering + compile (s) of one
# of the target programs, in a fresh process.
TARGETS = {
    "F5": "CEC2017 F5, D = 30, N = 50, T = 500",
    "bundle": "`edmo run`'s 10-function bundle (CEC2020, D = 10, N = 30, T = 200)",
}
COMPILE_WORKER = ASKED + r"""
try:
    from edmo_jax.experiments.bundling import bundle
except ImportError:  # older checkouts
    bundle = sweep.bundle
which = sys.argv[2]
if which == "F5":
    p, kd = problems.make("cec2017", 5, 30), sweep.run_keys(0, "cec2017", 5, 30, 30)
    cfg = algo.config(pop_size=50, max_iters=500, **options)
else:
    p = bundle([problems.make("cec2020", f, 10) for f in range(1, 11)])[0]
    kd, cfg = sweep.run_keys(0, "cec2020", 1, 10, 30), algo.config(pop_size=30, max_iters=200,
                                                                    **options)
t0 = time.perf_counter()
jax.jit(programs.cell_program(algo, cfg)).lower(kd, p).compile(
    compiler_options=distributed.CPU_COMPILER_OPTIONS)
print(json.dumps(time.perf_counter() - t0))
"""


def measure_target(checkout: str, asked: str, which: str) -> float:
    done = subprocess.run([sys.executable, "-c", COMPILE_WORKER, asked, which], cwd=checkout,
                          check=True, text=True, capture_output=True,
                          env=dict(os.environ, PYTHONPATH=checkout, JAX_PLATFORMS="cpu"))
    return json.loads(done.stdout.strip().splitlines()[-1])


def compile_targets(before: str, old: str, here: str, configs: dict, repeats: int) -> str:
    """EDMO's target programs, lowered and compiled at both commits in fresh processes,
    alternating: the table of medians and speed-ups."""
    took = {}
    for _ in range(repeats):
        for which in TARGETS:
            for tag, checkout, asked in ((before, old, spelled_out("EDMO", configs)),
                                         (here, ROOT, "EDMO")):
                took.setdefault((which, tag), []).append(measure_target(checkout, asked, which))
                print(which, tag, took[(which, tag)][-1], flush=True)
    lines = [f"| EDMO program | {before} (s) | {here} (s) | speed-up (target 2.5x) |",
             "|---|---:|---:|---:|"]
    for which, title in TARGETS.items():
        a, b = (statistics.median(took[(which, t)]) for t in (before, here))
        lines.append(f"| {title} | {a:.2f} | {b:.2f} | {a / b:.2f}x |")
    return "\n".join(lines) + (
        f"\n\nLowering + compile, 30 vmapped runs, float64, the sweep's options; each (commit, "
        f"program) in a fresh process, alternating, medians of {repeats}.\n")


def measure(checkout: str, asked: str, iters: int) -> dict:
    done = subprocess.run([sys.executable, "-c", WORKER, asked, str(iters),
                           json.dumps(FUNCTIONS)], cwd=checkout, check=True, text=True,
                          capture_output=True, env=dict(os.environ, PYTHONPATH=checkout,
                                                        JAX_PLATFORMS="cpu"))
    return {int(k): v for k, v in json.loads(done.stdout.strip().splitlines()[-1]).items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", required=True, help="the commit to compare with")
    ap.add_argument("--algorithms", nargs="+", default=["DMO", "EDMO-guided"])
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--target-repeats", type=int, default=3,
                    help="repeats of the compile targets (0: not measured)")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    here = here_label()
    rows = {}
    with other_commit(args.before, "edmo-speed-since-") as (before, old, _):
        configs = preset_configs(old)
        for _ in range(args.repeats):
            for name in args.algorithms:
                for tag, checkout, asked in ((before, old, spelled_out(name, configs)),
                                             (here, ROOT, name)):
                    got = measure(checkout, asked, args.iters)
                    rows.setdefault((name, tag), []).append(got)
                    print(name, tag, got, flush=True)
        targets = (compile_targets(before, old, here, configs, args.target_repeats)
                   if args.target_repeats else "")
    lines = ["| algorithm | code | " + " | ".join(f"F{f} compile / run (s)" for f in FUNCTIONS)
             + " | run summed, this / other |", "|---|---|" + "---:|" * (len(FUNCTIONS) + 1)]
    for name in args.algorithms:
        summed = {}
        for tag in (before, here):
            med = {f: [statistics.median(r[f][i] for r in rows[(name, tag)]) for i in (0, 1)]
                   for f in FUNCTIONS}
            summed[tag] = sum(m[1] for m in med.values())
            cells = " | ".join(f"{c:.2f} / {r:.3f}" for c, r in med.values())
            ratio = f"{summed[here] / summed[before]:.2f}x" if tag == here else ""
            lines.append(f"| {name} | {tag} | {cells} | {ratio} |")
    body = "\n".join(lines) + (
        f"\n\nCEC2017, D = {D}, N = {POP}, T = {args.iters}, {RUNS} vmapped runs, float64, the "
        f"sweep's options; each (commit, algorithm) in a fresh process, alternating, medians "
        f"of {args.repeats}; run: median of 3 calls. `python benchmarks/speed_since.py "
        f"--before {args.before} --iters {args.iters} --repeats {args.repeats} "
        f"--target-repeats {args.target_repeats}`\n") + (f"\n{targets}" if targets else "")
    print(body)
    if not args.no_write:
        from doc_sections import write_section
        write_section("speed-since", "#### Compile and run time against the commit before",
                      body)


if __name__ == "__main__":
    main()

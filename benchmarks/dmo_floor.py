"""30 vmapped DMO runs against their objective floor, measured in several processes.

    python benchmarks/dmo_floor.py --processes 3 --iters 100 --repeats 9

Issue 16's target: 30 vmapped DMO runs (CEC2017 F5, F10, F21, D = 30, N = 50) take
at most 1.5x their objective floor, the runs' evaluations at the objective's own
batched rate. In each of `--processes` fresh processes, and for each function, three
jitted calls are timed in turn (`timing.alternating`, medians of `--repeats`):

- the 30 runs of T' = `--iters` iterations (`jax.jit(jax.vmap(edmo.run))`, as in
  benchmarks/edmo_speed.py);
- one batch of 15000 uniform points (edmo_speed.py's floor: ten iterations' worth
  of the 30 runs' points, a larger batch than any inside a run);
- one batch of 30 x 47 = 1410 points, the largest batch a run evaluates: the 30
  runs' foragers of one phase, whose fitness the next phase needs.

The floors are the runs' evaluations (T' iterations) at each of the two rates. Each
process is a new start of the same code because the same program's times differ
between processes by up to 40% on this machine (one process 0.30 s, the next
0.41 s, for the same 30 runs); the ratios are taken within a process and their
median over processes is reported. Writes the `dmo-floor` section of
docs/benchmarks.md unless --no-write.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

import jax

jax.config.update("jax_enable_x64", True)

import problems  # noqa: E402
from edmo_jax import edmo  # noqa: E402
from doc_sections import write_section  # noqa: E402  (benchmarks/)
from timing import alternating  # noqa: E402

RUNS = 30


def measure(functions, iters, repeats) -> dict:
    """{function: times} in this process (see the module docstring)."""
    cfg = edmo.preset("DMO", pop_size=50, max_iters=iters)
    program = jax.jit(jax.vmap(edmo.run, in_axes=(0, None, None)))
    evaluate = jax.jit(lambda p, x: p(x))
    keys = jax.random.split(jax.random.key(0), RUNS)
    out = {}
    for fn in functions:
        p = problems.make("cec2017", fn, 30)
        batch = {size: jax.random.uniform(jax.random.key(1), (size, p.dim), p.lower.dtype,
                                          p.lower, p.upper)
                 for size in (15000, RUNS * cfg.n_foragers)}
        t_runs, *t_batch = alternating([lambda: program(keys, p, cfg)]
                                       + [lambda x=x: evaluate(p, x) for x in batch.values()],
                                       repeats)
        evals = int(program(keys, p, cfg).n_evals.sum())  # the runs' own counts differ
        floors = {size: evals * t / size for size, t in zip(batch, t_batch)}
        out[fn] = dict(runs=t_runs, evals=evals, floor_15000=floors[15000],
                       floor_run_batch=floors[RUNS * cfg.n_foragers])
    return out


def render(args, per_process) -> str:
    lines = [
        f"Command: `python benchmarks/dmo_floor.py --processes {args.processes} --iters "
        f"{args.iters} --repeats {args.repeats}`. CEC2017, D = 30, N = 50, {RUNS} vmapped DMO "
        f"runs of T' = {args.iters} iterations, float64, JAX {jax.__version__}, cpu, 2 cores. "
        "Per process: medians of alternating calls; the table gives the median over "
        f"{len(per_process)} processes, and each process's ratio in brackets.",
        "",
        "| function | 30 runs (s) | evaluations | floor, 15000-point batches (s) | runs / floor "
        "| floor, 1410-point batches (s) | runs / that floor |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for fn in args.functions:
        rows = [p[str(fn)] for p in per_process]
        med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
        r15 = [r["runs"] / r["floor_15000"] for r in rows]
        rb = [r["runs"] / r["floor_run_batch"] for r in rows]
        lines.append(
            f"| F{fn} | {med['runs']:.3f} | {int(med['evals'])} | {med['floor_15000']:.3f} | "
            f"{statistics.median(r15):.2f}x ({', '.join(f'{v:.2f}' for v in r15)}) | "
            f"{med['floor_run_batch']:.3f} | "
            f"{statistics.median(rb):.2f}x ({', '.join(f'{v:.2f}' for v in rb)}) |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--functions", type=int, nargs="+", default=[5, 10, 21])
    ap.add_argument("--iters", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--processes", type=int, default=3)
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # a child process
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(measure(args.functions, args.iters, args.repeats)))
        return
    child = [sys.executable, __file__, "--one", "--iters", str(args.iters), "--repeats",
             str(args.repeats), "--functions", *map(str, args.functions)]
    per_process = []
    for i in range(args.processes):
        done = subprocess.run(child, check=True, capture_output=True, text=True)
        per_process.append(json.loads(done.stdout.strip().splitlines()[-1]))
        print(f"process {i + 1}: {per_process[-1]}", file=sys.stderr, flush=True)
    text = render(args, per_process)
    print(text)
    if not args.no_write:
        write_section("dmo-floor", "#### DMO against its floor, in several processes", text)


if __name__ == "__main__":
    main()

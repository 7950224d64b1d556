"""Ask/tell from a Python loop against `run` with `from_callback` and with the JAX objective.

CEC2017 F5 at D = 10; one run of EDMO and one of CMA-ES, float64. Three ways to the same run: `jax.jit(run)` on the JAX problem; `jax.jit(run)`
on the same function in NumPy through `problems.from_callback`; and a Python loop of
`opt.ask` / `opt.tell` evaluating that NumPy function on the points asked (each
site compiled by a first, untimed loop). Seconds per whole run, median of repeats,
the three called in turn (`timing.alternating`). Then `--runs` runs: `run` vmapped
over their keys, against one ask/tell loop driving them together and one loop per run.

    python benchmarks/asktell_speed.py            # writes its section of docs/benchmarks.md
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import problems  # noqa: E402
from edmo_jax import algorithms  # noqa: E402
from callback_speed import NumpyF5  # noqa: E402  (benchmarks/)
from checkouts import here_label  # noqa: E402
from doc_sections import write_section  # noqa: E402
from timing import alternating  # noqa: E402


AGAIN = {"EDMO": {"peep": 2.5}, "CMA-ES": {"sigma0": 0.2}}  # the AskTell made again


def ask_tell_run(opt, key, fn):
    """The caller's loop: the NumPy function on the rows that count; the Result."""
    state = opt.init(key)
    while not opt.done(state):
        (x, counted), state = opt.ask(state)
        x, counted = np.asarray(x), np.asarray(counted)
        f = np.full(counted.shape, np.nan)  # (B,), or (R, B) for R runs
        f[counted] = fn(x[counted])
        state = opt.tell(state, x, f)
    return opt.result(state)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pop", type=int, default=20)
    ap.add_argument("--iters", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--runs", type=int, default=30, help="runs of the second table")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)

    jax_problem = problems.make("cec2017", 5, dim=10).replace(axis_objective=None)
    host_fn = NumpyF5(jax_problem)
    host_problem = problems.from_callback(host_fn, jax_problem.lower, jax_problem.upper)
    key = jax.random.key(0)
    lines = [
        f"Command: `python benchmarks/asktell_speed.py --pop {args.pop} --iters {args.iters} "
        f"--repeats {args.repeats} --runs {args.runs}`. CEC2017 F5, D = 10 (generic BDFSS stencils: a host "
        f"objective has no structured form), one run, N = {args.pop}, T = {args.iters}, "
        f"float64, JAX {jax.__version__}, {jax.devices()[0].platform}, at commit "
        f"{here_label()} on {os.cpu_count()} cores; seconds per run, "
        f"median of {args.repeats}, the three called in turn. The ask/tell loop's first "
        f"run, which compiles each evaluation site, is given apart, and the first run of "
        f"an AskTell made again with another float setting ("
        + ", ".join(f"{n} {k} = {v}" for n, o in AGAIN.items() for k, v in o.items())
        + "), which finds them compiled.",
        "",
        "| algorithm | `run`, JAX objective (s) | `run`, NumPy via `from_callback` (s) | "
        "ask/tell loop, NumPy (s) | its first run (s) | first run, made again (s) | "
        "host calls per run | evaluations |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in ("EDMO", "CMA-ES"):
        algorithm = algorithms.get(name)
        config = algorithm.config(pop_size=args.pop, max_iters=args.iters)
        run = jax.jit(algorithm.run)
        opt = algorithm.ask_tell(problems.box(jax_problem.lower, jax_problem.upper), config)
        host_fn.calls = 0
        t0 = time.perf_counter()
        res = ask_tell_run(opt, key, host_fn)
        t_first, calls = time.perf_counter() - t0, host_fn.calls
        again = algorithm.ask_tell(opt.problem, dataclasses.replace(config, **AGAIN[name]))
        t0 = time.perf_counter()
        ask_tell_run(again, key, host_fn)
        t_again = time.perf_counter() - t0
        t_jax, t_callback, t_loop = alternating(
            [lambda: run(key, jax_problem, config), lambda: run(key, host_problem, config),
             lambda: ask_tell_run(opt, key, host_fn)], args.repeats)
        lines.append(f"| {name} | {t_jax:.3f} | {t_callback:.3f} | {t_loop:.3f} | "
                     f"{t_first:.1f} | {t_again:.2f} | {calls} | {int(res.n_evals)} |")
        print(lines[-1], flush=True)
    lines += runs_table(args, jax_problem, host_fn, host_problem)
    text = "\n".join(lines)
    if not args.no_write:
        write_section("asktell_speed", "## Ask/tell from a Python loop", text)
    print(text)


def runs_table(args, jax_problem, host_fn, host_problem) -> list:
    """R runs: `run` vmapped over R keys (JAX objective, and NumPy via `from_callback`),
    the R runs driven together by one ask/tell loop (`init` of R keys), and R ask/tell
    loops one after the other; seconds for all R runs."""
    keys = jax.random.split(jax.random.key(0), args.runs)
    lines = ["", f"{args.runs} runs (`--runs`), the same problem and settings; seconds for all "
             f"{args.runs}, median of {args.repeats}, the four called in turn; the first run "
             "of the runs driven together compiles their sites (the one-run sites above are "
             "not theirs).", "",
             "| algorithm | `run` vmapped, JAX objective (s) | `run` vmapped, `from_callback` (s) "
             "| ask/tell, runs together (s) | its first run (s) | ask/tell, one run after "
             "another (s) | host calls, runs together |", "|---|---|---|---|---|---|---|"]
    for name in ("EDMO", "CMA-ES"):
        algorithm = algorithms.get(name)
        config = algorithm.config(pop_size=args.pop, max_iters=args.iters)
        run = jax.jit(jax.vmap(algorithm.run, in_axes=(0, None, None)))
        opt = algorithm.ask_tell(problems.box(jax_problem.lower, jax_problem.upper), config)
        ask_tell_run(opt, keys[0], host_fn)  # the one-run sites, compiled
        host_fn.calls = 0
        t0 = time.perf_counter()
        ask_tell_run(opt, keys, host_fn)
        t_first, calls = time.perf_counter() - t0, host_fn.calls
        t_jax, t_callback, t_together, t_each = alternating(
            [lambda: run(keys, jax_problem, config), lambda: run(keys, host_problem, config),
             lambda: ask_tell_run(opt, keys, host_fn),
             lambda: [ask_tell_run(opt, k, host_fn) for k in keys]], args.repeats)
        lines.append(f"| {name} | {t_jax:.3f} | {t_callback:.3f} | {t_together:.3f} | "
                     f"{t_first:.1f} | {t_each:.3f} | {calls} |")
        print(lines[-1], flush=True)
    return lines


if __name__ == "__main__":
    main()

"""DMO and EDMO speed on CEC2017 F5, F10, F21 (N = 50, T = 500).

For each (algorithm, function, D): compile time, wall time of 1 run and of 30
vmapped runs (median of repeats), evaluations per second, and the share of the
run time spent in the objective (1 - time with a free objective of the same
dimension / time with the real one). Projects the wall time of the paper's whole
CEC2017 D = 30 protocol (29 functions x 30 runs x 500 iterations, faithful finite
differences) from the mean 30-run time of the three functions.

    python benchmarks/edmo_speed.py               # writes its section of docs/benchmarks.md
    python benchmarks/edmo_speed.py --iters 100   # quicker; times extrapolated to T = 500

With `--iters T'` < 500 the runs last T' iterations, and the same programs are timed
with one iteration too; the run times and evaluation counts are extrapolated to
T = 500 on the line through the two (`to_full`): a run's once-only work (the
initial population, and EDMO's OLOBL on it) is counted once, every iteration 500
times. The ratios (30 runs / 1 run, the objective's share) are those of the T' runs.

    python benchmarks/edmo_speed.py --ab-draws --dims 30 --iters 100

compares, in one process, the 30-run programs with today's random draws against
the same programs with the Gumbel-max alpha roulette (`PREVIOUS_DRAWS`, patched in
while tracing), each with the real and with a free objective, all four called in
turn; it writes its own section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import statistics
import sys
import time

import jax
import jax.numpy as jnp

jax.config.update("jax_enable_x64", True)

import problems  # noqa: E402
from edmo_jax import edmo  # noqa: E402
from edmo_jax.strategies import dmo  # noqa: E402
from doc_sections import write_section  # noqa: E402  (benchmarks/)
from timing import alternating  # noqa: E402



def _free(params, x):
    return jnp.sum(x) * 0.0 + params


def _free_axis(params, x, delta):
    # A free structured path too: with only `_free`, the axis perturbations would go
    # through the generic path, which builds the 2D points the real (structured)
    # path never forms, and the "free" run would not be a lower bound.
    zero = x * 0.0 + params
    return zero, zero


def gumbel_roulette(key, fitness, n_draws: int):
    """`dmo.alpha_roulette`'s distribution drawn by Gumbel-max (`jax.random.categorical`):
    the same distribution, other numbers, an (n_draws, n) table of variates."""
    return jax.random.categorical(key, dmo.alpha_logits(fitness), shape=(n_draws,))


# The Gumbel-max alpha roulette in place of the inverse-CDF one: (module, attribute, replacement).
PREVIOUS_DRAWS = [(dmo, "alpha_roulette", gumbel_roulette)]


@contextlib.contextmanager
def previous_draws():
    """Trace with the draws of `PREVIOUS_DRAWS` in place of today's."""
    saved = [(mod, name, getattr(mod, name)) for mod, name, _ in PREVIOUS_DRAWS]
    try:
        for mod, name, fn in PREVIOUS_DRAWS:
            setattr(mod, name, fn)
        yield
    finally:
        for mod, name, fn in saved:
            setattr(mod, name, fn)


def free_problem(problem):
    """The same box and dimension, with a free objective and a free axis path."""
    return problems.Problem(_free, jnp.asarray(1.0), problem.lower, problem.upper,
                            name="free", dim=problem.dim, axis_objective=_free_axis)


def measure_ab(name, problem, iters, runs, repeats):
    """30-run times, today's draws against the previous ones, real and free objective."""
    cfg = edmo.preset(name, pop_size=50, max_iters=iters)
    keys = jax.random.split(jax.random.key(0), runs)
    free = free_problem(problem)

    def compiled(prob, previous):
        program = jax.jit(lambda k, p: jax.vmap(edmo.run, in_axes=(0, None, None))(k, p, cfg))
        with previous_draws() if previous else contextlib.nullcontext():
            exe = program.lower(keys, prob).compile()
        return lambda: exe(keys, prob)

    calls = [compiled(prob, prev) for prev in (False, True) for prob in (problem, free)]
    t_now, free_now, t_prev, free_prev = alternating(calls, repeats)
    floor = float("nan")
    if not cfg.bdfss:
        n_evals = int(jax.jit(lambda k: edmo.run(k, problem, cfg).n_evals)(keys[0]))
        floor = runs * n_evals / objective_rate(problem, 10 * runs * cfg.pop_size, repeats)
    return dict(t_now=t_now, t_prev=t_prev, share_now=max(0.0, 1 - free_now / t_now),
                share_prev=max(0.0, 1 - free_prev / t_prev), floor=floor)


def render_ab(args, rows) -> str:
    scale = 500 / args.iters
    lines = [
        f"Command: `python benchmarks/edmo_speed.py --ab-draws --dims {' '.join(map(str, args.dims))} "
        f"--iters {args.iters} --repeats {args.repeats}`. {args.runs} vmapped runs, N = 50, T' = "
        f"{args.iters} iterations, times scaled by 500 / T' to T = 500; float64, JAX "
        f"{jax.__version__}, {jax.devices()[0].platform}, 2 shared cores. In one process: the "
        "program with today's draws and the same program traced with the Gumbel-max alpha roulette "
        "(`PREVIOUS_DRAWS`), each with the real objective and with a free one, the four called in "
        f"turn, medians of {args.repeats} calls. Objective share: 1 - free / real. Floor (DMO): the "
        "runs' evaluations at the objective's own batched rate.",
        "",
        "| algorithm | function | D | 30 runs, before (s) | 30 runs, after (s) | before / after "
        "| objective share, before | after | floor (s) | after / floor | before / floor |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, fn, dim, m in rows:
        fl = m["floor"]
        lines.append(
            f"| {name} | F{fn} | {dim} | {m['t_prev'] * scale:.3f} | {m['t_now'] * scale:.3f} | "
            f"{m['t_prev'] / m['t_now']:.2f}x | {100 * m['share_prev']:.0f}% | "
            f"{100 * m['share_now']:.0f}% | "
            + ("- | - | - |" if fl != fl else
               f"{fl * scale:.3f} | {m['t_now'] / fl:.2f}x | {m['t_prev'] / fl:.2f}x |"))
    return "\n".join(lines)


def main_ab(args):
    rows = []
    for dim in args.dims:
        for fn in args.functions:
            p = problems.make("cec2017", fn, dim=dim)
            for name in args.algorithms:
                m = measure_ab(name, p, args.iters, args.runs, args.repeats)
                rows.append((name, fn, dim, m))
                print(name, f"F{fn}", f"D={dim}", {k: round(v, 4) for k, v in m.items()},
                      file=sys.stderr, flush=True)
                if not args.no_write:
                    write_section("edmo_draws_ab", "### Alpha roulette: inverse CDF against Gumbel-max",
                                  render_ab(args, rows))
    print(render_ab(args, rows))


def timed(fn, *args, repeats=3):
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    run = statistics.median(times)
    return max(first - run, 0.0), run


def objective_rate(problem, points, repeats):
    """Evaluations per second of one jitted batch of `points` uniform points."""
    x = jax.random.uniform(jax.random.key(1), (points, problem.dim), problem.lower.dtype,
                           problem.lower, problem.upper)
    _, t = timed(jax.jit(lambda p, x: p(x)), problem, x, repeats=repeats)
    return points / t


def to_full(at_one: float, at_iters: float, iters: int, full: int = 500) -> float:
    """A run's time (or count) for `full` iterations, on the line through its values
    for 1 and `iters` iterations: the once-only part once, each iteration `full` times."""
    if iters == full:
        return at_iters
    return at_one + (at_iters - at_one) * (full - 1) / (iters - 1)


def measure(name, problem, iters, runs, repeats, share=True):
    if iters < 2:
        raise ValueError(f"--iters must be >= 2 (the extrapolation needs two lengths), got {iters}")
    cfg = edmo.preset(name, pop_size=50, max_iters=iters)
    single = jax.jit(edmo.run)
    batch = jax.jit(jax.vmap(edmo.run, in_axes=(0, None, None)))
    keys = jax.random.split(jax.random.key(0), runs)
    compile_1, t1 = timed(single, keys[0], problem, cfg, repeats=repeats)
    compile_30, t30 = timed(batch, keys, problem, cfg, repeats=repeats)
    n_evals = int(single(keys[0], problem, cfg).n_evals)
    one = dataclasses.replace(cfg, max_iters=1)
    _, t1_one = timed(single, keys[0], problem, one, repeats=repeats)
    _, t30_one = timed(batch, keys, problem, one, repeats=repeats)
    evals_one = int(single(keys[0], problem, one).n_evals)
    full = dict(t1=to_full(t1_one, t1, iters), t30=to_full(t30_one, t30, iters),
                evals=to_full(evals_one, n_evals, iters))
    share_value = float("nan")
    generic_share = None
    if share:  # one more compilation: the same run with a free objective
        free = free_problem(problem)
        t_real, t_free = alternating([lambda: batch(keys, problem, cfg),
                                      lambda: batch(keys, free, cfg)], max(repeats, 7))
        share_value = max(0.0, 1.0 - t_free / t_real)
        if cfg.bdfss:  # the same with BDFSS's stencils through the generic axis path
            generic = dataclasses.replace(problem, axis_objective=None)
            t_generic, t_free = alternating([lambda: batch(keys, generic, cfg),
                                             lambda: batch(keys, free, cfg)], max(repeats, 7))
            generic_share = (max(0.0, 1.0 - t_free / t_generic), t_generic)
    # The floor of the 30-run time: its evaluations at the objective's batched rate
    # (a batch of ten iterations' worth of points, larger than any inside a run).
    # Only for algorithms whose evaluations are all plain ones (not BDFSS's stencils,
    # which the structured axis path evaluates at another rate).
    floor = float("nan")
    if not cfg.bdfss:  # for the T = 500 run's evaluations
        floor = runs * full["evals"] / objective_rate(problem, 10 * runs * cfg.pop_size, repeats)
    return dict(compile=compile_30, t1=t1, t30=t30, evals=n_evals, full=full,
                rate=runs * n_evals / t30, objective_share=share_value, floor=floor,
                generic_share=generic_share)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iters", type=int, default=500)
    ap.add_argument("--iters-large", type=int, default=None,
                    help="iterations at D >= 100 (default: --iters)")
    ap.add_argument("--dims", type=int, nargs="+", default=[10, 30, 100])
    ap.add_argument("--functions", type=int, nargs="+", default=[5, 10, 21])
    ap.add_argument("--algorithms", nargs="+", default=["DMO", "EDMO"])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--share-dims", type=int, nargs="+", default=[30],
                    help="dimensions at which to measure the objective's share")
    ap.add_argument("--ab-draws", action="store_true",
                    help="today's alpha roulette against the Gumbel-max one (see the docstring)")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    if args.ab_draws:
        return main_ab(args)
    rows, protocol = [], {}
    for dim in args.dims:
        iters = args.iters_large if (dim >= 100 and args.iters_large) else args.iters
        for fn in args.functions:
            p = problems.make("cec2017", fn, dim=dim)
            for name in args.algorithms:
                m = measure(name, p, iters, args.runs, args.repeats, dim in args.share_dims)
                rows.append((name, fn, dim, iters, m))
                if not args.no_write:  # a long benchmark never loses finished rows
                    write_section("edmo_speed", "## DMO and EDMO speed", render(args, rows, protocol))
                if dim == 30:
                    protocol.setdefault(name, []).append(m["full"]["t30"])
                print(name, f"F{fn}", f"D={dim}", {k: v if k in ("generic_share", "full") else round(v, 4)
                                                for k, v in m.items()},
                      file=sys.stderr, flush=True)
    text = render(args, rows, protocol)
    print(text)
    if not args.no_write:
        write_section("edmo_speed", "## DMO and EDMO speed", text)


def render(args, rows, protocol) -> str:
    lines = [
        f"Command: `python benchmarks/edmo_speed.py --iters {args.iters}"
        + (f" --iters-large {args.iters_large}" if args.iters_large else "") + f" --repeats {args.repeats}`. "
        "Runs last T' iterations (column T'), and 1 iteration; run times and evaluation "
        "counts are extrapolated to T = 500 on the line through the two (the once-only work "
        "of a run, such as EDMO's OLOBL on the initial population, counted once); the ratios "
        "and shares are those of the T' runs; compile times are of the T' programs.",
        f"N = 50, {args.runs} vmapped runs, float64, median of {args.repeats} repeats, "
        f"JAX {jax.__version__}, {jax.devices()[0].platform}, 2-core machine.",
        "",
        "Objective floor (DMO): the 30 runs' evaluations at the objective's own batched "
        "rate (jitted batches of 15000 points, same process), a lower bound of the 30-run "
        "time for any implementation of the algorithm around this objective. Objective "
        "share: 1 - (time with a free objective and a free axis path) / time, both "
        "30-run programs called alternately, medians of at least 7 calls each. For EDMO also "
        "with BDFSS's 2D stencils evaluated by the generic axis path (one batched evaluation "
        "of the explicit points, `Problem.axis_objective=None`) instead of the structured one.",
        "",
        "| algorithm | function | D | T' | compile (s) | 1 run (s) | 30 runs (s) | 30 runs / 1 run "
        "| objective floor (s) | floor / 1 run | evals per run | evals/s (30 runs) | objective share "
        "| share with the generic axis path (its 30-run time for T' iterations) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, fn, dim, iters, m in rows:
        full = m["full"]
        lines.append(
            f"| {name} | F{fn} | {dim} | {iters} | {m['compile']:.2f} | {full['t1']:.3f} | "
            f"{full['t30']:.3f} | {m['t30'] / m['t1']:.2f} | "
            + ("- | - | " if m["floor"] != m["floor"] else
               f"{m['floor']:.3f} | {m['floor'] / full['t1']:.2f} | ")
            + f"{int(full['evals'])} | "
            f"{m['rate']:.3g} | "
            + ("-" if m["objective_share"] != m["objective_share"] else f"{100 * m['objective_share']:.0f}%")
            + " | " + ("-" if m["generic_share"] is None else
                       f"{100 * m['generic_share'][0]:.0f}% ({m['generic_share'][1]:.2f} s)")
            + " |")
    dmo = [(fn, dim, m) for name, fn, dim, _, m in rows if name == "DMO"]
    if dmo:
        lines.append("")
        lines.append("Target *30 vmapped DMO runs at most 3 x one run*: "
                     + "; ".join(f"F{fn} D={dim}: {m['t30'] / m['t1']:.1f}x (floor "
                                 f"{m['floor'] / m['full']['t1']:.1f}x)" for fn, dim, m in dmo)
                     + ". Where the floor is above 3x, the evaluations of 30 runs alone take "
                       "longer than 3 single runs on this machine, so the target cannot be met by "
                       "any change of the algorithm's code.")
    for name, times in protocol.items():
        mean = statistics.mean(times)
        lines.append("")
        lines.append(f"Projected CEC2017 D = 30 protocol for {name} (29 functions x 30 runs x "
                     f"500 iterations): 29 x {mean:.1f} s = **{29 * mean / 60:.1f} min** "
                     f"(mean 30-run time of F{', F'.join(map(str, args.functions))}).")
    return "\n".join(lines)


if __name__ == "__main__":
    main()

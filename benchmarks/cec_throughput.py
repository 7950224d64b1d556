"""CEC throughput: batched evaluations per second and the axis-perturbation fast path.

    python benchmarks/cec_throughput.py [--batch 10000] [--repeats 5] [--no-write]
    python benchmarks/cec_throughput.py --axis-only [--functions cec2017:5,21]

For every CEC2017 function (F2 withdrawn, skipped) and every CEC2020 function at
D = 10, 30 and 100: evaluations per second of a jitted batched evaluation of `batch`
points in float64, after compilation, median of `repeats` runs. At D = 30, the
structured `axis_perturbations` path against the generic one (2D evaluations per
point), in evaluation-equivalents per second (2D * points / s), both on the batch
that 30 vmapped EDMO runs at N = 50 give the axis path (1410 points), called
alternately, medians of `--axis-repeats` calls. The organisers' C code
(single-threaded) is given beside ours where its rate is known. The table goes into
docs/benchmarks.md between the cec_throughput markers (other sections are kept).
`--axis-only` measures only the two D = 30 axis columns and prints their ratios and the
10x summary line, writing nothing (for development; the table needs a full run).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import re
import statistics
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import problems  # noqa: E402
from problems.core import generic_axis_perturbations  # noqa: E402
from timing import alternating  # noqa: E402

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
START, END = "<!-- cec_throughput:start -->", "<!-- cec_throughput:end -->"

# The organisers' C code, single-threaded, evaluations per second (given, not measured here).
C_REF = {
    30: {1: 1.81e6, 4: 1.67e6, 5: 7.7e5, 6: 2.4e5, 10: 3.7e5, 11: 1.0e6, 19: 6.5e4,
         20: 2.4e5, 21: 2.9e5, 26: 8.7e4, 30: 4.4e4},
    100: {1: 1.2e5, 5: 7.2e4, 21: 2.2e4, 30: 1.4e4},
}
DIMS = (10, 30, 100)


def _median_time(fn, *args, repeats):
    jax.block_until_ready(fn(*args))  # compile + warm up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t)
    return statistics.median(times)


@jax.jit
def _eval(p, x):
    return p(x)


@jax.jit
def _axis(p, x, delta):
    return p.axis_perturbations(x, delta)


@jax.jit
def _generic(p, x, delta):
    return generic_axis_perturbations(p, x, delta)


def measure(suite, batch, axis_points, repeats, axis_repeats, functions=None,
            axis_only=False):
    rows = []
    rng = np.random.default_rng(0)
    for fn in functions or problems.registry._spec(suite).default_functions:
        row = {"suite": suite, "function": fn, "rate": {}}
        for dim in () if axis_only else DIMS:
            p = problems.make(suite, fn, dim=dim)
            x = jnp.asarray(rng.uniform(-100.0, 100.0, (batch, dim)))
            row["rate"][dim] = batch / _median_time(_eval, p, x, repeats=repeats)
        p = problems.make(suite, fn, dim=30)
        x = jnp.asarray(rng.uniform(-100.0, 100.0, (axis_points, 30)))
        delta = jnp.full((30,), 0.5)
        n_eq = axis_points * 60
        t_axis, t_generic = alternating([lambda: _axis(p, x, delta),
                                         lambda: _generic(p, x, delta)], axis_repeats)
        row["axis"], row["generic"] = n_eq / t_axis, n_eq / t_generic
        rows.append(row)
        print(suite, fn, {d: f"{r:.3g}" for d, r in row["rate"].items()},
              f"axis {row['axis']:.3g} generic {row['generic']:.3g}",
              f"speed-up {row['axis'] / row['generic']:.1f}x", flush=True)
    return rows


def _fmt(v):
    return "" if v is None else f"{v:.2e}"


def table(rows, batch, axis_points, repeats, axis_repeats):
    lines = [
        f"Float64, jitted batched evaluation of {batch} points (`jax.jit(lambda p, x: p(x))`), "
        f"median of {repeats} runs after compilation; evaluations per second. "
        f"Axis path: `Problem.axis_perturbations` at D = 30 against "
        f"`generic_axis_perturbations`, each on a batch of {axis_points} points (2D = 60 "
        f"evaluation-equivalents each; 1410 is the batch that 30 vmapped EDMO runs at N = 50 "
        f"issue), the two called alternately, medians of {axis_repeats} calls. "
        f"C: the organisers' reference code, single-threaded (rates given, not measured here). "
        f"Machine: {platform.machine()}, {os.cpu_count()} CPU cores, load average "
        f"{os.getloadavg()[0]:.1f} when written, JAX {jax.__version__}, "
        f"backend {jax.default_backend()}.",
        "",
        "| suite | F | D=10 | D=30 | C D=30 | ratio | D=100 | C D=100 | ratio "
        "| axis D=30 | generic D=30 | speed-up |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    ratios, misses, speedups = {30: [], 100: []}, [], []
    for r in rows:
        cells = [r["suite"], str(r["function"]), _fmt(r["rate"][10])]
        for dim in (30, 100):
            ref = C_REF[dim].get(r["function"]) if r["suite"] == "cec2017" else None
            ours = r["rate"][dim]
            cells += [_fmt(ours), _fmt(ref)]
            if ref:
                q = ours / ref
                ratios[dim].append(q)
                cells.append(f"{q:.1f}x")
                if q < 1.0:
                    misses.append(f"F{r['function']} D={dim} ({q:.2f}x)")
            else:
                cells.append("")
        sp = r["axis"] / r["generic"]
        speedups.append((r["suite"], r["function"], sp))
        cells += [_fmt(r["axis"]), _fmt(r["generic"]), f"{sp:.1f}x"]
        lines.append("| " + " | ".join(cells) + " |")
    allq = ratios[30] + ratios[100]
    gm = math.exp(sum(map(math.log, allq)) / len(allq)) if allq else float("nan")
    gm30 = math.exp(sum(map(math.log, ratios[30])) / len(ratios[30])) if ratios[30] else float("nan")
    lines += [
        "",
        f"Against the C reference (CEC2017, the {len(allq)} function/dimension pairs with a "
        f"known C rate): geometric mean of our/C = {gm:.1f}x (D = 30 only: {gm30:.1f}x; "
        f"target >= 2x); every such function at least the C rate: "
        f"{'yes' if not misses else 'no, missed: ' + ', '.join(misses)}.",
        _axis_summary(speedups),
    ]
    return "\n".join(lines)


def _axis_summary(speedups):
    """The summary line of the axis columns from `(suite, function, speed-up)` triples."""
    slow = [f"{s} F{f} ({sp:.1f}x)" for s, f, sp in speedups if sp < 10.0]
    gm = math.exp(sum(math.log(sp) for *_, sp in speedups) / len(speedups))
    return (f"Structured axis path vs generic at D = 30: at least 10x for "
            f"{len(speedups) - len(slow)} of {len(speedups)} functions (geometric mean "
            f"{gm:.1f}x)" + (f"; below 10x: {', '.join(slow)}." if slow else "."))


def write_section(body):
    section = f"{START}\n## CEC throughput\n\n{body}\n{END}"
    text = DOC.read_text() if DOC.exists() else "# Benchmarks\n"
    if START in text and END in text:
        text = re.sub(re.escape(START) + r".*?" + re.escape(END), lambda m: section, text,
                      flags=re.S)
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text(text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=10_000)
    ap.add_argument("--axis-points", type=int, default=1410,
                    help="points per axis batch (default: 30 runs x 47 members, the batch "
                         "of 30 vmapped EDMO runs at N = 50)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--axis-repeats", type=int, default=9,
                    help="runs of each axis column (median)")
    ap.add_argument("--suites", default="cec2017,cec2020")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--axis-only", action="store_true",
                    help="measure only the D = 30 axis columns; print, write nothing")
    ap.add_argument("--functions", default="",
                    help="only these, e.g. 'cec2017:1,5;cec2020:3' (default: all)")
    args = ap.parse_args(argv)
    only = {}
    for item in filter(None, args.functions.split(";")):
        suite, _, fns = item.partition(":")
        only[suite] = [int(f) for f in fns.split(",")]
    rows = []
    for suite in only or args.suites.split(","):
        rows += measure(suite, args.batch, args.axis_points, args.repeats,
                        args.axis_repeats, only.get(suite), args.axis_only)
    if args.axis_only:
        print(_axis_summary([(r["suite"], r["function"], r["axis"] / r["generic"])
                             for r in rows]))
        return
    body = table(rows, args.batch, args.axis_points, args.repeats, args.axis_repeats)
    print(body)
    if not args.no_write:
        write_section(body)


if __name__ == "__main__":
    main()

"""bbob throughput: our batched float64 evaluation against cocoex, points per second.

    python benchmarks/bbob_throughput.py [--dim 20] [--batch 10000] [--repeats 5] [--no-write]

Every bbob function at one dimension (default D = 20), instance 1: a jitted
evaluation of `batch` points `(B, D) -> (B,)` in float64 after compilation, median
of `repeats` calls, against cocoex evaluating the same points one at a time from
Python (its C code behind one Python call per point: how a user of cocoex
evaluates a population), median of `repeats` passes over min(batch, 2000) points.
Then the separable f1-f5's structured finite differences (`axis_perturbations`, one
coordinate's term updated) against the generic 2D points, on 1000 points, called in
turn (`timing.alternating`). The tables go into docs/bbob.md between the
bbob_throughput markers.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import problems  # noqa: E402
from problems.bbob import FUNCTIONS  # noqa: E402
from problems.bbob.functions import SPECS, local  # noqa: E402
from problems.core import generic_axis_perturbations  # noqa: E402
from doc_sections import write_section  # noqa: E402  (benchmarks/)
from timing import alternating  # noqa: E402

DOC = Path(__file__).resolve().parents[1] / "docs" / "bbob.md"


def _median(call, repeats):
    call()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        call()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dim", type=int, default=20)
    ap.add_argument("--batch", type=int, default=10000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    import cocoex
    suite = cocoex.Suite("bbob", "instances: 1", f"dimensions: {args.dim}")
    x = np.random.default_rng(0).uniform(-5.0, 5.0, (args.batch, args.dim))
    xc = x[: min(args.batch, 2000)]
    evaluate = jax.jit(lambda p, x: p(x))
    rows = []
    for f in FUNCTIONS:
        p = problems.make("bbob", f, dim=args.dim)
        xj = jax.device_put(x)
        ours = args.batch / _median(lambda: jax.block_until_ready(evaluate(p, xj)), args.repeats)
        c = suite.get_problem_by_function_dimension_instance(f, args.dim, 1)
        theirs = len(xc) / _median(lambda: [c(xi) for xi in xc], args.repeats)
        c.free()
        rows.append((f, SPECS[f].title, ours, theirs))
        print(f"f{f}: {ours:.3g} vs {theirs:.3g} points/s", file=sys.stderr)
    body = [f"D = {args.dim}, instance 1, float64; ours: one jitted batch of {args.batch} "
            f"points, cocoex: one Python call per point; medians of {args.repeats} "
            f"(`python benchmarks/bbob_throughput.py`, {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} logical CPUs, JAX {jax.__version__}, {jax.devices()[0].platform}).",
            "", "| f | function | ours (points/s) | cocoex (points/s) | ratio |",
            "|---|---|---|---|---|"]
    for f, title, a, b in rows:
        body.append(f"| {f} | {title} | {a:.3g} | {b:.3g} | {a / b:.1f} |")
    ratios = [a / b for _, _, a, b in rows]
    body += ["", f"Median ratio {statistics.median(ratios):.1f} (from {min(ratios):.1f} to "
             f"{max(ratios):.1f})."]
    axis = jax.jit(lambda p, x, d: p.axis_perturbations(x, d))
    generic = jax.jit(lambda p, x, d: generic_axis_perturbations(p, x, d))
    xa, delta = jax.device_put(x[:1000]), np.full(args.dim, 1e-3)
    body += ["", f"Finite differences at D = {args.dim}, 1000 points (2D values each), "
             f"medians of {args.repeats} alternating calls:", "",
             "| f | structured (ms) | generic (ms) | speed-up |", "|---|---|---|---|"]
    for f in FUNCTIONS:
        if not local(SPECS[f]):
            continue
        p = problems.make("bbob", f, dim=args.dim)
        a, g = alternating([lambda: axis(p, xa, delta), lambda: generic(p, xa, delta)],
                           args.repeats)
        body.append(f"| {f} | {a * 1e3:.2f} | {g * 1e3:.2f} | {g / a:.1f} |")
    text = "\n".join(body) + "\n"
    print(text)
    if not args.no_write:
        write_section("bbob_throughput", "### Throughput against cocoex", text, DOC)
    return 0


if __name__ == "__main__":
    sys.exit(main())

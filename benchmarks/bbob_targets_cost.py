"""What recording bbob's targets costs a run: the same runs with the problem's targets
(COCO's 321 levels, every first hit recorded) and without (`targets=None`).

    python benchmarks/bbob_targets_cost.py [--dim 20] [--evals-per-dim 1000] [--repeats 5] [--no-write]

CMA-ES, L-SHADE and EDMO, one run each, jitted, on bbob f10 (ellipsoid) and f15
(rotated Rastrigin) at one dimension, instance 1, float64; the two programs are
called in turn after compilation (`timing.alternating`, medians of `repeats`), so
a change of the machine's load hits both alike. The results are equal but for the
hits (checked). The table goes into docs/bbob.md between the bbob_targets_cost markers.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import problems  # noqa: E402
from edmo_jax import algorithms  # noqa: E402
from doc_sections import write_section  # noqa: E402  (benchmarks/)
from timing import alternating  # noqa: E402

DOC = Path(__file__).resolve().parents[1] / "docs" / "bbob.md"
POPS = {"CMA-ES": lambda d: 4 + int(np.floor(3 * np.log(d))), "L-SHADE": lambda d: 18 * d,
        "EDMO": lambda d: 50}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dim", type=int, default=20)
    ap.add_argument("--evals-per-dim", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    d = args.dim
    rows = []
    for name, pop in POPS.items():
        algo = algorithms.get(name)
        cfg = algo.config(pop_size=pop(d), max_evals=args.evals_per_dim * d)
        run = jax.jit(lambda key, p: algo.run(key, p, cfg))
        for f in (10, 15):
            p = problems.make("bbob", f, dim=d)
            plain = p.replace(targets=None)
            key = jax.random.key(0)
            a, b = run(key, p), run(key, plain)
            assert float(a.best_fitness) == float(b.best_fitness)
            with_t, without = alternating(
                [lambda: jax.block_until_ready(run(key, p)),
                 lambda: jax.block_until_ready(run(key, plain))], args.repeats)
            rows.append((name, f, with_t, without, int((np.asarray(a.target_evals) > 0).sum())))
            print(rows[-1], file=sys.stderr)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, cwd=DOC.parent).stdout.strip() or "unknown"
    body = [f"D = {d}, {args.evals_per_dim} x D evaluations, one run, jitted, medians of "
            f"{args.repeats} alternating calls (`python benchmarks/bbob_targets_cost.py` at "
            f"commit {commit}, "
            f"{platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs, "
            f"JAX {jax.__version__}, {jax.devices()[0].platform}).", "",
            "| algorithm | f | with targets (ms) | without (ms) | ratio | targets reached |",
            "|---|---|---|---|---|---|"]
    for name, f, a, b, n in rows:
        body.append(f"| {name} | {f} | {a * 1e3:.1f} | {b * 1e3:.1f} | {a / b:.2f} | {n} |")
    text = "\n".join(body) + "\n"
    print(text)
    if not args.no_write:
        write_section("bbob_targets_cost", "### What recording the targets costs", text, DOC)
    return 0


if __name__ == "__main__":
    sys.exit(main())

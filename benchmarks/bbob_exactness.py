"""problems.make("bbob", ...) against cocoex over the whole grid, per function.

    python benchmarks/bbob_exactness.py            # prints the table, writes it into docs/bbob.md
    python benchmarks/bbob_exactness.py --no-write

Every function in every dimension of COCO's suite (2, 3, 5, 10, 20, 40), instances
1-15, the points of tests/test_bbob.py (8 uniform in [-5, 5]^D, 2 in [-6, 6]^D, COCO's
optimum, 1e-8 and 1e-3 from it), evaluated by a plainly jitted batch in float64 and
by cocoex. Per function: the largest difference relative to the terms COCO adds,
`|ours - coco| / (|f - fopt| + |fopt|)` (what tests/test_bbob.py bounds), the largest
relative to `|f|`, and, as a measure of what float64 allows, the largest change of
COCO's own value when every coordinate of x moves by one ulp, relative to the same
terms (its median over the points is given too: the rotated functions' values move
at that scale from any reordering of their sums). 2160 problems, about a minute on
one core.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import problems  # noqa: E402
from problems.bbob import DIMS, FUNCTIONS, best_parameter  # noqa: E402
from problems.bbob.functions import SPECS  # noqa: E402
from doc_sections import write_section  # noqa: E402  (benchmarks/)

DOC = Path(__file__).resolve().parents[1] / "docs" / "bbob.md"


def points(function, dim, instance):
    """The points of tests/test_bbob.py."""
    rng = np.random.default_rng([function, dim, instance])
    best = best_parameter(function, dim, instance)
    return np.vstack([rng.uniform(-5.0, 5.0, (8, dim)), rng.uniform(-6.0, 6.0, (2, dim)),
                      best, best + 1e-8 * rng.normal(size=dim),
                      best + 1e-3 * rng.normal(size=dim)])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--instances", type=int, default=15, help="instances 1..N (default 15)")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args(argv)
    import cocoex
    suite = cocoex.Suite("bbob", f"instances: 1-{args.instances}",
                         "dimensions: 2,3,5,10,20,40")
    evaluate = jax.jit(lambda p, x: p(x))
    t0 = time.perf_counter()
    rows = []
    for f in FUNCTIONS:
        scaled, rel, ulp = [], [], []
        for d in DIMS:
            for i in range(1, args.instances + 1):
                p = problems.make("bbob", f, dim=d, instance=i)
                x = points(f, d, i)
                ours = np.asarray(evaluate(p.replace(name="bbob", optimum=None), x))
                c = suite.get_problem_by_function_dimension_instance(f, d, i)
                ref = np.array([c(xi) for xi in x])
                moved = np.array([c(np.nextafter(xi, np.where(np.arange(d) % 2, np.inf, -np.inf)))
                                  for xi in x])
                c.free()
                scale = np.abs(ref - p.optimum) + abs(p.optimum)
                scaled.append(np.abs(ours - ref) / scale)
                rel.append(np.abs(ours - ref) / np.abs(ref))
                ulp.append(np.abs(moved - ref) / scale)
        scaled, rel, ulp = (np.concatenate(a) for a in (scaled, rel, ulp))
        rows.append((f, SPECS[f].title, scaled.max(), rel.max(), ulp.max(), np.median(ulp)))
        print(f"f{f}: {scaled.max():.1e} {rel.max():.1e} {ulp.max():.1e}", file=sys.stderr)
    wall = time.perf_counter() - t0
    n = len(DIMS) * args.instances
    body = [f"Every function at D in {{{', '.join(map(str, DIMS))}}}, instances "
            f"1-{args.instances} ({n} problems each), 13 points a problem "
            f"(`python benchmarks/bbob_exactness.py`, {wall:.0f} s). Columns: the largest "
            "`|ours - COCO| / (|f - fopt| + |fopt|)`; the largest `|ours - COCO| / |f|`; "
            "the largest and the median change of COCO's own value when x moves by one "
            "ulp per coordinate, relative to `|f - fopt| + |fopt|`.", "",
            "| f | function | vs COCO, of the terms | vs COCO, of f | COCO, 1 ulp of x (max) "
            "| (median) |", "|---|---|---|---|---|---|"]
    for f, title, a, b, c, m in rows:
        body.append(f"| {f} | {title} | {a:.1e} | {b:.1e} | {c:.1e} | {m:.1e} |")
    text = "\n".join(body) + "\n"
    print(text)
    if not args.no_write:
        write_section("bbob_exactness", "### Agreement measured per function", text, DOC)
        print(f"written: {DOC}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""One part of a preset's sweep, computed on its own: only the cells of the given
functions (and/or algorithm labels), into a results directory of the whole preset's
spec, so that the parts' archives merge into the preset's report.

    python scripts/results/preset_part.py --preset cec-budget-cec2017-d30 \
        --functions 1 3 4 --out DIR
    edmo report DIR --partial                    # this part's report and archive.npz
    edmo merge PART/archive.npz DIR2 --out ALL   # later: the parts joined
    edmo report ALL

The spec is the preset's own (the same run keys, programs and results as
`edmo bench --preset NAME`, cell for cell); a preset too long for one sitting is
computed a few functions at a time, each part resumable as any sweep, and
`edmo merge` refuses parts of another spec or a cell computed twice with other
results. Within one call the cells go program by program (algorithm by algorithm),
so a call stopped midway may finish no function: one function per call keeps every
finished call a whole function for `edmo report --partial`. Float64 unless
`--float32`, and JAX's persistent compilation cache, as `edmo bench`. Bad input is a
one-line error before anything is written.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", required=True, help="a preset of `edmo bench --preset`")
    ap.add_argument("--functions", type=int, nargs="+", help="the functions of this part")
    ap.add_argument("--algorithms", nargs="+", help="the algorithm labels of this part")
    ap.add_argument("--out", required=True, help="the part's results directory")
    ap.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    ap.add_argument("--float32", action="store_true",
                    help="compute in float32 (default: float64, as `edmo bench`)")
    args = ap.parse_args(argv)
    if args.functions is None and args.algorithms is None:
        ap.error("name the part: --functions and/or --algorithms (the whole preset is "
                 "`edmo bench --preset NAME`)")
    from edmo_jax import cli
    from edmo_jax.experiments import execute, protocols
    cli.setup_jax(args)  # float64 and the compilation cache, as `edmo bench` (the spec's x64)
    try:
        sweep = protocols.get(args.preset)
        execute.run(sweep, args.out, functions=args.functions, labels=args.algorithms,
                    progress=not args.quiet)
    except ValueError as e:
        ap.exit(2, f"{ap.prog}: error: {str(e).splitlines()[0]}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Time of `report.build` (tables and PNG + PDF plots) on a results directory, with
each figure's layout computed once for its first format (`plots.save`, today) against
computed again for every format.

    edmo run --out /tmp/run                  # any results directory
    python benchmarks/report_time.py /tmp/run --repeats 3

The two forms are built in turn into new directories, after one untimed build of
each; medians of `--repeats`.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import tempfile
import time

import matplotlib

matplotlib.use("Agg")

from edmo_jax.experiments import plots, report  # noqa: E402


def _save_relayout(fig, stem, formats=("png", "pdf"), dpi=110):
    """`plots.save` as it was: the layout engine runs again for every format."""
    os.makedirs(os.path.dirname(stem) or ".", exist_ok=True)
    paths = [f"{stem}.{fmt}" for fmt in formats]
    for path in paths:
        fig.savefig(path, dpi=dpi)
    plots.plt.close(fig)
    return paths


@contextlib.contextmanager
def form(name):
    saved = plots.save
    if name == "relayout":
        plots.save = _save_relayout
    try:
        yield
    finally:
        plots.save = saved


def build(results, name) -> float:
    with form(name):
        t0 = time.perf_counter()
        report.build(results, out=tempfile.mkdtemp(prefix="edmo-report-"), plots=True)
        return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    names = ("relayout", "once")
    for name in names:
        build(args.results, name)
    times = {name: [] for name in names}
    for _ in range(args.repeats):
        for name in names:
            times[name].append(build(args.results, name))
    med = {name: statistics.median(t) for name, t in times.items()}
    print(f"report.build of {args.results}, median of {args.repeats}: layout for every format "
          f"{med['relayout']:.2f} s, once per figure {med['once']:.2f} s "
          f"({med['relayout'] / med['once']:.2f}x)")


if __name__ == "__main__":
    main()

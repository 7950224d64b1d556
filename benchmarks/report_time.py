"""Time of `report.build` (tables and PNG + PDF plots) on a results directory, today's
`plots` against two earlier forms: each figure's layout computed again for every
format (`relayout`), and the titles placed by matplotlib's automatic placement, which
measures every tick label of the figure again at each draw (`auto-titles`).

    edmo run --out /tmp/run                  # any results directory
    python benchmarks/report_time.py /tmp/run --repeats 3

The forms are built in turn into new directories, after one untimed build of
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


def _auto_title(ax, text):
    """`plots._set_title` as it was: matplotlib places the title itself."""
    ax.set_title(text)


@contextlib.contextmanager
def form(name):
    saved = plots.save, plots._set_title
    if name == "relayout":
        plots.save, plots._set_title = _save_relayout, _auto_title
    elif name == "auto-titles":
        plots._set_title = _auto_title
    try:
        yield
    finally:
        plots.save, plots._set_title = saved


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
    names = ("relayout", "auto-titles", "today")
    for name in names:
        build(args.results, name)
    times = {name: [] for name in names}
    for _ in range(args.repeats):
        for name in names:
            times[name].append(build(args.results, name))
    med = {name: statistics.median(t) for name, t in times.items()}
    print(f"report.build of {args.results}, median of {args.repeats}: layout for every format "
          f"{med['relayout']:.2f} s, layout once and titles placed by matplotlib "
          f"{med['auto-titles']:.2f} s, today (titles at a fixed height) {med['today']:.2f} s "
          f"({med['auto-titles'] / med['today']:.2f}x)")


if __name__ == "__main__":
    main()

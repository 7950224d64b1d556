"""Figures of sweep results with matplotlib (Agg backend, set here, on import of
this module only): convergence curves, box plots of final errors, Friedman ranks.

Every function returns a `matplotlib.figure.Figure`; `save(fig, path_stem)` writes
`<stem>.png` and `<stem>.pdf`.

Convergence curves show the median over runs of the best-so-far error `f - f*`
after each iteration and its interquartile band, on a log scale, against
iterations or against evaluations (the median over runs of the cumulative count
at each iteration), at the iterations the archive keeps (`archive.BAND_POINTS`,
every iteration of a shorter run); a `sweep.Results` is drawn through its
archive. Errors below 1e-8 are drawn at 1e-8 (the CEC convention counts them as
zero).
"""

from __future__ import annotations

import io
import math
import os
from typing import Optional, Sequence

# No matplotlib.use() here: importing a library must not change a global backend
# (it would turn off inline figures in Jupyter). Without a display, matplotlib
# picks a non-interactive backend by itself; the `edmo` CLI selects Agg.
import matplotlib.pyplot as plt
import numpy as np

from edmo_jax.experiments import archive, files

FLOOR = 1e-8
XAXES = ("iterations", "evaluations")


def _title(results, function: int, dim: int) -> str:
    return f"{results.suite.upper()} F{function}, D = {dim}"


def _set_title(ax, text: str) -> None:
    # y given, so matplotlib does not measure every tick label of the figure again
    # to see whether the title must move up (nothing is drawn above these axes: the
    # same pixels, drawn faster; docs/benchmarks.md).
    ax.set_title(text, y=1.0)


def _labels(results, labels, function, dim):
    labels = list(labels or results.labels)
    return [a for a in labels if results.has(a, function, dim)]


def _draw_convergence(ax, results, function: int, dim: int, x: str, labels, legend=True):
    if x not in XAXES:
        raise ValueError(f"x must be one of {XAXES}, got {x!r}")
    for a in _labels(results, labels, function, dim):
        # The band the report's archive keeps (results or archive alike).
        it, evals, *band = archive.of(results).band(a, function, dim)
        q25, med, q75 = (np.maximum(q, FLOOR) for q in band)
        xs = it if x == "iterations" else evals
        (line,) = ax.plot(xs, med, label=a, lw=1.4)
        ax.fill_between(xs, q25, q75, color=line.get_color(), alpha=0.2, lw=0)
    ax.set_yscale("log")
    ax.set_xlabel("iteration" if x == "iterations" else "function evaluations")
    ax.set_ylabel("error f - f* (median, IQR)")
    _set_title(ax, _title(results, function, dim))
    ax.grid(True, which="major", alpha=0.3)
    if legend:
        ax.legend(fontsize="small")


def convergence(results, function: int, dim: int, x: str = "iterations",
                labels: Optional[Sequence[str]] = None):
    """Median and interquartile band of the error over runs, one line per algorithm."""
    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    _draw_convergence(ax, results, function, dim, x, labels)
    return fig


def _grid(n: int, width: float = 3.6, height: float = 2.9, max_cols: int = 5):
    cols = min(n, max_cols)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows),
                             layout="constrained", squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def convergence_grid(results, dim: int, x: str = "iterations",
                     functions: Optional[Sequence[int]] = None,
                     labels: Optional[Sequence[str]] = None):
    """`convergence` of several functions in one figure, one shared legend."""
    fns = list(functions or results.functions)
    fig, axes = _grid(len(fns))
    for ax, f in zip(axes, fns):
        _draw_convergence(ax, results, f, dim, x, labels, legend=False)
        ax.set_ylabel("error (median, IQR)" if ax is axes[0] else "")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncols=min(len(names), 8),
               fontsize="small")
    return fig


def _draw_box(ax, results, function: int, dim: int, labels):
    names = _labels(results, labels, function, dim)
    data = [np.maximum(results.errors(a, function, dim), FLOOR) for a in names]
    ax.boxplot(data, tick_labels=names, showfliers=True)
    ax.set_yscale("log")
    ax.set_ylabel("final error f - f*")
    _set_title(ax, _title(results, function, dim))
    _rotate(ax)
    ax.grid(True, axis="y", alpha=0.3)


def boxplot(results, function: int, dim: int, labels: Optional[Sequence[str]] = None):
    """Final errors over runs, one box per algorithm (log scale)."""
    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    _draw_box(ax, results, function, dim, labels)
    return fig


def boxplot_grid(results, dim: int, functions: Optional[Sequence[int]] = None,
                 labels: Optional[Sequence[str]] = None):
    fns = list(functions or results.functions)
    fig, axes = _grid(len(fns), height=3.2)
    for ax, f in zip(axes, fns):
        _draw_box(ax, results, f, dim, labels)
    return fig


def friedman_bar(labels: Sequence[str], mean_ranks: Sequence[float], title: str = ""):
    """Friedman mean rank per algorithm (lower is better), best first."""
    order = np.argsort(np.asarray(mean_ranks, float), kind="stable")
    names = [labels[i] for i in order]
    values = [float(mean_ranks[i]) for i in order]
    fig, ax = plt.subplots(figsize=(max(4.0, 0.7 * len(names) + 2), 3.5), layout="constrained")
    bars = ax.bar(names, values, color="tab:blue")
    bars[0].set_color("tab:orange")
    for b, v in zip(bars, values):
        ax.annotate(f"{v:.2f}", (b.get_x() + b.get_width() / 2, v), ha="center",
                    va="bottom", fontsize="small")
    ax.set_xlabel("algorithm")
    ax.set_ylabel("Friedman mean rank")
    _set_title(ax, title or "Friedman mean rank (lower is better)")
    _rotate(ax)
    return fig


def _rotate(ax):
    for label in ax.get_xticklabels():
        label.set_rotation(40)
        label.set_horizontalalignment("right")
        label.set_fontsize("small")


def check_formats(formats: Sequence[str]) -> None:
    """The figure formats are ones matplotlib writes (one-line ValueError naming them)."""
    from matplotlib.figure import Figure
    valid = sorted(Figure().canvas.get_supported_filetypes())
    bad = [f for f in formats if f not in valid]
    if bad or not formats:
        raise ValueError(f"figure formats {bad or list(formats)}: not formats matplotlib "
                         f"writes; valid: {valid}")


def save(fig, stem: str, formats: Sequence[str] = ("png", "pdf"), dpi: int = 110,
         root: Optional[str] = None) -> list:
    """Write `fig` as `<stem>.<fmt>` for each format (`files.write`: inside `root`,
    default the stem's folder, atomically, never through a link); returns the paths.

    The layout is computed for the first format and kept for the others: the
    constrained layout measures every tick label again at each draw
    (docs/benchmarks.md)."""
    root = root if root is not None else (os.path.dirname(stem) or ".")
    paths = []
    for fmt in formats:
        path = f"{stem}.{fmt}"
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=dpi)
        paths.append(files.write(path, buf.getvalue(), root))
        fig.set_layout_engine("none")  # the axes keep the positions just computed
    plt.close(fig)
    return paths

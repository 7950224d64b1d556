"""Figures: axes, scales and legends of the matplotlib Figure objects; files written."""

import os

import numpy as np
import pytest

from edmo_jax.experiments import sweep as ex
from edmo_jax.experiments import plots
from test_experiment_helpers import fake_results


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return ex.load(fake_results(tmp_path_factory.mktemp("fake")))


def test_convergence_iterations(results):
    fig = plots.convergence(results, 1, 3)
    (ax,) = fig.axes
    assert ax.get_yscale() == "log"
    assert ax.get_xlabel() == "iteration"
    assert "median" in ax.get_ylabel() and "IQR" in ax.get_ylabel()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["EDMO", "DMO", "PSO"]
    lines = ax.get_lines()
    assert len(lines) == 3 and len(ax.collections) == 3  # a band per algorithm
    x, y = lines[0].get_data()
    np.testing.assert_array_equal(x, np.arange(1, 7))
    err = results.cell("EDMO", 1, 3)[0]["curve"] - 100.0
    np.testing.assert_allclose(y, np.median(err, axis=0))
    assert ax.get_title() == "TINY F1, D = 3"


def test_convergence_evaluations_and_grid(results):
    fig = plots.convergence(results, 2, 3, x="evaluations", labels=["PSO", "EDMO"])
    (ax,) = fig.axes
    assert ax.get_xlabel() == "function evaluations"
    np.testing.assert_array_equal(ax.get_lines()[0].get_data()[0], np.arange(1, 7) * 10)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["PSO", "EDMO"]
    grid = plots.convergence_grid(results, 3)
    visible = [a for a in grid.axes if a.get_visible()]
    assert len(visible) == 2 and all(a.get_yscale() == "log" for a in visible)
    assert [t.get_text() for t in grid.legends[0].get_texts()] == ["EDMO", "DMO", "PSO"]
    with pytest.raises(ValueError, match="x must be"):
        plots.convergence(results, 1, 3, x="time")


def test_boxplot(results):
    fig = plots.boxplot(results, 1, 3)
    (ax,) = fig.axes
    assert ax.get_yscale() == "log"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["EDMO", "DMO", "PSO"]
    assert ax.get_ylabel() == "final error f - f*"
    assert len(plots.boxplot_grid(results, 3).axes) == 2


def test_friedman_bar_and_save(tmp_path):
    fig = plots.friedman_bar(["A", "B", "C"], [2.5, 1.0, 2.5])
    (ax,) = fig.axes
    assert [t.get_text() for t in ax.get_xticklabels()] == ["B", "A", "C"]  # best first
    assert [p.get_height() for p in ax.patches] == [1.0, 2.5, 2.5]
    assert ax.get_ylabel() == "Friedman mean rank"
    paths = plots.save(fig, str(tmp_path / "sub" / "fr"))
    assert [os.path.basename(p) for p in paths] == ["fr.png", "fr.pdf"]
    assert all(os.path.getsize(p) > 1000 for p in paths)
    assert open(paths[0], "rb").read(4) == b"\x89PNG"
    assert open(paths[1], "rb").read(4) == b"%PDF"


@pytest.mark.parametrize("draw", ["convergence_grid", "boxplot_grid", "friedman_bar"])
def test_titles_sit_where_matplotlib_would_place_them(results, draw):
    """The titles' fixed height (set so that a draw does not measure every tick
    label again) is the one matplotlib's automatic placement gives these axes."""
    import matplotlib.pyplot as plt

    def figure():
        if draw == "friedman_bar":
            return plots.friedman_bar(["A", "B", "C"], [2.5, 1.0, 2.5])
        return getattr(plots, draw)(results, 3)

    fixed, auto = figure(), figure()
    for ax in auto.axes:
        ax._autotitlepos = True  # matplotlib's own placement
    pixels = []
    for fig in (fixed, auto):
        fig.canvas.draw()
        pixels.append(np.asarray(fig.canvas.buffer_rgba()).copy())
        plt.close(fig)
    assert all(not ax._autotitlepos for ax in fixed.axes if ax.get_visible())
    np.testing.assert_array_equal(pixels[0], pixels[1])

"""The paper's Tables 2, 5, 6, 7 as transcribed (paper_tables.py), and their parser
(scripts/transcribe_paper_tables.py)."""

import importlib.util
import os

import pytest

from edmo_jax.experiments import paper_tables as P
from edmo_jax.experiments import report
from edmo_jax.experiments.protocols import PAPER_ALGORITHMS

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_spec = importlib.util.spec_from_file_location(
    "transcribe_paper_tables", os.path.join(ROOT, "scripts", "transcribe_paper_tables.py"))
T = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(T)

CEC2017 = (1,) + tuple(range(3, 31))
CEC2020 = tuple(range(1, 11))
PAPER = T.default_paper()
needs_paper = pytest.mark.skipif(not PAPER.exists(),
                                 reason=f"the paper's text is not here ({PAPER})")


@needs_paper
def test_module_is_the_parse_of_the_paper():
    tables = T.parse(PAPER.read_text(encoding="utf-8"))
    for t in tables.values():
        assert getattr(P, t["name"]) == t["values"], t["name"]
    for n in (5, 6, 7):
        assert P.FRIEDMAN[tables[n]["suite"], tables[n]["dim"]] == tables[n]["friedman"]
    # the module is exactly what the script writes (no hand edits)
    with open(T.MODULE, encoding="utf-8") as fh:
        assert fh.read() == T.render(tables)


@pytest.mark.parametrize("key,functions", [(("cec2017", 30), CEC2017),
                                           (("cec2017", 100), CEC2017),
                                           (("cec2020", 10), CEC2020)])
def test_every_paper_algorithm_has_every_function(key, functions):
    name, table = P.TABLES[key]
    assert set(table) == set(PAPER_ALGORITHMS) | {"CO_DWO"}, name
    for label in table:
        assert tuple(sorted(table[label])) == functions, (name, label)
        assert all(std >= 0 and ave > 0 for ave, std in table[label].values())
    fr = P.FRIEDMAN[key]
    assert set(fr["Friedman average"]) == set(table)
    assert sorted(fr["Overall Rank"].values()) == list(range(1, 16))


def test_spot_checks_by_hand():
    """Read off the paper's text by hand (line numbers of
    ../shared/seed/000_c3395bbc0ff9b26d.txt); the columns are QANA SMO IAO CMA_ES LSHADE
    LSHADE_cnEpSin GSA IPO MSMA GWCA OMA DMO CO_DWO BDMSAO EDMO."""
    t5, t6, t7 = P.CEC2017_D30, P.CEC2017_D100, P.CEC2020_D10
    # Table 5
    assert t5["IPO"][1][0] == 1.8032e3        # line 487, F1 Ave, 8th column
    assert t5["CO_DWO"][3][1] == 2.3153e4     # line 490, F3 Std, 13th column
    assert t5["BDMSAO"][30][0] == 2.4727e5    # line 548, F30 Ave, 14th column
    # Table 6
    assert t6["CMA-ES"][5][0] == 1.0934e3     # line 565, F5 Ave, 4th column (bold)
    assert t6["MSMA"][11][1] == 9.1081e4      # line 578, F11 Std, 9th column
    assert t6["OMA"][26][1] == 7.6682e8       # line 613, F26 Std, 11th column
    # Table 7
    assert t7["GWCA"][1][1] == 1.2103e1       # line 632, F1 Std, 10th column (bold)
    assert t7["IAO"][5][0] == 1.7557e3        # line 639, F5 Ave, 3rd column
    assert t7["GSA"][10][1] == 2.3491e0       # line 650, F10 Std, 7th column (bold)
    # Friedman rows: line 551 (Table 5 overall rank), line 622 (Table 6 average)
    assert P.FRIEDMAN["cec2017", 30]["Overall Rank"]["QANA"] == 2
    assert P.FRIEDMAN["cec2017", 100]["Friedman average"]["SMO"] == 7.45


def test_table6_defect_is_as_documented():
    """The docstring's claim: Table 6's F27-F30 rows repeat F1, F3, F4, F5."""
    t6 = P.CEC2017_D100
    assert all([t6[a][f] for f in (27, 28, 29, 30)] == [t6[a][f] for f in (1, 3, 4, 5)]
               for a in t6)
    assert not any([P.CEC2017_D30[a][f] for f in (27, 28, 29, 30)] ==
                   [P.CEC2017_D30[a][f] for f in (1, 3, 4, 5)] for a in P.CEC2017_D30)


SMALL = """Table 5. Test results for CEC2017 (d=30).

| ID | Metric | CMA_ES | EDMO |
|---|---|---|---|
| CEC2017-F1 | Ave | **1.0000E+02** | 2.5000E+03 |
| | Std | 1.0000E-01 | **2.0000E+00** |

| ID | Metric | CMA_ES | EDMO |
|---|---|---|---|
| CEC2017-F3 | Ave | 3.5000E+02 | 3.0100E+02 |
|  | Std | 5.0000E+00 | 1.0000E+00 |
| Friedman average |  | 1.50 | **1.50** |
| Overall Rank |  | 1 | **1** |

Next paragraph.
"""


def test_parser_reads_halves_and_bold():
    t = T.parse_table(SMALL.splitlines(), 5, "cec2017")
    assert t["values"] == {"CMA-ES": {1: (100.0, 0.1), 3: (350.0, 5.0)},
                           "EDMO": {1: (2500.0, 2.0), 3: (301.0, 1.0)}}
    assert t["friedman"] == {"Friedman average": {"CMA-ES": 1.5, "EDMO": 1.5},
                             "Overall Rank": {"CMA-ES": 1, "EDMO": 1}}
    assert t["lines"]["EDMO", 3] == 10


@pytest.mark.parametrize("edit,match", [
    (("| | Std | 1.0000E-01 | **2.0000E+00** |\n", ""), "has no Std row"),
    (("2.5000E+03", "2.5e3"), "not a number"),
    (("| CEC2017-F3 | Ave | 3.5000E+02 | 3.0100E+02 |",
      "| CEC2017-F3 | Ave | 3.5000E+02 |"), "expected 4 cells"),
    (("| ID | Metric | CMA_ES | EDMO |\n|---|---|---|---|\n| CEC2017-F3",
      "| ID | Metric | EDMO | CMA_ES |\n|---|---|---|---|\n| CEC2017-F3"), "header changes"),
    (("CMA_ES | EDMO |\n|---|---|---|---|\n| CEC2017-F1", "XYZ | EDMO |\n|---|---|---|---|\n"
      "| CEC2017-F1"), "unknown column"),
    (("CEC2017-F3", "CEC2017-F1"), "appears twice"),
])
def test_parser_refuses_what_it_does_not_expect(edit, match):
    bad = SMALL.replace(*edit)
    assert bad != SMALL
    with pytest.raises(ValueError, match=match):
        T.parse_table(bad.splitlines(), 5, "cec2017")


# ------------------------------------------------------------ report.paper_comparison
def _sweep_with_errors(root, suite, dim, errors, runs=30, pop_size=50, max_iters=500):
    """A results directory written through the store: algorithm a's runs on function f
    all end at error errors[a][f] (f = f* + error, f* from the registry)."""
    import numpy as np
    import problems
    from edmo_jax.experiments import sweep as ex
    labels = tuple(errors)
    functions = tuple(sorted({f for e in errors.values() for f in e}))
    sweep = ex.Sweep(suite=suite, algorithms=labels, dims=(dim,), functions=functions,
                     runs=runs, budget=ex.Budget(pop_size=pop_size, max_iters=max_iters),
                     seed=0, reference=labels[0])
    store = ex.Store.open(str(root), sweep)
    for cell in sweep.cells():
        opt = problems.make(suite, cell.function, dim).optimum
        final = np.full(runs, opt + errors[cell.label][cell.function])
        curve = np.repeat(final[:, None], 3, axis=1)
        arrays = {"best_fitness": final, "best_position": np.zeros((runs, dim)),
                  "curve": curve, "evals": np.tile([10, 20, 30], (runs, 1)),
                  "n_evals": np.full(runs, 30), "evals_by_phase": np.ones((runs, 1)),
                  "initial_best": curve[:, 0], "n_nonfinite": np.zeros(runs, int),
                  "key_data": ex.run_keys(0, suite, cell.function, dim, runs)}
        meta = {"cell": cell.id, "label": cell.label, "suite": suite,
                "function": cell.function, "dim": dim, "optimum": opt, "runs": runs,
                "n_evals": {"min": 30, "max": 30, "mean": 30.0},
                "compile_s": 1.0, "run_s": 0.5}
        store.write_cell(cell, arrays, meta)
    return ex.load(str(root))


def _row(text, label, function):
    """The cells of the detail row of (label, function)."""
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[:2] == [label, function]:
            return cells
    raise AssertionError(f"no row {label} {function}")


def _summary(text, label):
    """The cells of `label`'s row of the summary table (median ratio first)."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines)
                 if line.startswith("| Algorithm | median ours/paper | ours lower | within"))
    for line in lines[start + 2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] == label:
            return cells
    raise AssertionError(f"no summary row {label}")


def test_paper_error_and_ratio():
    # the paper prints 5 significant digits: 9.0000E+02 is 900 to within 0.005
    assert report.paper_error(900.0, 900.0) == (0.0, 0.005)
    err, res = report.paper_error(719.16, 700.0)
    assert err == pytest.approx(19.16) and res == pytest.approx(0.005)
    assert report.paper_ratio(38.32, 19.16, 0.005)[:2] == (pytest.approx(2.0), True)
    assert report.paper_ratio(191.7, 19.16, 0.005)[1] is False      # just over 10x
    assert report.paper_ratio(1.9, 19.16, 0.005)[1] is False        # just under 1/10
    assert report.paper_ratio(1.92, 19.16, 0.005)[1] is True
    # a paper error at f* to printed precision: no ratio; agreement below 10 x 0.005
    assert report.paper_ratio(0.04, 0.0, 0.005)[:2] == (None, True)
    assert report.paper_ratio(0.06, 0.0, 0.005)[:2] == (None, False)
    # below f* (Table 6's F27-F29): no verdict
    assert report.paper_ratio(1.0, -2071.35, 0.005) == (None, None, "paper below f*")


@pytest.fixture(scope="module")
def cec2020(tmp_path_factory):
    # Table 7: EDMO F3 719.16, F4 1900.8, F5 1724.0; GSA F3 727.56, F4 1904.4, F5 393620
    return _sweep_with_errors(tmp_path_factory.mktemp("c20"), "cec2020", 10, {
        "EDMO": {1: 1e-3, 3: 2 * 19.16, 4: 0.2, 5: 480.0},    # ratios 2, 0.25, 20
        "GSA": {1: 1.0, 3: 2756.0, 4: 0.22, 5: 391920.0},     # ratios 100, 0.05, 1
        "PSO": {1: 1.0, 3: 1.0, 4: 1.0, 5: 1.0}})             # not in the paper


def test_comparison_on_errors_with_ratios_and_flag(cec2020):
    text = report.paper_comparison(cec2020, 10)
    assert "Table 7" in text and "| PSO |" not in text
    f3 = _row(text, "EDMO", "CEC2020-F3")
    assert f3[2:5] == [report.fmt(38.32), report.fmt(719.16 - 700.0), "2"]
    assert _row(text, "EDMO", "CEC2020-F5")[4] == "**20**"          # more than 10x: bold
    assert _row(text, "GSA", "CEC2020-F4")[2:5] == [report.fmt(0.22), report.fmt(4.4),
                                                    "**0.05**"]
    assert "7.1916E+02" not in text  # never the biased f
    # F1 is a suspect row of Table 7: shown, not counted
    assert _row(text, "EDMO", "CEC2020-F1")[5] == "suspect row"
    edmo, gsa = _summary(text, "EDMO"), _summary(text, "GSA")
    assert edmo[1:4] == ["2", "1 of 3", "2 of 3"] and edmo[-1] == ""  # median, lower, within
    assert gsa[1] == "1" and gsa[3] == "1 of 3"
    assert gsa[6] == "11.04"    # the paper's own Friedman average
    assert gsa[-1] == "**ours differs by more than 10x on 2 of 3: to investigate**"
    assert "Caution" not in text  # N = 50, T = 500, 30 runs: the paper's protocol


def test_comparison_of_any_subset(tmp_path):
    res = _sweep_with_errors(tmp_path / "one", "cec2017", 30, {"CMA-ES": {9: 0.06, 4: 20.0}},
                             runs=2, pop_size=10, max_iters=3)
    text = report.paper_comparison(res, 30)
    assert "Caution" in text and "Table 5" in text
    # Table 5 prints CMA-ES F9 as 9.0000E+02: at f* to 0.005, and 0.06 > 10 x 0.005
    assert _row(text, "CMA-ES", "CEC2017-F9")[4:] == ["**—**", "paper at f* (to 5E-03)"]
    assert _row(text, "CMA-ES", "CEC2017-F4")[2:5] == [report.fmt(20.0), report.fmt(23.3),
                                                       "0.858"]
    cma = _summary(text, "CMA-ES")
    assert cma[3] == "1 of 2" and cma[-1] == ""   # one of two is not most
    none = _sweep_with_errors(tmp_path / "none", "cec2017", 30, {"PSO": {4: 1.0}}, runs=2,
                              pop_size=10, max_iters=3)
    assert report.paper_comparison(none, 30) is None

"""Reports: the paper's table layout in Markdown, CSV and LaTeX; report.build."""

import csv
import io
import os

import pytest

from edmo_jax.experiments import sweep as ex
from edmo_jax.experiments import report
from test_experiment_helpers import fake_results


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return fake_results(tmp_path_factory.mktemp("fake"))


def test_main_table_layout(root):
    res = ex.load(root)
    t = report.main_table(res, 3)
    assert t.header == ["Function", "Metric", "EDMO", "DMO", "PSO"]
    firsts = [r[0] for r in t.rows]
    assert firsts == ["TINY-F1", "", "TINY-F2", "", "Friedman mean rank", "Overall rank",
                      "+/=/- (signed-rank)", "+/=/- (rank-sum)", "+/=/- (signed-rank)",
                      "Evaluations per run", "Evaluations compared"]
    assert [r[1] for r in t.rows[:4]] == ["Ave", "Std", "Ave", "Std"]
    # every verdict names its budget; the evaluations each spent are beside them
    assert [r[1] for r in t.rows[4:]] == ["equal iterations (T = 6)"] * 4 + [
        "equal evaluations", "median", "equal evaluations, median"]
    assert t.rows[8][2] == ["—", "2/0/0", "2/0/0"] and t.rows[9][2] == ["60"] * 3
    assert t.rows[10][2] == ["—", "56", "56"]  # the last grid count <= 60: 10 ** (7 / 4)
    ave = t.rows[0]
    assert ave[3] == [True, False, False]  # EDMO has the lowest mean: bold
    assert ave[2][0] == report.fmt(res.errors("EDMO", 1, 3).mean())
    assert t.rows[4][2] == ["1.00", "2.00", "3.00"] and t.rows[5][2] == ["1", "2", "3"]
    assert t.rows[6][2] == ["—", "2/0/0", "2/0/0"]  # errors of EDMO < DMO < PSO in every run

    md = t.markdown()
    assert "| TINY-F1 | Ave | **" in md
    tex = t.latex()
    assert r"\toprule" in tex and r"\midrule" in tex and r"\bottomrule" in tex
    assert r"\textbf{" in tex and r"+/=/- (signed-rank)" in tex
    rows = list(csv.reader(io.StringIO(t.csv())))
    assert rows[0] == t.header and len(rows) == 1 + len(t.rows)
    assert report.fmt(2706.1) == "2.7061E+03"


def test_gamma_table(root):
    res = ex.load(root)
    g = report.gamma_table(res, 3)
    assert g.header == ["Function", "", "DMO"]
    f_edmo = res.fitness("EDMO", 1, 3).mean()
    f_dmo = res.fitness("DMO", 1, 3).mean()
    assert g.rows[0][1] == "gamma (f)" and g.rows[0][2] == [f"{f_edmo / f_dmo:.2f}"]
    e_edmo, e_dmo = res.errors("EDMO", 1, 3).mean(), res.errors("DMO", 1, 3).mean()
    assert g.rows[1][1] == "gamma (f - f*)" and g.rows[1][2] == [f"{e_edmo / e_dmo:.2f}"]


def test_build_writes_everything(root, tmp_path):
    out = str(tmp_path / "rep")
    written = report.build(root, out=out, formats=("png",))
    names = {os.path.relpath(p, out) for k in written for p in written[k]}
    assert {"report.md", "tables/summary_D3.md", "tables/summary_D3.csv",
            "tables/summary_D3.tex", "tables/details_D3.csv", "tables/runs_D3.csv",
            "tables/gamma_D3.md", "tables/equal_evals_D3.csv", "archive.npz",
            "plots/friedman_D3.png", "plots/convergence_iterations_D3.png",
            "plots/convergence_evaluations_D3.png", "plots/box_D3.png"} <= names
    text = open(os.path.join(out, "report.md")).read()
    assert "Friedman test over 2 functions and 3 algorithms" in text
    details = list(csv.DictReader(open(os.path.join(out, "tables", "details_D3.csv"))))
    assert len(details) == 6 and details[1]["sign_signedrank"] == "+"
    runs = list(csv.DictReader(open(os.path.join(out, "tables", "runs_D3.csv"))))
    assert len(runs) == 2 * 3 * 6  # functions x algorithms x runs (6: the least n with p < 0.05)

"""The paper's Tables 2, 5, 6, 7 as transcribed (paper_tables.py), and their parser
(scripts/transcribe_paper_tables.py)."""

import importlib.util
import os

import pytest

from edmo_jax.experiments import paper_tables as P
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
